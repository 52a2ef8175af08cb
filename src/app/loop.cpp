// The fixed-rate loop (see include/lapsph/app/loop.h).
#include "lapsph/app/loop.h"

#include <chrono>
#include <cmath>
#include <optional>
#include <sstream>
#include <thread>

#if defined(__linux__)
#include <sys/prctl.h>
#endif
#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

#include "lapsph/app/haptics.h"
#include "lapsph/app/output_thread.h"
#include "lapsph/engine/rigid.h"
#include "lapsph/engine/step.h"

namespace lapsph {
namespace {

void cpu_relax() {
#if defined(__x86_64__) || defined(__i386__)
  _mm_pause();
#endif
}

}  // namespace

double SteadyClock::now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// A tick that ends early waits for its deadline, often for less than 0.1 ms. A plain sleep wakes
// late by the thread's timer slack (50 us by default on Linux) and the wake-up: 68 us measured in
// the median on a 2-core VM, most of the margin of a 0.9 ms tick, and every late wake starts the
// next tick late. So the thread's slack is set to 1 ns, it sleeps to an absolute time kSpinMargin
// before the deadline (measured overshoot then 17 us median, 27 us at the 99th percentile), and
// spins the rest. The spin costs the core at most kSpinMargin a tick.
void SteadyClock::sleep_until(double t) {
  constexpr double kSpinMargin = 50e-6;  // s
#if defined(__linux__)
  static thread_local const bool precise_timers = prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL) == 0;
  (void)precise_timers;
#endif
  using Ticks = std::chrono::steady_clock::duration;  // rounded up: never before t
  const auto deadline = std::chrono::steady_clock::time_point(std::chrono::ceil<Ticks>(std::chrono::duration<double>(t)));
  const auto wake = deadline - std::chrono::ceil<Ticks>(std::chrono::duration<double>(kSpinMargin));
  if (std::chrono::steady_clock::now() < wake) std::this_thread::sleep_until(wake);
  while (std::chrono::steady_clock::now() < deadline) cpu_relax();
}

void TickTimes::add(double seconds) {
  const double bin = std::floor(std::max(0.0, seconds) / kBin);
  ++bins_[static_cast<std::size_t>(std::min(bin, static_cast<double>(kBins - 1)))];
  ++count_;
  largest_ = std::max(largest_, seconds);
}

double TickTimes::quantile(double q) const {
  if (count_ == 0) return 0.0;
  const auto needed = static_cast<std::int64_t>(std::ceil(q * static_cast<double>(count_)));
  std::int64_t seen = 0;
  for (int b = 0; b < kBins; ++b)
    if ((seen += bins_[static_cast<std::size_t>(b)]) >= std::max<std::int64_t>(1, needed))
      return b == kBins - 1 ? largest_ : std::min(largest_, (b + 1) * kBin);  // the last bin holds all longer ones
  return largest_;
}

namespace {

// First particle whose position or velocity is not finite, or -1.
std::int64_t first_non_finite(const State& s) {
  for (std::size_t i = 0; i < s.position.size(); ++i)
    if (!s.position[i].allFinite() || !s.velocity[i].allFinite()) return static_cast<std::int64_t>(i);
  return -1;
}

Status notify(std::vector<RunObserver*>& observers, const BuiltScene& scene, const State& s, const TickFindings& found, bool frame) {
  for (RunObserver* o : observers) {
    Status st = frame ? o->on_frame(scene, s, found) : o->on_tick(scene, s, found);
    if (!st) return st;
  }
  return Ok{};
}

}  // namespace

