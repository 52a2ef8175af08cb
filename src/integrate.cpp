// Stage: time integration, split into kick (velocity) and drift (position) so that step_tick can
// write velocity Verlet and symplectic Euler as sequences of the same two operations.
#include "lapsph/step.h"

namespace lapsph {

// v += dt * f / m   (clamped particles have 1/m = 0 and keep v = 0)
void kick(const Model& model, const Scratch& scratch, double dt, State& state, ThreadPool& pool) {
  pool.parallel_for(model.particle_count(), [&](std::int64_t begin, std::int64_t end) {
    for (std::int64_t i = begin; i < end; ++i) state.velocity[i] += (dt * model.inverse_mass[i]) * scratch.force[i];
  });
}

// x += dt * v
void drift(const Model& model, double dt, State& state, ThreadPool& pool) {
  pool.parallel_for(model.particle_count(), [&](std::int64_t begin, std::int64_t end) {
    for (std::int64_t i = begin; i < end; ++i) state.position[i] += dt * state.velocity[i];
  });
}

}  // namespace lapsph
