// Cameras for the renderer: a laparoscope through its trocar (a remote centre of motion: the shaft
// always passes through the port), scripted by keyframes or carried by an instrument, and a free camera.
#include <Eigen/Geometry>
#include <cmath>

#include "lapsph/engine/instrument.h"
#include "lapsph/render/render.h"

namespace lapsph {

namespace {

// The scope tip's view, given the shaft's pose through its trocar (the same remote centre of motion
// as an instrument's): the eye at the tip, and an angled optic looking off the shaft by optic_deg,
// towards the image's down side.
CameraPose scope_pose(const CameraDesc& c, const ToolPose& port) {
  CameraPose pose;
  pose.fov_rad = c.fov_deg * M_PI / 180.0;
  pose.light_range = c.light_range;
  const Vec3 d = port.rotation.col(2), u = port.rotation.col(1);
  pose.shaft = d;
  pose.eye = port.origin;
  pose.light = pose.eye;
  const double tilt = c.optic_deg * M_PI / 180.0;
  pose.forward = (std::cos(tilt) * d - std::sin(tilt) * u).normalized();
  pose.up = (std::cos(tilt) * u + std::sin(tilt) * d).normalized();
  return pose;
}

}  // namespace

CameraPose camera_pose(const CameraDesc& c, double time) {
  CameraPose pose;
  pose.fov_rad = c.fov_deg * M_PI / 180.0;
  pose.light_range = c.light_range;
  if (c.kind == CameraDesc::kFree) {
    pose.eye = c.eye;
    pose.forward = (c.target - c.eye).normalized();
    pose.up = (c.up - c.up.dot(pose.forward) * pose.forward).normalized();
    pose.light = pose.eye;
    pose.shaft = pose.forward;
    return pose;
  }
  // the script at `time`: linear between keyframes, held outside them
  ScopeKeyframe k = c.keyframes.front();
  if (time >= c.keyframes.back().time) {
    k = c.keyframes.back();
  } else {
    for (std::size_t i = 0; i + 1 < c.keyframes.size(); ++i) {
      const ScopeKeyframe &a = c.keyframes[i], &b = c.keyframes[i + 1];
      if (time < a.time || time > b.time) continue;
      const double s = (time - a.time) / (b.time - a.time);
      k.insertion = a.insertion + s * (b.insertion - a.insertion);
      k.pitch = a.pitch + s * (b.pitch - a.pitch);
      k.yaw = a.yaw + s * (b.yaw - a.yaw);
      k.roll = a.roll + s * (b.roll - a.roll);
      break;
    }
  }
  return scope_pose(c, port_pose(c.trocar, c.direction, c.up, {k.insertion, k.pitch, k.yaw, k.roll, 0.0}));
}

std::int32_t scope_instrument(const CameraDesc& c, const Model& model) {
  if (c.kind != CameraDesc::kLaparoscope || c.instrument.empty()) return -1;
  for (std::size_t k = 0; k < model.instruments.size(); ++k)
    if (model.instruments[k].name == c.instrument) return static_cast<std::int32_t>(k);
  return -1;
}

CameraPose camera_pose(const CameraDesc& c, const Model& model, const State& state) {
  const std::int32_t tool = scope_instrument(c, model);
  if (tool < 0 || static_cast<std::size_t>(tool) >= state.tools.size()) return camera_pose(c, static_cast<double>(state.tick) * model.tick_dt);
  const auto k = static_cast<std::size_t>(tool);
  return scope_pose(c, tool_pose(model.instruments[k], state.tools[k].controls));
}

Mat4 view_matrix(const CameraPose& p) {
  const Vec3 f = p.forward.normalized(), s = f.cross(p.up).normalized(), u = s.cross(f);
  Mat4 v = Mat4::Identity();
  v.block<1, 3>(0, 0) = s.transpose();
  v.block<1, 3>(1, 0) = u.transpose();
  v.block<1, 3>(2, 0) = -f.transpose();
  v(0, 3) = -s.dot(p.eye), v(1, 3) = -u.dot(p.eye), v(2, 3) = f.dot(p.eye);
  return v;
}

Mat4 projection_matrix(double fov_rad, double aspect, double n, double f) {
  const double t = 1.0 / std::tan(0.5 * fov_rad);
  Mat4 m = Mat4::Zero();
  m(0, 0) = t / aspect, m(1, 1) = t;
  m(2, 2) = (f + n) / (n - f), m(2, 3) = 2 * f * n / (n - f);
  m(3, 2) = -1;
  return m;
}

}  // namespace lapsph
