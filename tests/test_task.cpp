// The task stage (src/app/task.cpp): the metrics against hand-made trajectories with known answers;
// each goal kind met, and each limit failing the task for its own reason, on small scenes; and a
// session that writes score.json and scores the same bits when its recording is replayed.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "lapsph/app/session.h"
#include "lapsph/app/task.h"
#include "lapsph/render/render.h"
#include "test_scenes.h"

namespace fs = std::filesystem;
using namespace lapsph;

namespace {

constexpr double kDt = 1e-3;  // s, a 1 kHz tick

// ---- metrics on hand-made trajectories

// 10 cm along x at 5 cm/s (2 s), then still for 1 s: the path is the line, one movement, the pause
// idle, and the path is the shortest one to the goal at its end.
TEST(TaskMetrics, AStraightLineIsItsLengthOneMovementAndNoDetour) {
  MotionMetrics m(kDt, 1.0);
  const Vec3 start(0.01, 0.02, -0.03);
  for (int k = 0; k <= 3000; ++k) m.add_tick(start + Vec3(0.05 * std::min(k * kDt, 2.0), 0, 0), 0.0);
  m.waypoint(start + Vec3(0.1, 0, 0));
  const TaskMetrics r = m.result();
  EXPECT_NEAR(r.task_time, 3.0, 1e-12);
  EXPECT_NEAR(r.path_length, 0.1, 1e-12);
  EXPECT_NEAR(r.economy_of_motion, 1.0, 1e-12);
  EXPECT_EQ(r.movements, 1);
  EXPECT_NEAR(r.idle_time, 1.0, 1e-9);  // the hundred 10 ms samples of the pause
  EXPECT_EQ(r.peak_force, 0.0);
  EXPECT_EQ(r.contact_time, 0.0);
}

// A 5 cm square, a side a second, pausing 0.5 s at each corner; the goal is the far corner, then
// back to the start: four movements, 2 s idle, and a path of 4 sides against the two diagonals
// (economy sqrt 2).
TEST(TaskMetrics, ASquareWithPausesCountsFourMovementsAndItsDetour) {
  const double a = 0.05;
  const Vec3 corners[5] = {{0, 0, 0}, {a, 0, 0}, {a, a, 0}, {0, a, 0}, {0, 0, 0}};
  MotionMetrics m(kDt, 1.0);
  m.add_tick(corners[0], 0.0);
  for (int side = 0; side < 4; ++side) {
    for (int k = 1; k <= 1000; ++k) m.add_tick(corners[side] + (corners[side + 1] - corners[side]) * (k / 1000.0), 0.0);
    if (side == 1) m.waypoint(corners[2]);
    for (int k = 1; k <= 500; ++k) m.add_tick(corners[side + 1], 0.0);
  }
  m.waypoint(corners[4]);
  const TaskMetrics r = m.result();
  EXPECT_NEAR(r.path_length, 4 * a, 1e-12);
  EXPECT_EQ(r.movements, 4);
  EXPECT_NEAR(r.idle_time, 2.0, 1e-9);
  EXPECT_NEAR(r.economy_of_motion, 4 * a / (2 * a * std::sqrt(2.0)), 1e-12);
  EXPECT_NEAR(r.task_time, 6.0, 1e-12);
}

// Jerk: x = c t^3 has the constant jerk 6c (third differences of a cubic are exact); a line at
// constant velocity has none.
TEST(TaskMetrics, JerkIsSixCOnACubicAndZeroOnALine) {
  const double c = 0.02;
  MotionMetrics cubic(kDt, 1.0), line(kDt, 1.0);
  for (int k = 0; k <= 1000; ++k) {
    const double t = k * kDt;
    cubic.add_tick(Vec3(c * t * t * t, 0, 0), 0.0);
    line.add_tick(Vec3(0.01 + 0.03 * t, -0.02 * t, 0), 0.0);
  }
  EXPECT_NEAR(cubic.result().rms_jerk, 6 * c, 1e-6 * 6 * c);
  EXPECT_LT(line.result().rms_jerk, 1e-9);
}

// Forces: a constant 0.5 N for 1 s has that peak, mean and RMS; a ramp of 1 N/s for 2 s under a
// 1.5 N ceiling is above it for the last 0.5 s, and its mean and RMS are the ramp's discrete sums.
TEST(TaskMetrics, AConstantForceAndARampOverTheCeiling) {
  MotionMetrics constant(kDt, 1.0);
  constant.add_tick(Vec3::Zero(), 0.0);
  for (int k = 1; k <= 1000; ++k) constant.add_tick(Vec3::Zero(), 0.5);
  const TaskMetrics c = constant.result();
  EXPECT_EQ(c.peak_force, 0.5);
  EXPECT_NEAR(c.mean_force, 0.5, 1e-12);
  EXPECT_NEAR(c.rms_force, 0.5, 1e-12);
  EXPECT_NEAR(c.contact_time, 1.0, 1e-12);
  EXPECT_EQ(c.time_above_ceiling, 0.0);
  EXPECT_EQ(c.movements, 0);
  EXPECT_NEAR(c.idle_time, 1.0, 1e-12);

  const int n = 2000;
  MotionMetrics ramp(kDt, 1.5);
  ramp.add_tick(Vec3::Zero(), 0.0);
  for (int k = 1; k <= n; ++k) ramp.add_tick(Vec3::Zero(), k / 1000.0);
  const TaskMetrics r = ramp.result();
  EXPECT_NEAR(r.time_above_ceiling, 0.5, 1e-12);  // k = 1501 .. 2000
  EXPECT_EQ(r.peak_force, 2.0);
  EXPECT_NEAR(r.mean_force, (n + 1) / 2000.0, 1e-12);
  EXPECT_NEAR(r.rms_force, std::sqrt((n + 1.0) * (2.0 * n + 1.0) / 6.0) / 1000.0, 1e-12);
  EXPECT_NEAR(r.contact_time, 2.0, 1e-12);
}

// ---- tasks on small scenes

// A ball probe (R 5 mm) through a trocar above a clamped 3 x 2 x 1.2 cm pad of 50 kPa tissue, a
// forbidden "kidney" pad 1 cm beside it. The task: touch the pad's centre with 0.2-0.8 N for 0.1 s,
// never above 1 N, within 0.4 s. The keyframes are the trainee: `keys` replaces them.
const std::string kTouchGoals = R"([{"type": "touch", "name": "centre", "body": "pad", "point": [0, 0, 0], "radius": 0.005,
                                     "force": [0.2, 0.8], "hold": 0.1}])";
