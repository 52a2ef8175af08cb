// Real-time pacing (issue: rendering and file output must not stall the haptic tick, and the safety
// fade runs in wall time): the output thread, the wall-clock haptic watchdog, and both in the loop.
// Nothing here asserts how long anything took. Where a test needs an output to be slower than the
// simulation, the output waits until the loop has gone far enough, whatever the machine's speed.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "lapsph/app/haptics.h"
#include "lapsph/app/loop.h"
#include "lapsph/app/output.h"
#include "lapsph/app/output_thread.h"
#include "lapsph/app/session.h"
#include "test_scenes.h"

namespace fs = std::filesystem;
using namespace lapsph;
using lapsph::test::edit;
using lapsph::test::kBeamScene;
using namespace std::chrono_literals;

namespace {

BuiltScene build(const std::string& text) {
  auto scene = parse_scene(text, "t.json");
  EXPECT_TRUE(scene.ok()) << scene.error().what();
  auto built = build_scene(*scene);
  EXPECT_TRUE(built.ok()) << built.error().what();
  return std::move(*built);
}

// Records what it is called with, and on which thread. Frame number `gated_frame` (0 the first)
// can be held until `frame_gate` returns true (or 60 s pass: never a hang); `at_frame`, when set, is
// read as each frame is written.
class Recorder final : public RunObserver {
 public:
  Status on_tick(const BuiltScene&, const State& s, const TickFindings&) override {
    ticks.push_back(s.tick), tip.push_back(s.position.back()), threads.push_back(std::this_thread::get_id());
    return Ok{};
  }
  Status on_frame(const BuiltScene&, const State& s, const TickFindings&) override {
    if (at_frame) at_frames.push_back(at_frame());
    if (frame_gate && frame_ticks.size() == gated_frame) {
      const auto give_up = std::chrono::steady_clock::now() + 60s;
      while (!(gate_opened = frame_gate()) && std::chrono::steady_clock::now() < give_up)
        std::this_thread::sleep_for(1ms);
    }
    frame_ticks.push_back(s.tick), threads.push_back(std::this_thread::get_id());
    return Ok{};
  }
  void release_thread() override { ++releases; }
  std::vector<std::int64_t> ticks, frame_ticks;
  std::vector<Vec3> tip;
  std::vector<std::thread::id> threads;
  int releases = 0;
  std::function<bool()> frame_gate;
  std::size_t gated_frame = 0;
  bool gate_opened = false;
  std::function<std::int64_t()> at_frame;
  std::vector<std::int64_t> at_frames;
};

// A clock for real-time runs that never waits: sleeping moves its time forward. It counts the
// loop's readings, one at the start and one after each tick's outputs are posted.
class CountingClock final : public Clock {
 public:
  double now() override { ++readings; return t_; }
  void sleep_until(double t) override { t_ = std::max(t_, t); }
  std::atomic<std::int64_t> readings{0};

 private:
  double t_ = 0.0;
};

// A device that records every force it is sent, with the wall time.
struct Write {
  std::chrono::steady_clock::time_point at;
  std::int64_t tick;
  Vec3 force;
};
class RecordingDevice final : public HapticDevice {
 public:
  bool read(const Model& model, std::int64_t tick, std::vector<ToolControls>& controls) override {
    if (tick == stall_at) std::this_thread::sleep_for(stall_for);
    return script.read(model, tick, controls);
  }
  void write(std::int64_t tick, const std::vector<Vec3>& force) override {
    std::lock_guard lock(mutex);
    writes.push_back({std::chrono::steady_clock::now(), tick, force.at(0)});
  }
  std::vector<Write> snapshot() {
    std::lock_guard lock(mutex);
    return writes;
  }
  ScriptedDevice script;
  std::int64_t stall_at = -1;
  std::chrono::milliseconds stall_for = 0ms;
  std::mutex mutex;
  std::vector<Write> writes;
};

}  // namespace

