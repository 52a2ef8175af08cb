// Initial state and the stable state hash.
#include <cstring>

#include "lapsph/engine/state.h"

#include "lapsph/engine/hash.h"

namespace lapsph {

State initial_state(const Model& model) {
  State s;
  s.position = model.rest_position;
  s.velocity.assign(model.rest_position.size(), Vec3::Zero());
  for (std::int32_t i = 0; i < model.particle_count(); ++i)
    if (!model.clamped[i]) s.velocity[i] = model.bodies[static_cast<std::size_t>(model.body_of[i])].initial_velocity;
  for (const InstrumentModel& tool : model.instruments) {
    ToolState t;
    t.controls = scripted_tool_controls(tool, 0.0);
    s.tools.push_back(t);
  }
  return s;
}

std::uint64_t state_hash(const State& state) {
  Fnv1a h;
  h.mix(&state.tick, sizeof state.tick);
  const std::uint64_t n = state.position.size();
  h.mix(&n, sizeof n);
  for (const Vec3& x : state.position) h.mix(x.data(), 3 * sizeof(double));
  for (const Vec3& v : state.velocity) h.mix(v.data(), 3 * sizeof(double));
  for (const ToolState& t : state.tools) {
    const double c[5] = {t.controls.insertion, t.controls.pitch, t.controls.yaw, t.controls.roll, t.controls.jaw};
    h.mix(c, sizeof c);
    h.mix(t.contact_force.data(), 3 * sizeof(double));
    h.mix(t.haptic_force.data(), 3 * sizeof(double));
    h.mix(&t.engaged, sizeof t.engaged);
    h.mix(&t.gain, sizeof t.gain);
    h.mix(&t.contacts, sizeof t.contacts);
    h.mix(&t.rigid_contacts, sizeof t.rigid_contacts);
    h.mix(&t.grasp_losses, sizeof t.grasp_losses);
  }
  for (const GraspedParticle& g : state.grasped) {
    h.mix(&g.tool, sizeof g.tool);
    h.mix(&g.particle, sizeof g.particle);
    h.mix(g.local.data(), 3 * sizeof(double));
    h.mix(g.deformation.data(), 9 * sizeof(double));
  }
  if (!state.tool_contact.empty()) {
    const std::uint64_t k = state.tool_contact.size();
    h.mix(&k, sizeof k);
    h.mix(state.tool_contact.data(), k * sizeof(std::int32_t));
    for (const Vec3& n : state.tool_contact_normal) h.mix(n.data(), 3 * sizeof(double));
  }
  if (!state.pressure_increment.empty()) h.mix(state.pressure_increment.data(), state.pressure_increment.size() * sizeof(double));
  return h.value;
}

}  // namespace lapsph