std::string touch_scene(const std::string& keys, double duration = 0.45, const std::string& goals = kTouchGoals) {
  std::ostringstream s;
  s << R"({"format": "lapsph-scene", "version": 1, "name": "touch",
    "simulation": {"duration": )" << duration << R"(, "gravity": [0, 0, 0]},
    "elasticity": {"damping": 10, "correction": "linear"},
    "materials": {"tissue": {"model": "hookean", "youngs_modulus": 50000, "poisson_ratio": 0.45, "density": 1000}},
    "bodies": [{"name": "pad", "material": "tissue", "spacing": 0.0025,
                "shape": {"type": "box", "center": [0, 0, -0.006], "size": [0.03, 0.02, 0.012]}},
               {"name": "kidney", "material": "tissue", "spacing": 0.0025,
                "shape": {"type": "box", "center": [0.04, 0, -0.006], "size": [0.02, 0.02, 0.012]}}],
    "fixed": [{"region": {"type": "box", "center": [0, 0, -0.011], "size": [1, 1, 0.0025]}}],
    "instruments": [{"name": "probe", "spacing": 0.001,
      "parts": [{"sphere": {"radius": 0.005, "center": [0, 0, 0.003]}}],
      "trocar": [0, 0, 0.1], "direction": [0, 0, -1], "up": [0, 1, 0],
      "keyframes": )" << keys << R"(}],
    "outputs": {"particles_vtk": false, "surfaces_vtk": false},
    "task": {"name": "touch the pad",
             "goals": )" << goals << R"(,
             "limits": {"force": 1.0, "forbidden": ["kidney"], "time": 0.4}}})";
  return s.str();
}
// the sphere's bottom reaches the pad's top at insertion 0.092
const std::string kExpertPress = R"([{"time": 0.0, "insertion": 0.088}, {"time": 0.2, "insertion": 0.0935}])";

struct Scored {
  TaskScore score;
  RunReport report;
};