// The outputs on their own thread see every tick in order and the same states as in the loop; a
// frame that is still being written when the next is due is skipped, and the simulation does not
// wait. The run's clock starts once tick 0's outputs are written (the renderer's set-up is not late
// ticks).
// A frame's snapshot carries the contact grid only when an observer draws it (render.grid): the
// copy costs the loop's thread tens of microseconds a frame. With such an observer the grid comes
// through whole; without one the frame sees none.
class GridReader final : public RunObserver {
 public:
  explicit GridReader(bool reads) : reads_(reads) {}
  bool reads_contact_grid() const override { return reads_; }
  Status on_frame(const BuiltScene&, const State&, const TickFindings& found) override {
    saw_grid.push_back(found.contact_grid != nullptr);
    if (found.contact_grid) cells.push_back(found.contact_grid->start.size()), sorted.push_back(found.contact_grid->particle);
    return Ok{};
  }
  std::vector<bool> saw_grid;
  std::vector<std::size_t> cells;
  std::vector<std::vector<std::int32_t>> sorted;

 private:
  bool reads_;
};

TEST(OutputThread, AFrameCarriesTheContactGridOnlyForAnObserverThatDrawsIt) {
  const BuiltScene built = build(kBeamScene);
  State state = initial_state(built.model);
  SpatialGrid grid;
  grid.build(state.position, 0.01);
  ASSERT_GT(grid.start.size(), 1u);
  TickFindings found;
  found.contact_grid = &grid;
  for (const bool reads : {false, true}) {
    GridReader reader(reads);
    {
      OutputThread thread(built, {&reader});
      ASSERT_TRUE(thread.post(state, found, true).ok());
      ASSERT_TRUE(thread.finish().ok());
    }
    ASSERT_EQ(reader.saw_grid.size(), 1u);
    EXPECT_EQ(reader.saw_grid[0], reads) << (reads ? "the observer that draws the grid gets it" : "no copy for one that does not");
    if (reads) {
      EXPECT_EQ(reader.cells[0], grid.start.size());
      EXPECT_EQ(reader.sorted[0], grid.particle) << "the grid as the loop had it";
    }
  }
}

TEST(OutputThread, WritesEveryTickFromSnapshotsAndSkipsFramesThatDoNotFit) {
  // frames every 5 ticks; the beam's load is a step that it has not settled from by 0.1 s
  const BuiltScene built = build(edit(kBeamScene, "\"duration\": 0.01", "\"duration\": 0.08"));
  ThreadPool pool(2);
  auto run = [&](Recorder& rec, bool on_thread, Clock& clock) {
    State s = initial_state(built.model);
    Scratch w = make_scratch(built.model);
    LoopOptions o{built.config.ticks_total, on_thread};  // real time (on a clock that never waits) with the thread
    o.outputs_on_thread = on_thread;
    return run_loop(built, s, w, pool, o, clock, {&rec});
  };
  SteadyClock steady;
  CountingClock counting;
  Recorder inline_rec, threaded;
  // tick 5's frame is still being written when the loop has posted tick 15's: the frames of ticks
  // 10 and 15 fell due meanwhile and are skipped, however fast or slow this machine is
  threaded.gated_frame = 1;
  threaded.frame_gate = [&] { return counting.readings.load() >= 1 + 15; };
  threaded.at_frame = [&] { return counting.readings.load(); };
  const RunReport a = run(inline_rec, false, steady), b = run(threaded, true, counting);
  ASSERT_TRUE(a.completed && b.completed) << a.failure << b.failure;
  EXPECT_TRUE(threaded.gate_opened) << "the loop went on while the output thread was busy";
  EXPECT_EQ(b.final_hash, a.final_hash) << "the outputs' thread does not touch the simulation";
  EXPECT_EQ(threaded.ticks, inline_rec.ticks) << "every tick is written, in order";
  EXPECT_EQ(threaded.tip, inline_rec.tip) << "from snapshots equal to the states the loop had";
  for (std::thread::id t : threaded.threads) EXPECT_NE(t, std::this_thread::get_id());
  EXPECT_EQ(threaded.releases, 2) << "released by the loop's thread before, and by the output thread after";

  // 17 frames were due (ticks 0, 5, ..., 80)
  EXPECT_EQ(static_cast<std::int64_t>(inline_rec.frame_ticks.size()), 17);
  EXPECT_TRUE(b.pacing.outputs_on_thread);
  EXPECT_GE(b.pacing.frames_dropped, 2);
  EXPECT_EQ(b.frames + b.pacing.frames_dropped, 17);
  EXPECT_EQ(static_cast<std::int64_t>(threaded.frame_ticks.size()), b.frames);
  ASSERT_GE(threaded.frame_ticks.size(), 3u);
  EXPECT_EQ(threaded.frame_ticks[0], 0);
  EXPECT_EQ(threaded.at_frames[0], 0) << "tick 0's frame was written before the loop read its clock";
  EXPECT_EQ(threaded.frame_ticks[1], 5);
  EXPECT_GT(threaded.frame_ticks[2], 15) << "the frames due while tick 5's was written were skipped";
  for (std::int64_t t : threaded.frame_ticks) EXPECT_EQ(t % 5, 0) << "a written frame is one that was due";
}

