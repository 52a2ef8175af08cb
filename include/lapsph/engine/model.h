// Model: everything the step reads that is constant once a scene is built (after MuJoCo's mjModel).
// Nothing else: how long to run, what to write, what to draw and the haptic device's limits are the
// run's configuration (include/lapsph/build/build_model.h, RunConfig). Particle data is stored as
// flat arrays over all bodies; body b owns the particle range
// [bodies[b].first, bodies[b].first + bodies[b].count).
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "lapsph/engine/instrument.h"
#include "lapsph/engine/kernels.h"
#include "lapsph/engine/materials.h"
#include "lapsph/engine/mesh.h"

namespace lapsph {

// kSplit: explicit (symplectic Euler) for the elastic force less its volumetric part, linearly
// implicit for the volumetric part (README Physics notes 7): the step is bound by the shear wave.
enum class IntegratorKind { kVelocityVerlet, kSymplecticEuler, kRK2, kSplit };

// Where the stability guard's limit at rest comes from: the estimate dx / c_p, or that estimate
// scaled per body to the limit 2 / omega_max measured by power iteration at build (README
// "Stability guard"). kAuto: measured for the split integrator, the estimate for the others.
enum class StabilityGuard { kAuto, kEstimate, kMeasured };

// What happens when the stable time step (CFL) is shorter than the scene's max_substep.
enum class StepPolicy { kAdapt, kRefuse };

// SPH elasticity settings, shared by every body (paper Sec. 3).
struct ElasticityDesc {
  bool enabled = true;
  KernelKind kernel = KernelKind::kSpiky;
  double support = 2.0;          // kernel support radius h in units of each body's spacing
  // The defaults are the accurate mode (README "Accuracy, measured by the tests"); the real-time
  // training scenes choose correction_order 1 and the midpoint rule.
  bool correction = true;    // kernel-gradient correction
  int correction_order = 2;  // 1: Bonet-Lok (linear fields exact); 2: quadratic fields exact too
  // Each particle's energy integrated over its cell with the strain's gradient (README Physics notes
  // 11), not at its centre alone: needs correction_order 2, whose quadratic fit gives that gradient
  bool second_order_quadrature = true;
  bool kernel_sum_volumes = false;  // V = m / rho with rho = sum_j m_j W_ij (the paper) instead of dx^3
  StrainMeasure strain = StrainMeasure::kGreen;
  double hourglass = 0.0;        // zero-energy mode penalty (Ganzenmueller 2015), dimensionless
  double xsph = 0.0;             // XSPH velocity smoothing epsilon in [0, 1]
  double damping = 0.0;          // mass-proportional damping rate c, 1/s: f = -c m v
  // Inversion-robust stress (Irving et al. 2004; README Physics notes): the law is evaluated at F
  // with its principal stretches clamped to at least this value, and below it the stress goes on
  // linearly with the body's rest p-wave modulus, through det F = 0 and past it. 0.6 lies above
  // 1/sqrt(3), where St.Venant-Kirchhoff's uniaxial stress turns back. 0: the laws as written, and
  // an inverted particle stops the run.
  double inversion_clamp = 0.6;
  // Stiffening cap of the organ laws (README Physics notes 8): their exponential (eq. 10's
  // exp(2 lambda3 tr eps), the hyperelastic law's exp(lambda3 (Ibar1 - 3))) may stiffen the tissue
  // by at most this factor over its rest value; beyond it the exponential goes on linearly (C1), so
  // a particle torn far past rupture strains does not drive the stable step to zero. 0: as written.
  double stiffening_cap = 0.0;
};

struct BodyModel {
  std::string name;
  int material = -1;             // index into ElasticModel::laws
  std::int32_t first = 0;        // first particle
  std::int32_t count = 0;        // number of particles
  double spacing = 0.0;          // lattice spacing, m
  Vec3 initial_velocity = Vec3::Zero();  // m/s, of every particle that is not clamped
};
// A distributed load: particle k of the load gets weight[k] * factor(t) * total_force.
struct LoadModel {
  std::vector<std::int32_t> particles;
  std::vector<double> weight;    // V_i / sum V, sums to 1
  Vec3 total_force = Vec3::Zero();  // N
  double start = 0.0, ramp = 0.0;   // s (the script that drives Controls::load_factor)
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
  std::vector<Vec3> vgrad;                  // (nnz) V_j grad W(X_i - X_j), the d_ij of eq. 7 (F's coefficient)
  // (nnz) the force's coefficient of pair (i, j), -(V_j / V_i) times j's vgrad for i; empty when it is
  // vgrad itself (the kernel's gradient is antisymmetric: all but the quadratic correction)
  std::vector<Vec3> vgrad_force;
  // Second-order quadrature only (else empty): dG_d/du_j, G_d = dF/dX_d = sum_j (u_j - u_i) h_ij,d^T
  // with h_ij,d = hessian[a].col(d) (the quadratic fit's Hessian of pair a); the force's reverse
  // coefficients hessian_reverse[a] = hessian of pair (j, i); hessian_sum[i] = sum_j hessian[a];
  // quadrature_weight[i] = dx_i^2 / 24 (a cell's second moment over 2); the rest moduli per body
  std::vector<Mat3> hessian, hessian_reverse, hessian_sum;
  std::vector<double> quadrature_weight, quadrature_lambda, quadrature_mu;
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
  // (bodies) compliance of a particle of the body against another organ, m/N: a pair's compliance is
  // the sum of its two particles' (springs in series); all zero: rigid projection
  std::vector<double> organ_compliance;
  bool pressure_mask = false;
  // m/s: the push-out of a particle found inside an instrument (or inside its held tissue) is at
  // most (v_tool.n + depenetration_speed) dt in a substep; what is left, the next substeps remove
  double depenetration_speed = std::numeric_limits<double>::infinity();
  double environment_stiffness = 0.0;  // N/m, the wall force per metre an instrument is inside rigid geometry
  std::vector<double> radius;           // (bodies) contact radius of a particle: half its spacing, m
  std::vector<std::uint8_t> surface;    // (n) 1 for particles on a body's surface (organ-organ pairs)
};

// Static rigid geometry for Bullet.
struct EnvironmentModel {
  std::string name;
  TriangleMesh mesh;                    // m, world frame
};

struct Model {
  // time
  double tick_dt = 1e-3;            // s, 1/haptic_rate
  int min_substeps_per_tick = 1;    // from max_substep; the CFL guard and the instruments' travel add more
  double max_substep_dt = 1e-3;     // s, tick_dt / min_substeps_per_tick: no substep is longer
  double cfl = 0.3;
  std::vector<double> stability_scale;  // (bodies, or empty: 1) measured limit / (dx / c_p) at rest
  StepPolicy step_policy = StepPolicy::kAdapt;
  IntegratorKind integrator = IntegratorKind::kVelocityVerlet;
  double implicit_tolerance = 1e-2;   // kSplit: relative residual of the pressure solve
  int implicit_max_iterations = 100;  // kSplit: CG iterations per substep at most
  Vec3 gravity = Vec3::Zero();      // m/s^2
  double gravity_ramp = 0.0;        // s: gravity grows linearly from zero over this long (0: whole from the start)
  int settle_ticks = 0;             // ticks stepped before tick 0, to rest under gravity (src/engine/settle.cpp)
  double settle_damping = 0.0;      // 1/s: the mass damping while settling