Scored run_task(const std::string& text, int threads = 1) {
  auto scene = parse_scene(text, LAPSPH_SOURCE_DIR "/tests/task.json");
  EXPECT_TRUE(scene.ok()) << scene.error().what();
  auto built = build_scene(*scene);
  EXPECT_TRUE(built.ok()) << built.error().what();
  State st = initial_state(built->model);
  Scratch w = make_scratch(built->model);
  ThreadPool pool(threads);
  SteadyClock clock;
  TaskTracker tracker(*built);
  Scored r;
  LoopOptions options{built->config.ticks_total, false};
  options.stop = tracker.decided_flag();  // as a session ends it (task.end_run)
  r.report = run_loop(*built, st, w, pool, options, clock, {&tracker});
  EXPECT_TRUE(r.report.completed) << r.report.failure;
  r.score = tracker.finish(*built, st);
  return r;
}

TEST(Task, TouchingTheTargetInItsForceWindowPasses) {
  const Scored r = run_task(touch_scene(kExpertPress));
  const TaskScore& s = r.score;
  EXPECT_TRUE(s.passed) << s.reason << ": " << s.message;
  EXPECT_EQ(s.reason, "");
  ASSERT_EQ(s.goals.size(), 1u);
  EXPECT_TRUE(s.goals[0].met);
  EXPECT_EQ(s.goals[0].tick, s.decided_tick);
  const TaskMetrics& m = s.metrics;
  // the goal needs 0.1 s of contact in the window, so contact began at least 100 ticks before
  EXPECT_GE(m.contact_time, 0.1 - 1e-9);
  EXPECT_GE(m.peak_force, 0.2);
  EXPECT_LE(m.peak_force, 1.0);
  EXPECT_NEAR(m.task_time, static_cast<double>(s.decided_tick) * kDt, 1e-12);
  EXPECT_EQ(m.time_above_ceiling, 0.0);
  EXPECT_EQ(m.forbidden_contacts, 0);
  // the tip went straight down: its path is the insertion travelled, and there was no detour
  EXPECT_NEAR(m.economy_of_motion, 1.0, 1e-9);
  EXPECT_GT(m.path_length, 0.0025);
  EXPECT_LE(m.path_length, 0.0055 + 1e-12);
}

TEST(Task, PressingTooHardFailsForTheForce) {
  const Scored r = run_task(touch_scene(R"([{"time": 0.0, "insertion": 0.088}, {"time": 0.2, "insertion": 0.097}])"));
  EXPECT_FALSE(r.score.passed);
  EXPECT_EQ(r.score.reason, "force") << r.score.message;
  EXPECT_GT(r.score.metrics.peak_force, 1.0);
  EXPECT_GT(r.score.metrics.time_above_ceiling, 0.0);
}

TEST(Task, TouchingAForbiddenStructureFails) {
  // swung over the kidney beside the pad (yaw about the trocar), then lowered onto it 1 mm
  const Scored r = run_task(touch_scene(R"([{"time": 0.0, "insertion": 0.088}, {"time": 0.05, "insertion": 0.088, "yaw": -0.4},
                                           {"time": 0.15, "insertion": 0.1015, "yaw": -0.4}])"));
  EXPECT_FALSE(r.score.passed);
  EXPECT_EQ(r.score.reason, "forbidden_contact") << r.score.message;
  EXPECT_EQ(r.score.metrics.forbidden_contacts, 1);
  EXPECT_NE(r.score.message.find("kidney"), std::string::npos) << r.score.message;
}

TEST(Task, NeverReachingTheTargetFailsOnTheTimeLimitOrUnfinished) {
  const std::string hover = R"([{"time": 0.0, "insertion": 0.088}])";
  const Scored slow = run_task(touch_scene(hover));
  EXPECT_EQ(slow.score.reason, "time_limit") << slow.score.message;
  EXPECT_EQ(slow.score.decided_tick, 400);
  EXPECT_FALSE(slow.score.goals[0].met);
  const Scored cut = run_task(touch_scene(hover, 0.2));  // the run ends before the time limit
  EXPECT_EQ(cut.score.reason, "unfinished") << cut.score.message;
  EXPECT_EQ(cut.score.decided_tick, 200);
}

