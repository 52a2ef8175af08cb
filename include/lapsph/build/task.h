// A training task (a scene's "task" section): goals a trainee must reach, in order or in any order,
// and limits that fail the task, checked every tick by the task stage (include/lapsph/app/task.h).
// TaskDesc is what the scene says; TaskModel is it resolved against the built model (the particles
// of each target region, the bodies by index).
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "lapsph/engine/error.h"
#include "lapsph/engine/model.h"

namespace lapsph {

struct TaskGoalDesc {
  enum Kind { kTouch, kLift, kView } kind = kTouch;
  std::string name;
  std::string body;            // touch, lift: the organ
  Vec3 point = Vec3::Zero();   // touch, lift: the target's centre at rest; view: the point to centre, m
  double radius = 0.01;        // touch, lift: the target region, the body's particles this close to `point` at rest, m
  double force_min = 0.0;      // touch: N, the force on the body while the instrument touches the target ...
  double force_max = std::numeric_limits<double>::infinity();  // ... must lie in [force_min, force_max]
  double distance = 0.0;       // lift: m, how far the target region's centre must rise (against gravity; move, without
                               // gravity) from where it was when the jaws took it, while they hold it
  double hold = 0.0;           // s the condition must hold without a break (0: one tick)
  double angle = 10.0 * M_PI / 180.0;    // view: rad, the point within this angle of the view axis
  double horizon = 15.0 * M_PI / 180.0;  // view: rad, the horizon tilted no more than this
  std::string json_path;
};

// Tissue damage: the largest principal Green strain above `strain` over more than `volume` of
// tissue, for longer than `time`, fails the task.
struct DamageLimit {
  bool enabled = false;
  double strain = 0.3;
  double volume = 0.0;  // m^3
  double time = 0.0;    // s
};

struct TaskDesc {
  std::string name;
  std::string instrument;  // the instrument the motion metrics follow ("" = the first)
  bool in_order = true;    // goals one after the other ("order": "sequence"), else in any order ("any")
  std::vector<TaskGoalDesc> goals;
  double time_limit = std::numeric_limits<double>::infinity();   // s: every goal met by then
  double force_limit = std::numeric_limits<double>::infinity();  // N: the tissue force ceiling (any instrument's)
  double force_grace = 0.0;                  // s the force may stay above the ceiling before the task fails
  std::vector<std::string> forbidden;        // bodies no instrument may touch
  int grasp_losses = std::numeric_limits<int>::max();  // slipped grasps allowed
  DamageLimit damage;
  bool end_run = true;     // the run ends when the task is decided
  std::string json_path = "task";
};

struct TaskGoalModel {
  TaskGoalDesc desc;
  std::int32_t body = -1;               // touch, lift
  std::vector<std::int32_t> particles;  // touch, lift: the target region, increasing
};

struct TaskModel {
  TaskDesc desc;
  std::int32_t instrument = 0;
  std::vector<TaskGoalModel> goals;
  std::vector<std::uint8_t> forbidden_body;  // (bodies) 1 when no instrument may touch it
};

// Resolves a task against the model: the bodies and the instrument by name, each target region's
// particles. A name that is not there, a region with no particle, or a view goal without a
// laparoscope (`has_scope`) is refused, naming the field.
Expected<TaskModel> build_task(const TaskDesc& task, const Model& model, bool has_scope, const std::string& scene_file);

}  // namespace lapsph
