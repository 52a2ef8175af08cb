// What `lapsph validate` prints: the bodies, particle counts, time stepping and stages a scene builds.
#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include "lapsph/report.h"

namespace lapsph {

std::uint64_t available_memory_bytes() {
  std::ifstream in("/proc/meminfo");
  std::string key;
  std::uint64_t kb = 0;
  std::string unit;
  while (in >> key >> kb >> unit)
    if (key == "MemAvailable:") return kb * 1024;
  return 0;
}

std::string describe_model(const Model& m) {
  std::ostringstream s;
  s.precision(4);
  s << "scene " << m.scene_name << " (" << m.scene_file << ")\n";
  s << "bodies: " << m.bodies.size() << ", particles: " << m.particle_count() << "\n";
  for (const BodyModel& b : m.bodies) {
    std::int32_t clamped = 0;
    for (std::int32_t i = b.first; i < b.first + b.count; ++i) clamped += m.clamped[i];
    s << "  " << b.name << ": " << b.shape << ", spacing " << b.spacing << " m, " << b.count << " particles ("
      << clamped << " clamped), volume " << b.sampled_volume << " m^3 (shape " << b.shape_volume << "), mass " << b.mass
      << " kg, material " << m.materials[static_cast<std::size_t>(b.material)].name << "\n";
  }
  for (std::size_t l = 0; l < m.loads.size(); ++l)
    s << "load " << l << ": " << m.loads[l].particles.size() << " particles, total force (" << m.loads[l].total_force.x()
      << ", " << m.loads[l].total_force.y() << ", " << m.loads[l].total_force.z() << ") N\n";
  for (const ProbeModel& p : m.probes)
    s << "probe " << p.name << ": particle " << p.particle << ", " << p.distance << " m from the point\n";
  s << "time: tick " << m.tick_dt << " s (" << 1.0 / m.tick_dt << " Hz), " << m.ticks_total << " ticks, a frame every "
    << m.ticks_per_frame << " ticks\n";
  const int cfl_substeps = std::isfinite(m.rest_stable_dt) ? static_cast<int>(std::ceil(m.tick_dt / m.rest_stable_dt - 1e-9)) : 1;
  s << "substeps: " << std::max(m.substeps_per_tick, cfl_substeps) << " per tick at rest (" << m.substeps_per_tick
    << " from max_substep; stable step at rest " << m.rest_stable_dt << " s at CFL " << m.cfl << "), "
    << (m.step_policy == StepPolicy::kAdapt ? "more when the tissue stiffens" : "refused if the tissue stiffens past it") << "\n";
  s << "stages:\n";
  for (const Stage& st : m.stages) s << "  " << (st.built ? "[built] " : "[off]   ") << st.name << ": " << st.reason << "\n";
  for (const std::string& w : m.warnings) s << "warning: " << w << "\n";
  return s.str();
}

}  // namespace lapsph
