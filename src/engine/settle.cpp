// Stage: settling before tick 0 (simulation.settle).
//
// An organ is built in its CT shape, which is its shape in the scanner, not at rest under the
// scene's gravity and supports: released at tick 0 it would drop and ring for a second or more,
// and a trainee's first touch would meet a vibrating liver. Settling steps the model for
// Model::settle_ticks ticks first, with
//   - whole gravity (no ramp: the scene refuses settle with gravity_ramp),
//   - the instruments held where the run will start them (the driver's pose, or the keyframes' at
//     time 0),
//   - mass-proportional damping at Model::settle_damping, which damps the slow (sag and bending)
//     modes that ring longest: a mode of angular frequency w gets the damping ratio c / (2 w),
// and then restarts the clock at tick 0 with the bodies' initial velocities. The run starts
// from the settled shape, so its probes and forces measure what the instruments do.
#include "lapsph/engine/rigid.h"
#include "lapsph/engine/step.h"

namespace lapsph {

bool settle(const Model& model, State& state, ThreadPool& pool, TickFailure& failure, const std::vector<ToolControls>* pose) {
  if (model.settle_ticks <= 0) return true;
  Model settling = model;
  settling.elastic.settings.damping = model.settle_damping;
  settling.gravity_ramp = 0.0;
  const std::shared_ptr<RigidWorld> rigid = RigidWorld::create(settling);  // null without instruments
  Scratch scratch = make_scratch(settling);
  Controls hold = scripted_controls(settling, 0.0);
  // the driver's pose (the first settling tick moves the instruments there from their built pose, as
  // the run that made a recording moved them to its first row: its replay settles the same bits)
  if (pose && pose->size() == state.tools.size()) hold.tool_end = *pose;
  const State start = state;
  for (int k = 0; k < model.settle_ticks; ++k) {
    step_tick(settling, hold, state, scratch, pool, rigid.get());
    if (scratch.failure.failed) {
      failure = scratch.failure;
      failure.message = "simulation.settle: at settling tick " + std::to_string(k) + " of " + std::to_string(model.settle_ticks) + ": " +
                        failure.message;
      return false;
    }
  }
  state.tick = 0;
  state.velocity = start.velocity;  // at rest, or the bodies' initial velocities
  state.pressure_increment = start.pressure_increment;  // and the pressure solve starts afresh
  // the instruments keep their pose and their grasps; what they felt while the tissue settled
  // (force, ramp-in, gain, counts) is not the run's
  for (std::size_t t = 0; t < state.tools.size(); ++t) {
    const ToolControls settled = state.tools[t].controls;
    state.tools[t] = start.tools[t];
    state.tools[t].controls = settled;
  }
  return true;
}

}  // namespace lapsph
