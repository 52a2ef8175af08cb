// The shipped training scenarios (assets/scenes/palpation.json, retraction.json,
// scope_navigation.json) replayed from
// their shipped recordings (assets/scenes/recordings/): each expert session passes and each
// novice's fails for its named reason. A recording ends where its live session's task was decided,
// so a replay that decides at the recording's last tick reproduced the session. Slow: each is
// seconds of the CT liver (3,639 particles).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "lapsph/app/haptics.h"
#include "lapsph/app/scene_json.h"
#include "lapsph/app/task.h"
#include "lapsph/build/build_model.h"

using namespace lapsph;

namespace {

TaskScore replay(const char* scene_name, const char* recording, std::int64_t* last_tick) {
  const std::string dir = LAPSPH_SOURCE_DIR "/assets/scenes/";
  auto scene = load_scene(dir + scene_name);
  EXPECT_TRUE(scene.ok()) << scene.error().what();
  auto built = build_scene(*scene);
  EXPECT_TRUE(built.ok()) << built.error().what();
  auto device = ReplayDevice::open(dir + "recordings/" + recording, built->model);
  EXPECT_TRUE(device.ok()) << device.error().what();
  EXPECT_FALSE(device->truncated());
  *last_tick = device->last_tick();
  State st = initial_state(built->model);
  Scratch w = make_scratch(built->model);
  ThreadPool pool(2);
  SteadyClock clock;
  TaskTracker tracker(*built);
  LoopOptions options{built->config.ticks_total, false, &*device};
  options.stop = tracker.decided_flag();
  const RunReport r = run_loop(*built, st, w, pool, options, clock, {&tracker});
  EXPECT_TRUE(r.completed) << r.failure;
  TaskScore score = tracker.finish(*built, st, r.failure);
  std::printf("%s with %s: %s (%s) at tick %lld: %s\n", scene_name, recording, score.passed ? "passed" : "failed", score.reason.c_str(),
              static_cast<long long>(score.decided_tick), score.message.c_str());
  return score;
}

TEST(Scenarios, PalpationExpertPasses) {
  std::int64_t last = 0;
  const TaskScore s = replay("palpation.json", "palpation_expert.csv.gz", &last);
  EXPECT_TRUE(s.passed) << s.message;
  EXPECT_EQ(s.decided_tick, last) << "the replay decides where the live session did";
  for (const GoalResult& g : s.goals) EXPECT_TRUE(g.met) << g.name;
  EXPECT_EQ(s.metrics.time_above_ceiling, 0.0);
  EXPECT_EQ(s.metrics.forbidden_contacts, 0);
}

TEST(Scenarios, PalpationNovicePressesTooHard) {
  std::int64_t last = 0;
  const TaskScore s = replay("palpation.json", "palpation_novice.csv.gz", &last);
  EXPECT_FALSE(s.passed);
  EXPECT_EQ(s.reason, "force") << s.message;
  EXPECT_EQ(s.decided_tick, last);
  EXPECT_GT(s.metrics.peak_force, 1.5);
  EXPECT_TRUE(s.goals[2].met) << "the first three targets were touched well";
  EXPECT_FALSE(s.goals[3].met) << "the fourth was pressed too hard";
}

TEST(Scenarios, RetractionExpertLiftsAndHolds) {
  std::int64_t last = 0;
  const TaskScore s = replay("retraction.json", "retraction_expert.csv.gz", &last);
  EXPECT_TRUE(s.passed) << s.message;
  EXPECT_EQ(s.decided_tick, last);
  EXPECT_EQ(s.metrics.grasp_losses, 0);
  EXPECT_GE(s.metrics.task_time, 3.0) << "the lift is held 3 s";
}

// The novice pitches the grasped edge up twice as far as the expert, five times as fast: the grasp
// holds (the jaws pull 3.4 N at most, the grasp holds 15), and the liver beside the jaws is
// strained past the damage limit.
TEST(Scenarios, RetractionNoviceYanksAndTearsTheTissue) {
  std::int64_t last = 0;
  const TaskScore s = replay("retraction.json", "retraction_novice.csv.gz", &last);
  EXPECT_FALSE(s.passed);
  EXPECT_EQ(s.reason, "damage") << s.message;
  EXPECT_EQ(s.decided_tick, last);
  EXPECT_EQ(s.metrics.grasp_losses, 0);
  EXPECT_GT(s.metrics.peak_damaged_volume, 2e-6) << "more than the 2 cm^3 the task allows";
}

// The scope is an instrument: the recording holds its controls, so the replay sees what it saw.
TEST(Scenarios, ScopeNavigationExpertCentresEachTargetWithTheHorizonLevel) {
  std::int64_t last = 0;
  const TaskScore s = replay("scope_navigation.json", "scope_navigation_expert.csv.gz", &last);
  EXPECT_TRUE(s.passed) << s.message;
  EXPECT_EQ(s.decided_tick, last);
  for (const GoalResult& g : s.goals) EXPECT_TRUE(g.met) << g.name;
  EXPECT_LT(s.metrics.max_horizon_tilt, 15.0 * M_PI / 180.0);
  EXPECT_GE(s.metrics.time_on_target, 4 * 0.5 - 1e-9) << "each target held 0.5 s (1e-9: 2000 ticks of 1 ms summed)";
}

TEST(Scenarios, ScopeNavigationNoviceRollsTheOpticTiltsTheHorizonAndRunsOutOfTime) {
  std::int64_t last = 0;
  const TaskScore s = replay("scope_navigation.json", "scope_navigation_novice.csv.gz", &last);
  EXPECT_FALSE(s.passed);
  EXPECT_EQ(s.reason, "time_limit") << s.message;
  EXPECT_EQ(s.decided_tick, last);
  EXPECT_TRUE(s.goals[0].met) << "the first target was centred well";
  EXPECT_FALSE(s.goals[1].met) << "the second was looked at by rolling the 30-degree optic";
  EXPECT_GT(s.metrics.max_horizon_tilt, 30.0 * M_PI / 180.0);
}

}  // namespace
