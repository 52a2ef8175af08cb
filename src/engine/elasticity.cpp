// Stage: SPH elastic forces, total-Lagrangian (paper Sec. 3.1, eqs. 3-10), in gather form: each
// particle sums over its own neighbours and writes only its own entries, in a fixed order, so the
// result is the same bits for any thread count and needs no atomics.
#include <Eigen/LU>
#include <cmath>

#include "lapsph/engine/elastic.h"

namespace lapsph {
namespace {

constexpr double kAbsurdStrain = 100.0;  // |eps| beyond this is a blow-up, not tissue

}  // namespace

void accumulate_elastic_forces(const Model& m, const State& s, Scratch& w, ThreadPool& pool) {
  const ElasticModel& e = m.elastic;
  const StrainMeasure measure = e.settings.strain;

  // pass 0: displacements u = x - X (read 27 times each by pass 1)
  pool.parallel_for(m.particle_count(), [&](std::int64_t begin, std::int64_t end) {
    for (std::int64_t i = begin; i < end; ++i) w.displacement[i] = s.position[i] - m.rest_position[i];
  });

  // pass 1: deformation gradient (eq. 4), strain (eq. 5), stress (eqs. 3, 8-10) per particle
  pool.parallel_for(m.particle_count(), [&](std::int64_t begin, std::int64_t end) {
    for (std::int64_t i = begin; i < end; ++i) {
      const Mat3 F = deformation_gradient(e, w.displacement, i);
      const MaterialLaw& law = e.laws[static_cast<std::size_t>(e.material_of_body[static_cast<std::size_t>(m.body_of[i])])];
      double modulus = 0.0;
      const Mat3 S = second_piola_stress(law, F, measure, &modulus);
      const Mat3 P = F * S;
      w.deformation[i] = F;
      w.piola_b[i] = P * e.correction[i];
      w.wave_modulus[i] = modulus;
      w.bad[i] = !(P.allFinite() && F.determinant() > 0.0 && strain(F, StrainMeasure::kGreen).norm() < kAbsurdStrain);
    }
  }, ThreadPool::kHeavyGrain);

  // pass 2: forces, f_i = V_i sum_j (P_i B_i + P_j B_j) V_j grad W_ij  (eqs. 6-7, -dE/dx_i)
  //       = V_i (P_i B_i g_i + sum_j P_j B_j V_j grad W_ij),  g_i = sum_j V_j grad W_ij precomputed
  pool.parallel_for(m.particle_count(), [&](std::int64_t begin, std::int64_t end) {
    for (std::int64_t i = begin; i < end; ++i) {
      Vec3 f = w.piola_b[i] * e.vgrad_sum[i];
      for (std::int32_t a = e.neighbor_begin[i]; a < e.neighbor_begin[i + 1]; ++a)
        f.noalias() += w.piola_b[e.neighbor[a]] * e.vgrad[a];
      w.force[i] += e.volume[i] * f;
    }
  }, ThreadPool::kHeavyGrain);
}

double elastic_energy(const Model& m, const Scratch& w) {
  const ElasticModel& e = m.elastic;
  double energy = 0.0;
  for (std::int32_t i = 0; i < m.particle_count(); ++i) {
    const MaterialLaw& law = e.laws[static_cast<std::size_t>(e.material_of_body[static_cast<std::size_t>(m.body_of[i])])];
    energy += e.volume[i] * strain_energy_density(law, w.deformation[i], e.settings.strain);
  }
  return energy;
}

}  // namespace lapsph
