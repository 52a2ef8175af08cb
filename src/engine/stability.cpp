// Stage: the stability guard. An explicit step is stable below the CFL limit
//   dt = cfl * dx / c_p,   c_p = sqrt((lambda + 2 mu) / rho)            (README Physics notes 4)
// where lambda + 2 mu is the current tangent (the organ tensor stiffens with tr eps, eq. 10). The
// split integrator solves the volumetric part implicitly, so its limit is the rest of the tangent.
#include <cmath>
#include <limits>

#include "lapsph/engine/elastic.h"

namespace lapsph {
namespace {

double stability_scale(const Model& m, std::int32_t body) {
  return m.stability_scale.empty() ? 1.0 : m.stability_scale[static_cast<std::size_t>(body)];
}

}  // namespace

double stable_substep(const Model& m, const Scratch& w, std::int32_t* stiffest_particle) {
  if (stiffest_particle) *stiffest_particle = -1;
  if (!m.elastic.enabled) return std::numeric_limits<double>::infinity();
  // The particle with the smallest limit L_b / c_p (L_b = cfl scale_b dx_b) has the largest
  // c_p^2 / L_b^2 = M_i V_i / (m_i L_b^2). The scan compares that ratio by cross products, without a
  // square root or a division per particle, and the limit is taken once, from the particle found.
  const auto limit_length = [&](std::int32_t i) {  // L_b of particle i's body
    return m.cfl * stability_scale(m, m.body_of[i]) * m.bodies[static_cast<std::size_t>(m.body_of[i])].spacing;
  };
  std::int32_t stiffest = -1;
  double top = 0.0, bottom = 1.0;  // the stiffest ratio so far, as top / bottom
  for (std::int32_t i = 0; i < m.particle_count(); ++i) {
    if (m.elastic.neighbor_begin[i + 1] == m.elastic.neighbor_begin[i]) continue;  // no elastic neighbour
    const double modulus = w.wave_modulus[i];
    if (!(modulus > 0.0)) continue;
    const double L = limit_length(i);
    const double num = modulus * m.volume[i], den = m.mass[i] * L * L;
    if (stiffest < 0 || num * bottom > top * den) stiffest = i, top = num, bottom = den;
  }
  if (stiffest < 0) return std::numeric_limits<double>::infinity();
  if (stiffest_particle) *stiffest_particle = stiffest;
  const double rho = m.mass[stiffest] / m.volume[stiffest];
  const double c = std::sqrt(w.wave_modulus[stiffest] / rho);
  return limit_length(stiffest) / c;
}

double rest_stable_substep(const Model& m) { return rest_stable_substep(m, m.integrator); }

double rest_stable_substep(const Model& m, IntegratorKind integrator) {
  double dt = std::numeric_limits<double>::infinity();
  if (!m.elastic.enabled) return dt;
  for (const BodyModel& b : m.bodies) {
    if (b.count < 2) continue;
    const MaterialLaw& law = m.elastic.laws[static_cast<std::size_t>(b.material)];
    double modulus = 0.0;
    if (integrator == IntegratorKind::kSplit)
      modulus = split_stress(law, Mat3::Identity(), m.elastic.settings.strain).rest_wave_modulus;
    else
      second_piola_stress(law, Mat3::Identity(), m.elastic.settings.strain, &modulus);
    const double c = std::sqrt(modulus / law.density);
    const double scale = integrator == m.integrator ? stability_scale(m, static_cast<std::int32_t>(&b - m.bodies.data())) : 1.0;
    if (c > 0.0) dt = std::min(dt, m.cfl * scale * b.spacing / c);
  }
  return dt;
}

void measure_stability(Model& m, ThreadPool& pool) {
  m.stability_scale.assign(m.bodies.size(), 1.0);
  if (!m.elastic.enabled) return;
  const std::vector<double> omega = rest_max_frequency(m, pool);
  for (std::size_t b = 0; b < m.bodies.size(); ++b) {
    const BodyModel& body = m.bodies[b];
    if (body.count < 2 || !(omega[b] > 0.0)) continue;
    const MaterialLaw& law = m.elastic.laws[static_cast<std::size_t>(body.material)];
    double modulus = 0.0;
    if (m.integrator == IntegratorKind::kSplit)
      modulus = split_stress(law, Mat3::Identity(), m.elastic.settings.strain).rest_wave_modulus;
    else
      second_piola_stress(law, Mat3::Identity(), m.elastic.settings.strain, &modulus);
    const double estimate = body.spacing / std::sqrt(modulus / law.density);  // dx / c_p
    if (modulus > 0.0) m.stability_scale[b] = (2.0 / omega[b]) / estimate;
  }
}

SolveEstimate estimate_volume_solve(const Model& m, double dt) {
  SolveEstimate out;
  out.bulk_dt = rest_stable_substep(m, IntegratorKind::kSymplecticEuler);  // the estimate, unscaled
  if (!std::isfinite(out.bulk_dt) || !(dt > 0.0)) return out;
  const double x = 2.0 * m.cfl * dt / out.bulk_dt;
  out.condition = 1.0 + x * x;
  out.iterations = static_cast<int>(std::ceil(0.5 * std::sqrt(out.condition) * std::log(2.0 / m.implicit_tolerance)));
  return out;
}

std::vector<double> rest_max_frequency(const Model& m, ThreadPool& pool, int iterations) {
  const std::size_t nb = m.bodies.size();
  std::vector<double> omega(nb, 0.0);
  if (!m.elastic.enabled || m.particle_count() == 0) return omega;
  const std::int32_t n = m.particle_count();
  // v: a fixed pseudo-random start (the same every build), zero along held axes
  std::vector<Vec3> v(static_cast<std::size_t>(n)), kv(static_cast<std::size_t>(n));
  std::uint64_t seed = 0x9e3779b97f4a7c15ull;
  auto next = [&] {
    seed ^= seed << 13, seed ^= seed >> 7, seed ^= seed << 17;
    return static_cast<double>(seed >> 11) / 9007199254740992.0 - 0.5;
  };
  auto hold = [&](std::vector<Vec3>& x) {
    for (std::int32_t i = 0; i < n; ++i)
      for (int a = 0; a < 3; ++a)
        if (m.inverse_mass[i] == 0.0 || (m.fixed_axes[i] & (1u << a))) x[i][a] = 0.0;
  };
  for (Vec3& x : v) x = Vec3(next(), next(), next());
  hold(v);
  Scratch w = make_scratch(m);
  State s;
  s.velocity.assign(static_cast<std::size_t>(n), Vec3::Zero());
  // K v = -(f(X + e v) - f(X - e v)) / (2 e), e making the largest displacement 1e-6 spacings
  auto stiffness_times = [&](double e, std::vector<Vec3>& out) {
    std::vector<Vec3> plus(static_cast<std::size_t>(n));
    for (int sign : {1, -1}) {
      s.position = m.rest_position;
      for (std::int32_t i = 0; i < n; ++i) s.position[i] += (sign * e) * v[i];
      for (Vec3& f : w.force) f.setZero();
      accumulate_elastic_forces(m, s, w, pool);
      if (m.elastic.settings.hourglass > 0.0) accumulate_hourglass_forces(m, s, w, pool);
      if (sign == 1) plus = w.force;
      else
        for (std::int32_t i = 0; i < n; ++i) out[i] = -(plus[i] - w.force[i]) / (2.0 * e);
    }
  };
  for (int it = 0; it < iterations; ++it) {
    // normalise each body's part to unit mass norm
    std::vector<double> norm2(nb, 0.0);
    double vmax = 0.0;
    for (std::int32_t i = 0; i < n; ++i) norm2[m.body_of[i]] += m.mass[i] * v[i].squaredNorm();
    for (std::int32_t i = 0; i < n; ++i) {
      const double s2 = norm2[m.body_of[i]];
      v[i] = s2 > 0.0 ? Vec3(v[i] / std::sqrt(s2)) : Vec3::Zero();
      vmax = std::max(vmax, v[i].norm() / m.bodies[m.body_of[i]].spacing);
    }
    if (!(vmax > 0.0)) break;
    stiffness_times(1e-6 / vmax, kv);
    // Rayleigh quotient per body (v^T K v / v^T M v, v^T M v = 1), then v <- M^-1 K v
    std::vector<double> rq(nb, 0.0);
    for (std::int32_t i = 0; i < n; ++i) rq[m.body_of[i]] += v[i].dot(kv[i]);
    for (std::size_t b = 0; b < nb; ++b) omega[b] = std::sqrt(std::max(rq[b], 0.0));
    for (std::int32_t i = 0; i < n; ++i) v[i] = m.inverse_mass[i] * kv[i];
    hold(v);
  }
  return omega;
}

}  // namespace lapsph