// The flap of tests/test_contact.cpp (a 6 mm, 12 x 1.5 cm liver-like strip, held at its far end)
// grasped at its free edge and lifted 2 cm by pitching about the trocar: a lift goal of 1.5 cm held
// for 30 ms passes; with a holding force of 0.02 N the grasp slips as the lift begins, which the
// task allows none of.
std::string lift_scene(double holding_force) {
  std::ostringstream s;
  s << R"({"format": "lapsph-scene", "version": 1,
    "simulation": {"duration": 0.30, "haptic_rate": 1000, "gravity": [0, 0, 0]},
    "elasticity": {"damping": 50, "hourglass": 0.05, "correction": "linear"},  // the training scenes' mode
    "materials": {"liver": {"model": "hookean", "youngs_modulus": 5000, "poisson_ratio": 0.45, "density": 1060}},
    "bodies": [{"name": "liver", "material": "liver", "spacing": 0.0025,
                "shape": {"type": "box", "center": [-0.03, 0, 0], "size": [0.12, 0.015, 0.006]}}],
    "fixed": [{"body": "liver", "region": {"type": "box", "center": [-0.088, 0, 0], "size": [0.006, 1, 1]}}],
    "instruments": [{"name": "grasper", "spacing": 0.0015, "holding_force": )" << holding_force << R"(,
      "parts": [{"mesh": "../assets/data/lapgym/instrument_shaft.stl"},
                {"mesh": "../assets/data/lapgym/forceps_jaw_left.stl", "jaw": "left"},
                {"mesh": "../assets/data/lapgym/forceps_jaw_right.stl", "jaw": "right"}],
      "trocar": [0.15, 0, 0], "direction": [-1, 0, 0], "up": [0, 0, 1], "grasp_below_deg": 45,
      "keyframes": [{"time": 0.0, "insertion": 0.08, "jaw_deg": 60},
                    {"time": 0.06, "insertion": 0.112, "jaw_deg": 60},
                    {"time": 0.12, "insertion": 0.112, "jaw_deg": 35},
                    {"time": 0.24, "insertion": 0.112, "jaw_deg": 35, "pitch": 0.165},
                    {"time": 0.30, "insertion": 0.112, "jaw_deg": 35, "pitch": 0.165}]}],
    "task": {"name": "lift the edge",
             "goals": [{"type": "lift", "name": "edge up", "body": "liver", "point": [0.027, 0, 0], "radius": 0.005,
                        "distance": 0.015, "hold": 0.03}],
             "limits": {"grasp_losses": 0}}})";
  return s.str();
}

TEST(Task, GraspingAndLiftingTheEdgePassesAndASlipFails) {
  const Scored held = run_task(lift_scene(5.0), 2);
  EXPECT_TRUE(held.score.passed) << held.score.reason << ": " << held.score.message;
  EXPECT_EQ(held.score.metrics.grasp_losses, 0);
  // the jaws lift it 2 cm by 0.24 s: 1.5 cm is reached before that, and then held 30 ms
  EXPECT_GT(held.score.goals[0].tick, 150);
  EXPECT_LT(held.score.goals[0].tick, 260);

  const Scored slipped = run_task(lift_scene(0.02), 2);
  EXPECT_FALSE(slipped.score.passed);
  EXPECT_EQ(slipped.score.reason, "grasp_lost") << slipped.score.message;
  EXPECT_EQ(slipped.score.metrics.grasp_losses, 1);
}

// A scope looking along -y at a pad, horizontal (world up +z), turned by yaw and pitch over 0.2 s.
// Its view goals are the points its axis passes at 0.1 s and 0.2 s, found from the camera itself
// (so the test does not hang on the pivot's sign conventions), 8 cm ahead. Level, a 30-degree scope
// meets them in order. Rolled 30 degrees about its shaft, a 0-degree scope (whose horizon tilt is
// then the roll exactly) still passes the points, but past the goals' 15-degree horizon they never
// count, and the task runs out of time.
std::string scope_scene(double roll, double optic, const std::string& goals) {
  std::ostringstream k;
  k.precision(17);
  k << R"([{"time": 0.0, "insertion": 0.05, "roll": )" << roll << R"(},
           {"time": 0.1, "insertion": 0.05, "yaw": 0.15, "roll": )" << roll << R"(},
           {"time": 0.2, "insertion": 0.05, "yaw": 0.15, "pitch": 0.1, "roll": )" << roll << R"(}])";
  return R"({"format": "lapsph-scene", "version": 1, "name": "scope",
    "simulation": {"duration": 0.3, "gravity": [0, 0, -9.81]},
    "materials": {"tissue": {"model": "hookean", "youngs_modulus": 5000, "poisson_ratio": 0.3, "density": 1000}},
    "bodies": [{"name": "pad", "material": "tissue", "spacing": 0.01,
                "shape": {"type": "box", "center": [0, -0.05, 0], "size": [0.04, 0.02, 0.04]}}],
    "fixed": [{"region": {"type": "box", "center": [0, -0.05, 0], "size": [1, 1, 1]}}],
    "instruments": [{"name": "probe", "parts": [{"sphere": {"radius": 0.003}}],
                     "trocar": [0.1, 0.1, 0.1], "direction": [0, -1, 0], "up": [0, 0, 1],
                     "keyframes": [{"time": 0.0, "insertion": 0.01}]}],
    "render": {"camera": {"type": "laparoscope", "trocar": [0, 0.1, 0], "direction": [0, -1, 0], "up": [0, 0, 1], "optic": )" +
         std::to_string(optic) + R"(, "keyframes": )" + k.str() + R"(}},
    "task": {"name": "navigate", "goals": )" + goals + R"(, "limits": {"time": 0.28}}})";
}

