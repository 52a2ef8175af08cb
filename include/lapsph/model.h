// Model: everything that is constant once a scene is built (see ../shared/STYLE.md, after MuJoCo's
// mjModel). Particle data is stored as flat arrays over all bodies; body b owns the particle range
// [bodies[b].first, bodies[b].first + bodies[b].count).
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "lapsph/instrument.h"
#include "lapsph/kernels.h"
#include "lapsph/materials.h"
#include "lapsph/scene.h"
#include "lapsph/prepare.h"

namespace lapsph {

struct BodyModel {
  std::string name;
  int material = -1;             // index into Model::materials
  std::int32_t first = 0;        // first particle
  std::int32_t count = 0;        // number of particles
  double spacing = 0.0;          // lattice spacing, m
  double shape_volume = 0.0;     // analytic volume of the primitive, m^3
  double sampled_volume = 0.0;   // sum of particle volumes, m^3
  double mass = 0.0;             // kg
  std::string shape;             // human-readable description of the primitive or the organ's recipe
  TriangleMesh surface;          // organs: the display surface at rest (empty for primitives)
  SkinWeights skin;              // organs: surface vertex -> this body's particles (local indices), eq. 12
  Vec3 color = Vec3::Ones();     // display colour, linear RGB
};

// A distributed load: particle k of the load gets weight[k] * factor(t) * total_force.
struct LoadModel {
  std::vector<std::int32_t> particles;
  std::vector<double> weight;    // V_i / sum V, sums to 1
  Vec3 total_force = Vec3::Zero();  // N
  double start = 0.0, ramp = 0.0;   // s (the script that drives Controls::load_factor)
};

struct ProbeModel {
  std::string name;
  std::int32_t particle = -1;    // nearest rest particle of the probed body
  double distance = 0.0;         // from the requested point to that particle, m
};

// One pipeline stage and whether this scene builds it.
struct Stage {
  std::string name;
  bool built = false;
  std::string reason;            // why built or why not
};

// Total-Lagrangian SPH data, all computed once from the rest configuration (paper Sec. 3.1:
// "the neighbor information and density of each particle is pre-computed"). Neighbours of particle
// i are neighbor[neighbor_begin[i] .. neighbor_begin[i+1]), in increasing index order, all in i's body.
struct ElasticModel {
  bool enabled = false;
  ElasticityDesc settings;
  std::vector<MaterialLaw> laws;            // (materials)
  std::vector<Kernel> kernel;               // (bodies) support h = settings.support * spacing
  std::vector<std::int32_t> neighbor_begin; // (n + 1)
  std::vector<std::int32_t> neighbor;       // (nnz) j
  std::vector<Vec3> vgrad;                  // (nnz) V_j grad W(X_i - X_j), the d_ij of eq. 7
  std::vector<double> vw;                   // (nnz) V_j W(|X_i - X_j|), for XSPH and hourglass control
  std::vector<Vec3> vgrad_sum;              // (n) sum_j V_j grad W(X_i - X_j): zero in the interior
  std::vector<int> material_of_body;        // (bodies) index into laws
  std::vector<Mat3> correction;             // (n) B_i: Bonet-Lok correction, pseudo-inverse of M_i (I when off)
                                            //     (a thin neighbourhood's blind directions get F = I)
  std::vector<std::int8_t> rank;            // (n) rank of M_i (3 in the interior of a solid)
  std::vector<double> density;              // (n) rest density by kernel summation, kg/m^3
  std::vector<double> volume;               // (n) V_i in the SPH sums: dx^3, or m_i / density_i
  std::vector<double> youngs_modulus;       // (bodies) small-strain E of the body's law, for hourglass control
};

// Contact (paper Sec. 4): a uniform grid over the organ particles, rebuilt every substep, finds
// instrument-organ and organ-organ pairs within its cell edge; impulses with Coulomb friction answer
// them. The pressure mask (eq. 11) shares each instrument contact among the instrument's particles
// around the nearest one (InstrumentModel::mask_points).
struct ContactModel {
  bool enabled = false;                 // the grid is built: instruments, or bodies that can touch
  bool organ_organ = false;             // two or more bodies, at least one movable
  double cell = 0.0;                    // m, grid cell edge = the largest search radius
  double organ_friction = 0.0;
  bool pressure_mask = false;
  std::vector<double> radius;           // (bodies) contact radius of a particle: half its spacing, m
  std::vector<std::uint8_t> surface;    // (n) 1 for particles on a body's surface (organ-organ pairs)
};

// Static rigid geometry for Bullet.
struct EnvironmentModel {
  std::string name;
  TriangleMesh mesh;                    // m, world frame
};

struct Model {
  std::string scene_file;
  std::string scene_name;

  // time
  double tick_dt = 1e-3;          // s, 1/haptic_rate
  int substeps_per_tick = 1;      // at least this many per tick (from max_substep); the CFL guard adds more
  double substep_dt = 1e-3;       // s, tick_dt / substeps_per_tick
  double cfl = 0.3;
  StepPolicy step_policy = StepPolicy::kAdapt;
  double rest_stable_dt = 0.0;    // s, CFL limit at rest (infinity without elasticity)
  std::int64_t ticks_total = 0;   // duration * haptic_rate, rounded
  std::int64_t ticks_per_frame = 1;
  IntegratorKind integrator = IntegratorKind::kVelocityVerlet;
  Vec3 gravity = Vec3::Zero();    // m/s^2

  // particles (n = rest_position.size())
  std::vector<Vec3> rest_position;      // (n) X, m
  std::vector<double> volume;           // (n) V, m^3
  std::vector<double> mass;             // (n) m, kg
  std::vector<double> inverse_mass;     // (n) 1/m, 0 for clamped particles
  std::vector<std::int32_t> body_of;    // (n) owning body
  std::vector<std::uint8_t> clamped;    // (n) 1 when inside a fixed region along every axis
  std::vector<std::uint8_t> fixed_axes; // (n) bit a set: held along axis a (7 for clamped particles)

  std::vector<BodyModel> bodies;
  std::vector<MaterialDesc> materials;
  std::vector<LoadModel> loads;
  std::vector<ProbeModel> probes;
  ElasticModel elastic;
  std::vector<Stage> stages;
  OutputDesc outputs;
  RenderDesc render;             // frames drawn off-screen (render.enabled)
  std::vector<InstrumentModel> instruments;
  std::vector<EnvironmentModel> environment;
  ContactModel contact;
  HapticsDesc haptics;
  std::vector<std::string> warnings;    // found while building; copied to the run summary

  std::int32_t particle_count() const { return static_cast<std::int32_t>(rest_position.size()); }
  bool stage_built(const std::string& name) const;
};

// Limits checked before any particle is allocated.
struct BuildLimits {
  std::uint64_t memory_budget_bytes = 0;  // 0 = ask the system (80 % of available memory)
  std::string cache_dir = default_cache_dir();  // prepared organs ("" = no cache)
  // Called while organs are prepared: (body name, stage, fraction).
  std::function<void(const std::string&, const std::string&, double)> progress;
};

// Bytes the built model, state and scratch need per particle (used by the memory estimate).
std::uint64_t bytes_per_particle(const ElasticityDesc& elasticity);

// Builds the Model from a checked scene: samples bodies, selects regions, finds probes, plans
// stages. Refuses (with the estimate) a scene whose particles would not fit in memory.
Expected<Model> build_model(const SceneDesc& scene, const BuildLimits& limits = {});

}  // namespace lapsph
