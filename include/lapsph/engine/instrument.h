// Instruments (paper Sec. 4): kinematic rigid tools through a trocar, represented for contact by
// particles on their surface. The instrument frame has its origin at the jaw pivot, +z towards the
// tip (along the shaft, into the body) and +y the instrument's up; jaws turn about its x axis.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

#include "lapsph/engine/mesh.h"
#include "lapsph/engine/types.h"

namespace lapsph {

// Which way a part turns with the jaw opening: not at all, or about the local x axis by +jaw/2
// (left) or -jaw/2 (right).
enum class JawSide { kFixed, kLeft, kRight };

// An instrument's controls at `time`: interpolated linearly between keyframes, held outside them.
struct ToolKeyframe {
  double time = 0.0;            // s
  double insertion = 0.1;       // m: from the trocar to the instrument's origin along the shaft
  double pitch = 0.0, yaw = 0.0;  // rad: pivots about the trocar (about its right and up axes)
  double roll = 0.0;            // rad: about the shaft
  double jaw = 0.0;             // rad: opening angle between the jaws
};

// What a haptic device or a script sets for one instrument at one instant.
struct ToolControls {
  double insertion = 0.0;         // m, trocar to the instrument's origin
  double pitch = 0.0, yaw = 0.0;  // rad, pivots about the trocar
  double roll = 0.0;              // rad, about the shaft
  double jaw = 0.0;               // rad, jaw opening
};

struct InstrumentPartModel {
  JawSide jaw = JawSide::kFixed;
  std::int32_t first = 0, count = 0;  // its surface particles in InstrumentModel::points, sorted by local z
  TriangleMesh mesh;                  // local frame, m: drawn, and its convex hull is the Bullet shape
  bool sphere = false;                // an exact sphere for Bullet (radius, center)
  double radius = 0.0;
  Vec3 center = Vec3::Zero();
};

struct InstrumentModel {
  std::string name;
  Vec3 trocar = Vec3::Zero(), direction = Vec3(0, 0, -1), up = Vec3(0, 1, 0);
  double spacing = 0.0, jaw_min = 0.0, jaw_max = 0.0, grasp_below = 0.0, friction = 0.0;
  double holding_force = 0.0;         // N: a grasp pulled harder than this slips (step.h, update_grasps)
  double held_tissue_clearance = 0.0; // lattice spacings a free particle keeps from a held one (0: off; contact.cpp)
  bool held_tissue_rigid = false;     // held tissue keeps its F at the grasp, turned with the jaws (elasticity.cpp)
  bool can_grasp = false;             // has jaw parts
  double jaw_length = 0.0;            // m, how far the jaws reach along +z (the grasp wedge)
  double jaw_half_width = 0.0;        // m, half their extent along x
  std::vector<InstrumentPartModel> parts;
  std::vector<Vec3> points, normals;  // surface particles and outward unit normals, local frame
  std::vector<std::int32_t> part_of;  // (points) owning part
  std::vector<ToolKeyframe> keyframes;
};

// The rigid transform of the instrument frame, x_world = rotation x_local + origin, and the jaw opening.
struct ToolPose {
  Mat3 rotation = Mat3::Identity();
  Vec3 origin = Vec3::Zero();
  double jaw = 0.0;
};

// The frame of a shaft through a port (a remote centre of motion): pivot about the trocar (yaw
// about `up`, then pitch about right), roll about the shaft, then `insertion` along it. Columns of
// the rotation: x = up x shaft, y = up (rolled), z = shaft. The shaft always passes the trocar.
ToolPose port_pose(const Vec3& trocar, const Vec3& direction, const Vec3& up, const ToolControls& c);

ToolPose tool_pose(const InstrumentModel& tool, const ToolControls& c);

// Rotation of part `part` in the instrument frame: a jaw turns about x by +jaw/2 (left) or -jaw/2 (right).
Mat3 part_rotation(const InstrumentModel& tool, int part, double jaw);

// World position of surface particle k at `pose`.
inline Vec3 tool_point(const InstrumentModel& tool, const ToolPose& pose, std::int32_t k, Vec3* normal = nullptr) {
  const Mat3 r = pose.rotation * part_rotation(tool, tool.part_of[k], pose.jaw);
  if (normal) *normal = r * tool.normals[k];
  return pose.origin + r * tool.points[k];
}

// Controls from the scene's keyframes at time t: linear between keyframes, held outside them.
ToolControls scripted_tool_controls(const InstrumentModel& tool, double t);

// Linear blend of two controls, a + s (b - a).
ToolControls blend(const ToolControls& a, const ToolControls& b, double s);

}  // namespace lapsph
