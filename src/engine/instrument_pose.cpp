// Instrument kinematics: the trocar's remote centre of motion, jaw rotations and keyframe scripts.
#include <algorithm>

#include "lapsph/engine/instrument.h"

namespace lapsph {

ToolPose port_pose(const Vec3& trocar, const Vec3& direction, const Vec3& up, const ToolControls& c) {
  // the port frame at zero pivot: shaft d0, up u0, right r0
  const Vec3 d0 = direction.normalized();
  const Vec3 u0 = (up - up.dot(d0) * d0).normalized();
  const Vec3 r0 = d0.cross(u0);
  const Mat3 pivot = (Eigen::AngleAxisd(c.yaw, u0) * Eigen::AngleAxisd(c.pitch, r0)).toRotationMatrix();
  const Vec3 d = pivot * d0;
  const Vec3 u = Eigen::AngleAxisd(c.roll, d).toRotationMatrix() * (pivot * u0);
  ToolPose p;
  p.rotation.col(0) = u.cross(d);
  p.rotation.col(1) = u;
  p.rotation.col(2) = d;
  p.origin = trocar + c.insertion * d;
  p.jaw = c.jaw;
  return p;
}

ToolPose tool_pose(const InstrumentModel& tool, const ToolControls& c) {
  return port_pose(tool.trocar, tool.direction, tool.up, c);
}

Mat3 part_rotation(const InstrumentModel& tool, int part, double jaw) {
  const JawSide side = tool.parts[static_cast<std::size_t>(part)].jaw;
  if (side == JawSide::kFixed) return Mat3::Identity();
  // +angle about x takes the tip (+z) towards -y: the left jaw opens to -y, the right one to +y
  const double a = side == JawSide::kLeft ? 0.5 * jaw : -0.5 * jaw;
  return Eigen::AngleAxisd(a, Vec3::UnitX()).toRotationMatrix();
}

ToolControls blend(const ToolControls& a, const ToolControls& b, double s) {
  return {a.insertion + s * (b.insertion - a.insertion), a.pitch + s * (b.pitch - a.pitch), a.yaw + s * (b.yaw - a.yaw),
          a.roll + s * (b.roll - a.roll), a.jaw + s * (b.jaw - a.jaw)};
}

ToolControls scripted_tool_controls(const InstrumentModel& tool, double t) {
  auto controls = [](const ToolKeyframe& k) { return ToolControls{k.insertion, k.pitch, k.yaw, k.roll, k.jaw}; };
  const std::vector<ToolKeyframe>& keys = tool.keyframes;
  if (t <= keys.front().time) return controls(keys.front());
  if (t >= keys.back().time) return controls(keys.back());
  const auto next = std::upper_bound(keys.begin(), keys.end(), t, [](double x, const ToolKeyframe& k) { return x < k.time; });
  const ToolKeyframe& a = *(next - 1);
  const ToolKeyframe& b = *next;
  return blend(controls(a), controls(b), (t - a.time) / (b.time - a.time));
}

}  // namespace lapsph
