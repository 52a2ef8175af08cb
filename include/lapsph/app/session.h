// A session: one run of a scene, wired as `lapsph run` wires it, in-process. Scene file in; the
// output folder (probes.csv, instruments.csv, VTK series, frames, video, score.json, summary.json) and the
// loop's report out. The command line (src/app/main.cpp) only parses arguments and prints.
#pragma once

#include <array>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "lapsph/app/loop.h"
#include "lapsph/app/igtl_device.h"
#include "lapsph/app/task.h"
#include "lapsph/engine/error.h"

namespace lapsph {

struct SessionOptions {
  std::string scene;                            // the scene file
  std::string out;                              // output folder ("" = out/<scene name>)
  std::optional<double> duration;               // s, overriding simulation.duration
  int threads = 0;                              // 0 = the number of cores
  bool realtime = false;                        // pace ticks against the wall clock
  bool catch_up = false;                        // ... and after an overrun catch up instead of skipping (LoopOptions::realtime_catch_up)
  int width = 0, height = 0;                    // overriding render.width/height (0 = the scene's)
  std::string replay;                           // an instruments.csv to drive the instruments ("" = haptics.replay)
  std::string device;                           // a live device, "igtl:PORT" ("" = haptics.device); runs in real time
  std::optional<std::array<double, 6>> camera;  // a free camera's eye and target, m (turns rendering on)
};

struct SessionResult {
  std::string out;  // the output folder
  int threads = 1;
  RunReport report;
  std::optional<TaskScore> score;     // the scene's task, when it has one (also in score.json)
  std::optional<IgtlStats> device_stats;  // a live OpenIGTLink device's counts
  std::vector<std::string> warnings;  // the build's (the renderer's and the replay's are written as they happen)
};

// Loads a scene file, applies the options' overrides (duration, resolution, free camera; none when
// null) and builds it, drawing a progress bar per organ on a terminal.
Expected<BuiltScene> load_and_build(const std::string& scene_file, const SessionOptions* overrides);

// Loads and builds the scene, opens the outputs, runs the loop and writes summary.json last.
// Progress lines (what renders, what runs) go to `log`, warnings that arise on the way (rendering
// off, a cut-off recording) to `warn`, as "lapsph: warning: ..." lines. A bad scene, a bad recording or an output
// that cannot be written is an Error; a run that stops early is a result whose report says why.
Expected<SessionResult> run_session(const SessionOptions& options, std::ostream& log, std::ostream& warn);

}  // namespace lapsph
