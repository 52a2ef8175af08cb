// Scratch: buffers a tick writes and reads again, never saved and never part of the State hash.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "lapsph/model.h"

namespace lapsph {

// The stages of a tick, in the order step_tick runs them (see src/step.cpp).
enum class StageId : int { kExternalForces = 0, kIntegrate, kConstraints, kOutput, kCount };
const char* stage_name(StageId id);

struct StageTimers {
  std::array<double, static_cast<int>(StageId::kCount)> seconds{};  // wall time per stage
  std::array<std::int64_t, static_cast<int>(StageId::kCount)> calls{};
};

struct Scratch {
  std::vector<Vec3> force;           // (n) total force on each particle, N
  StageTimers timers;
};

Scratch make_scratch(const Model& model);

}  // namespace lapsph
