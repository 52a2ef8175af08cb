// `lapsph report RUN_DIR [--compare OTHER_RUN_DIR] [--out report.html]`: the instructor's report on
// a run of a scene with a task, from the files the run wrote (score.json, task.csv, frames.csv and
// the frame PNGs). One self-contained HTML page, its images embedded, and a PNG of the same figures
// beside it: the task and its result with the reason, the metrics beside the other run's, the tissue
// force over time with the ceiling, the damaged volume over time, the horizon tilt (view goals), the
// tip's path drawn over a frame of the scope view, and the frame at each goal. The figures are drawn
// with OpenCV (src/render/image_io.cpp), so the report needs nothing at run time beyond lapsph.
#pragma once

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "lapsph/app/task.h"

namespace lapsph {

// score.json as read back.
struct ScoreFile {
  std::string path;
  std::string scene, task, result, reason, message;
  std::int64_t decided_tick = -1;
  std::vector<std::pair<std::string, double>> limits;   // in the file's order; NaN for null
  std::vector<GoalResult> goals;                        // tick -1 when not met
  std::vector<double> goal_times;                       // s, NaN when not met
  std::vector<std::optional<Vec3>> goal_points;         // m, each goal's target point
  std::vector<double> goal_horizons;                    // deg, view goals' horizon bound (NaN for others)
  std::string instrument, scope_instrument;             // the scored instrument; the one carrying the scope ("" none)
  std::vector<std::pair<std::string, double>> metrics;  // in the file's order; NaN for null
};

// Reads score.json; an error names the file, the field and what was wrong. (JSON is read in
// src/app/scene_json.cpp, with the scene format.)
Expected<ScoreFile> read_score_file(const std::string& path);

struct ReportOptions {
  std::string run;      // the run's output folder
  std::string compare;  // "" or another run of the same task, set beside it (an expert's)
  std::string out;      // the HTML file; "" for RUN/report.html. The PNG is beside it (.png)
};

struct ReportFiles {
  std::string html, png;
  int images = 0;  // images embedded in the HTML
};

Expected<ReportFiles> write_report(const ReportOptions& options);

// Base64 (RFC 4648, with padding), for the images embedded in the page.
std::string base64(const std::string& bytes);

}  // namespace lapsph
