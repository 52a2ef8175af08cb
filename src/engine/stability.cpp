// Stage: the stability guard. An explicit step is stable below the CFL limit
//   dt = cfl * dx / c_p,   c_p = sqrt((lambda + 2 mu) / rho)            (README Physics notes 4)
// where lambda + 2 mu is the current tangent (the organ tensor stiffens with tr eps, eq. 10).
#include <cmath>
#include <limits>

#include "lapsph/engine/elastic.h"

namespace lapsph {

double stable_substep(const Model& m, const Scratch& w) {
  double dt = std::numeric_limits<double>::infinity();
  if (!m.elastic.enabled) return dt;
  for (std::int32_t i = 0; i < m.particle_count(); ++i) {
    if (m.elastic.neighbor_begin[i + 1] == m.elastic.neighbor_begin[i]) continue;  // no elastic neighbour
    const BodyModel& b = m.bodies[static_cast<std::size_t>(m.body_of[i])];
    const double rho = m.mass[i] / m.volume[i];
    const double c = std::sqrt(std::max(w.wave_modulus[i], 0.0) / rho);
    if (c > 0.0) dt = std::min(dt, m.cfl * b.spacing / c);
  }
  return dt;
}

double rest_stable_substep(const Model& m) {
  double dt = std::numeric_limits<double>::infinity();
  if (!m.elastic.enabled) return dt;
  for (const BodyModel& b : m.bodies) {
    if (b.count < 2) continue;
    const MaterialLaw& law = m.elastic.laws[static_cast<std::size_t>(b.material)];
    double modulus = 0.0;
    second_piola_stress(law, Mat3::Identity(), m.elastic.settings.strain, &modulus);
    const double c = std::sqrt(modulus / law.density);
    if (c > 0.0) dt = std::min(dt, m.cfl * b.spacing / c);
  }
  return dt;
}

}  // namespace lapsph
