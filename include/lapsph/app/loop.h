// The fixed-rate loop: ticks of 1/haptic_rate s, outputs every RunConfig::ticks_per_frame ticks, as fast
// as possible or paced against a clock. The clock is an interface so that pacing can be tested
// without measuring wall time.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

#include "lapsph/build/build_model.h"
#include "lapsph/engine/controls.h"
#include "lapsph/engine/scratch.h"
#include "lapsph/engine/state.h"
#include "lapsph/engine/threads.h"

namespace lapsph {

class Clock {
 public:
  virtual ~Clock() = default;
  virtual double now() = 0;                   // s, monotonic
  virtual void sleep_until(double t) = 0;     // s, on the same scale as now()
};

// std::chrono::steady_clock.
class SteadyClock final : public Clock {
 public:
  double now() override;
  void sleep_until(double t) override;
};

// Receives the run as it goes; the output writers implement it, and tests count calls with it.
class RunObserver {
 public:
  virtual ~RunObserver() = default;
  virtual Status on_tick(const BuiltScene&, const State&, const TickFindings& /*found*/) { return Ok{}; }  // after every tick
  // tick 0, then every k ticks; `found` is what that tick found besides the state (contacts)
  virtual Status on_frame(const BuiltScene&, const State&, const TickFindings& /*found*/) { return Ok{}; }
  // The calling thread makes no more calls: free what is bound to it (an OpenGL context), so that
  // another thread can make them (the output thread in real time, include/lapsph/app/output_thread.h).
  virtual void release_thread() {}
  // Whether on_tick reads the particles (State::position, velocity). An observer whose on_tick reads
  // only the tick, the instruments, the grasps and `found` says false: in real time the output
  // thread's snapshot of a tick that is not a frame then leaves the particle arrays out (empty), so
  // handing the tick over copies a few hundred bytes instead of the whole State.
  virtual bool reads_particles_every_tick() const { return true; }
  // Whether on_frame reads the contact grid (TickFindings::contact_grid): only then does a frame's
  // snapshot copy it (tens of kB, about 70 us on the loop's thread when it is not needed).
  virtual bool reads_contact_grid() const { return false; }
};

struct PacingReport {
  bool realtime = false;
  double wall_seconds = 0.0;          // whole loop
  double simulated_seconds = 0.0;
  double target_tick_rate = 0.0;      // Hz
  double achieved_tick_rate = 0.0;    // ticks / wall second
  double target_frame_rate = 0.0;     // Hz
  double achieved_frame_rate = 0.0;   // frames / wall second
  // realtime: wall-clock period ends without a tick ending on time: ticks that ended after their
  // deadline, and (skipping) the periods skipped; the run's deadlines are its ticks plus those
  std::int64_t deadlines_missed = 0;
  double worst_lateness = 0.0;        // s, largest amount a tick ended past its deadline
  bool catch_up = false;              // realtime: the overrun policy (LoopOptions::realtime_catch_up)
  // realtime, skipping (the default): the wall-clock periods that ended during an overrun and took no
  // tick; the simulation ends this many ticks behind the wall clock
  std::int64_t periods_skipped = 0;
  bool outputs_on_thread = false;     // the outputs ran on their own thread, from snapshots
  std::int64_t frames_dropped = 0;    // ... frames skipped because the previous one was still being written
  std::int64_t output_waits = 0;      // ... ticks that waited for the output thread (its queue was full)
  std::int64_t stalls = 0;            // realtime: times a tick ran past haptics.stall and the device force faded
  double lowest_gain = 1.0;           // realtime: the lowest wall-clock gain the device force had
  // s, the wall time each tick was busy, from its start to its outputs handed over (not the wait for
  // its deadline): median, 99th percentile (to TickTimes' bin, rounded up) and largest. A median
  // near the tick means the machine is too slow for real time; a p99 or largest well above it means
  // stalls, each of which makes the ticks after it late until the margin has caught up
  double tick_busy_median = 0.0, tick_busy_p99 = 0.0, tick_busy_max = 0.0;
};

// How long the ticks were busy, in fixed memory whatever the run's length: a histogram of 10 us bins
// up to 100 ms (longer ones in the last), and the largest exactly.
class TickTimes {
 public:
  static constexpr double kBin = 10e-6;  // s
  static constexpr int kBins = 10000;
  void add(double seconds);
  double quantile(double q) const;       // s: the upper edge of the bin where the fraction q is reached
  double largest() const { return largest_; }
  std::int64_t count() const { return count_; }