RunReport run_loop(const BuiltScene& scene, State& state, Scratch& scratch, ThreadPool& pool,
                   const LoopOptions& options, Clock& clock, std::vector<RunObserver*> observers) {
  const Model& model = scene.model;
  const RunConfig& config = scene.config;
  const std::shared_ptr<RigidWorld> rigid = RigidWorld::create(model);  // null without instruments
  RunReport r;
  r.pacing.realtime = options.realtime;
  r.pacing.target_tick_rate = 1.0 / model.tick_dt;
  r.pacing.target_frame_rate = 1.0 / (model.tick_dt * static_cast<double>(config.ticks_per_frame));
  const std::int64_t first_tick = state.tick;

  // in real time the outputs run on their own thread; the loop's thread may hold what a writer
  // binds to (the renderer's context) until then
  std::optional<OutputThread> output_thread;
  if (options.outputs_on_thread) {
    for (RunObserver* o : observers) o->release_thread();
    output_thread.emplace(scene, observers);
  }
  auto output = [&](bool frame) {
    const auto t0 = std::chrono::steady_clock::now();
    Status st = output_thread ? output_thread->post(state, tick_findings(scratch), frame)
                              : notify(observers, scene, state, tick_findings(scratch), frame);
    scratch.timers.seconds[static_cast<int>(StageId::kOutput)] +=
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ++scratch.timers.calls[static_cast<int>(StageId::kOutput)];
    return st;
  };

  ScriptedDevice script;
  HapticDevice& device = options.device ? *options.device : script;
  std::optional<HapticWatchdog> watchdog;  // real time: the force fades in wall time when a tick stalls
  if (options.realtime && options.outputs_on_thread && !model.instruments.empty())
    watchdog.emplace(device, config.haptics, model.tick_dt);
  std::vector<Vec3> sent(model.instruments.size());
  auto send = [&] {
    for (std::size_t t = 0; t < sent.size(); ++t) sent[t] = state.tools[t].haptic_force;
    if (sent.empty()) return;
    if (watchdog) watchdog->write(state.tick, sent);
    else device.write(state.tick, sent);
  };
  // a failed tick: the device's force fades to zero over the fade time (the state is kept as it
  // was), one write per tick of wall time in real time
  auto fade_out = [&] {
    if (model.instruments.empty()) return;
    const auto ticks = static_cast<std::int64_t>(std::ceil(config.haptics.fade / model.tick_dt));
    const double t0 = clock.now();
    for (std::int64_t k = 0; k <= ticks; ++k) {
      if (options.realtime && k > 0) clock.sleep_until(t0 + static_cast<double>(k) * model.tick_dt);
      for (ToolState& t : state.tools) haptic_filter(config.haptics, Vec3::Zero(), false, false, model.tick_dt, t);
      send();
    }
  };

  // the device may place the instruments where the run starts (a recording's own first row)
  if (std::vector<ToolControls> start; !model.instruments.empty() && device.start(model, state.tick, start) && start.size() == state.tools.size())
    for (std::size_t t = 0; t < start.size(); ++t) state.tools[t].controls = start[t];
  if (state.tick % config.ticks_per_frame == 0) {
    if (Status st = output(true); !st) r.failure = st.error().what();
    else ++r.frames;
  }
  // in real time the clock starts once the first outputs are written: their set-up (the renderer
  // compiling its shaders, tens of milliseconds on llvmpipe) is not counted as ticks gone late
  if (options.realtime && output_thread && r.failure.empty())
    if (Status st = output_thread->drain(); !st) r.failure = st.error().what();
  const double t_start = clock.now();
  // real time: the wall-clock period the next tick is due at the end of (t_start + (slot + 1) tick_dt)
  std::int64_t slot = 0;
  TickTimes busy;
  double tick_start = t_start;  // the clock is read once a tick, after its outputs are posted
  for (std::int64_t k = 0; k < options.ticks && r.failure.empty(); ++k) {
    Controls controls = scripted_controls(model, state_time(model, state));
    if (!model.instruments.empty() && !device.read(model, state.tick, controls.tool_end)) {
      r.ended_early = "the recording ends at tick " + std::to_string(state.tick) + " (its last whole record)";
      break;
    }
    const std::int64_t before = state.tick;
    step_tick(model, controls, state, scratch, pool, rigid.get());
    if (state.tick > before) filter_haptics(config.haptics, model, state);  // the tick reached its end
    r.ticks = state.tick - first_tick;
    if (scratch.failure.failed) {
      r.failure = scratch.failure.message;
      r.failure_is_bad_input = scratch.failure.bad_input;
      fade_out();
      break;
    }
    send();
    r.substeps += scratch.substeps_last_tick;

    // never write a non-finite number: stop before this tick's outputs
    if (std::int64_t bad = first_non_finite(state); bad >= 0) {
      std::ostringstream msg;
      msg << "tick " << state.tick << ": particle " << bad << " has a non-finite "
          << (state.position[bad].allFinite() ? "velocity" : "position") << "; the run stopped before writing it";
      r.failure = msg.str();
      fade_out();
      break;
    }
    if (Status st = output(false); !st) { r.failure = st.error().what(); break; }
    if (state.tick % config.ticks_per_frame == 0) {
      if (Status st = output(true); !st) { r.failure = st.error().what(); break; }
      ++r.frames;
    }

    if (options.stop && options.stop->load(std::memory_order_acquire)) {
      r.ended_early = "the task was decided (the run ends with it at tick " + std::to_string(state.tick) + ")";
      break;
    }
    const double now = clock.now();
    busy.add(now - tick_start);
    tick_start = now;
    if (options.realtime) {
      // this tick is due at the end of period `slot`; catching up, slot k is tick k
      const double deadline = t_start + static_cast<double>(slot + 1) * model.tick_dt;
      ++slot;
      if (now > deadline) {
        ++r.pacing.deadlines_missed;
        r.pacing.worst_lateness = std::max(r.pacing.worst_lateness, now - deadline);
        if (!options.realtime_catch_up) {
          // skipping: the next tick is due at the end of the period under way; the periods that ended
          // during the overrun had no tick, so their deadlines are missed too
          const auto under_way = static_cast<std::int64_t>(std::floor((now - t_start) / model.tick_dt));
          const std::int64_t skipped = std::max<std::int64_t>(0, under_way - slot);
          r.pacing.periods_skipped += skipped;
          r.pacing.deadlines_missed += skipped;
          slot += skipped;
        }
      } else {
        clock.sleep_until(deadline);
        tick_start = deadline;  // the next tick starts as the wait ends (SteadyClock's to within its spin)
      }
    }
  }

  if (output_thread) {
    Status st = output_thread->finish();  // what is queued is written before the run reports
    if (!st && r.failure.empty()) r.failure = st.error().what();
    r.frames = output_thread->frames_written();
    r.pacing.outputs_on_thread = true;
    r.pacing.frames_dropped = output_thread->frames_dropped();
    r.pacing.output_waits = output_thread->waits();
  }
  r.pacing.catch_up = options.realtime_catch_up;
  r.pacing.tick_busy_median = busy.quantile(0.5);
  r.pacing.tick_busy_p99 = busy.quantile(0.99);
  r.pacing.tick_busy_max = busy.largest();
  if (watchdog) r.pacing.stalls = watchdog->stalls(), r.pacing.lowest_gain = watchdog->lowest_gain();
  r.completed = r.failure.empty();
  r.pacing.wall_seconds = clock.now() - t_start;
  r.pacing.simulated_seconds = static_cast<double>(r.ticks) * model.tick_dt;
  if (r.pacing.wall_seconds > 0.0) {
    r.pacing.achieved_tick_rate = static_cast<double>(r.ticks) / r.pacing.wall_seconds;
    r.pacing.achieved_frame_rate = static_cast<double>(r.frames) / r.pacing.wall_seconds;
  }
  r.final_hash = state_hash(state);
  r.min_stable_dt = scratch.min_stable_dt;
  r.max_substeps = scratch.max_substeps;
  r.mid_tick_resplits = scratch.mid_tick_resplits;
  r.implicit_iterations = scratch.volume.iterations_total;
  r.implicit_max_iterations = scratch.volume.max_iterations;
  r.implicit_unconverged = scratch.volume.unconverged;
  r.timers = scratch.timers;
  return r;
}

}  // namespace lapsph
