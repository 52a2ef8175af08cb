// Stage: the training task, scored every tick (see include/lapsph/app/task.h).
#include "lapsph/app/task.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <limits>
#include <cmath>

#include "lapsph/engine/elastic.h"
#include "lapsph/render/render.h"
#include "output_files.h"

namespace lapsph {

double instrument_reach(const InstrumentModel& tool) {
  double reach = 0.0;
  for (const Vec3& p : tool.points) reach = std::max(reach, p.z());
  return reach;
}

Vec3 instrument_tip(const InstrumentModel& tool, const ToolControls& controls, double reach) {
  const ToolPose pose = tool_pose(tool, controls);
  return pose.origin + pose.rotation * Vec3(0.0, 0.0, reach);
}

// ---- motion and force metrics

MotionMetrics::MotionMetrics(double tick_dt, double force_ceiling)
    : tick_dt_(tick_dt), ceiling_(force_ceiling), stride_(std::max<std::int64_t>(1, std::llround(1.0 / (kMetricSampleRate * tick_dt)))) {}

void MotionMetrics::add_tick(const Vec3& tip, double force) {
  if (samples_.empty()) {  // the start
    samples_.push_back(tip), waypoints_.push_back(tip), last_ = tip;
    return;
  }
  ++ticks_;
  last_ = tip;
  if (ticks_ % stride_ == 0) samples_.push_back(tip);
  force_peak_ = std::max(force_peak_, force);
  if (force > 0.0) ++contact_ticks_, force_sum_ += force, force_sum2_ += force * force;
  if (force > ceiling_) ++above_ticks_;
}

void MotionMetrics::waypoint(const Vec3& tip) { waypoints_.push_back(tip); }

TaskMetrics MotionMetrics::result() const {
  TaskMetrics r;
  r.task_time = static_cast<double>(ticks_) * tick_dt_;
  if (samples_.empty()) return r;
  // the intervals between samples, and the part of one after the last sample
  const double h = static_cast<double>(stride_) * tick_dt_;
  std::vector<std::pair<double, double>> intervals;  // (distance, duration)
  for (std::size_t k = 1; k < samples_.size(); ++k) intervals.emplace_back((samples_[k] - samples_[k - 1]).norm(), h);
  if (const std::int64_t rest = ticks_ % stride_; rest > 0)
    intervals.emplace_back((last_ - samples_.back()).norm(), static_cast<double>(rest) * tick_dt_);
  bool moving = false;
  for (const auto& [distance, duration] : intervals) {
    r.path_length += distance;
    const double speed = distance / duration;
    if (speed < kStillSpeed) r.idle_time += duration;
    if (!moving && speed > kMovingSpeed) moving = true, ++r.movements;
    else if (moving && speed < kStillSpeed) moving = false;
  }
  // jerk: third differences of the evenly spaced samples
  double jerk2 = 0.0;
  std::size_t jerks = 0;
  for (std::size_t k = 3; k < samples_.size(); ++k, ++jerks)
    jerk2 += ((samples_[k] - 3.0 * samples_[k - 1] + 3.0 * samples_[k - 2] - samples_[k - 3]) / (h * h * h)).squaredNorm();
  r.rms_jerk = jerks ? std::sqrt(jerk2 / static_cast<double>(jerks)) : 0.0;
  double shortest = 0.0;
  for (std::size_t k = 1; k < waypoints_.size(); ++k) shortest += (waypoints_[k] - waypoints_[k - 1]).norm();
  r.economy_of_motion = shortest > 0.0 ? r.path_length / shortest : 0.0;
  r.peak_force = force_peak_;
  if (contact_ticks_ > 0) {
    r.mean_force = force_sum_ / static_cast<double>(contact_ticks_);
    r.rms_force = std::sqrt(force_sum2_ / static_cast<double>(contact_ticks_));
  }
  r.contact_time = static_cast<double>(contact_ticks_) * tick_dt_;
  r.time_above_ceiling = static_cast<double>(above_ticks_) * tick_dt_;
  return r;
}

// ---- the task

namespace {

const char* goal_type(TaskGoalDesc::Kind k) {
  return k == TaskGoalDesc::kTouch ? "touch" : k == TaskGoalDesc::kLift ? "lift" : "view";
}

std::int64_t ticks_for(double seconds, double tick_dt) {
  return std::max<std::int64_t>(1, static_cast<std::int64_t>(std::ceil(seconds / tick_dt - 1e-9)));
}

std::string seconds(double t) { return format_number(t, 4) + " s"; }

// Force on the tissue from instrument `tool`, N: on body `body`, or on all bodies when it is -1.
double tissue_force(const Model& m, const TickFindings& found, std::size_t tool, std::int32_t body = -1) {
  const std::size_t bodies = m.bodies.size();
  if (found.tool_body_impulse.size() != m.instruments.size() * bodies) return 0.0;
  Vec3 impulse = Vec3::Zero();
  for (std::size_t b = 0; b < bodies; ++b)
    if (body < 0 || static_cast<std::int32_t>(b) == body) impulse += found.tool_body_impulse[tool * bodies + b];
  return impulse.norm() / m.tick_dt;
}

bool in_region(const TaskGoalModel& g, std::int32_t particle) {
  return std::binary_search(g.particles.begin(), g.particles.end(), particle);
}

// The scope's horizon tilt: the angle between the image's up and the world's up (against gravity)
// seen in the image plane; 0 when the scope looks straight up or down.
double horizon_tilt(const CameraPose& pose, const Vec3& gravity) {
  const Vec3 up = gravity.norm() > 0.0 ? Vec3(-gravity.normalized()) : Vec3(Vec3::UnitZ());
  const Vec3 f = pose.forward.normalized();
  const Vec3 seen = up - up.dot(f) * f;
  if (seen.norm() < 1e-6) return 0.0;
  return std::acos(std::clamp(pose.up.normalized().dot(seen.normalized()), -1.0, 1.0));
}

}  // namespace

TaskTracker::TaskTracker(const BuiltScene& scene)
    : task_(*scene.config.task),
      motion_(scene.model.tick_dt, task_.desc.force_limit),
      reach_(instrument_reach(scene.model.instruments[static_cast<std::size_t>(task_.instrument)])) {
  score_.task = task_.desc.name;
  for (const TaskGoalModel& g : task_.goals) score_.goals.push_back({g.desc.name, goal_type(g.desc.kind)});
  held_.assign(task_.goals.size(), 0);
  lift_held_.assign(task_.goals.size(), 0);
  lift_from_.assign(task_.goals.size(), Vec3::Zero());
  touching_forbidden_.assign(scene.model.instruments.size(), 0);
}

void TaskTracker::start(const BuiltScene& scene, const State& state) {
  started_ = true;
  for (const ToolState& t : state.tools) losses_at_start_ += t.grasp_losses;
  const Vec3 tip = instrument_tip(scene.model.instruments[static_cast<std::size_t>(task_.instrument)],
                                  state.tools[static_cast<std::size_t>(task_.instrument)].controls, reach_);
  motion_.add_tick(tip, 0.0);
  sample_stride_ = std::max<std::int64_t>(1, std::llround(1.0 / (kMetricSampleRate * scene.model.tick_dt)));
  window_ = TaskSample{state.tick, tip};
  if (has_view_goal()) window_.horizon_tilt = horizon_tilt(camera_pose(scene.config.render.camera, scene.model, state), scene.model.gravity);
  score_.series.push_back(window_);
  window_ = TaskSample{};
}

bool TaskTracker::has_view_goal() const {
  return std::any_of(task_.goals.begin(), task_.goals.end(), [](const TaskGoalModel& g) { return g.desc.kind == TaskGoalDesc::kView; });
}

Status TaskTracker::on_frame(const BuiltScene& scene, const State& state, const TickFindings&) {
  if (!started_) start(scene, state);
  return Ok{};
}

// Tissue past the damage strain, m^3: the particles whose largest principal Green strain exceeds
// it, from the tick's deformation gradients (recomputed from the positions when the tick did not
// pass them on). |E|_F bounds the largest eigenvalue, so most particles need no eigensolve.
double TaskTracker::damaged_volume(const BuiltScene& scene, const State& s, const TickFindings& found) {
  const Model& m = scene.model;
  if (!m.elastic.enabled) return 0.0;
  const bool given = found.deformation.size() == s.position.size();
  if (!given) {
    displacement_.resize(s.position.size());
    for (std::size_t i = 0; i < s.position.size(); ++i) displacement_[i] = s.position[i] - m.rest_position[i];
  }
  const double limit = task_.desc.damage.strain;
  double volume = 0.0;
  for (std::int32_t i = 0; i < m.particle_count(); ++i) {
    const Mat3 F = given ? found.deformation[static_cast<std::size_t>(i)] : deformation_gradient(m.elastic, displacement_, i);
    const Mat3 green = 0.5 * (F.transpose() * F - Mat3::Identity());
    if (green.norm() <= limit) continue;
    Eigen::SelfAdjointEigenSolver<Mat3> eig;
    eig.computeDirect(green, Eigen::EigenvaluesOnly);
    if (eig.eigenvalues()(2) > limit) volume += m.elastic.volume[static_cast<std::size_t>(i)];
  }
  return volume;
}

bool TaskTracker::goal_holds(const BuiltScene& scene, const State& s, const TickFindings& found, std::size_t k, bool* on_target) {
  const Model& m = scene.model;
  const TaskGoalModel& g = task_.goals[k];
  const auto tool = static_cast<std::size_t>(task_.instrument);
  switch (g.desc.kind) {
    case TaskGoalDesc::kTouch: {
      const bool touching = std::any_of(found.tool_touches.begin(), found.tool_touches.end(), [&](const auto& c) {
        return c.first == task_.instrument && in_region(g, c.second);
      });
      if (!touching) return false;
      const double f = tissue_force(m, found, tool, g.body);
      return f >= g.desc.force_min && f <= g.desc.force_max;
    }
    case TaskGoalDesc::kLift: {
      // lifted: the region's centre raised (against gravity; moved, without gravity) from where it
      // was when the jaws took it, while they still hold some of it
      const bool held = std::any_of(s.grasped.begin(), s.grasped.end(),
                                    [&](const GraspedParticle& p) { return p.tool == task_.instrument && in_region(g, p.particle); });
      Vec3 centre = Vec3::Zero();
      for (std::int32_t i : g.particles) centre += s.position[i];
      centre /= static_cast<double>(g.particles.size());
      if (!held) return lift_held_[k] = 0, false;
      if (!lift_held_[k]) lift_held_[k] = 1, lift_from_[k] = centre;
      const Vec3 moved = centre - lift_from_[k];
      const double lift = m.gravity.norm() > 0.0 ? moved.dot(-m.gravity.normalized()) : moved.norm();
      return lift >= g.desc.distance;
    }
    case TaskGoalDesc::kView: {
      const CameraPose pose = camera_pose(scene.config.render.camera, m, s);
      const Vec3 to = g.desc.point - pose.eye;
      const double angle = std::acos(std::clamp(pose.forward.normalized().dot(to.normalized()), -1.0, 1.0));
      const bool holds = to.norm() > 0.0 && angle <= g.desc.angle && horizon_tilt(pose, m.gravity) <= g.desc.horizon;
      *on_target |= holds;
      return holds;
    }
  }
  return false;
}

void TaskTracker::decide(const BuiltScene& scene, const State& s, bool passed, std::string reason, std::string message) {
  TaskMetrics r = motion_.result();
  const TaskMetrics& own = score_.metrics;  // what the tracker itself counts
  r.damage = own.damage, r.peak_damaged_volume = own.peak_damaged_volume;
  r.forbidden_contacts = own.forbidden_contacts, r.grasp_losses = own.grasp_losses;
  r.time_on_target = own.time_on_target, r.max_horizon_tilt = own.max_horizon_tilt;
  r.mean_horizon_tilt = tilt_ticks_ ? tilt_sum_ / static_cast<double>(tilt_ticks_) : 0.0;
  score_.metrics = r;
  score_.decided = true;
  score_.passed = passed;
  score_.reason = std::move(reason);
  score_.message = std::move(message);
  score_.decided_tick = s.tick;
  if (!score_.series.empty() && score_.series.back().tick < s.tick && window_.tick == s.tick) score_.series.push_back(window_);
  decided_flag_.store(true, std::memory_order_release);
  (void)scene;
}

Status TaskTracker::on_tick(const BuiltScene& scene, const State& s, const TickFindings& found) {
  if (!started_) start(scene, s);
  if (score_.decided) return Ok{};
  const Model& m = scene.model;
  const TaskDesc& d = task_.desc;
  const double dt = m.tick_dt, t = state_time(m, s);
  const auto tool = static_cast<std::size_t>(task_.instrument);
  TaskMetrics& own = score_.metrics;

  // limits first: a tick that breaks one fails the task even if it also reaches the last goal
  std::string forbidden_hit;
  for (std::size_t k = 0; k < m.instruments.size(); ++k) {
    bool touching = false;
    for (const auto& [ti, j] : found.tool_touches)
      if (ti == static_cast<std::int32_t>(k) && task_.forbidden_body[static_cast<std::size_t>(m.body_of[j])])
        touching = true, forbidden_hit = m.bodies[static_cast<std::size_t>(m.body_of[j])].name;
    for (const GraspedParticle& g : s.grasped)
      if (g.tool == static_cast<std::int32_t>(k) && task_.forbidden_body[static_cast<std::size_t>(m.body_of[g.particle])])
        touching = true, forbidden_hit = m.bodies[static_cast<std::size_t>(m.body_of[g.particle])].name;
    if (touching && !touching_forbidden_[k]) ++own.forbidden_contacts;
    touching_forbidden_[k] = touching;
  }
  double force_max = 0.0;
  for (std::size_t k = 0; k < m.instruments.size(); ++k) force_max = std::max(force_max, tissue_force(m, found, k));
  above_for_ = force_max > d.force_limit ? above_for_ + 1 : 0;
  double damaged_now = 0.0;
  if (d.damage.enabled) {
    const double v = damaged_now = damaged_volume(scene, s, found);
    own.damage += v * dt;
    own.peak_damaged_volume = std::max(own.peak_damaged_volume, v);
    damaged_for_ = v > d.damage.volume ? damaged_for_ + 1 : 0;
  }
  std::int32_t losses = -losses_at_start_;
  for (const ToolState& ts : s.tools) losses += ts.grasp_losses;
  own.grasp_losses = losses;

  const Vec3 tip = instrument_tip(m.instruments[tool], s.tools[tool].controls, reach_);
  const double force = tissue_force(m, found, tool);
  motion_.add_tick(tip, force);

  // the scope's horizon, over the whole task when it has view goals
  double tilt = 0.0;
  if (has_view_goal()) {
    tilt = horizon_tilt(camera_pose(scene.config.render.camera, m, s), m.gravity);
    tilt_sum_ += tilt, ++tilt_ticks_;
    own.max_horizon_tilt = std::max(own.max_horizon_tilt, tilt);
  }
  window_.tick = s.tick, window_.tip = tip, window_.horizon_tilt = tilt;
  window_.force = std::max(window_.force, force);
  window_.damaged_volume = std::max(window_.damaged_volume, damaged_now);
  if ((s.tick - score_.series.front().tick) % sample_stride_ == 0) score_.series.push_back(window_), window_ = TaskSample{};

  if (!forbidden_hit.empty())
    return decide(scene, s, false, "forbidden_contact", "touched " + forbidden_hit + ", a forbidden structure, at " + seconds(t)), Ok{};
  if (above_for_ > 0 && static_cast<double>(above_for_) * dt > d.force_grace + 1e-12)
    return decide(scene, s, false, "force",
                  "the tissue force reached " + format_number(force_max, 3) + " N, above the " + format_number(d.force_limit, 3) +
                      " N ceiling" + (d.force_grace > 0.0 ? " for more than " + seconds(d.force_grace) : "") + ", at " + seconds(t)),
           Ok{};
  if (d.damage.enabled && damaged_for_ > 0 && static_cast<double>(damaged_for_) * dt > d.damage.time + 1e-12)
    return decide(scene, s, false, "damage",
                  "tissue damage: " + format_number(own.peak_damaged_volume * 1e6, 3) + " cm^3 strained past a Green strain of " +
                      format_number(d.damage.strain, 3) + " (the limit is " + format_number(d.damage.volume * 1e6, 3) + " cm^3" +
                      (d.damage.time > 0.0 ? " for " + seconds(d.damage.time) : "") + "), at " + seconds(t)),
           Ok{};
  if (losses > d.grasp_losses)
    return decide(scene, s, false, "grasp_lost",
                  "the grasp slipped at " + seconds(t) + " (" + std::to_string(losses) + " slip(s), " + std::to_string(d.grasp_losses) +
                      " allowed): the jaws pulled harder than the tissue can be held"),
           Ok{};

  // goals: the first one not met (in order), or every one not met (any order)
  bool on_target = false;
  for (std::size_t k = 0; k < task_.goals.size(); ++k) {
    if (score_.goals[k].met) continue;
    if (goal_holds(scene, s, found, k, &on_target)) {
      if (++held_[k] >= ticks_for(task_.goals[k].desc.hold, dt)) {
        score_.goals[k].met = true, score_.goals[k].tick = s.tick;
        motion_.waypoint(tip);
      }
    } else {
      held_[k] = 0;
    }
    if (d.in_order) break;
  }
  if (on_target) own.time_on_target += dt;
  const auto open = std::find_if(score_.goals.begin(), score_.goals.end(), [](const GoalResult& g) { return !g.met; });
  if (open == score_.goals.end()) return decide(scene, s, true, "", "every goal met at " + seconds(t)), Ok{};
  if (t >= d.time_limit - 1e-9)
    return decide(scene, s, false, "time_limit",
                  "too slow: goal \"" + open->name + "\" was not met within the " + seconds(d.time_limit) + " time limit"),
           Ok{};
  return Ok{};
}

TaskScore TaskTracker::finish(const BuiltScene& scene, const State& state, const std::string& failure) {
  if (!started_) start(scene, state);
  if (!score_.decided) {
    const auto open = std::find_if(score_.goals.begin(), score_.goals.end(), [](const GoalResult& g) { return !g.met; });
    decide(scene, state, false, "unfinished",
           (failure.empty() ? "the run ended" : "the simulation stopped") + std::string(" at ") + seconds(state_time(scene.model, state)) +
               " before goal \"" + open->name + "\" was met" + (failure.empty() ? "" : ": " + failure));
  }
  return score_;
}

Status write_score(const std::string& path, const BuiltScene& scene, const TaskScore& score) {
  const double dt = scene.model.tick_dt;
  const TaskMetrics& r = score.metrics;
  std::string s = "{\n";
  s += "  \"format\": \"lapsph-score\",\n  \"version\": 1,\n";
  s += "  \"scene\": " + json_string(scene.config.scene_name) + ",\n";
  s += "  \"task\": " + json_string(score.task) + ",\n";
  if (scene.config.task) {
    const Model& m = scene.model;
    const std::int32_t scope = scope_instrument(scene.config.render.camera, m);
    s += "  \"instrument\": " + json_string(m.instruments[static_cast<std::size_t>(scene.config.task->instrument)].name) + ",\n";
    s += "  \"scope_instrument\": " + (scope >= 0 ? json_string(m.instruments[static_cast<std::size_t>(scope)].name) : std::string("null")) + ",\n";
  }
  s += "  \"result\": " + json_string(score.passed ? "passed" : "failed") + ",\n";
  s += "  \"reason\": " + json_string(score.reason) + ",\n";
  s += "  \"message\": " + json_string(score.message) + ",\n";
  s += "  \"decided_tick\": " + std::to_string(score.decided_tick) + ",\n";
  if (scene.config.task) {
    const TaskDesc& d = scene.config.task->desc;
    s += "  \"limits\": {\"time_s\": " + json_number(d.time_limit) + ", \"force_n\": " + json_number(d.force_limit) +
         ", \"force_grace_s\": " + json_number(d.force_grace) + ", \"grasp_losses\": " +
         (d.grasp_losses == std::numeric_limits<int>::max() ? std::string("null") : std::to_string(d.grasp_losses)) +
         ", \"damage_strain\": " + json_number(d.damage.enabled ? d.damage.strain : NAN) +
         ", \"damage_volume_m3\": " + json_number(d.damage.enabled ? d.damage.volume : NAN) + "},\n";
  }
  s += "  \"goals\": [";
  for (std::size_t k = 0; k < score.goals.size(); ++k) {
    const GoalResult& g = score.goals[k];
    s += std::string(k ? "," : "") + "\n    {\"name\": " + json_string(g.name) + ", \"type\": " + json_string(g.type) +
         ", \"met\": " + (g.met ? "true" : "false") + ", \"tick\": " + (g.met ? std::to_string(g.tick) : "null") +
         ", \"time\": " + (g.met ? json_number(static_cast<double>(g.tick) * dt) : "null");
    if (scene.config.task && k < scene.config.task->goals.size()) {
      const TaskGoalDesc& d = scene.config.task->goals[k].desc;
      s += ", \"point\": [" + json_number(d.point.x()) + ", " + json_number(d.point.y()) + ", " + json_number(d.point.z()) + "]";
      if (d.kind == TaskGoalDesc::kView)
        s += ", \"angle_deg\": " + json_number(d.angle * 180.0 / M_PI) + ", \"horizon_deg\": " + json_number(d.horizon * 180.0 / M_PI);
    }
    s += "}";
  }
  s += "\n  ],\n  \"metrics\": {\n";
  // null where the task does not measure it: damage without a damage limit, the scope's metrics
  // without a view goal
  const bool damage = scene.config.task && scene.config.task->desc.damage.enabled;
  const bool view = scene.config.task && std::any_of(scene.config.task->goals.begin(), scene.config.task->goals.end(),
                                                     [](const TaskGoalModel& g) { return g.desc.kind == TaskGoalDesc::kView; });
  const std::pair<const char*, double> fields[] = {
      {"task_time_s", r.task_time},
      {"path_length_m", r.path_length},
      {"economy_of_motion", r.economy_of_motion > 0.0 ? r.economy_of_motion : NAN},
      {"movements", r.movements},
      {"rms_jerk_m_per_s3", r.rms_jerk},
      {"idle_time_s", r.idle_time},
      {"peak_force_n", r.peak_force},
      {"mean_force_n", r.mean_force},
      {"rms_force_n", r.rms_force},
      {"contact_time_s", r.contact_time},
      {"time_above_ceiling_s", r.time_above_ceiling},
      {"damage_m3_s", damage ? r.damage : NAN},
      {"peak_damaged_volume_m3", damage ? r.peak_damaged_volume : NAN},
      {"forbidden_contacts", r.forbidden_contacts},
      {"grasp_losses", r.grasp_losses},
      {"time_on_target_s", view ? r.time_on_target : NAN},
      {"mean_horizon_tilt_deg", view ? r.mean_horizon_tilt * 180.0 / M_PI : NAN},
      {"max_horizon_tilt_deg", view ? r.max_horizon_tilt * 180.0 / M_PI : NAN},
  };
  for (std::size_t k = 0; k < std::size(fields); ++k)
    s += std::string("    ") + json_string(fields[k].first) + ": " + json_number(fields[k].second) + (k + 1 < std::size(fields) ? ",\n" : "\n");
  s += "  }\n}\n";
  return write_file_atomically(path, s);
}

Status write_task_series(const std::string& path, const BuiltScene& scene, const TaskScore& score) {
  std::string s = "tick,time,tip_x,tip_y,tip_z,force,damaged_volume,horizon_tilt_deg\n";
  for (const TaskSample& x : score.series)
    s += std::to_string(x.tick) + "," + json_number(static_cast<double>(x.tick) * scene.model.tick_dt) + "," + json_number(x.tip.x()) + "," +
         json_number(x.tip.y()) + "," + json_number(x.tip.z()) + "," + json_number(x.force) + "," + json_number(x.damaged_volume) + "," +
         json_number(x.horizon_tilt * 180.0 / M_PI) + "\n";
  return write_file_atomically(path, s);
}

}  // namespace lapsph
