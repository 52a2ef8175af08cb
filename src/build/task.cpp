// A scene's task resolved against the built model (see include/lapsph/build/task.h).
#include "lapsph/build/task.h"

#include <cmath>

namespace lapsph {
namespace {

std::int32_t find_body(const Model& m, const std::string& name) {
  for (std::size_t b = 0; b < m.bodies.size(); ++b)
    if (m.bodies[b].name == name) return static_cast<std::int32_t>(b);
  return -1;
}

}  // namespace

Expected<TaskModel> build_task(const TaskDesc& task, const Model& m, bool has_scope, const std::string& file) {
  TaskModel t;
  t.desc = task;
  t.forbidden_body.assign(m.bodies.size(), 0);
  if (task.instrument.empty()) {
    if (m.instruments.empty()) return bad_input(file, task.json_path, "a task needs an instrument to score, and the scene has none");
  } else {
    t.instrument = -1;
    for (std::size_t k = 0; k < m.instruments.size(); ++k)
      if (m.instruments[k].name == task.instrument) t.instrument = static_cast<std::int32_t>(k);
    if (t.instrument < 0)
      return bad_input(file, task.json_path + ".instrument", "expected the name of an instrument, found \"" + task.instrument + "\"");
  }
  for (std::size_t k = 0; k < task.forbidden.size(); ++k) {
    const std::int32_t b = find_body(m, task.forbidden[k]);
    if (b < 0)
      return bad_input(file, task.json_path + ".limits.forbidden[" + std::to_string(k) + "]",
                       "expected the name of a body, found \"" + task.forbidden[k] + "\"");
    t.forbidden_body[static_cast<std::size_t>(b)] = 1;
  }
  for (const TaskGoalDesc& g : task.goals) {
    TaskGoalModel goal;
    goal.desc = g;
    if (g.kind == TaskGoalDesc::kView) {
      if (!has_scope)
        return bad_input(file, g.json_path, "a view goal needs the scene's laparoscope (a \"render\" section with a laparoscope camera)");
      t.goals.push_back(std::move(goal));
      continue;
    }
    goal.body = find_body(m, g.body);
    if (goal.body < 0) return bad_input(file, g.json_path + ".body", "expected the name of a body, found \"" + g.body + "\"");
    if (t.forbidden_body[static_cast<std::size_t>(goal.body)])
      return bad_input(file, g.json_path + ".body", "the body \"" + g.body + "\" is also forbidden (limits.forbidden)");
    const BodyModel& body = m.bodies[static_cast<std::size_t>(goal.body)];
    for (std::int32_t i = body.first; i < body.first + body.count; ++i)
      if ((m.rest_position[i] - g.point).norm() <= g.radius) goal.particles.push_back(i);
    if (goal.particles.empty())
      return bad_input(file, g.json_path + ".radius",
                       "the target region selects no particle of \"" + g.body + "\": no particle lies within " + format_number(g.radius) +
                           " m of the point at rest (the body's spacing is " + format_number(body.spacing) + " m)");
    t.goals.push_back(std::move(goal));
  }
  return t;
}

}  // namespace lapsph
