// Scratch: buffers a tick writes and reads again, never saved and never part of the State hash.
#pragma once

#include <array>
#include <limits>
#include <span>
#include <string>
#include <cmath>
#include <cstdint>
#include <utility>
#include <vector>

#include "lapsph/engine/model.h"
#include "lapsph/engine/spatial_grid.h"

namespace lapsph {

// The stages of a tick, in the order step_tick runs them (see src/engine/step.cpp).
enum class StageId : int { kExternalForces = 0, kElasticity, kHourglass, kIntegrate, kVolumeSolve, kConstraints, kContact, kHaptics, kOutput, kCount };
const char* stage_name(StageId id);

struct StageTimers {
  std::array<double, static_cast<int>(StageId::kCount)> seconds{};  // wall time per stage
  std::array<std::int64_t, static_cast<int>(StageId::kCount)> calls{};
};

// Why a tick could not go on: the first bad particle and what was wrong with it.
struct TickFailure {
  bool failed = false;
  bool bad_input = false;            // the scene asked for it (a fixed step past the stable limit)
  std::int32_t particle = -1;
  std::string message;
};

// Contact scratch: the grid, the instruments' particles in world space, the nearest instrument
// particle of each organ particle, and the impulses summed over a tick.
struct ContactScratch {
  SpatialGrid grid;                           // the uniform grid of the organ particles (paper Fig. 4)
  std::vector<Vec3> tool_x, tool_v, tool_n;   // (all instrument particles) world position, velocity, contact normal at the substep's end
  std::vector<std::int32_t> tool_first;       // (instruments + 1) where each instrument's particles start
  std::vector<std::pair<std::int32_t, std::int32_t>> tool_window;  // (parts of all instruments) the particles placed this substep
  std::vector<std::int32_t> touched;          // organ particles with a candidate this substep
  std::vector<std::int32_t> part_touched;     // the same, for the instrument part being searched
  // For each organ particle near an instrument part: the nearest instrument particle and, for the
  // pressure mask (eq. 11), kernel-weighted sums over the part's particles near it: weight,
  // signed plane distance, point, normal, velocity
  struct MaskSum {
    double best_d2 = std::numeric_limits<double>::infinity();
    std::int32_t nearest = -1;
    double w = 0.0, d = 0.0;
    Vec3 p = Vec3::Zero(), n = Vec3::Zero(), v = Vec3::Zero();
  };
  std::vector<MaskSum> mask;                  // (n) of the part holding the nearest particle
  std::vector<MaskSum> part_mask;             // (n) of the part being searched
  std::vector<std::uint8_t> held;             // (n) 1 while grasped
  // organ-organ candidate pairs (i < j, of different bodies, nearer than their reach plus a margin),
  // one list per fixed block of particles i, in the order the pass takes them
  std::vector<std::vector<std::pair<std::int32_t, std::int32_t>>> organ_candidates;
  std::vector<Vec3> body_lo, body_hi;         // (bodies) the box around each body's surface particles, this substep
  std::vector<Vec3> tool_impulse;             // (instruments) N s the organs received from each, this tick
  std::vector<Vec3> grasp_impulse;            // (instruments) the part of it the grasped particles received
  std::vector<Mat3> grasp_rotation;           // (instruments) the instrument frame's rotation where the grasped particles last followed it
  std::vector<std::int32_t> tool_contacts;    // (instruments) most organ particles touched in one substep
  std::vector<Vec3> contact_points;           // organ particles touching an instrument in the last substep
  std::vector<std::pair<std::int32_t, std::int32_t>> jaw_contacts;  // (instrument, particle) touching a jaw, last substep
  std::vector<std::pair<std::int32_t, std::int32_t>> tool_touches;  // (instrument, particle) touching any part, last substep
  std::vector<Vec3> tool_body_impulse;        // (instruments x bodies) N s each body received from each instrument, this tick
  std::vector<std::pair<std::int32_t, Vec3>> pushed;  // organ particles an instrument pushed this substep, with the normal
  std::int64_t pairs_tested = 0, organ_pairs = 0;  // this tick
};

// The split integrator's implicit volumetric solve (src/engine/volume_solve.cpp).
struct VolumeSolveScratch {
  std::vector<double> pressure;      // (n) sigma0: dU/dt at the last force pass, Pa
  std::vector<double> tangent;       // (n) k = d pressure / dt, Pa
  std::vector<Mat43> gradient;       // (n) H_i = (dt/dF)_i B_i, padded
  std::vector<Vec4> inverse_mass;    // (n) 1/m per axis, 0 along held axes (clamped, fixed, grasped, pushed), padded
  std::vector<Vec4> normal;          // (n) State::tool_contact's normal, zero elsewhere: held along it
  // The solve's own copy of the neighbour lists, each padded with pairs of i with itself (zero
  // coefficients) to a multiple of four pairs: its loops take four pairs at a time with no
  // remainder, so their trip counts are whole and branch alike. c and e are in this layout.
  std::vector<std::int32_t> padded_begin;     // (n + 1)
  std::vector<std::int32_t> padded_neighbor;  // (padded nnz) j, or i itself in the padding
  std::vector<Vec4f> c, e;           // (padded nnz) H_i d_ij and H_j d_ij, padded (float: the solve's tolerance is far coarser)
  std::vector<Vec4> q;               // (n) H_i g_i, padded
  std::vector<Vec4f> q_f;            // (n) q in float, for the CG iterations
  std::vector<Vec4f> volume_inverse_mass_f;  // (n) V_i times inverse_mass, float
  std::vector<std::int32_t> pushed;  // the particles with a nonzero normal, in order
  // inverse_mass and volume_inverse_mass_f as the model holds them (clamped and fixed axes), and the
  // particles whose entries this tick holds otherwise (grasped, pushed): prepare_volumetric restores
  // and sets only those
  std::vector<Vec4> model_inverse_mass;
  std::vector<Vec4f> model_volume_inverse_mass_f;
  std::vector<std::int32_t> changed;
  std::vector<float> p_f;            // (n) the search direction p, float
  std::vector<double> compliance;    // (n) V_i / k_i
  std::vector<double> diagonal_mass; // (n) V_i^2 sum_k |dt_i/dx_k|^2 / m_k: the dt^2 part of the Jacobi diagonal
  std::vector<double> inverse_diagonal;  // (n) Jacobi preconditioner: 1 / A_ii
  std::vector<double> sigma, r, z, p, Ap;  // (n) conjugate gradients
  std::vector<Vec4f> y, velocity;    // (n) the velocity with the start's force; the velocity after the kick (float, padded)
  std::vector<Vec4f> direction_velocity;  // (n) M^-1 f_vol of the search direction p (float, see volume_solve.cpp)
  std::vector<Vec4f> direction_force;     // (n) f_vol of p over V (float): p_k q_k + sum_i p_i e_ki
  std::vector<double> start_pressure;  // (n) where the solve starts: sigma0 plus State::pressure_increment
  std::vector<Vec4> start_force;     // (n) f_vol(start_pressure), from the force pass
  std::vector<Vec4f> force_change;   // (n) f_vol(sigma) - f_vol(start_pressure) over V, summed over the CG steps (float, as its terms)
  std::vector<Vec4> solved_force;    // (n) f_vol(sigma): the pressure force the solve applied, N, padded
  std::vector<double> partial;       // per reduction block, its sums side by side
  int iterations_last_tick = 0;      // over the tick's substeps
  int max_iterations = 0;            // most in one substep, this run
  std::int64_t iterations_total = 0;
  std::int64_t unconverged = 0;      // substeps that stopped at implicit_max_iterations
};

struct Scratch {
  std::vector<Vec3> force;           // (n) total force on each particle, N
  std::vector<Vec3> reaction;        // (fixed regions) N, each region's force on its bodies over the tick's last substep
  std::vector<Vec3> probe_external;  // (model.force_probe_particles) N, the external force on each, last force pass
  std::vector<Vec3> probe_force;     // (force probes) N, the tissue's internal force on each probe's region, last substep
  std::vector<Vec4> displacement;    // (n) u = x - X, padded
  std::vector<Mat3> deformation;     // (n) F_i, eq. 4 (with correction)
  std::vector<Mat43> piola_b;        // (n) P_i B_i: first Piola stress times the correction, padded
  std::vector<double> wave_modulus;  // (n) current p-wave modulus, Pa (sets the stable step)
  std::vector<std::uint8_t> bad;     // (n) 1 where F is not finite, absurdly strained, or inverted with the clamp off
  std::vector<Mat3> held_deformation;   // (n) F of a grasped particle, set for the force pass (elasticity.cpp)
  std::vector<std::uint8_t> is_held;    // (n) 1 during a force pass where the particle is grasped
  std::vector<Vec3> smoothed_velocity;         // (n) XSPH velocity used by the drift
  // second-order quadrature only: Q_i,d = 2 V_i c_i F_i T_i,d (3n, paired with dG_d) and each
  // particle's energy of its strain gradient (n)
  std::vector<Mat3> quadrature_q;
  std::vector<double> quadrature_energy;
  std::vector<Vec3> start_position, start_velocity;  // (n) RK2 state at the start of a substep
  int substeps_last_tick = 0;
  double stable_dt_last_tick = 0.0;  // s
  double min_stable_dt = 0.0;        // s, smallest CFL limit seen in the run
  int max_substeps = 0;
  std::int64_t mid_tick_resplits = 0;  // ticks whose substeps were shortened after a force pass
  ContactScratch contact;
  VolumeSolveScratch volume;
  TickFailure failure;
  StageTimers timers;
};

Scratch make_scratch(const Model& model);

// What the last tick found besides the state, read-only, for debug views (valid until the next tick).
// The task stage (src/app/task.cpp) scores a session from the last two.
struct TickFindings {
  std::span<const Vec3> contact_points;  // organ particles touching an instrument in the last substep
  const SpatialGrid* contact_grid = nullptr;  // the last substep's contact grid (paper Fig. 4), if one was built
  std::span<const std::pair<std::int32_t, std::int32_t>> tool_touches;  // (instrument, particle) touching, last substep
  std::span<const Vec3> tool_body_impulse;  // (instruments x bodies) N s each body received from each instrument, this tick
  std::span<const Mat3> deformation;        // (n, or empty) F of each particle at the tick's last elastic force pass
  std::span<const Vec3> reactions;          // (fixed regions) N, each region's force on its bodies, last substep
  std::span<const Vec3> force_probes;       // (force probes) N, the tissue's internal force on each region, last substep
};
inline TickFindings tick_findings(const Scratch& s) {
  return {s.contact.contact_points, s.contact.grid.cell > 0 && !s.contact.grid.start.empty() ? &s.contact.grid : nullptr,
          s.contact.tool_touches, s.contact.tool_body_impulse, s.deformation, s.reaction, s.probe_force};
}

}  // namespace lapsph
