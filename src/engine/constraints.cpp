// Stage: constraints. (model.clamped, model.rest_position) => (state.position, state.velocity)
// Clamped particles are held exactly at their rest positions with zero velocity; particles fixed
// along some axes only (a roller) have those components held. Once a tick, the supports' reaction
// forces: what holding them takes.
#include <algorithm>

#include "lapsph/engine/elastic.h"
#include "lapsph/engine/step.h"

namespace lapsph {

void apply_constraints(const Model& model, State& state, ThreadPool& pool) {
  // split like the force passes, although light (see integrate.cpp)
  pool.parallel_for(model.particle_count(), [&](std::int64_t begin, std::int64_t end) {
    for (std::int64_t i = begin; i < end; ++i)
      if (model.clamped[i]) {
        state.position[i] = model.rest_position[i], state.velocity[i] = Vec3::Zero();
      } else if (const std::uint8_t axes = model.fixed_axes[i]) {
        for (int a = 0; a < 3; ++a)
          if (axes & (1u << a)) state.position[i][a] = model.rest_position[i][a], state.velocity[i][a] = 0.0;
      }
  }, ThreadPool::kHeavyGrain);
}

void support_reactions(const Model& model, Scratch& w) {
  std::fill(w.reaction.begin(), w.reaction.end(), Vec3::Zero());
  const bool pressure = model.integrator == IntegratorKind::kSplit && model.elastic.enabled;
  for (std::size_t k = 0; k < model.held.size(); ++k) {
    const std::int32_t i = model.held[k];
    Vec3 f = w.force[i];
    if (pressure) f += w.volume.solved_force[i].head<3>();
    for (int a = 0; a < 3; ++a)
      if (model.fixed_axes[i] & (1u << a)) w.reaction[static_cast<std::size_t>(model.held_by[k])][a] -= f[a];
  }
}

}  // namespace lapsph