 private:
  std::vector<std::int64_t> bins_ = std::vector<std::int64_t>(kBins, 0);
  std::int64_t count_ = 0;
  double largest_ = 0.0;
};

struct RunReport {
  bool completed = false;
  std::string failure;                // why the run stopped early ("" when completed)
  bool failure_is_bad_input = false;  // the scene asked for what failed (exit code 2)
  std::int64_t ticks = 0;
  std::int64_t frames = 0;
  std::int64_t substeps = 0;
  double min_stable_dt = 0.0;         // s, smallest CFL limit met (0 without elasticity)
  int max_substeps = 0;               // most substeps one tick needed
  std::int64_t mid_tick_resplits = 0;  // ticks whose substeps were shortened when the stiffness rose mid-tick
  std::int64_t implicit_iterations = 0;  // split integrator: CG iterations over the run
  int implicit_max_iterations = 0;       // ... most in one substep
  std::int64_t implicit_unconverged = 0; // ... substeps that stopped at simulation.implicit_max_iterations
  std::uint64_t final_hash = 0;
  std::string ended_early;            // why a completed run stopped before options.ticks (the end of a replay)
  PacingReport pacing;
  StageTimers timers;
};

class HapticDevice;  // include/lapsph/app/haptics.h

struct LoopOptions {
  std::int64_t ticks = 0;             // how many ticks to run
  bool realtime = false;
  HapticDevice* device = nullptr;     // the instruments' controls and forces (null: the scene's keyframes)
  // The observers run on an output thread from snapshots of the State, so that writing and rendering
  // do not stall the tick; a frame due while the last one is still being written is skipped
  // (PacingReport::frames_dropped). With `realtime`, the device force also fades in wall time when a
  // tick stalls (HapticWatchdog, include/lapsph/app/haptics.h). `lapsph run --realtime` sets it.
  bool outputs_on_thread = false;
  // Set by an observer (the task stage, when its task is decided and task.end_run) to end the run
  // after the tick in which the loop sees it (RunReport::ended_early says why). With the outputs on
  // their own thread that may be a few ticks after the observer saw the deciding tick.
  const std::atomic<bool>* stop = nullptr;
  // What a real-time tick that ends past its deadline does to the ticks after it (README "Real time
  // in --realtime"). Skipping (false, the default), as a periodic servo loop does: the next tick is
  // due at the end of the wall-clock period under way, so the periods that ended during the overrun
  // get no tick (their deadlines count as missed, PacingReport::periods_skipped) and the simulation
  // falls behind the wall clock by them; the ticks after it are on time again. Catching up (true):
  // tick k stays due at (k + 1) ticks from the start, so the ticks after an overrun run back to
  // back, late, until the ticks' margin has made up the time, and the simulation keeps the wall
  // clock's time.
  bool realtime_catch_up = false;
};

// Runs `options.ticks` ticks from `state`, with the Bullet world built from the model. An observer
// error stops the run (completed = false). A non-finite position or velocity stops it before that
// tick's output is written. After every tick the instruments' reaction forces go through the
// safety filter (RunConfig::haptics) to the device; when a tick fails, the device gets the fade to
// zero (HapticsDesc::fade) before the loop returns, over that much wall time in real time.
RunReport run_loop(const BuiltScene& scene, State& state, Scratch& scratch, ThreadPool& pool,
                   const LoopOptions& options, Clock& clock, std::vector<RunObserver*> observers);

}  // namespace lapsph
