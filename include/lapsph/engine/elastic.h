// SPH elasticity stages (paper Sec. 3): the elastic force, hourglass control and the stability
// (CFL) guard, one file each in src/engine/. The rest precompute is the build's
// (src/build/elastic_precompute.cpp).
#pragma once

#include "lapsph/engine/scratch.h"
#include "lapsph/engine/state.h"
#include "lapsph/engine/threads.h"

namespace lapsph {


// (model.elastic, state.position) => (scratch.deformation, piola_b, wave_modulus, bad, force +=)
//   F_i = I + sum_j V_j (u_j - u_i) grad W_ij^T B_i                eq. 4, corrected
//   S_i = C(eps_i) eps_i (or the hyperelastic law), P_i = F_i S_i   eqs. 3, 5, 8-10
//   f_i += V_i sum_j (P_i B_i + P_j B_j) V_j grad W_ij              eqs. 6-7, gathered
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

// Total strain energy sum_i V_i W(F_i) from the last force pass (J); NaN when a body's law has no
// energy (organ_paper). The elastic force is exactly minus its gradient.
double elastic_energy(const Model& model, const Scratch& scratch);

// Stable substep from the current stiffness: dt = cfl * min_i spacing_i / c_p,i with
// c_p = sqrt(wave_modulus / rho). Infinity when no particle is elastic.
double stable_substep(const Model& model, const Scratch& scratch);

// The CFL limit at rest, from each material's rest p-wave modulus.
double rest_stable_substep(const Model& model);

}  // namespace lapsph
