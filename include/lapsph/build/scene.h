// The scene description: what a scene file says, parsed and checked, before anything is built.
//
// Units are SI throughout: metres, seconds, kilograms, newtons, pascals. Paths inside a scene are
// relative to the scene file. The JSON format is documented in README.md ("Scene format").
#pragma once

#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "lapsph/engine/error.h"
#include "lapsph/engine/instrument.h"
#include "lapsph/engine/kernels.h"
#include "lapsph/engine/materials.h"
#include "lapsph/engine/model.h"
#include "lapsph/build/task.h"
#include "lapsph/organ/prepare.h"

namespace lapsph {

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

struct BodyDesc {
  std::string name;
  std::string material;          // key into SceneDesc::materials
  int material_index = -1;       // resolved by the parser
  Shape shape;                   // a primitive, unless `organ` or `model_file` is set
  std::optional<OrganRecipe> organ;  // an organ prepared from a CT ("volume") or a mesh ("mesh"), cached
  std::string model_file;        // an organ prepared by `lapsph prepare` ("model")
  double spacing = 0.0;          // lattice spacing dx, m (0: from `particles`)
  long long particles = 0;       // target particle count for an organ body (instead of spacing)
  Vec3 velocity = Vec3::Zero();  // initial velocity, m/s
  std::optional<Vec3> color;     // display colour, linear RGB in [0, 1] (default: by name, then a palette)
  std::string json_path;         // "bodies[2]", for messages raised after parsing
};

// Particles inside `region` (of `body`, or of every body when body is empty).
struct RegionSelection {
  std::string body;              // "" = all bodies
  Shape region;
  std::string json_path;
};

// Particles held at their rest position: along every axis, or only along some ("axes": "z" is a
// frictionless support, a roller).
struct FixedDesc : RegionSelection {
  std::uint8_t axes = 7;         // bit 0: x, bit 1: y, bit 2: z
};

// A total force spread over the selected particles in proportion to their volume.
struct LoadDesc : RegionSelection {
  Vec3 force = Vec3::Zero();     // total, N
  // kVolume: shared by the selected particles by volume. kTraction: a uniform traction on the face
  // the region selects, shared as the discretisation's nodal forces of that traction (build_model.cpp)
  enum class Distribution { kVolume, kTraction } distribution = Distribution::kVolume;
  double start = 0.0;            // s: zero before
  double ramp = 0.0;             // s: linear rise from start to start+ramp (0 = step)
};

// The tissue's internal force on the selected particles, reported every tick (force_probes.cpp).
struct ForceProbeDesc : RegionSelection {
  std::string name;
};

struct ProbeDesc {
  std::string name;
  std::string body;
  Vec3 point = Vec3::Zero();     // rest position, m
  std::string json_path;
};

struct SimulationDesc {
  double duration = 1.0;                  // s of simulated time
  double haptic_rate = 1000.0;            // Hz: one tick = 1/haptic_rate s
  std::optional<double> max_substep;      // s: physics dt bound; none = one substep per tick
  IntegratorKind integrator = IntegratorKind::kVelocityVerlet;
  double implicit_tolerance = 1e-2;   // split: relative residual of the pressure solve (README "Speed and accuracy")
  int implicit_max_iterations = 100;  // split: CG iterations per substep at most
  Vec3 gravity = Vec3(0.0, 0.0, -9.81);   // m/s^2
  double gravity_ramp = 0.0;              // s: gravity grows linearly from zero over this long
  double settle = 0.0;                    // s stepped before time 0 to rest under gravity (0: none)
  double settle_damping = 50.0;           // 1/s: mass damping while settling
  double cfl = 0.3;                       // stable dt = cfl * spacing / p-wave speed (times the measured scale)
  StabilityGuard stability = StabilityGuard::kAuto;  // where the guard's limit comes from
  StepPolicy step_policy = StepPolicy::kAdapt;
};

struct OutputDesc {
  double frame_rate = 50.0;               // Hz of simulated time for frame outputs
  bool probes_csv = true;                 // probes.csv, one row per tick
  bool reactions_csv = true;              // reactions.csv, one row per tick (scenes with fixed regions or force probes)
  bool particles_vtk = true;              // particles.pvd + particles_NNNNNN.vtu per frame
  bool surfaces_vtk = true;               // surfaces.pvd + surfaces_NNNNNN.vtp per frame (organ bodies)
};

// The laparoscope's script: at `time`, the controls of a scope through its trocar. Between keyframes
// the controls are interpolated linearly; before the first and after the last they are held.
struct ScopeKeyframe {
  double time = 0.0;         // s
  double insertion = 0.05;   // m: trocar to scope tip along the shaft
  double pitch = 0.0;        // rad: pivot about the trocar, up/down
  double yaw = 0.0;          // rad: pivot about the trocar, left/right
  double roll = 0.0;         // rad: about the shaft (turns a 30-degree optic's view around it)
};

struct CameraDesc {
  enum Kind { kLaparoscope, kFree } kind = kLaparoscope;
  double fov_deg = 70.0;      // vertical field of view
  // laparoscope: the shaft passes through the trocar; at zero pivot it points along `direction`
  // "" (its own trocar, direction, up and keyframes below), or the instrument that carries the scope:
  // then the scope is that instrument, driven like any other (keyframes, a recording or a live
  // device), its controls are in the State and instruments.csv, and a replay sees what it saw
  std::string instrument;
  Vec3 trocar = Vec3::Zero();
  Vec3 direction = Vec3(0, 0, -1);  // into the body, unit
  Vec3 up = Vec3(0, 1, 0);          // the image's up at zero roll (projected off the shaft)
  double optic_deg = 0.0;           // 0 or 30: the view is tilted this far from the shaft, towards image-down
  std::vector<ScopeKeyframe> keyframes;
  double light_range = 0.08;        // m: the tip light has fallen to half at this distance
  // free camera
  Vec3 eye = Vec3(0, -0.3, 0), target = Vec3::Zero();
  std::string json_path;
};

struct RenderDesc {
  bool enabled = false;             // a "render" section turns frame outputs on
  int width = 640, height = 480;    // pixels
  bool png = true;                  // frame_NNNNNN.png per frame
  std::string video;                // "" (none) or a file name ending .mp4 or .avi
  CameraDesc camera;                // the scene's camera (its laparoscope, which a task's view goals judge)
  std::optional<CameraDesc> viewer; // `run --camera`: a free camera that draws the frames instead
  // debug: particles as point sprites, coloured by Green strain (red at 10 %) or von Mises Cauchy
  // stress (red at 10 % of the body's Young's modulus)
  enum ParticleView { kNone, kStrain, kStress } particles = kNone;
  bool organs = true;               // draw the organs' skinned surfaces
  // The most organ triangles a frame draws, all organs together: each organ's display surface is
  // decimated at build to its share when they have more. kAutoTriangles: one per
  // kPixelsPerTriangle pixels of the frame (a 25k-triangle surface is wasted on 320x240); 0: the
  // surfaces as prepared (surface.triangles), whatever the frame.
  static constexpr long long kAutoTriangles = -1;
  static constexpr long long kPixelsPerTriangle = 12;
  long long triangles = kAutoTriangles;
  // where the surfaces are skinned (eq. 12): on the CPU, or in compute shaders that write the
  // vertex buffer (bench/bench_render.cpp measures both)
  enum Skinning { kCpuSkinning, kGpuSkinning } skinning = kCpuSkinning;
  // organ surfaces in frames and surfaces.vtp: 1 carries each vertex's offset from a particle by the
  // particle's F (exact for rigid and affine motion), 0 is the paper's eq. 12 (translations only)
  int skinning_order = 1;
  bool grid = false;                // debug: the occupied cells of a uniform grid of the particles (paper Fig. 4)
  bool force_arrow = false;         // debug: each load's force at its particles' centre, each instrument's contact force
  bool contacts = false;            // debug: organ particles touching an instrument, drawn through everything
  std::string json_path;
};

// One rigid part of an instrument, in the instrument's frame: origin at the jaw pivot, the tip
// towards +z, the shaft along -z (the frame of the LapGym meshes, which are in mm).
struct InstrumentPartDesc {
  enum Kind { kMesh, kSphere } kind = kMesh;
  std::string file;             // mesh: a closed surface mesh
  double scale = 1e-3;          // mesh: file units -> m
  double radius = 0.0;          // sphere: m
  Vec3 center = Vec3::Zero();   // sphere: m, instrument frame
  JawSide jaw = JawSide::kFixed;  // jaws turn about the local x axis by +-opening/2
  std::string json_path;
};

// A kinematic instrument through its trocar (a remote centre of motion).
struct InstrumentDesc {
  std::string name;
  std::vector<InstrumentPartDesc> parts;
  Vec3 trocar = Vec3::Zero();           // m, the port
  Vec3 direction = Vec3(0, 0, -1);      // unit, the shaft into the body at zero pivot
  Vec3 up = Vec3(0, 1, 0);              // the instrument's local +y at zero roll
  double spacing = 1.5e-3;              // m, surface particle spacing
  double jaw_min = 0.0, jaw_max = M_PI / 3.0;  // rad, the jaw opening's range (0..60 degrees)
  double grasp_below = M_PI / 18.0;     // rad (10 degrees): jaws closing below this hold the tissue between them
  double friction = 0.3;                // Coulomb coefficient, instrument on tissue
  // N: a grasp holds the tissue until the jaws must pull on it harder than this; then it slips out.
  // 5 N is the pull at which Heijnsdijk et al. (2004) held pig bowel in laparoscopic graspers.
  double holding_force = 5.0;
  // lattice spacings: while the jaws hold, free tissue is kept this far from the held tissue
  // (0: off, the jaws act through the grasp alone); at most 1
  double held_tissue_clearance = 0.0;
  // true ("held_tissue": "rigid"): held tissue keeps the deformation it had when the jaws took it,
  // turned with them, and exerts no elastic force; false ("elastic"): its F is the neighbour sum's
  bool held_tissue_rigid = false;
  std::vector<ToolKeyframe> keyframes;
  std::string json_path;
};

// Static rigid geometry (for example the abdominal wall): instruments touch it through Bullet.
struct EnvironmentDesc {
  std::string name;
  std::string file;
  double scale = 1e-3;
  std::string json_path;
};

struct ContactDesc {
  bool enabled = true;
  double organ_friction = 0.2;          // Coulomb coefficient between organs
  // Organ-organ pairs: 0 rigid (each pair projected to its distance every substep); kTissue the
  // series stiffness of the two particles' own tissue, E spacing each; or N/m per pair.
  static constexpr double kTissue = -1.0;
  double organ_stiffness = 0.0;
  bool pressure_mask = true;            // eq. 11: share each instrument contact among the instrument particles around it
  // m/s: an instrument pushes a particle out of itself at most this much faster than its own surface
  // moves towards the particle (infinity: all the way in one substep)
  double depenetration_speed = 1.0;
};

// The force sent to the haptic device, one per instrument per tick, after the safety filter.
struct HapticsDesc {
  double max_force = 3.3;               // N, clamp (Geomagic Touch continuous force)
  double max_rate = 1000.0;             // N/s, rate limit
  double ramp = 0.05;                   // s, ramp-in after first contact
  double fade = 0.01;                   // s, fade to zero after a failed tick
  double stall = 0.02;                  // s of wall time without a tick (real time) before the force fades
  double environment_stiffness = 400.0; // N/m, wall force per metre of penetration into rigid geometry
  std::string replay;                   // "" (script) or an instruments.csv recording to drive the instruments
  // "" (script), or a live device: "igtl:PORT" (an OpenIGTLink server on every interface) or
  // "igtl:localhost:PORT" (loopback only); see include/lapsph/app/igtl_device.h
  std::string device;
  double device_timeout = 0.1;          // s of wall time without a message before a live client counts as silent
  double device_scale = 1e-3;           // m per unit of the client's positions (mm: Slicer and PLUS)
  std::string json_path = "haptics";
};

struct SceneDesc {
  std::string file;                       // the scene file as given
  std::string directory;                  // its folder, for relative paths
  std::string name;
  int version = 1;
  SimulationDesc simulation;
  ElasticityDesc elasticity;
  std::vector<MaterialDesc> materials;
  std::vector<BodyDesc> bodies;
  std::vector<FixedDesc> fixed;
  std::vector<LoadDesc> loads;
  std::vector<ProbeDesc> probes;
  std::vector<ForceProbeDesc> force_probes;
  OutputDesc outputs;
  RenderDesc render;
  std::vector<InstrumentDesc> instruments;
  std::vector<EnvironmentDesc> environment;
  ContactDesc contact;
  HapticsDesc haptics;
  std::optional<TaskDesc> task;           // a "task" section: goals and limits, scored every tick
};

}  // namespace lapsph
