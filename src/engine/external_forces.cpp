// Stage: external forces. (model, controls, state.velocity) => (scratch.force, scratch.probe_external)
//   f_i = m_i factor_g g - c m_i v_i + sum over loads l containing i of  factor_l * w_il * F_l
// The damping rate c (elasticity.damping, 1/s) is mass-proportional: it damps a mode of angular
// frequency w with the damping ratio c / (2 w), so it damps slow (rigid and bending) motion most.
#include "lapsph/engine/step.h"

namespace lapsph {

void accumulate_external_forces(const Model& model, const Controls& controls, const State& state,
                                Scratch& scratch, ThreadPool& pool) {
  // gravity and damping on every particle (each writes only its own force: any thread count gives
  // equal bits). Split like the elastic passes that add to it, although it is light (see
  // integrate.cpp).
  const double c = model.elastic.enabled ? model.elastic.settings.damping : 0.0;
  const Vec3 g = controls.gravity_factor * model.gravity;  // ramped in (simulation.gravity_ramp), else whole
  pool.parallel_for(model.particle_count(), [&](std::int64_t begin, std::int64_t end) {
    for (std::int64_t i = begin; i < end; ++i) scratch.force[i] = model.mass[i] * (g - c * state.velocity[i]);
  }, ThreadPool::kHeavyGrain);
  // distributed loads, serially in the scene's order: a particle in two loads sums them in a fixed order
  for (std::size_t l = 0; l < model.loads.size(); ++l) {
    const LoadModel& load = model.loads[l];
    const double factor = controls.load_factor[l];
    if (factor == 0.0) continue;
    for (std::size_t k = 0; k < load.particles.size(); ++k)
      scratch.force[load.particles[k]] += (factor * load.weight[k]) * load.total_force;
  }
  // the force probes' particles: so that force_probe_forces can take the external part off again
  for (std::size_t k = 0; k < model.force_probe_particles.size(); ++k) scratch.probe_external[k] = scratch.force[model.force_probe_particles[k]];
}

}  // namespace lapsph
