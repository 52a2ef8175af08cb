// The fixed-rate loop: tick counts, output cadence, real-time pacing (against a fake clock, so
// nothing here measures wall time), and the stop on non-finite numbers.
#include <gtest/gtest.h>

#include <cmath>

#if defined(__linux__)
#include <sys/prctl.h>
#endif

#include "lapsph/app/loop.h"
#include "test_scenes.h"

using namespace lapsph;
using lapsph::test::edit;
using lapsph::test::kBeamScene;

namespace {

struct Sim {
  SceneDesc scene;
  BuiltScene built;
  State state;
  Scratch scratch;
};

Sim make(const std::string& text) {
  auto scene = parse_scene(text, "t.json");
  EXPECT_TRUE(scene.ok()) << scene.error().what();
  auto built = build_scene(*scene);
  EXPECT_TRUE(built.ok()) << built.error().what();
  Sim s{*scene, *built, {}, {}};
  s.state = initial_state(s.built.model);
  s.scratch = make_scratch(s.built.model);
  return s;
}

// A clock that only moves when told: compute "costs" the time a CostObserver adds per tick.
class FakeClock final : public Clock {
 public:
  double t = 100.0;
  int sleeps = 0;
  double now() override { return t; }
  void sleep_until(double until) override { ++sleeps, t = std::max(t, until); }
};

class CostObserver final : public RunObserver {
 public:
  CostObserver(FakeClock& c, std::function<double(std::int64_t)> cost) : clock_(c), cost_(std::move(cost)) {}
  Status on_tick(const BuiltScene&, const State& s, const TickFindings&) override {
    clock_.t += cost_(s.tick);
    ++ticks;
    return Ok{};
  }
  Status on_frame(const BuiltScene&, const State& s, const TickFindings&) override {
    frame_ticks.push_back(s.tick);
    return Ok{};
  }
  int ticks = 0;
  std::vector<std::int64_t> frame_ticks;

 private:
  FakeClock& clock_;
  std::function<double(std::int64_t)> cost_;
};

}  // namespace

TEST(Loop, TickCountAndOutputCadence) {
  Sim s = make(kBeamScene);  // 10 ticks, a frame every 5
  FakeClock clock;
  CostObserver obs(clock, [](std::int64_t) { return 0.0; });
  ThreadPool pool(1);
  RunReport r = run_loop(s.built, s.state, s.scratch, pool, {s.built.config.ticks_total, false}, clock, {&obs});
  EXPECT_TRUE(r.completed) << r.failure;
  EXPECT_EQ(r.ticks, 10);
  EXPECT_EQ(s.state.tick, 10);
  EXPECT_EQ(obs.ticks, 10);
  EXPECT_EQ(obs.frame_ticks, (std::vector<std::int64_t>{0, 5, 10}));
  EXPECT_EQ(r.frames, 3);
  EXPECT_EQ(r.substeps, 40) << "4 substeps per tick: max_substep (0.25 ms) is below the CFL limit (0.49 ms)";
  EXPECT_EQ(r.timers.calls[static_cast<int>(StageId::kConstraints)], 40) << "one constraint pass per substep";
  EXPECT_EQ(clock.sleeps, 0) << "as fast as possible never sleeps";
}

TEST(Loop, ContinuingRunKeepsTheFrameCadence) {
  Sim s = make(kBeamScene);
  FakeClock clock;
  CostObserver obs(clock, [](std::int64_t) { return 0.0; });
  ThreadPool pool(1);
  run_loop(s.built, s.state, s.scratch, pool, {3, false}, clock, {});
  run_loop(s.built, s.state, s.scratch, pool, {7, false}, clock, {&obs});
  EXPECT_EQ(obs.frame_ticks, (std::vector<std::int64_t>{5, 10})) << "frames stay on multiples of ticks_per_frame";
}

TEST(Loop, RealtimeFastEnoughMissesNothing) {
  Sim s = make(edit(kBeamScene, "\"duration\": 0.01", "\"duration\": 0.1"));
  FakeClock clock;
  CostObserver obs(clock, [](std::int64_t) { return 0.4e-3; });
  ThreadPool pool(1);
  RunReport r = run_loop(s.built, s.state, s.scratch, pool, {s.built.config.ticks_total, true}, clock, {&obs});
  EXPECT_EQ(r.ticks, 100);
  EXPECT_EQ(r.pacing.deadlines_missed, 0);
  EXPECT_EQ(clock.sleeps, 100);
  EXPECT_NEAR(r.pacing.wall_seconds, 0.1, 1e-9) << "paced to the simulated time";
  EXPECT_NEAR(r.pacing.achieved_tick_rate, 1000.0, 1e-6);
  EXPECT_NEAR(r.pacing.achieved_frame_rate, 21 / 0.1, 1e-6) << "frames at ticks 0, 5, ..., 100";
}

