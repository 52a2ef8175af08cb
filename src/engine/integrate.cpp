// Stage: time integration, split into kick (velocity) and drift (position) so that step_tick can
// write velocity Verlet, symplectic Euler and RK2 as sequences of the same few operations.
// Light as they are, kick and drift are split over the threads like the force passes around them
// (the same chunks): each thread then updates the particles whose forces and positions its own
// cache holds, where a serial loop would pull the other thread's half across (the deformation step
// at 5,000 particles, 2 threads: 5 % faster with these, the external forces, the displacements and
// the constraints split, README "Benchmarks").
#include "lapsph/engine/step.h"

namespace lapsph {

// v += dt * f / m   (clamped particles have 1/m = 0 and keep v = 0)
void kick(const Model& model, const Scratch& scratch, double dt, State& state, ThreadPool& pool) {
  pool.parallel_for(model.particle_count(), [&](std::int64_t begin, std::int64_t end) {
    for (std::int64_t i = begin; i < end; ++i) state.velocity[i] += (dt * model.inverse_mass[i]) * scratch.force[i];
  }, ThreadPool::kHeavyGrain);
}

// x += dt * v, or dt * (XSPH-smoothed v) when the scene asks for XSPH (paper Sec. 3.1, ref. [4]):
//   v^_i = v_i + eps sum_j V_j W_ij (v_j - v_i)
void drift(const Model& model, double dt, State& state, Scratch& scratch, ThreadPool& pool) {
  const double eps = model.elastic.enabled ? model.elastic.settings.xsph : 0.0;
  if (eps == 0.0) {
    pool.parallel_for(model.particle_count(), [&](std::int64_t begin, std::int64_t end) {
      for (std::int64_t i = begin; i < end; ++i) state.position[i] += dt * state.velocity[i];
    }, ThreadPool::kHeavyGrain);
    return;
  }
  const ElasticModel& e = model.elastic;
  pool.parallel_for(model.particle_count(), [&](std::int64_t begin, std::int64_t end) {
    for (std::int64_t i = begin; i < end; ++i) {
      Vec3 sum = Vec3::Zero();
      for (std::int32_t a = e.neighbor_begin[i]; a < e.neighbor_begin[i + 1]; ++a)
        sum += e.vw[a] * (state.velocity[e.neighbor[a]] - state.velocity[i]);
      scratch.smoothed_velocity[i] = state.velocity[i] + eps * sum;
    }
  }, ThreadPool::kHeavyGrain);
  pool.parallel_for(model.particle_count(), [&](std::int64_t begin, std::int64_t end) {
    for (std::int64_t i = begin; i < end; ++i) state.position[i] += dt * scratch.smoothed_velocity[i];
  });
}

}  // namespace lapsph