// A tick that is not a frame goes to the output thread without the particles when no observer
// reads them every tick, as instruments.csv and reactions.csv do not: those files are the loop's
// own, byte for byte, and an observer that does read the particles every tick still gets them.
TEST(OutputThread, ATickGoesOverWithoutTheParticlesWhenNoObserverReadsThem) {
  const BuiltScene built = build(edit(lapsph::test::kPressScene, "\"duration\": 0.15", "\"duration\": 0.04"));
  const std::size_t n = built.model.rest_position.size();
  struct Light final : RunObserver {
    Status on_tick(const BuiltScene&, const State& s, const TickFindings&) override {
      tick_particles.push_back(s.position.size() + s.velocity.size());
      return Ok{};
    }
    Status on_frame(const BuiltScene&, const State& s, const TickFindings&) override {
      frame_particles.push_back(s.position.size());
      return Ok{};
    }
    bool reads_particles_every_tick() const override { return false; }
    std::vector<std::size_t> tick_particles, frame_particles;
  };
  const fs::path dir = fs::temp_directory_path() / ("lapsph-light-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  ThreadPool pool(2);
  auto run = [&](const std::string& name, bool on_thread, Light& light, RunObserver* also) {
    fs::create_directories(dir / name);
    auto instruments = InstrumentCsvWriter::open(built, (dir / name / "instruments.csv").string());
    auto reactions = ReactionCsvWriter::open(built, (dir / name / "reactions.csv").string());
    EXPECT_TRUE(instruments && reactions);
    std::vector<RunObserver*> observers{instruments->get(), reactions->get(), &light};
    if (also) observers.push_back(also);
    State s = initial_state(built.model);
    Scratch w = make_scratch(built.model);
    CountingClock clock;
    LoopOptions o{built.config.ticks_total, on_thread};
    o.outputs_on_thread = on_thread;
    return run_loop(built, s, w, pool, o, clock, observers);  // the writers close their files here
  };
  auto slurp = [](const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  Light inline_light, light, light_beside;
  Recorder reads;
  const RunReport a = run("inline", false, inline_light, nullptr), b = run("thread", true, light, nullptr),
                  c = run("beside", true, light_beside, &reads);
  ASSERT_TRUE(a.completed && b.completed && c.completed) << a.failure << b.failure << c.failure;
  EXPECT_EQ(b.final_hash, a.final_hash);
  const std::string rows = slurp(dir / "inline" / "instruments.csv");
  EXPECT_GT(std::count(rows.begin(), rows.end(), '\n'), 40);
  EXPECT_EQ(slurp(dir / "thread" / "instruments.csv"), rows) << "the instruments' rows are the loop's";
  EXPECT_EQ(slurp(dir / "thread" / "reactions.csv"), slurp(dir / "inline" / "reactions.csv"));
  ASSERT_EQ(light.tick_particles.size(), 40u);
  for (std::size_t k : inline_light.tick_particles) EXPECT_EQ(k, 2 * n);
  for (std::size_t k : light.tick_particles) EXPECT_EQ(k, 0u) << "no observer reads a tick's particles: they stay behind";
  ASSERT_FALSE(light.frame_particles.empty());
  for (std::size_t k : light.frame_particles) EXPECT_EQ(k, n) << "a frame's snapshot is the whole State";
  for (std::size_t k : light_beside.tick_particles) EXPECT_EQ(k, 2 * n) << "an observer beside it reads them";
  EXPECT_EQ(reads.ticks.size(), 40u);
  fs::remove_all(dir);
}

// An observer's error on the output thread stops the run, and the loop reports it.
TEST(OutputThread, AnObserverErrorStopsTheRun) {
  struct Failing final : RunObserver {
    Status on_tick(const BuiltScene&, const State& s, const TickFindings&) override {
      if (s.tick == 4) return internal_error("probes.csv", "write failed (disk full?)");
      return Ok{};
    }
  } failing;
  const BuiltScene built = build(edit(kBeamScene, "\"duration\": 0.01", "\"duration\": 0.2"));
  State s = initial_state(built.model);
  Scratch w = make_scratch(built.model);
  SteadyClock clock;
  ThreadPool pool(1);
  LoopOptions o{built.config.ticks_total, false};
  o.outputs_on_thread = true;
  const RunReport r = run_loop(built, s, w, pool, o, clock, {&failing});
  EXPECT_FALSE(r.completed);
  EXPECT_NE(r.failure.find("disk full"), std::string::npos) << r.failure;
  EXPECT_LT(r.ticks, 200) << "the run stopped";
}

// With no tick for `stall` s of wall time, the device force fades to zero over `fade` s, repeated
// once per tick of wall time; when ticks resume it comes back over `ramp` s, not at once.
TEST(HapticWatchdog, AStalledTickFadesTheForceInWallTimeAndItComesBackSmoothly) {
  HapticsDesc limits;
  limits.stall = 0.01, limits.fade = 0.02, limits.ramp = 0.05;
  RecordingDevice device;
  const Vec3 f(0, 0, 1.5);
  std::size_t before_stall = 0;
  {
    HapticWatchdog dog(device, limits, 1e-3);
    for (int k = 0; k < 5; ++k) dog.write(k, {f});
    before_stall = device.snapshot().size();
    std::this_thread::sleep_for(150ms);  // the tick after 4 stalls: 0.01 s to notice, 0.02 s to fade
    for (int k = 5; k < 100; ++k) dog.write(k, {f}), std::this_thread::sleep_for(1ms);
    EXPECT_EQ(dog.stalls(), 1);
    EXPECT_EQ(dog.lowest_gain(), 0.0);
  }
  const std::vector<Write> w = device.snapshot();
  ASSERT_EQ(before_stall, 5u);
  for (std::size_t k = 0; k < 5; ++k) EXPECT_EQ(w[k].force, f) << "before a stall the force passes unchanged";
  // the watchdog's writes repeat tick 4, falling, down to zero
  std::size_t k = 5;
  double last = f.norm();
  for (; k < w.size() && w[k].tick == 4; ++k) {
    EXPECT_LE(w[k].force.norm(), last + 1e-12) << "write " << k;
    EXPECT_GE(w[k - 1].at, w[0].at);
    last = w[k].force.norm();
  }
  ASSERT_GT(k, 6u) << "the watchdog wrote during the stall";
  EXPECT_EQ(last, 0.0) << "faded to zero";
  ASSERT_LT(k, w.size());
  EXPECT_EQ(w[k].tick, 5);
  EXPECT_LT(w[k].force.norm(), 0.5 * f.norm()) << "the first tick after the stall does not jump back";
  EXPECT_EQ(w.back().force, f) << "after the ramp the force is whole again";
  for (std::size_t j = k + 1; j < w.size(); ++j) EXPECT_GE(w[j].force.norm(), w[j - 1].force.norm() - 1e-12);
}

TEST(HapticWatchdog, TicksOnTimePassUnchanged) {
  HapticsDesc limits;
  limits.stall = 0.5;  // far longer than these writes are apart, however loaded the machine
  RecordingDevice device;
  {
    HapticWatchdog dog(device, limits, 1e-3);
    for (int k = 0; k < 20; ++k) dog.write(k, {Vec3(0.1 * k, 0, 0)}), std::this_thread::sleep_for(1ms);
    EXPECT_EQ(dog.stalls(), 0);
    EXPECT_EQ(dog.lowest_gain(), 1.0);
  }
  const std::vector<Write> w = device.snapshot();
  ASSERT_EQ(w.size(), 20u);
  for (int k = 0; k < 20; ++k) {
    EXPECT_EQ(w[k].tick, k);
    EXPECT_EQ(w[k].force, Vec3(0.1 * k, 0, 0));
  }
}

// In the loop: a tick that stalls (the device's read blocks for 150 ms) fades the force the device
// gets, but not the simulation: the State ends on the same bits as a run at full speed.
TEST(HapticWatchdog, InTheLoopAStallFadesTheDeviceNotTheState) {
  const BuiltScene built = build(edit(edit(lapsph::test::kPressScene, "\"duration\": 0.15", "\"duration\": 0.12"), "\"outputs\":",
                                      R"("haptics": {"ramp": 0.005, "stall": 0.02, "fade": 0.01}, "outputs":)"));
  SteadyClock clock;
  ThreadPool pool(2);
  auto run = [&](RecordingDevice& device, bool realtime) {
    State s = initial_state(built.model);
    Scratch w = make_scratch(built.model);
    LoopOptions o{built.config.ticks_total, realtime, &device};
    o.outputs_on_thread = realtime;
    return run_loop(built, s, w, pool, o, clock, {});
  };
  RecordingDevice steady, stalled;
  stalled.stall_at = 90, stalled.stall_for = 150ms;  // the read that starts tick 90 -> 91
  const RunReport a = run(steady, false), b = run(stalled, true);
  ASSERT_TRUE(a.completed && b.completed) << a.failure << b.failure;
  EXPECT_EQ(b.final_hash, a.final_hash);
  EXPECT_GE(b.pacing.stalls, 1);
  EXPECT_EQ(b.pacing.lowest_gain, 0.0);
  const std::vector<Write> w = stalled.snapshot();
  const std::vector<Write> ref = steady.snapshot();
  ASSERT_EQ(ref.size(), 120u);
  ASSERT_EQ(ref[89].tick, 90);
  ASSERT_GT(ref[89].force.norm(), 0.0) << "the probe presses the pad by tick 90";
  // while the tick after 90 stalled, the device heard tick 90's force again, fading to zero
  std::size_t repeats = 0;
  bool reached_zero = false;
  for (std::size_t k = 1; k < w.size(); ++k)
    if (w[k].tick == 90 && w[k - 1].tick == 90) ++repeats, reached_zero |= w[k].force.norm() == 0.0;
  EXPECT_GT(repeats, 5u);
  EXPECT_TRUE(reached_zero);
}

// `lapsph run --realtime` renders on the output thread: the frames are the pixels the loop's own
// thread renders, and the summary says how many frames fitted.
TEST(Session, RealtimeRendersOnTheOutputThreadTheSamePixels) {
  const fs::path dir = fs::temp_directory_path() / ("lapsph-realtime-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  SessionOptions o;
  o.scene = std::string(LAPSPH_SOURCE_DIR) + "/assets/scenes/fig3_block.json";
  o.duration = 0.04;  // frames due at ticks 0, 20 and 40
  o.width = 96, o.height = 72;
  o.threads = 2;
  std::ostringstream log, warn;
  o.out = (dir / "inline").string();
  auto a = run_session(o, log, warn);
  o.out = (dir / "realtime").string(), o.realtime = true;
  auto b = run_session(o, log, warn);
  ASSERT_TRUE(a && b);
  ASSERT_TRUE(a->report.completed && b->report.completed) << a->report.failure << b->report.failure;
  if (warn.str().find("rendering is off") != std::string::npos) GTEST_SKIP() << "no EGL here: " << warn.str();
  EXPECT_EQ(b->report.final_hash, a->report.final_hash);
  EXPECT_EQ(a->report.frames, 3);
  EXPECT_GE(b->report.frames, 1);
  EXPECT_EQ(b->report.frames + b->report.pacing.frames_dropped, 3);
  auto slurp = [](const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  const std::string first = slurp(dir / "inline" / "frame_000000.png");
  EXPECT_FALSE(first.empty());
  EXPECT_EQ(slurp(dir / "realtime" / "frame_000000.png"), first) << "tick 0 is drawn the same on either thread";
  std::ifstream in(dir / "realtime" / "summary.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["pacing"]["outputs_on_thread"], true);
  EXPECT_EQ(j["frames"], b->report.frames);
  fs::remove_all(dir);
}