// The scene's goals: the points 8 cm along the view axis at 0.1 s and 0.2 s.
std::string points_on_the_axis(double roll, double optic) {
  auto probe = parse_scene(scope_scene(roll, optic, R"([{"type": "view", "point": [0, 0, 0]}])"), LAPSPH_SOURCE_DIR "/tests/task.json");
  EXPECT_TRUE(probe.ok()) << probe.error().what();
  std::ostringstream goals;
  goals.precision(17);
  goals << "[";
  for (double t : {0.1, 0.2}) {
    const CameraPose pose = camera_pose(probe->render.camera, t);
    const Vec3 p = pose.eye + 0.08 * pose.forward;
    goals << (t > 0.15 ? ", " : "") << R"({"type": "view", "name": "t)" << t << R"(", "point": [)" << p.x() << ", " << p.y() << ", "
          << p.z() << R"(], "angle_deg": 3, "hold": 0.01})";
  }
  return goals.str() + "]";
}

TEST(Task, ViewGoalsAreMetInOrderWithTheHorizonLevel) {
  const Scored level = run_task(scope_scene(0.0, 30, points_on_the_axis(0.0, 30)));
  EXPECT_TRUE(level.score.passed) << level.score.reason << ": " << level.score.message;
  ASSERT_EQ(level.score.goals.size(), 2u);
  EXPECT_LT(level.score.goals[0].tick, level.score.goals[1].tick);
  EXPECT_GT(level.score.goals[0].tick, 50);   // within 3 degrees of the first point from about 0.08 s
  EXPECT_GT(level.score.goals[1].tick, 150);  // ... and of the second from about 0.17 s
  EXPECT_LT(level.score.metrics.max_horizon_tilt, 1e-6);  // level to acos's rounding near 1
  EXPECT_GE(level.score.metrics.time_on_target, 0.02 - 1e-12);  // each goal held 10 ms at least

  const Scored rolled = run_task(scope_scene(M_PI / 6, 0, points_on_the_axis(M_PI / 6, 0)));
  EXPECT_EQ(rolled.score.reason, "time_limit") << rolled.score.message;
  EXPECT_NEAR(rolled.score.metrics.max_horizon_tilt, M_PI / 6, 1e-9);
  EXPECT_NEAR(rolled.score.metrics.mean_horizon_tilt, M_PI / 6, 1e-9);
  EXPECT_EQ(rolled.score.metrics.time_on_target, 0.0);
}

// ---- the scene format

// The same scope carried by an instrument: its keyframes are the instrument's, so its controls are
// in the State (and instruments.csv). The camera is where the controls put the tool, the view goals
// are met at the same ticks as the scene's own keyframed scope, and a run viewed through a free
// camera (`run --camera`) is still judged through the scope.
std::string carried_scope_scene(const std::string& goals) {
  std::string s = scope_scene(0.0, 30, goals);
  const std::size_t keys = s.find(R"("keyframes": [{"time": 0.0, "insertion": 0.05)");
  const std::size_t keys_end = s.find("}]", keys) + 2;
  const std::string script = s.substr(keys, keys_end - keys);
  s.erase(keys - 2, keys_end - keys + 2);  // with the ", " before it
  const std::string own = R"("trocar": [0, 0.1, 0], "direction": [0, -1, 0], "up": [0, 0, 1], )";
  s.replace(s.find(own), own.size(), R"("instrument": "scope", )");
  const std::string tools = R"("instruments": [)";
  s.insert(s.find(tools) + tools.size(), R"({"name": "scope", "parts": [{"sphere": {"radius": 0.002}}], "trocar": [0, 0.1, 0],
      "direction": [0, -1, 0], "up": [0, 0, 1], )" + script + "}, ");
  return s;
}

