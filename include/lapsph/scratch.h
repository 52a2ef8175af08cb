// Scratch: buffers a tick writes and reads again, never saved and never part of the State hash.
#pragma once

#include <array>
#include <string>
#include <cstdint>
#include <vector>

#include "lapsph/model.h"

namespace lapsph {

// The stages of a tick, in the order step_tick runs them (see src/step.cpp).
enum class StageId : int { kExternalForces = 0, kElasticity, kHourglass, kIntegrate, kConstraints, kOutput, kCount };
const char* stage_name(StageId id);

struct StageTimers {
  std::array<double, static_cast<int>(StageId::kCount)> seconds{};  // wall time per stage
  std::array<std::int64_t, static_cast<int>(StageId::kCount)> calls{};
};

// Why a tick could not go on: the first bad particle and what was wrong with it.
struct TickFailure {
  bool failed = false;
  bool bad_input = false;            // the scene asked for it (a fixed step past the stable limit)
  std::int32_t particle = -1;
  std::string message;
};

struct Scratch {
  std::vector<Vec3> force;           // (n) total force on each particle, N
  std::vector<Vec3> displacement;    // (n) u = x - X
  std::vector<Mat3> deformation;     // (n) F_i, eq. 4 (with correction)
  std::vector<Mat3> piola_b;         // (n) P_i B_i: first Piola stress times the correction
  std::vector<double> wave_modulus;  // (n) current p-wave modulus, Pa (sets the stable step)
  std::vector<std::uint8_t> bad;     // (n) 1 where F is not finite, inverted or absurdly strained
  std::vector<Vec3> smoothed_velocity;         // (n) XSPH velocity used by the drift
  std::vector<Vec3> start_position, start_velocity;  // (n) RK2 state at the start of a substep
  int substeps_last_tick = 0;
  double stable_dt_last_tick = 0.0;  // s
  double min_stable_dt = 0.0;        // s, smallest CFL limit seen in the run
  int max_substeps = 0;
  TickFailure failure;
  StageTimers timers;
};

Scratch make_scratch(const Model& model);

}  // namespace lapsph
