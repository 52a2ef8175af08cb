// Stage: grasping (paper Sec. 4). Jaws that close past InstrumentModel::grasp_below hold the organ
// particles in the wedge between them and those touching them; held particles follow the
// instrument frame exactly, substep by substep, until the jaws open kReleaseHysteresis past the
// threshold, or until holding them takes more than InstrumentModel::holding_force: then the
// tissue slips out of the jaws (ToolState::grasp_losses counts it), and it takes opening and
// closing them again to take hold.
#include <algorithm>
#include <cmath>

#include "lapsph/engine/step.h"

namespace lapsph {
namespace {

constexpr double kReleaseHysteresis = 5.0 * M_PI / 180.0;  // jaws release this far above grasp_below

}  // namespace

// Grasped particles follow the instrument frame; the impulse that makes them do so is the tool's.
void follow_grasps(const Model& m, const Controls& c, State& s, double f0, double f1, double dt, ContactScratch& w) {
  for (const GraspedParticle& g : s.grasped) {
    const InstrumentModel& tool = m.instruments[g.tool];
    const ToolPose p0 = tool_pose(tool, blend(s.tools[g.tool].controls, c.tool_end[g.tool], f0));
    const ToolPose p1 = tool_pose(tool, blend(s.tools[g.tool].controls, c.tool_end[g.tool], f1));
    const Vec3 x1 = p1.origin + p1.rotation * g.local;
    const Vec3 v = (x1 - (p0.origin + p0.rotation * g.local)) / dt;
    const Vec3 impulse = m.mass[g.particle] * (v - s.velocity[g.particle]);
    w.tool_impulse[g.tool] += impulse;
    w.grasp_impulse[g.tool] += impulse;
    w.tool_body_impulse[static_cast<std::size_t>(g.tool) * m.bodies.size() + static_cast<std::size_t>(m.body_of[g.particle])] += impulse;
    s.position[g.particle] = x1;
    s.velocity[g.particle] = v;
    w.grasp_rotation[g.tool] = p1.rotation;
  }
}

void set_grasp_rotations(const Model& m, const State& s, ContactScratch& w) {
  w.grasp_rotation.resize(m.instruments.size());
  for (std::size_t t = 0; t < m.instruments.size(); ++t) w.grasp_rotation[t] = tool_pose(m.instruments[t], s.tools[t].controls).rotation;
}

void update_grasps(const Model& m, const Controls& c, State& s, Scratch& scratch) {
  ContactScratch& w = scratch.contact;
  for (std::size_t t = 0; t < m.instruments.size(); ++t) {
    const InstrumentModel& tool = m.instruments[t];
    if (!tool.can_grasp) continue;
    const auto tool_id = static_cast<std::int32_t>(t);
    const bool holding =
        std::any_of(s.grasped.begin(), s.grasped.end(), [&](const GraspedParticle& g) { return g.tool == tool_id; });
    const double jaw0 = s.tools[t].controls.jaw, jaw1 = c.tool_end[t].jaw;
    if (holding && jaw1 > tool.grasp_below + kReleaseHysteresis) {
      std::erase_if(s.grasped, [&](const GraspedParticle& g) { return g.tool == tool_id; });
      continue;
    }
    // slip: the force with which the jaws held the tissue over this tick (the grasped particles'
    // impulse over the tick, and the held tissue's pushes on the tissue beside it) exceeded what
    // the grasp can hold
    if (holding && w.grasp_impulse[t].norm() > tool.holding_force * m.tick_dt) {
      std::erase_if(s.grasped, [&](const GraspedParticle& g) { return g.tool == tool_id; });
      ++s.tools[t].grasp_losses;
      continue;
    }
    if (holding || !(jaw1 <= tool.grasp_below && jaw0 > tool.grasp_below)) continue;
    // the jaws just closed past grasp_below: hold what lies in the wedge between them, and what
    // touches them
    const ToolPose pose = tool_pose(tool, c.tool_end[t]);
    const double half_tan = std::tan(0.5 * tool.grasp_below);
    std::vector<std::int32_t> take;
    for (const auto& [ti, j] : w.jaw_contacts)
      if (ti == tool_id) take.push_back(j);
    for (std::int32_t j = 0; j < m.particle_count(); ++j) {
      const Vec3 q = pose.rotation.transpose() * (s.position[j] - pose.origin);
      const double r = m.contact.radius[static_cast<std::size_t>(m.body_of[j])];
      if (q.z() > 0.0 && q.z() <= tool.jaw_length && std::abs(q.x()) <= tool.jaw_half_width + r &&
          std::abs(q.y()) <= q.z() * half_tan + r)
        take.push_back(j);
    }
    std::sort(take.begin(), take.end());
    take.erase(std::unique(take.begin(), take.end()), take.end());
    for (std::int32_t j : take) {
      if (m.inverse_mass[j] == 0.0) continue;
      const Mat3 F = scratch.deformation.empty() ? Mat3::Identity() : scratch.deformation[static_cast<std::size_t>(j)];
      s.grasped.push_back({tool_id, j, pose.rotation.transpose() * (s.position[j] - pose.origin), pose.rotation.transpose() * F});
    }
  }
}

}  // namespace lapsph
