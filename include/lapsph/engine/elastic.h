// SPH elasticity stages (paper Sec. 3): the elastic force, hourglass control and the stability
// (CFL) guard, one file each in src/engine/. The rest precompute is the build's
// (src/build/elastic_precompute.cpp).
#pragma once

#include "lapsph/engine/scratch.h"
#include "lapsph/engine/state.h"
#include "lapsph/engine/threads.h"

namespace lapsph {


// (model.elastic, state.position, state.grasped, scratch.contact.grasp_rotation)
//   => (scratch.deformation, piola_b, wave_modulus, bad, force +=)
//   F_i = I + sum_j V_j (u_j - u_i) grad W_ij^T B_i                eq. 4, corrected
//   S_i = C(eps_i) eps_i (or the hyperelastic law), P_i = F_i S_i   eqs. 3, 5, 8-10
//   f_i += V_i sum_j (P_i B_i + P_j B_j) V_j grad W_ij              eqs. 6-7, gathered
// A particle held by an instrument with held_tissue_rigid has F = R F(grasp) instead and no
// stress in the force (its rotation: scratch.contact.grasp_rotation, set by step_tick and
// follow_grasps; a caller outside step_tick sets it with set_grasp_rotations).
// F_i = I + (sum_j V_j (u_j - u_i) grad W_ij^T) B_i: eq. 4 with the Bonet-Lok correction, from the
// displacements u = x - X (so the rest state gives F = I exactly).
inline Mat3 deformation_gradient(const ElasticModel& e, const std::vector<Vec3>& displacement, std::int64_t i) {
  const Vec3 ui = displacement[static_cast<std::size_t>(i)];
  Mat3 G = Mat3::Zero();
  for (std::int32_t a = e.neighbor_begin[static_cast<std::size_t>(i)]; a < e.neighbor_begin[static_cast<std::size_t>(i) + 1]; ++a)
    G.noalias() += (displacement[static_cast<std::size_t>(e.neighbor[static_cast<std::size_t>(a)])] - ui) * e.vgrad[static_cast<std::size_t>(a)].transpose();
  return Mat3::Identity() + G * e.correction[static_cast<std::size_t>(i)];
}

void accumulate_elastic_forces(const Model& model, const State& state, Scratch& scratch, ThreadPool& pool);

// (model.elastic, state.position, scratch.deformation) => (scratch.force +=)
// Zero-energy mode penalty after Ganzenmueller (2015): for each pair, the error of the affine
// prediction F_i X_ij - x_ij along x_ij is resisted with stiffness alpha E V_i V_j W_ij / |X_ij|^2.
void accumulate_hourglass_forces(const Model& model, const State& state, Scratch& scratch, ThreadPool& pool);

// The split integrator's implicit volumetric step (src/engine/volume_solve.cpp). prepare_volumetric
// before each force pass: (model, state.grasped, state.tool_contact) => (scratch.volume.inverse_mass);
// solve_volumetric per substep, after the explicit kick: (scratch.volume from the force pass,
// state.velocity) => (state.velocity). With SplitPasses::kKickSolveDrift it also does the kick
// before it (v += dt M^-1 f, f the explicit force) and the drift after it (x += dt v) inside its
// own first and last passes: two passes over the particles fewer a substep. Only without XSPH,
// whose drift reads the neighbours' velocities (split_fuses_kick_and_drift).
// The model's held axes in the solve's inverse masses (make_scratch, once).
enum class SplitPasses { kSolveOnly, kKickSolveDrift };
// The finest relative residual the solve goes to, whatever Model::implicit_tolerance asks: its
// operator is stored in float (rounding 6e-8), and a scene asking for less is refused at load.
inline constexpr double kFinestTolerance = 1e-6;
inline bool split_fuses_kick_and_drift(const Model& m) { return m.elastic.enabled && m.elastic.settings.xsph == 0.0; }
void init_volumetric(const Model& model, Scratch& scratch);
void prepare_volumetric(const Model& model, const State& state, Scratch& scratch);
void solve_volumetric(const Model& model, double dt, State& state, Scratch& scratch, ThreadPool& pool,
                      SplitPasses passes = SplitPasses::kSolveOnly);

// The volumetric force on particle k of a pressure field p, from the operator the last split force
// pass stored: f_k = V_k (p_k q_k + sum_i p_i e_ki) = -(J^T V p)_k. With p = scratch.volume.pressure
// it is the force the explicit pass left out, so the two add up to the whole elastic force.
inline Vec4 volumetric_force4(const ElasticModel& e, const VolumeSolveScratch& v, const std::vector<double>& p, std::int64_t k) {
  const auto k_ = static_cast<std::size_t>(k);
  Vec4 f0 = p[k_] * v.q[k_], f1 = Vec4::Zero();  // two sums: the adds of one do not wait on the other
  // the solve's padded lists: whole groups of four pairs, the padding's e zero
  for (auto a = static_cast<std::size_t>(v.padded_begin[k_]), end = static_cast<std::size_t>(v.padded_begin[k_ + 1]); a < end; a += 2) {
    f0 += p[static_cast<std::size_t>(v.padded_neighbor[a])] * v.e[a].cast<double>();
    f1 += p[static_cast<std::size_t>(v.padded_neighbor[a + 1])] * v.e[a + 1].cast<double>();
  }
  return e.volume[k_] * (f0 + f1);
}
inline Vec3 volumetric_force(const ElasticModel& e, const VolumeSolveScratch& v, const std::vector<double>& p, std::int64_t k) {
  return volumetric_force4(e, v, p, k).head<3>();
}

// Total strain energy sum_i V_i W(F_i) from the last force pass (J); NaN when a body's law has no
// energy (organ_paper). The elastic force is exactly minus its gradient.
double elastic_energy(const Model& model, const Scratch& scratch);

// Stable substep from the current stiffness: dt = cfl * min_i scale_b spacing_i / c_p,i with
// c_p = sqrt(wave_modulus / rho) and scale_b the body's Model::stability_scale (1 unless
// measured). Infinity when no particle is elastic.
double stable_substep(const Model& model, const Scratch& scratch, std::int32_t* stiffest_particle = nullptr);

// The CFL limit at rest, from each material's rest p-wave modulus.
double rest_stable_substep(const Model& model);
// ... as if the model were integrated by `integrator` (the split one's limit is the shear wave's).
double rest_stable_substep(const Model& model, IntegratorKind integrator);

// The largest angular frequency of each body's explicit elastic force at rest, rad/s: power
// iteration on M^-1 K, K v by central differences of the force, from a fixed start (the same
// every run). The Rayleigh quotient approaches the top from below, so after `iterations` it is a
// slight underestimate. Symplectic Euler and velocity Verlet are stable for dt < 2 / omega.
std::vector<double> rest_max_frequency(const Model& model, ThreadPool& pool, int iterations = 60);

// Sets model.stability_scale: per body, the measured limit 2 / omega_max over the guard's estimate
// dx / c_p at rest, for the model's integrator. The guard then steps at cfl times the measured
// limit, still following the current stiffness through c_p.
void measure_stability(Model& model, ThreadPool& pool);

// The split integrator's pressure solve at a substep dt, estimated from the rest state: the
// condition number of its Jacobi-preconditioned system, about 1 + (2 cfl dt / dt_bulk)^2 with
// dt_bulk the explicit (bulk-wave) limit, and the conjugate-gradient iterations that reach
// Model::implicit_tolerance from a cold start, 1/2 sqrt(condition) ln(2 / tolerance).
struct SolveEstimate {
  double bulk_dt = 0.0;     // s, the explicit limit the split step exceeds
  double condition = 1.0;
  int iterations = 0;
};
SolveEstimate estimate_volume_solve(const Model& model, double dt);

}  // namespace lapsph
