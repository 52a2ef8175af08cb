// Controls: the inputs applied between ticks. A tick reads them and never writes them; a scripted
// scenario (or, later, a haptic device or a recording) produces one Controls per tick.
#pragma once

#include <vector>

#include "lapsph/engine/model.h"

namespace lapsph {

struct Controls {
  std::vector<double> load_factor;   // (loads) scale of each distributed load, 0..1
  double gravity_factor = 1.0;       // scale of gravity, 0..1 (Model::gravity_ramp)
  // (instruments) the controls at the end of the tick; the tick moves each instrument linearly
  // from State::tools[k].controls to these
  std::vector<ToolControls> tool_end;
};

// The scene's own script: each load's factor from its start and ramp times, and gravity's from its
// ramp, at time t (s), the start of the tick.
// Each instrument's controls come from its keyframes at t + tick.
Controls scripted_controls(const Model& model, double t);

}  // namespace lapsph