  // particles (n = rest_position.size())
  std::vector<Vec3> rest_position;      // (n) X, m
  std::vector<double> volume;           // (n) V, m^3
  std::vector<double> mass;             // (n) m, kg
  std::vector<double> inverse_mass;     // (n) 1/m, 0 for clamped particles
  std::vector<std::int32_t> body_of;    // (n) owning body
  std::vector<std::uint8_t> clamped;    // (n) 1 when inside a fixed region along every axis
  std::vector<std::uint8_t> fixed_axes; // (n) bit a set: held along axis a (7 for clamped particles)
  std::vector<std::string> fixed_names;  // (fixed regions) as the scene names them: "fixed[k]"
  std::vector<std::int32_t> held;        // particles held along some axis, increasing
  std::vector<std::int32_t> held_by;     // (held) the first fixed region that selects each
  // force probes (scene "force_probes"): the tissue's internal force on a region, src/engine/force_probes.cpp
  std::vector<std::string> force_probe_names;       // (force probes) as the scene names them
  std::vector<std::int32_t> force_probe_begin;      // (force probes + 1) each probe's range in force_probe_particles
  std::vector<std::int32_t> force_probe_particles;  // increasing within each probe

  std::vector<BodyModel> bodies;
  std::vector<LoadModel> loads;
  ElasticModel elastic;
  std::vector<InstrumentModel> instruments;
  std::vector<EnvironmentModel> environment;
  ContactModel contact;

  std::int32_t particle_count() const { return static_cast<std::int32_t>(rest_position.size()); }
};

}  // namespace lapsph
