// What `lapsph validate` prints: the bodies, particle counts, time stepping and stages a scene builds.
#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>

#include "lapsph/app/report.h"
#include "lapsph/engine/elastic.h"
#include "lapsph/engine/threads.h"

namespace lapsph {

std::string describe_model(const BuiltScene& scene) {
  const Model& m = scene.model;
  const RunConfig& config = scene.config;
  std::ostringstream s;
  s.precision(4);
  s << "scene " << config.scene_name << " (" << config.scene_file << ")\n";
  s << "bodies: " << m.bodies.size() << ", particles: " << m.particle_count() << "\n";
  for (const BodyModel& b : m.bodies) {
    std::int32_t clamped = 0;
    for (std::int32_t i = b.first; i < b.first + b.count; ++i) clamped += m.clamped[i];
    const BodyInfo& info = config.bodies[static_cast<std::size_t>(&b - m.bodies.data())];
    s << "  " << b.name << ": " << info.shape << ", spacing " << b.spacing << " m, " << b.count << " particles ("
      << clamped << " clamped), volume " << info.sampled_volume << " m^3 (shape " << info.shape_volume << "), mass " << info.mass
      << " kg, material " << config.materials[static_cast<std::size_t>(b.material)] << "\n";
  }
  for (std::size_t l = 0; l < m.loads.size(); ++l)
    s << "load " << l << ": " << m.loads[l].particles.size() << " particles, total force (" << m.loads[l].total_force.x()
      << ", " << m.loads[l].total_force.y() << ", " << m.loads[l].total_force.z() << ") N\n";
  for (const ProbeModel& p : config.probes)
    s << "probe " << p.name << ": interpolated from " << p.particles.size() << " particles (the nearest, " << p.particle << ", "
      << p.distance << " m from the point)\n";
  s << "time: tick " << m.tick_dt << " s (" << 1.0 / m.tick_dt << " Hz), " << config.ticks_total << " ticks, a frame every "
    << config.ticks_per_frame << " ticks\n";
  if (m.settle_ticks > 0)
    s << "settle: " << m.settle_ticks << " ticks before tick 0 under whole gravity, instruments at their pose at time 0, damping "
      << m.settle_damping << " 1/s (a mode of f Hz gets the damping ratio " << m.settle_damping << " / (4 pi f)); then the clock restarts at rest\n";
  const int cfl_substeps = std::isfinite(config.rest_stable_dt) ? static_cast<int>(std::ceil(m.tick_dt / config.rest_stable_dt - 1e-9)) : 1;
  s << "substeps: " << std::max(m.min_substeps_per_tick, cfl_substeps) << " per tick at rest (" << m.min_substeps_per_tick
    << " from max_substep; stable step at rest " << config.rest_stable_dt << " s at CFL " << m.cfl << "), "
    << (m.step_policy == StepPolicy::kAdapt ? "more when the tissue stiffens" : "refused if the tissue stiffens past it") << "\n";
  if (m.elastic.enabled && m.integrator != IntegratorKind::kRK2) {
    // the guard's estimate against the limit measured by power iteration, 2 / omega_max
    ThreadPool pool(1);
    const std::vector<double> omega = rest_max_frequency(m, pool);
    double measured = std::numeric_limits<double>::infinity();
    for (double w : omega)
      if (w > 0.0) measured = std::min(measured, 2.0 / w);
    if (std::isfinite(measured) && std::isfinite(config.rest_stable_dt))
      s << "stability: measured limit at rest " << measured << " s (2 / omega_max, power iteration on the "
        << (m.integrator == IntegratorKind::kSplit ? "explicit part's " : "") << "stiffness); the guard's step at CFL " << m.cfl
        << " is " << config.rest_stable_dt / measured << " of it ("
        << (m.stability_scale.empty() ? "the estimate dx / c_p; \"stability\": \"measured\" scales it to the measured limit"
                                      : "scaled to the measured limit") << ")\n";
  }
  if (m.integrator == IntegratorKind::kSplit && m.elastic.enabled) {
    const double dt = m.tick_dt / std::max(m.min_substeps_per_tick, cfl_substeps);
    const SolveEstimate est = estimate_volume_solve(m, dt);
    s << "split integrator: the substep " << dt << " s is bound by the shear wave; the volumetric part, whose bulk wave alone "
      << "would limit an explicit step to " << est.bulk_dt << " s, is solved implicitly each substep: about "
      << est.iterations << " CG iterations from a cold start (condition number about " << est.condition
      << ", tolerance " << m.implicit_tolerance << "), fewer from the current pressure\n";
  }
  s << "stages:\n";
  for (const Stage& st : config.stages) s << "  " << (st.built ? "[built] " : "[off]   ") << st.name << ": " << st.reason << "\n";
  for (const std::string& w : config.warnings) s << "warning: " << w << "\n";
  return s.str();
}

}  // namespace lapsph
