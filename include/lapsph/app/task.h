// The task stage: a scene's training task (include/lapsph/build/task.h) checked every tick, and the
// motion and force metrics of the laparoscopic-skills literature, written to score.json.
//
// It reads only what a replay reproduces (the State, and the tick's contacts in TickFindings), so
// a replayed session scores the same bits.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

#include "lapsph/app/loop.h"

namespace lapsph {

struct TaskMetrics {
  double task_time = 0.0;            // s, from the start to the tick the task was decided (or the run's end)
  double path_length = 0.0;          // m, the instrument tip's path (sampled at kMetricSampleRate)
  double economy_of_motion = 0.0;    // the path over the straight lines through the goals reached (1: no detour; 0: none reached)
  int movements = 0;                 // times the tip set off: its speed rose past kMovingSpeed after falling below kStillSpeed
  double rms_jerk = 0.0;             // m/s^3, root mean square of the tip's jerk (smoothness)
  double idle_time = 0.0;            // s with the tip slower than kStillSpeed
  double peak_force = 0.0;           // N, tissue force from the scored instrument, largest
  double mean_force = 0.0;           // N, mean over the ticks in contact
  double rms_force = 0.0;            // N, root mean square over the ticks in contact
  double contact_time = 0.0;         // s in contact with tissue
  double time_above_ceiling = 0.0;   // s with the scored instrument's tissue force above limits.force
  double damage = 0.0;               // m^3 s: tissue volume past the damage strain, integrated over time
  double peak_damaged_volume = 0.0;  // m^3
  int forbidden_contacts = 0;        // times an instrument came into contact with a forbidden body
  int grasp_losses = 0;              // grasps that slipped, over the task
  double time_on_target = 0.0;       // s with a view goal's point within its angle and the horizon level (view goals)
  double mean_horizon_tilt = 0.0;    // rad, the scope's horizon tilt, mean of its magnitude (view goals)
  double max_horizon_tilt = 0.0;     // rad
};

// Tip kinematics are sampled at 100 Hz: third differences of 1 kHz samples would amplify a
// device's noise a thousandfold into the jerk.
inline constexpr double kMetricSampleRate = 100.0;  // Hz
inline constexpr double kMovingSpeed = 0.010;       // m/s: a movement starts above this ...
inline constexpr double kStillSpeed = 0.005;        // ... and ends below this, which is also idle

// The motion and force metrics from one sample per tick of the tip position and the tissue force.
class MotionMetrics {
 public:
  MotionMetrics(double tick_dt, double force_ceiling);
  // The tip and the tissue force after each tick; the first call is the start (its force is not counted).
  void add_tick(const Vec3& tip, double force);
  void waypoint(const Vec3& tip);                // a goal was reached here (for the economy of motion)
  // The motion and force fields of TaskMetrics (the others are left at zero).
  TaskMetrics result() const;

 private:
  double tick_dt_, ceiling_;
  std::int64_t stride_ = 1, ticks_ = 0;
  std::vector<Vec3> samples_;          // the start, then every stride-th tick's tip
  std::vector<Vec3> waypoints_;        // the start, then each goal reached
  Vec3 last_ = Vec3::Zero();
  double force_peak_ = 0.0, force_sum_ = 0.0, force_sum2_ = 0.0;
  std::int64_t contact_ticks_ = 0, above_ticks_ = 0;
};

struct GoalResult {
  std::string name, type;
  bool met = false;
  std::int64_t tick = -1;  // the tick at which it was met
};

// The task over time, at kMetricSampleRate: what `lapsph report` plots (task.csv).
struct TaskSample {
  std::int64_t tick = 0;
  Vec3 tip = Vec3::Zero();       // m, the scored instrument's tip
  double force = 0.0;            // N, the largest tissue force in the ticks since the last sample
  double damaged_volume = 0.0;   // m^3 past the damage strain, the largest since the last sample (damage limits)
  double horizon_tilt = 0.0;     // rad, the scope's horizon (view goals)
};

struct TaskScore {
  std::string task;
  bool decided = false;
  bool passed = false;
  // "" when passed, else the first reason: "force", "forbidden_contact", "damage", "grasp_lost",
  // "time_limit", or "unfinished" (the run ended first)
  std::string reason;
  std::string message;           // the reason in words
  std::int64_t decided_tick = -1;
  std::vector<GoalResult> goals;
  TaskMetrics metrics;
  std::vector<TaskSample> series;  // from the start to the decided tick
};

class TaskTracker final : public RunObserver {
 public:
  explicit TaskTracker(const BuiltScene& scene);
  Status on_tick(const BuiltScene& scene, const State& state, const TickFindings& found) override;
  Status on_frame(const BuiltScene& scene, const State& state, const TickFindings& found) override;  // the start (tick 0)
  // The score; a task still open is `unfinished` at `state`'s tick (with `failure`, why the run
  // stopped early, in its message).
  TaskScore finish(const BuiltScene& scene, const State& state, const std::string& failure = "");
  // Set once the task is decided (LoopOptions::stop ends the run with it).
  const std::atomic<bool>* decided_flag() const { return &decided_flag_; }

 private:
  void start(const BuiltScene& scene, const State& state);
  bool has_view_goal() const;
  void decide(const BuiltScene& scene, const State& state, bool passed, std::string reason, std::string message);
  double damaged_volume(const BuiltScene& scene, const State& state, const TickFindings& found);
  bool goal_holds(const BuiltScene& scene, const State& state, const TickFindings& found, std::size_t g, bool* on_target);

  const TaskModel& task_;
  bool started_ = false;
  TaskScore score_;
  MotionMetrics motion_;
  double reach_ = 0.0;                  // instrument_reach of the scored instrument
  std::vector<std::int64_t> held_;      // (goals) ticks the goal's condition has held
  std::vector<std::uint8_t> lift_held_; // (goals) lift: the jaws hold some of the region
  std::vector<Vec3> lift_from_;         // (goals) lift: the region's centre when they took it
  std::vector<std::uint8_t> touching_forbidden_;  // (instruments) in contact with a forbidden body last tick
  std::int64_t above_for_ = 0, damaged_for_ = 0;  // ticks in a row above the force ceiling, past the damage volume
  std::int32_t losses_at_start_ = 0;
  double tilt_sum_ = 0.0;
  std::int64_t tilt_ticks_ = 0;
  std::int64_t sample_stride_ = 1;      // ticks between TaskSamples
  TaskSample window_;                   // the sample being gathered
  std::vector<Vec3> displacement_;      // (particles) scratch for the strain
  std::atomic<bool> decided_flag_{false};
};

// How far an instrument reaches past its origin along the shaft (+z): its farthest surface
// particle, m.
double instrument_reach(const InstrumentModel& tool);
// The tip of instrument `tool` at `controls`: `reach` along the shaft axis from its origin (the
// end of its jaws, or of a probe's ball), world frame.
Vec3 instrument_tip(const InstrumentModel& tool, const ToolControls& controls, double reach);

// score.json: the task, its limits, its result and reason, each goal's tick, and the metrics.
Status write_score(const std::string& path, const BuiltScene& scene, const TaskScore& score);
// task.csv: TaskScore::series, one row per sample (tick, time, tip, force, damaged volume, tilt).
Status write_task_series(const std::string& path, const BuiltScene& scene, const TaskScore& score);

}  // namespace lapsph
