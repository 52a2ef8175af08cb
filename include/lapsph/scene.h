// The scene description: what a scene file says, parsed and checked, before anything is built.
//
// Units are SI throughout: metres, seconds, kilograms, newtons, pascals. Paths inside a scene are
// relative to the scene file. The JSON format is documented in README.md ("Scene format").
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "lapsph/error.h"

namespace lapsph {

using Vec3 = Eigen::Vector3d;

// A primitive solid: a body's shape, or a region that selects particles.
struct Shape {
  enum class Type { kBox, kSphere, kCylinder };
  Type type = Type::kBox;
  Vec3 center = Vec3::Zero();        // m
  Vec3 size = Vec3::Zero();          // box: full edge lengths, m
  double radius = 0.0;               // sphere, cylinder: m
  Vec3 axis = Vec3::UnitZ();         // cylinder: unit axis
  double length = 0.0;               // cylinder: full length along axis, m

  bool contains(const Vec3& p) const;
  double volume() const;                          // m^3
  void bounds(Vec3& lo, Vec3& hi) const;          // axis-aligned bounding box
  std::string describe() const;                   // "box 0.1 x 0.02 x 0.02 m"
};

struct MaterialDesc {
  std::string name;
  enum class Model { kHookean };
  Model model = Model::kHookean;
  double youngs_modulus = 0.0;   // E, Pa
  double poisson_ratio = 0.0;    // nu, dimensionless, in (-1, 0.5)
  double density = 0.0;          // rho, kg/m^3
};

struct BodyDesc {
  std::string name;
  std::string material;          // key into SceneDesc::materials
  int material_index = -1;       // resolved by the parser
  Shape shape;
  double spacing = 0.0;          // lattice spacing dx, m
  Vec3 velocity = Vec3::Zero();  // initial velocity, m/s
  std::string json_path;         // "bodies[2]", for messages raised after parsing
};

// Particles inside `region` (of `body`, or of every body when body is empty).
struct RegionSelection {
  std::string body;              // "" = all bodies
  Shape region;
  std::string json_path;
};

struct FixedDesc : RegionSelection {};

// A total force spread over the selected particles in proportion to their volume.
struct LoadDesc : RegionSelection {
  Vec3 force = Vec3::Zero();     // total, N
  double start = 0.0;            // s: zero before
  double ramp = 0.0;             // s: linear rise from start to start+ramp (0 = step)
};

struct ProbeDesc {
  std::string name;
  std::string body;
  Vec3 point = Vec3::Zero();     // rest position, m
  std::string json_path;
};

enum class IntegratorKind { kVelocityVerlet, kSymplecticEuler };

struct SimulationDesc {
  double duration = 1.0;                  // s of simulated time
  double haptic_rate = 1000.0;            // Hz: one tick = 1/haptic_rate s
  std::optional<double> max_substep;      // s: physics dt bound; none = one substep per tick
  IntegratorKind integrator = IntegratorKind::kVelocityVerlet;
  Vec3 gravity = Vec3(0.0, 0.0, -9.81);   // m/s^2
};

struct OutputDesc {
  double frame_rate = 50.0;               // Hz of simulated time for frame outputs
  bool probes_csv = true;                 // probes.csv, one row per tick
  bool particles_vtk = true;              // particles.pvd + particles_NNNNNN.vtu per frame
};

struct SceneDesc {
  std::string file;                       // the scene file as given
  std::string directory;                  // its folder, for relative paths
  std::string name;
  int version = 1;
  SimulationDesc simulation;
  std::vector<MaterialDesc> materials;
  std::vector<BodyDesc> bodies;
  std::vector<FixedDesc> fixed;
  std::vector<LoadDesc> loads;
  std::vector<ProbeDesc> probes;
  OutputDesc outputs;
};

inline constexpr const char* kSceneFormat = "lapsph-scene";
inline constexpr int kSceneVersion = 1;

// Reads, parses and checks a scene file. Comments (// and /* */) are allowed; unknown keys,
// duplicate keys, wrong types and out-of-range values are errors naming file, JSON path and reason.
Expected<SceneDesc> load_scene(const std::string& path);

// Same, from text in memory; `file` is used in messages and for relative paths.
Expected<SceneDesc> parse_scene(const std::string& text, const std::string& file);

}  // namespace lapsph
