// Stage: zero-energy (hourglass) mode control after Ganzenmueller, "An hourglass control algorithm
// for Lagrangian Smooth Particle Hydrodynamics" (2015). A checkerboard displacement leaves
// grad u = 0 in SPH, so the elastic force cannot see it; this penalty compares each pair's current
// separation x_ij with the prediction F_i X_ij of the particle's own deformation gradient:
//   delta_ij^i = (F_i X_ij - x_ij) . x_ij / |x_ij|
//   f_i -= alpha/2 * sum_j V_i V_j W_ij E / |X_ij|^2 (delta_ij^i + delta_ji^j) x_ij / |x_ij|
// Pair forces are antisymmetric, so momentum is conserved; an affine field gives delta = 0.
#include "lapsph/engine/elastic.h"

namespace lapsph {

void accumulate_hourglass_forces(const Model& m, const State& s, Scratch& w, ThreadPool& pool) {
  const ElasticModel& e = m.elastic;
  const double alpha = e.settings.hourglass;
  pool.parallel_for(m.particle_count(), [&](std::int64_t begin, std::int64_t end) {
    for (std::int64_t i = begin; i < end; ++i) {
      const double E = e.youngs_modulus[static_cast<std::size_t>(m.body_of[i])];
      Vec3 f = Vec3::Zero();
      for (std::int32_t a = e.neighbor_begin[i]; a < e.neighbor_begin[i + 1]; ++a) {
        const std::int32_t j = e.neighbor[a];
        const Vec3 X = m.rest_position[j] - m.rest_position[i];
        const Vec3 x = s.position[j] - s.position[i];
        const double len = x.norm();
        if (!(len > 0.0)) continue;
        const Vec3 dir = x / len;
        const double delta_i = (w.deformation[i] * X - x).dot(dir);
        const double delta_j = (w.deformation[j] * X - x).dot(dir);  // F_j X_ji - x_ji projected on x_ji
        f -= (0.5 * alpha * e.vw[a] * E / X.squaredNorm() * (delta_i + delta_j)) * dir;
      }
      w.force[i] += e.volume[i] * f;
    }
  }, ThreadPool::kHeavyGrain);
}

}  // namespace lapsph
