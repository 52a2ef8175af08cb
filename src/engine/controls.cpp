// The scene's script for the inputs: load ramps, and each instrument's keyframes.
#include <algorithm>

#include "lapsph/engine/controls.h"

namespace lapsph {

Controls scripted_controls(const Model& model, double t) {
  Controls c;
  c.load_factor.reserve(model.loads.size());
  for (const LoadModel& l : model.loads) {
    double f = 0.0;
    if (t >= l.start) f = l.ramp > 0.0 ? std::min(1.0, (t - l.start) / l.ramp) : 1.0;
    c.load_factor.push_back(f);
  }
  if (model.gravity_ramp > 0.0) c.gravity_factor = std::min(1.0, t / model.gravity_ramp);
  for (const InstrumentModel& tool : model.instruments) c.tool_end.push_back(scripted_tool_controls(tool, t + model.tick_dt));
  return c;
}

}  // namespace lapsph
