// Scratch: buffers a tick writes and reads again, never saved and never part of the State hash.
#pragma once

#include <array>
#include <limits>
#include <memory>
#include <span>
#include <string>
#include <cmath>
#include <cstdint>
#include <utility>
#include <vector>

#include "lapsph/model.h"

namespace lapsph {

// The stages of a tick, in the order step_tick runs them (see src/step.cpp).
enum class StageId : int { kExternalForces = 0, kElasticity, kHourglass, kIntegrate, kConstraints, kContact, kHaptics, kOutput, kCount };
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

// The uniform grid (paper Sec. 4, Fig. 4): cubic cells of edge `cell` over the box around the organ
// particles, filled by a counting sort every substep. Cell c holds the particles
// particle[start[c] .. start[c + 1]); the arrays grow to their largest size and are then reused.
struct UniformGrid {
  Vec3 lo = Vec3::Zero();
  double cell = 0.0;
  std::array<int, 3> dims{0, 0, 0};
  std::vector<std::int32_t> start;         // (cells + 1)
  std::vector<std::int32_t> particle;      // (n) sorted by cell
  std::vector<std::int32_t> cell_of;       // (n) each particle's cell
  std::int64_t cells() const { return static_cast<std::int64_t>(dims[0]) * dims[1] * dims[2]; }
  // The cell coordinate of x along `axis`, clamped into the grid (a non-finite x gives cell 0).
  int coord(const Vec3& x, int axis) const {
    const double q = (x[axis] - lo[axis]) / cell;
    if (!(q >= 0.0)) return 0;
    return q >= dims[axis] ? dims[axis] - 1 : static_cast<int>(q);
  }
  bool inside(const Vec3& x, double margin) const {
    for (int a = 0; a < 3; ++a)
      if (x[a] < lo[a] - margin || x[a] > lo[a] + dims[a] * cell + margin) return false;
    return true;
  }
  // Calls f(j) for every particle j in the 27 cells around x.
  template <class F>
  void for_each_near(const Vec3& x, F&& f) const {
    const int cx = coord(x, 0), cy = coord(x, 1), cz = coord(x, 2);
    for (int z = std::max(0, cz - 1); z <= std::min(dims[2] - 1, cz + 1); ++z)
      for (int y = std::max(0, cy - 1); y <= std::min(dims[1] - 1, cy + 1); ++y) {
        const std::int64_t row = (static_cast<std::int64_t>(z) * dims[1] + y) * dims[0];
        const std::int64_t c0 = row + std::max(0, cx - 1), c1 = row + std::min(dims[0] - 1, cx + 1);
        for (std::int32_t k = start[c0]; k < start[c1 + 1]; ++k) f(particle[k]);
      }
  }
};

class RigidWorld;  // Bullet, src/rigid_world.cpp

// Contact scratch: the grid, the instruments' particles in world space, the nearest instrument
// particle of each organ particle, and the impulses summed over a tick.
struct ContactScratch {
  UniformGrid grid;
  std::vector<Vec3> tool_x, tool_v, tool_n;   // (all instrument particles) world position, velocity, contact normal at the substep's end
  std::vector<std::int32_t> tool_first;       // (instruments + 1) where each instrument's particles start
  std::vector<std::pair<std::int32_t, std::int32_t>> tool_window;  // (parts of all instruments) the particles placed this substep
  std::vector<std::int32_t> touched;          // organ particles with a candidate this substep
  std::vector<std::int32_t> part_touched;     // the same, for the instrument part being searched
  // For each organ particle near an instrument part: the nearest instrument particle and, for the
  // pressure mask (eq. 11), kernel-weighted sums over the part's particles near it: weight,
  // signed plane distance, point, normal, velocity
  struct MaskSum {
    double best_d2 = std::numeric_limits<double>::infinity();
    std::int32_t nearest = -1;
    double w = 0.0, d = 0.0;
    Vec3 p = Vec3::Zero(), n = Vec3::Zero(), v = Vec3::Zero();
  };
  std::vector<MaskSum> mask;                  // (n) of the part holding the nearest particle
  std::vector<MaskSum> part_mask;             // (n) of the part being searched
  std::vector<std::uint8_t> held;             // (n) 1 while grasped
  std::vector<Vec3> body_lo, body_hi;         // (bodies) the box around each body's surface particles, this substep
  std::vector<Vec3> tool_impulse;             // (instruments) N s the organs received from each, this tick
  std::vector<std::int32_t> tool_contacts;    // (instruments) most organ particles touched in one substep
  std::vector<Vec3> contact_points;           // organ particles touching an instrument in the last substep
  std::vector<std::pair<std::int32_t, std::int32_t>> jaw_contacts;  // (instrument, particle) touching a jaw, last substep
  std::int64_t pairs_tested = 0, organ_pairs = 0;  // this tick
  std::shared_ptr<RigidWorld> rigid;          // instruments and environment in Bullet (null without instruments)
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
  ContactScratch contact;
  TickFailure failure;
  StageTimers timers;
};

Scratch make_scratch(const Model& model);

// What the last tick found besides the state, read-only, for debug views (valid until the next tick).
struct TickFindings {
  std::span<const Vec3> contact_points;  // organ particles touching an instrument in the last substep
  const UniformGrid* contact_grid = nullptr;  // the last substep's contact grid (paper Fig. 4), if one was built
};
inline TickFindings tick_findings(const Scratch& s) {
  return {s.contact.contact_points, s.contact.grid.cell > 0 && !s.contact.grid.start.empty() ? &s.contact.grid : nullptr};
}

}  // namespace lapsph