TEST(Loop, RealtimeTooSlowCatchingUpCountsEveryMissedDeadline) {
  Sim s = make(edit(kBeamScene, "\"duration\": 0.01", "\"duration\": 0.02"));
  FakeClock clock;
  CostObserver obs(clock, [](std::int64_t) { return 1.5e-3; });  // each tick takes 1.5 ms for 1 ms
  ThreadPool pool(1);
  LoopOptions catching_up{s.built.config.ticks_total, true};
  catching_up.realtime_catch_up = true;
  RunReport r = run_loop(s.built, s.state, s.scratch, pool, catching_up, clock, {&obs});
  EXPECT_EQ(r.pacing.deadlines_missed, 20);
  EXPECT_EQ(r.pacing.periods_skipped, 0) << "catching up skips nothing";
  EXPECT_NEAR(r.pacing.worst_lateness, 20 * 0.5e-3, 1e-9) << "0.5 ms later each tick";
  EXPECT_NEAR(r.pacing.achieved_tick_rate, 1.0 / 1.5e-3, 1e-6);
}

TEST(Loop, RealtimeCatchingUpAfterASlowTick) {
  // every 10th tick costs 2.5 ms, the others 0.4 ms: a slow tick ends 1.5 ms late, the next two
  // 0.9 and 0.3 ms late, the one after that is on time again; the slow tick 100 is the last tick
  Sim s = make(edit(kBeamScene, "\"duration\": 0.01", "\"duration\": 0.1"));
  FakeClock clock;
  CostObserver obs(clock, [](std::int64_t tick) { return tick % 10 == 0 ? 2.5e-3 : 0.4e-3; });
  ThreadPool pool(1);
  LoopOptions catching_up{s.built.config.ticks_total, true};
  catching_up.realtime_catch_up = true;
  RunReport r = run_loop(s.built, s.state, s.scratch, pool, catching_up, clock, {&obs});
  EXPECT_EQ(r.pacing.deadlines_missed, 9 * 3 + 1);
  EXPECT_NEAR(r.pacing.wall_seconds, 0.1 + 1.5e-3, 1e-9) << "the ticks keep the wall clock's time";
  EXPECT_NEAR(r.pacing.worst_lateness, 1.5e-3, 1e-9);
  // how long the ticks were busy (not their waits): 90 of 0.4 ms and 10 of 2.5 ms, so the median is
  // a fast one and the 99th percentile a slow one, each to the histogram's bin (10 us, rounded up)
  EXPECT_GE(r.pacing.tick_busy_median, 0.4e-3 - 1e-9);
  EXPECT_LE(r.pacing.tick_busy_median, 0.4e-3 + TickTimes::kBin);
  EXPECT_GE(r.pacing.tick_busy_p99, 2.5e-3 - 1e-9);
  EXPECT_LE(r.pacing.tick_busy_p99, 2.5e-3 + TickTimes::kBin);
  EXPECT_NEAR(r.pacing.tick_busy_max, 2.5e-3, 1e-9);
}

// Skipping, the default: the same slow ticks (2.5 ms every 10th, 0.4 ms the others). A slow tick
// that began at the start of its period ends 1.5 ms late, in the period after the next: its own
// deadline is missed, and so is the next period's, which ended during it and gets no tick (skipped).
// The tick after it is due at the end of the period under way, 0.5 ms away, and is on time, as
// are the rest. So each slow tick misses 2 deadlines where catching up missed 3 (4 for an overrun
// of 2.5 periods), and the simulation ends 10 ticks behind the wall clock.
TEST(Loop, RealtimeSkipsThePeriodsASlowTickOverran) {
  Sim s = make(edit(kBeamScene, "\"duration\": 0.01", "\"duration\": 0.1"));
  FakeClock clock;
  CostObserver obs(clock, [](std::int64_t tick) { return tick % 10 == 0 ? 2.5e-3 : 0.4e-3; });
  ThreadPool pool(1);
  RunReport r = run_loop(s.built, s.state, s.scratch, pool, {s.built.config.ticks_total, true}, clock, {&obs});
  EXPECT_FALSE(r.pacing.catch_up);
  EXPECT_EQ(r.ticks, 100);
  EXPECT_EQ(r.pacing.periods_skipped, 10);
  EXPECT_EQ(r.pacing.deadlines_missed, 10 * 2);
  EXPECT_NEAR(r.pacing.worst_lateness, 1.5e-3, 1e-9) << "as catching up: the slow tick itself";
  // tick 100 begins at the end of period 108 (99 ticks and 9 skipped) and takes 2.5 ms
  EXPECT_NEAR(r.pacing.wall_seconds, 0.108 + 2.5e-3, 1e-9);
}

