// Stage: constraints. (model.clamped, model.rest_position) => (state.position, state.velocity)
// Clamped particles are held exactly at their rest positions with zero velocity.
#include "lapsph/step.h"

namespace lapsph {

void apply_constraints(const Model& model, State& state, ThreadPool& pool) {
  pool.parallel_for(model.particle_count(), [&](std::int64_t begin, std::int64_t end) {
    for (std::int64_t i = begin; i < end; ++i)
      if (model.clamped[i]) state.position[i] = model.rest_position[i], state.velocity[i] = Vec3::Zero();
  });
}

}  // namespace lapsph
