// State: exactly what a replay needs to continue a run, nothing else (after MuJoCo's mjData, less
// the scratch). Positions and velocities are per particle, in the Model's particle order.
#pragma once

#include <cstdint>
#include <vector>

#include "lapsph/model.h"

namespace lapsph {

struct State {
  std::int64_t tick = 0;           // ticks completed; simulated time = tick * Model::tick_dt
  std::vector<Vec3> position;      // (n) x, m
  std::vector<Vec3> velocity;      // (n) v, m/s
};

// The rest state: x = X, v = each body's initial velocity (zero for clamped particles).
State initial_state(const Model& model, const SceneDesc& scene);

// Stable 64-bit hash: FNV-1a over tick, then every position and velocity component as the
// IEEE-754 bytes of a double, in particle order. Equal states give equal hashes on any run of the
// same build; this is what determinism tests and replay checks compare.
std::uint64_t state_hash(const State& state);

// Simulated time of a state, s.
inline double state_time(const Model& model, const State& state) {
  return static_cast<double>(state.tick) * model.tick_dt;
}

}  // namespace lapsph
