// Stage: haptics. The reaction force on each instrument at the end of a tick (paper Sec. 4: the
// force the pressure mask spreads is the haptic force). The safety filter between it and the device
// is the application's (src/app/haptics.cpp).
#include <vector>

#include "lapsph/engine/rigid.h"
#include "lapsph/engine/step.h"

namespace lapsph {

void update_tool_forces(const Model& m, RigidWorld* rigid_world, State& s, Scratch& w) {
  if (m.instruments.empty()) return;
  RigidContacts rigid;
  if (rigid_world) {
    std::vector<ToolPose> poses;
    for (std::size_t t = 0; t < m.instruments.size(); ++t)
      poses.push_back(tool_pose(m.instruments[t], s.tools[t].controls));
    rigid_world->collide(m, poses, rigid);
  }
  for (std::size_t t = 0; t < m.instruments.size(); ++t) {
    ToolState& tool = s.tools[t];
    Vec3 raw = -w.contact.tool_impulse[t] / m.tick_dt;
    tool.contacts = w.contact.tool_contacts[t];
    tool.rigid_contacts = rigid.points.empty() ? 0 : rigid.points[t];
    if (!rigid.force.empty()) raw += rigid.force[t];
    tool.contact_force = raw;
  }
}

}  // namespace lapsph