TEST(Task, AScopeCarriedByAnInstrumentSeesWhereItsControlsPointIt) {
  const std::string goals = points_on_the_axis(0.0, 30);
  const std::string text = carried_scope_scene(goals);
  auto scene = parse_scene(text, LAPSPH_SOURCE_DIR "/tests/task.json");
  ASSERT_TRUE(scene.ok()) << scene.error().what();
  EXPECT_EQ(scene->render.camera.instrument, "scope");
  auto built = build_scene(*scene);
  ASSERT_TRUE(built.ok()) << built.error().what();
  const Model& m = built->model;
  ASSERT_EQ(scope_instrument(scene->render.camera, m), 0);
  // the camera follows the State's controls, whatever they are
  State st = initial_state(m);
  st.tools[0].controls = {0.03, 0.2, -0.1, 0.4, 0.0};
  const CameraPose pose = camera_pose(scene->render.camera, m, st);
  const ToolPose tool = tool_pose(m.instruments[0], st.tools[0].controls);
  EXPECT_EQ(pose.eye, tool.origin);
  const Vec3 d = tool.rotation.col(2), u = tool.rotation.col(1);
  EXPECT_LT((pose.forward - (std::cos(M_PI / 6) * d - std::sin(M_PI / 6) * u)).norm(), 1e-15) << "30 degrees off the shaft, towards image-down";

  const Scored carried = run_task(text);
  const Scored own = run_task(scope_scene(0.0, 30, goals));
  ASSERT_TRUE(own.score.passed) << own.score.message;
  EXPECT_TRUE(carried.score.passed) << carried.score.message;
  for (std::size_t g = 0; g < 2; ++g)
    EXPECT_EQ(carried.score.goals[g].tick, own.score.goals[g].tick) << "the same script, the same ticks";
  EXPECT_EQ(carried.score.metrics.max_horizon_tilt, own.score.metrics.max_horizon_tilt);
}

TEST(Task, AScopeOnAnInstrumentIsRefusedByFieldWhenMisnamedOrGivenItsOwnTrocar) {
  const std::string good = carried_scope_scene(R"([{"type": "view", "point": [0, -0.05, 0]}])");
  auto refused = [&](const std::string& from, const std::string& to) {
    std::string text = good;
    const std::size_t at = text.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    text.replace(at, from.size(), to);
    auto scene = parse_scene(text, "task.json");
    if (!scene) return std::string(scene.error().what());
    auto built = build_scene(*scene);
    return built ? std::string("accepted") : std::string(built.error().what());
  };
  const std::string misnamed = refused(R"("instrument": "scope", )", R"("instrument": "scpoe", )");
  EXPECT_NE(misnamed.find("render.camera.instrument"), std::string::npos) << misnamed;
  EXPECT_NE(misnamed.find("scpoe"), std::string::npos) << misnamed;
  const std::string own_trocar = refused(R"("instrument": "scope", )", R"("instrument": "scope", "trocar": [0, 0, 0], )");
  EXPECT_NE(own_trocar.find("render.camera.trocar"), std::string::npos) << own_trocar;
  EXPECT_NE(own_trocar.find("from the instrument"), std::string::npos) << own_trocar;
}

