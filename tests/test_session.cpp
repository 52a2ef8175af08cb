// The Session (src/app/session.cpp) in-process: what `lapsph run` wires, without launching the
// executable. Scene file in; outputs, summary and report out.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "lapsph/app/session.h"
#include "test_scenes.h"

namespace fs = std::filesystem;
using namespace lapsph;

namespace {

fs::path scene_file(const std::string& name, const std::string& text) {
  const fs::path dir = fs::temp_directory_path() / ("lapsph-session-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream(dir / "scene.json") << text;
  return dir;
}

// A session of the scene in `dir` writing into dir/out.
SessionOptions options(const fs::path& dir, int threads = 1) {
  SessionOptions o;
  o.scene = (dir / "scene.json").string();
  o.out = (dir / "out").string();
  o.threads = threads;
  return o;
}

std::int64_t lines(const fs::path& p) {
  std::ifstream in(p);
  std::int64_t n = 0;
  for (std::string line; std::getline(in, line);) ++n;
  return n;
}

TEST(Session, RunsASceneInProcessAndWritesItsOutputs) {
  const fs::path dir = scene_file("beam", test::kBeamScene);
  const SessionOptions o = options(dir, 2);
  std::ostringstream log, warn;
  auto session = run_session(o, log, warn);
  ASSERT_TRUE(session) << session.error().what();
  const RunReport& r = session->report;
  EXPECT_TRUE(r.completed) << r.failure;
  EXPECT_EQ(r.ticks, 10) << "duration 0.01 s at 1 kHz";
  EXPECT_EQ(r.frames, 3) << "tick 0, 5 and 10 at 200 Hz";
  EXPECT_EQ(session->out, o.out);
  EXPECT_NE(log.str().find("running beam"), std::string::npos) << log.str();
  EXPECT_EQ(lines(dir / "out" / "probes.csv"), 1 + 11) << "a header and ticks 0..10";
  EXPECT_TRUE(fs::exists(dir / "out" / "particles.pvd"));
  std::ifstream in(dir / "out" / "summary.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  char hash[32];
  std::snprintf(hash, sizeof hash, "%016llx", static_cast<unsigned long long>(r.final_hash));
  EXPECT_EQ(j["final_state_hash"], hash);

  // the same scene wired by hand (build, state, loop) ends on the same bits
  auto scene = parse_scene(test::kBeamScene, o.scene);
  auto built = build_scene(*scene);
  ASSERT_TRUE(built);
  State s = initial_state(built->model);
  Scratch w = make_scratch(built->model);
  ThreadPool pool(2);
  SteadyClock clock;
  EXPECT_EQ(run_loop(*built, s, w, pool, {built->config.ticks_total, false}, clock, {}).final_hash, r.final_hash);
}

TEST(Session, OptionsOverrideTheScene) {
  const fs::path dir = scene_file("override", test::kBeamScene);
  SessionOptions o = options(dir);
  o.duration = 0.004;
  std::ostringstream log, warn;
  auto session = run_session(o, log, warn);
  ASSERT_TRUE(session) << session.error().what();
  EXPECT_EQ(session->report.ticks, 4);
}

TEST(Session, ABadSceneIsAnErrorNamingTheFieldAndWritesNothing) {
  const fs::path dir = scene_file("bad", test::edit(test::kBeamScene, "\"spacing\": 0.01", "\"spacing\": -0.01"));
  const SessionOptions o = options(dir);
  std::ostringstream log, warn;
  auto session = run_session(o, log, warn);
  ASSERT_FALSE(session);
  EXPECT_EQ(session.error().path, "bodies[0].spacing") << session.error().what();
  EXPECT_NE(session.error().what().find("scene.json"), std::string::npos);
  EXPECT_FALSE(fs::exists(dir / "out")) << "nothing is written for an invalid scene";
}

// A blow-up while settling stops `lapsph run` before tick 0 with the field named once, and as the
// run's own blow-ups are: lapsph's failure (exit 1), not the scene's.
TEST(Session, ASettlingBlowUpNamesTheFieldOnce) {
  std::string text = test::edit(test::kBeamScene, "\"gravity\": [0, 0, -9.81]", "\"gravity\": [0, 0, -20000], \"settle\": {\"duration\": 0.5}");
  text = test::edit(text, "\"materials\"", "\"elasticity\": {\"inversion_clamp\": 0}, \"materials\"");
  const fs::path dir = scene_file("settle_blowup", text);
  std::ostringstream log, warn;
  auto session = run_session(options(dir), log, warn);
  ASSERT_FALSE(session);
  EXPECT_EQ(session.error().path, "simulation.settle");
  EXPECT_EQ(session.error().message.rfind("at settling tick ", 0), 0u) << session.error().message;
  const std::string what = session.error().what();
  EXPECT_EQ(what.find("simulation.settle"), what.rfind("simulation.settle")) << what;
  EXPECT_EQ(session.error().kind, ErrorKind::kInternal) << "a blow-up, not a malformed scene";
}

// A replayed recording that starts somewhere else than the scene's keyframes (a live session, say)
// has the tissue settle under the recording's first pose, not the keyframes': here the recording
// holds the probe 4 mm deeper, pressing the pad from time 0, and tick 0 of the replay already shows
// the pad pressed as the recording's own tick 0 did (within 10 %: the replayed scene's instrument
// starts from its own keyframe and reaches the recording's pose in the first settling tick).
TEST(Session, SettlingHoldsTheInstrumentsWhereARecordingStarts) {
  std::string scene = test::edit(test::kPressScene, "\"gravity\": [0, 0, -9.81]}", "\"gravity\": [0, 0, -9.81], \"settle\": {\"duration\": 0.05}}");
  scene = test::edit(scene, "\"outputs\": {\"probes_csv\": false", "\"probes\": [{\"name\": \"top\", \"body\": \"pad\", \"point\": [0, 0, -0.0015]}], \"outputs\": {\"probes_csv\": true");
  scene = test::edit(scene, "\"duration\": 0.15", "\"duration\": 0.005");
  const std::string deeper = test::edit(scene, "{\"time\": 0, \"insertion\": 0.093}", "{\"time\": 0, \"insertion\": 0.097}");
  auto tick0_uz = [](const fs::path& csv) {
    std::ifstream in(csv);
    std::string header, row;
    std::getline(in, header), std::getline(in, row);
    return std::stod(row.substr(row.rfind(',') + 1));
  };
  const fs::path rec_dir = scene_file("settle_rec", deeper);
  std::ostringstream log, warn;
  auto recorded = run_session(options(rec_dir), log, warn);
  ASSERT_TRUE(recorded) << recorded.error().what();
  const double pressed = tick0_uz(rec_dir / "out" / "probes.csv");
  const fs::path dir = scene_file("settle_replay", scene);
  auto keyframes = run_session(options(dir), log, warn);
  ASSERT_TRUE(keyframes) << keyframes.error().what();
  const double free = tick0_uz(dir / "out" / "probes.csv");
  EXPECT_LT(pressed, free - 5e-4) << "the deeper pose presses the pad while it settles";
  SessionOptions o = options(dir);
  o.replay = (rec_dir / "out" / "instruments.csv").string();
  auto replayed = run_session(o, log, warn);
  ASSERT_TRUE(replayed) << replayed.error().what();
  EXPECT_NEAR(tick0_uz(dir / "out" / "probes.csv"), pressed, 0.1 * std::abs(pressed)) << "settled under the recording's first pose";
  // replayed on the scene that made it, the settling and the run repeat the recorded bits
  SessionOptions same = options(rec_dir);
  same.out = (rec_dir / "replay").string();
  same.replay = o.replay;
  auto again = run_session(same, log, warn);
  ASSERT_TRUE(again) << again.error().what();
  EXPECT_EQ(tick0_uz(rec_dir / "replay" / "probes.csv"), pressed);
  EXPECT_EQ(again->report.final_hash, recorded->report.final_hash);
}

}  // namespace

// The supports' reactions (reactions.csv, summary.json "reactions"): a 3 x 2 x 2 cm block (96
// particles, 12 g) clamped along its bottom layer, under gravity and a 0.05 N load along x spread over
// its top layer, damped to rest. Holding it still takes R = -(load + weight) = (-0.05, 0, m g) N,
// with the clamped layer's own weight in m g: the elastic forces between particles sum to zero, so
// the supports carry every external force. Measured within 1e-7 of it with either integrator (the
// split one adds its pressure force on the held particles); asserted within 1e-5 N.
TEST(Session, FixedRegionsReportTheForceThatHoldsTheBody) {
  for (const char* integrator : {"velocity_verlet", "split"}) {
    const fs::path dir = scene_file(std::string("reactions-") + integrator, std::string(R"({"format": "lapsph-scene", "version": 1,
      "simulation": {"duration": 1.0, "haptic_rate": 1000, "gravity": [0, 0, -9.81], "integrator": ")") + integrator + R"("},
      "elasticity": {"damping": 30, "correction": "linear"},
      "materials": {"m": {"youngs_modulus": 20000, "poisson_ratio": 0.45, "density": 1000}},
      "bodies": [{"name": "block", "material": "m", "spacing": 0.005, "shape": {"type": "box", "center": [0, 0, 0], "size": [0.03, 0.02, 0.02]}}],
      "fixed": [{"region": {"type": "box", "center": [0, 0, -0.0075], "size": [1, 1, 0.006]}}],
      "loads": [{"region": {"type": "box", "center": [0, 0, 0.0075], "size": [1, 1, 0.006]}, "force": [0.05, 0, 0], "ramp": 0.2}],
      "outputs": {"particles_vtk": false, "surfaces_vtk": false}})");
    std::ostringstream log, warn;
    auto session = run_session(options(dir), log, warn);
    ASSERT_TRUE(session) << session.error().what();
    ASSERT_TRUE(session->report.completed) << session->report.failure;
    EXPECT_EQ(lines(dir / "out" / "reactions.csv"), 1 + 1001) << "a header and ticks 0..1000";
    std::ifstream in(dir / "out" / "summary.json");
    const nlohmann::json j = nlohmann::json::parse(in);
    ASSERT_EQ(j["reactions"].size(), 1u);
    const nlohmann::json& r = j["reactions"][0];
    EXPECT_EQ(r["region"], "fixed[0]");
    EXPECT_EQ(r["particles"], 24) << "the bottom layer, 6 x 4";
    const double weight = 1000.0 * 0.03 * 0.02 * 0.02 * 9.81;  // the sampled volume is the box's: 96 x (5 mm)^3
    EXPECT_NEAR(r["final_n"][0].get<double>(), -0.05, 1e-5) << integrator;
    EXPECT_NEAR(r["final_n"][1].get<double>(), 0.0, 1e-5) << integrator;
    EXPECT_NEAR(r["final_n"][2].get<double>(), weight, 1e-5) << integrator;
    EXPECT_GT(r["peak_n"].get<double>(), std::hypot(0.05, weight)) << "it overshoots while the load ramps in";
    fs::remove_all(dir);
  }
}