// Skipping when every tick is too slow (1.37 ms for a 1 ms period): every tick is late, and the
// periods that ended during a tick besides its own are skipped; every period that ended in the run
// is one deadline, a tick's or a skipped one, and none is met.
TEST(Loop, RealtimeTooSlowSkippingCountsEveryPeriod) {
  Sim s = make(edit(kBeamScene, "\"duration\": 0.01", "\"duration\": 0.02"));
  FakeClock clock;
  CostObserver obs(clock, [](std::int64_t) { return 1.37e-3; });
  ThreadPool pool(1);
  RunReport r = run_loop(s.built, s.state, s.scratch, pool, {s.built.config.ticks_total, true}, clock, {&obs});
  EXPECT_EQ(r.ticks, 20);
  EXPECT_NEAR(r.pacing.wall_seconds, 20 * 1.37e-3, 1e-9) << "never waits";
  EXPECT_EQ(r.pacing.deadlines_missed, r.ticks + r.pacing.periods_skipped) << "every deadline missed";
  EXPECT_EQ(r.ticks + r.pacing.periods_skipped, static_cast<std::int64_t>(std::floor(r.pacing.wall_seconds / 1e-3)))
      << "one deadline for each period that ended";
  EXPECT_GT(r.pacing.periods_skipped, 0);
  EXPECT_LT(r.pacing.worst_lateness, 1.37e-3) << "each tick is due at the end of the period under way when it starts: late by less than itself";
}

// The busy-time histogram: quantiles to the bin above, the largest exact, and a tick longer than
// the histogram's range counted in its last bin (its quantile is then the largest itself).
TEST(TickTimes, QuantilesToTheirBinAndTheLargestExactly) {
  TickTimes t;
  EXPECT_EQ(t.quantile(0.5), 0.0) << "no tick yet";
  for (int k = 0; k < 98; ++k) t.add(0.8e-3);
  t.add(3.2e-3);
  t.add(0.5);  // a stall past the 100 ms range
  EXPECT_EQ(t.count(), 100);
  EXPECT_GT(t.quantile(0.5), 0.8e-3);
  EXPECT_LE(t.quantile(0.5), 0.8e-3 + TickTimes::kBin);
  EXPECT_GT(t.quantile(0.99), 3.2e-3);
  EXPECT_LE(t.quantile(0.99), 3.2e-3 + TickTimes::kBin);
  EXPECT_EQ(t.quantile(1.0), 0.5);
  EXPECT_EQ(t.largest(), 0.5);
}

// The real clock's wait (SteadyClock::sleep_until): it never returns before its deadline, however
// short the wait (the last stretch is a spin), returns at once for a deadline already past, and on
// Linux has asked the kernel for a 1 ns timer slack for the waiting thread, so that a sleep is not
// woken the default 50 us late. No time is asserted beyond "not early".
TEST(SteadyClock, WaitsUntilItsDeadlineAndNotEarlier) {
  SteadyClock clock;
  for (const double wait : {0.0, 1e-6, 20e-6, 80e-6, 300e-6, 2e-3}) {
    const double deadline = clock.now() + wait;
    clock.sleep_until(deadline);
    EXPECT_GE(clock.now(), deadline) << "a wait of " << wait << " s returned early";
  }
  const double before = clock.now();
  clock.sleep_until(before - 1.0);  // a deadline gone by: no wait at all (the loop calls it only when early)
  EXPECT_LT(clock.now() - before, 0.5);
#if defined(__linux__)
  EXPECT_EQ(prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0), 1) << "the waiting thread's timer slack";
#endif
}

TEST(Loop, ObserverErrorStopsTheRun) {
  struct Failing final : RunObserver {
    Status on_tick(const BuiltScene&, const State& s, const TickFindings&) override {
      if (s.tick == 4) return internal_error("probes.csv", "write failed (disk full?)");
      return Ok{};
    }
  } failing;
  Sim s = make(kBeamScene);
  FakeClock clock;
  ThreadPool pool(1);
  RunReport r = run_loop(s.built, s.state, s.scratch, pool, {s.built.config.ticks_total, false}, clock, {&failing});
  EXPECT_FALSE(r.completed);
  EXPECT_EQ(r.ticks, 4);
  EXPECT_NE(r.failure.find("disk full"), std::string::npos);
}

TEST(Loop, NonFiniteStateStopsBeforeItIsWritten) {
  // a force that overflows a double: m g = 1e4 kg * 1e308 m/s^2
  std::string text = edit(kBeamScene, "\"gravity\": [0, 0, -9.81]", "\"gravity\": [0, 0, -1e308]");
  text = edit(text, "\"density\": 1000", "\"density\": 1e10");
  Sim s = make(text);
  FakeClock clock;
  CostObserver obs(clock, [](std::int64_t) { return 0.0; });
  ThreadPool pool(1);
  RunReport r = run_loop(s.built, s.state, s.scratch, pool, {s.built.config.ticks_total, false}, clock, {&obs});
  EXPECT_FALSE(r.completed);
  EXPECT_EQ(r.ticks, 1);
  EXPECT_EQ(obs.ticks, 0) << "the non-finite tick reached no writer";
  EXPECT_NE(r.failure.find("tick 1: particle"), std::string::npos) << r.failure;
  EXPECT_NE(r.failure.find("non-finite"), std::string::npos) << r.failure;
}