TEST(Task, BadTaskSectionsAreRefusedByField) {
  struct Case {
    std::string from, to, field;
  };
  const std::string good = touch_scene(kExpertPress);
  const Case cases[] = {
      {R"("body": "pad", "point")", R"("body": "spleen", "point")", "task.goals[0].body"},
      {R"("forbidden": ["kidney"])", R"("forbidden": ["lung"])", "task.limits.forbidden[0]"},
      {R"("forbidden": ["kidney"])", R"("forbidden": ["pad"])", "task.goals[0].body"},
      {R"("force": [0.2, 0.8])", R"("force": [0.8, 0.2])", "task.goals[0].force"},
      {R"("point": [0, 0, 0], "radius")", R"("point": [0, 0, 0.02], "radius")", "task.goals[0].radius"},
      {R"("type": "touch")", R"("type": "poke")", "task.goals[0].type"},
      {R"("time": 0.4})", R"("time": 0.4, "speed": 1})", "task.limits.speed"},
      {R"("hold": 0.1)", R"("hold": -1)", "task.goals[0].hold"},
  };
  for (const Case& c : cases) {
    std::string text = good;
    const auto at = text.find(c.from);
    ASSERT_NE(at, std::string::npos) << c.from;
    text.replace(at, c.from.size(), c.to);
    auto scene = parse_scene(text, "task.json");
    std::string message;
    if (!scene) {
      message = scene.error().what();
    } else {
      auto built = build_scene(*scene);
      ASSERT_FALSE(built.ok()) << c.to << " was accepted";
      message = built.error().what();
    }
    EXPECT_NE(message.find("task.json: " + c.field + ":"), std::string::npos) << c.to << " -> " << message;
  }
  // a view goal in a scene with no laparoscope
  auto scene = parse_scene(touch_scene(kExpertPress, 0.45, R"([{"type": "view", "point": [0, 0, 0]}])"), "task.json");
  ASSERT_TRUE(scene.ok()) << scene.error().what();
  auto built = build_scene(*scene);
  ASSERT_FALSE(built.ok());
  EXPECT_NE(std::string(built.error().what()).find("task.json: task.goals[0]: a view goal needs the scene's laparoscope"), std::string::npos)
      << built.error().what();
}

// ---- the session: score.json, and a replay that scores the same bits

std::string read(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(Task, TheSessionWritesScoreJsonAndAReplayScoresTheSameBits) {
  const fs::path dir = fs::temp_directory_path() / ("lapsph-task-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream(dir / "scene.json") << touch_scene(kExpertPress);
  SessionOptions o;
  o.scene = (dir / "scene.json").string();
  o.out = (dir / "live").string();
  o.threads = 2;
  std::ostringstream log, warn;
  auto live = run_session(o, log, warn);
  ASSERT_TRUE(live) << live.error().what();
  ASSERT_TRUE(live->score);
  const std::string text = read(dir / "live" / "score.json");
  const auto j = nlohmann::json::parse(text);
  EXPECT_EQ(j["format"], "lapsph-score");
  EXPECT_EQ(j["result"], "passed");
  EXPECT_EQ(j["goals"][0]["tick"].get<std::int64_t>(), live->score->goals[0].tick);
  EXPECT_EQ(j["metrics"]["peak_force_n"].get<double>(), live->score->metrics.peak_force);  // the shortest text reads back exact
  EXPECT_EQ(j["metrics"]["path_length_m"].get<double>(), live->score->metrics.path_length);
  EXPECT_EQ(j["metrics"]["contact_time_s"].get<double>(), live->score->metrics.contact_time);
  const auto summary = nlohmann::json::parse(read(dir / "live" / "summary.json"));
  EXPECT_NE(summary["outputs"].dump().find("score.json"), std::string::npos);

  o.out = (dir / "replay").string();
  o.replay = (dir / "live" / "instruments.csv").string();
  o.threads = 1;
  auto replay = run_session(o, log, warn);
  ASSERT_TRUE(replay) << replay.error().what();
  EXPECT_EQ(read(dir / "replay" / "score.json"), text) << "a replay scores the same bits";
  fs::remove_all(dir);
}

TEST(Task, AFreeCameraReplayIsStillJudgedThroughTheScope) {
  const fs::path dir = fs::temp_directory_path() / ("lapsph-task-free-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream(dir / "scene.json") << carried_scope_scene(points_on_the_axis(0.0, 30));
  SessionOptions o;
  o.scene = (dir / "scene.json").string();
  o.out = (dir / "scope").string();
  o.threads = 1;
  std::ostringstream log, warn;
  auto live = run_session(o, log, warn);
  ASSERT_TRUE(live) << live.error().what();
  ASSERT_TRUE(live->score && live->score->passed) << (live->score ? live->score->message : "no score");
  o.out = (dir / "free").string();
  o.replay = (dir / "scope" / "instruments.csv").string();
  o.camera = std::array<double, 6>{0.2, 0.1, 0.2, 0, -0.05, 0};
  o.width = 64, o.height = 48;
  auto free = run_session(o, log, warn);
  ASSERT_TRUE(free) << free.error().what();
  EXPECT_EQ(read(dir / "free" / "score.json"), read(dir / "scope" / "score.json")) << "the view goals judge the scope, not the free camera";
  EXPECT_TRUE(fs::exists(dir / "free" / "frame_000000.png"));
  fs::remove_all(dir);
}

}  // namespace
