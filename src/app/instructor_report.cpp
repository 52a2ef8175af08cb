// The instructor's report (see include/lapsph/app/instructor_report.h).
#include "lapsph/app/instructor_report.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "lapsph/organ/prepare.h"  // write_file_atomically
#include "lapsph/render/image.h"
#include "output_files.h"

namespace lapsph {
namespace fs = std::filesystem;

std::string base64(const std::string& bytes) {
  static const char* digits = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  for (std::size_t i = 0; i < bytes.size(); i += 3) {
    const std::uint32_t a = static_cast<unsigned char>(bytes[i]);
    const std::uint32_t b = i + 1 < bytes.size() ? static_cast<unsigned char>(bytes[i + 1]) : 0;
    const std::uint32_t c = i + 2 < bytes.size() ? static_cast<unsigned char>(bytes[i + 2]) : 0;
    const std::uint32_t v = (a << 16) | (b << 8) | c;
    out += digits[(v >> 18) & 63];
    out += digits[(v >> 12) & 63];
    out += i + 1 < bytes.size() ? digits[(v >> 6) & 63] : '=';
    out += i + 2 < bytes.size() ? digits[v & 63] : '=';
  }
  return out;
}

namespace {

// One run's files.
struct RunFiles {
  std::string dir, label;
  double tick_dt = 1e-3;  // s, from task.csv's ticks and times
  ScoreFile score;
  std::vector<std::map<std::string, double>> series;  // task.csv rows
  struct Frame {
    std::int64_t tick = 0;
    std::string file;
    CameraPose pose;
  };
  std::vector<Frame> frames;  // frames.csv with a frame_NNNNNN.png on disk
};

// A CSV of numbers with a header row; an error names the file, the line and the column.
Expected<std::vector<std::map<std::string, double>>> read_numbers_csv(const std::string& path, const std::vector<std::string>& needed) {
  std::ifstream in(path);
  if (!in) return bad_input(path, "", "no such file");
  std::string line;
  std::vector<std::string> header;
  if (std::getline(in, line)) {
    std::stringstream s(line);
    for (std::string cell; std::getline(s, cell, ',');) header.push_back(cell);
  }
  for (const std::string& n : needed)
    if (std::find(header.begin(), header.end(), n) == header.end()) return bad_input(path, n, "missing column");
  std::vector<std::map<std::string, double>> rows;
  for (int number = 2; std::getline(in, line); ++number) {
    if (line.empty()) continue;
    std::stringstream s(line);
    std::map<std::string, double> row;
    std::size_t c = 0;
    for (std::string cell; std::getline(s, cell, ',') && c < header.size(); ++c) {
      char* end = nullptr;
      const double v = std::strtod(cell.c_str(), &end);
      if (cell.empty() || end != cell.c_str() + cell.size())
        return bad_input(path, "line " + std::to_string(number) + ", " + header[c], "expected a number, found \"" + cell + "\"");
      row[header[c]] = v;
    }
    if (c != header.size()) break;  // a cut last line: the rows before it stand
    rows.push_back(std::move(row));
  }
  return rows;
}

std::string folder_name(const std::string& dir) {
  const fs::path p = fs::path(dir).lexically_normal();
  return p.has_filename() ? p.filename().string() : p.parent_path().filename().string();
}

Expected<RunFiles> read_run(const std::string& dir, const std::string& label) {
  RunFiles r;
  r.dir = dir, r.label = label;
  auto score = read_score_file((fs::path(dir) / "score.json").string());
  if (!score) return score.error();
  r.score = std::move(*score);
  auto series = read_numbers_csv((fs::path(dir) / "task.csv").string(), {"tick", "time", "tip_x", "tip_y", "tip_z", "force", "damaged_volume", "horizon_tilt_deg"});
  if (!series) return series.error();
  r.series = std::move(*series);
  for (const auto& row : r.series)
    if (row.at("tick") > 0) {
      r.tick_dt = row.at("time") / row.at("tick");
      break;
    }
  const std::string frames = (fs::path(dir) / "frames.csv").string();
  if (fs::exists(frames)) {
    auto rows = read_numbers_csv(frames, {"frame", "tick", "eye_x", "forward_x", "up_x", "fov_deg"});
    if (!rows) return rows.error();
    for (auto& row : *rows) {
      char name[32];
      std::snprintf(name, sizeof name, "frame_%06lld.png", static_cast<long long>(row["frame"]));
      if (!fs::exists(fs::path(dir) / name)) continue;
      RunFiles::Frame f;
      f.tick = static_cast<std::int64_t>(row["tick"]), f.file = (fs::path(dir) / name).string();
      f.pose.eye = Vec3(row["eye_x"], row["eye_y"], row["eye_z"]);
      f.pose.forward = Vec3(row["forward_x"], row["forward_y"], row["forward_z"]);
      f.pose.up = Vec3(row["up_x"], row["up_y"], row["up_z"]);
      f.pose.fov_rad = row["fov_deg"] * M_PI / 180.0;
      r.frames.push_back(f);
    }
  }
  return r;
}

std::vector<double> column(const RunFiles& r, const char* name, double scale = 1.0) {
  std::vector<double> v;
  for (const auto& row : r.series) v.push_back(row.at(name) * scale);
  return v;
}

double limit(const ScoreFile& s, const char* name) {
  for (const auto& [k, v] : s.limits)
    if (k == name) return v;
  return NAN;
}

// The frame drawn nearest to `tick` and not after it (the first one if all are later).
const RunFiles::Frame* frame_at(const RunFiles& r, std::int64_t tick) {
  const RunFiles::Frame* best = r.frames.empty() ? nullptr : &r.frames.front();
  for (const RunFiles::Frame& f : r.frames)
    if (f.tick <= tick) best = &f;
  return best;
}

// A world point in a frame's pixels (top row first); nullopt behind the camera.
std::optional<std::array<double, 2>> project(const CameraPose& pose, int width, int height, const Vec3& p) {
  const Eigen::Vector4d clip = projection_matrix(pose.fov_rad, static_cast<double>(width) / height) * view_matrix(pose) * Eigen::Vector4d(p.x(), p.y(), p.z(), 1.0);
  if (!(clip.w() > 1e-9)) return std::nullopt;
  const std::array<double, 2> px{(clip.x() / clip.w() + 1.0) * 0.5 * width, (1.0 - clip.y() / clip.w()) * 0.5 * height};
  if (!(std::abs(px[0]) < 1e5 && std::abs(px[1]) < 1e5)) return std::nullopt;  // far off the frame (or not finite)
  return px;
}

const Rgb kRunColour{200, 40, 30}, kOtherColour{40, 90, 200}, kLimitColour{90, 90, 90};

// The tip's path over the last frame of the run, each goal reached numbered where it was met.
std::optional<Image> path_figure(const RunFiles& run, const RunFiles* other, int width) {
  const RunFiles::Frame* f = frame_at(run, run.score.decided_tick);
  if (!f) return std::nullopt;
  auto img = read_png(f->file);
  if (!img) return std::nullopt;
  Image frame = std::move(*img);
  auto path_of = [&](const RunFiles& r) {
    std::vector<std::array<double, 2>> points;
    for (const auto& row : r.series)
      if (auto p = project(f->pose, frame.width, frame.height, Vec3(row.at("tip_x"), row.at("tip_y"), row.at("tip_z")))) points.push_back(*p);
    return points;
  };
  if (other) draw_polyline(frame, path_of(*other), kOtherColour, 2);
  draw_polyline(frame, path_of(run), Rgb{255, 220, 0}, 2);
  for (std::size_t g = 0; g < run.score.goals.size(); ++g) {
    if (!run.score.goals[g].met) continue;
    for (const auto& row : run.series)
      if (static_cast<std::int64_t>(row.at("tick")) >= run.score.goals[g].tick) {
        if (auto p = project(f->pose, frame.width, frame.height, Vec3(row.at("tip_x"), row.at("tip_y"), row.at("tip_z"))))
          draw_marker(frame, (*p)[0], (*p)[1], std::to_string(g + 1), Rgb{0, 160, 60});
        break;
      }
  }
  draw_label(frame, 10, 22, "tip path (yellow" + std::string(other ? "; blue: " + other->label : "") + "), goals numbered where met");
  return resize_image(frame, width);
}

// The frame at each goal met, and at the decision.
std::optional<Image> key_frames_figure(const RunFiles& run, int width) {
  struct Moment {
    std::int64_t tick;
    std::string caption;
    std::optional<Vec3> point;  // the goal's target, ringed
    std::string number;
  };
  std::vector<Moment> moments;
  for (std::size_t g = 0; g < run.score.goals.size(); ++g)
    if (run.score.goals[g].met)
      moments.push_back({run.score.goals[g].tick, std::to_string(g + 1) + ": " + run.score.goals[g].name, run.score.goal_points[g], std::to_string(g + 1)});
  moments.push_back({run.score.decided_tick, run.score.result == "passed" ? "passed" : "failed: " + run.score.reason, std::nullopt, ""});
  const int per_row = 3, gap = 8, thumb = (width - gap * (per_row - 1)) / per_row;
  std::vector<Image> rows, row;
  for (const Moment& m : moments) {
    const RunFiles::Frame* f = frame_at(run, m.tick);
    if (!f) return std::nullopt;
    auto img = read_png(f->file);
    if (!img) continue;
    Image t = resize_image(*img, thumb);
    if (m.point)
      if (auto p = project(f->pose, t.width, t.height, *m.point)) draw_marker(t, (*p)[0], (*p)[1], m.number, Rgb{0, 160, 60});
    draw_label(t, 6, 18, m.caption + " (" + format_number(static_cast<double>(f->tick) * run.tick_dt, 3) + " s)", Rgb{0, 0, 0}, 0.45);
    row.push_back(std::move(t));
    if (static_cast<int>(row.size()) == per_row) rows.push_back(row_of_images(row, gap)), row.clear();
  }
  if (!row.empty()) rows.push_back(row_of_images(row, gap));
  if (rows.empty()) return std::nullopt;
  for (Image& r : rows)  // a short last row padded with white to the full width
    if (const int pad = width - r.width; pad > 0) r = row_of_images({r, Image{pad, 1, std::vector<std::uint8_t>(static_cast<std::size_t>(3 * pad), 255)}}, 0);
  return stack_images(rows);
}

std::string html_escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

// A metric's value as read (the same digits as score.json), shown to 4 significant digits.
std::string metric_cell(double v) {
  if (!std::isfinite(v)) return "<td data-value=\"null\">n/a</td>";
  return "<td data-value=\"" + json_number(v) + "\">" + html_escape(format_number(v, 4)) + "</td>";
}


// What the metrics are called in the report.
std::string metric_label(const std::string& key) {
  static const std::map<std::string, std::string> names = {
      {"task_time_s", "task time (s)"},
      {"path_length_m", "tip path length (m)"},
      {"economy_of_motion", "economy of motion (path / shortest)"},
      {"movements", "movements"},
      {"rms_jerk_m_per_s3", "RMS jerk (m/s^3)"},
      {"idle_time_s", "idle time (s)"},
      {"peak_force_n", "peak tissue force (N)"},
      {"mean_force_n", "mean tissue force in contact (N)"},
      {"rms_force_n", "RMS tissue force in contact (N)"},
      {"contact_time_s", "contact time (s)"},
      {"time_above_ceiling_s", "time above the force ceiling (s)"},
      {"damage_m3_s", "tissue damage (m^3 s)"},
      {"peak_damaged_volume_m3", "peak damaged volume (m^3)"},
      {"forbidden_contacts", "forbidden contacts"},
      {"grasp_losses", "grasp losses"},
      {"time_on_target_s", "time on target (s)"},
      {"mean_horizon_tilt_deg", "mean horizon tilt (deg)"},
      {"max_horizon_tilt_deg", "largest horizon tilt (deg)"},
  };
  const auto it = names.find(key);
  return it == names.end() ? key : it->second;
}

double metric(const ScoreFile& s, const std::string& key) {
  for (const auto& [k, v] : s.metrics)
    if (k == key) return v;
  return NAN;
}

std::vector<std::string> wrap(const std::string& text, std::size_t width) {
  std::vector<std::string> lines;
  std::string line;
  std::stringstream words(text);
  for (std::string w; words >> w;) {
    if (!line.empty() && line.size() + 1 + w.size() > width) lines.push_back(line), line.clear();
    line += (line.empty() ? "" : " ") + w;
  }
  if (!line.empty()) lines.push_back(line);
  return lines;
}

std::string goal_cell(const RunFiles& r, std::size_t g) {
  if (g >= r.score.goals.size()) return "<td>-</td>";
  if (!r.score.goals[g].met) return "<td class=\"no\">not met</td>";
  return "<td data-value=\"" + json_number(r.score.goal_times[g]) + "\">met at " + format_number(r.score.goal_times[g], 4) + " s</td>";
}

}  // namespace

Expected<ReportFiles> write_report(const ReportOptions& o) {
  auto run = read_run(o.run, folder_name(o.run));
  if (!run) return run.error();
  std::optional<RunFiles> other;
  if (!o.compare.empty()) {
    auto r = read_run(o.compare, folder_name(o.compare));
    if (!r) return r.error();
    if (r->score.task != run->score.task)
      return bad_input(o.compare, "--compare", "a run of task \"" + r->score.task + "\", not \"" + run->score.task + "\"");
    other = std::move(*r);
  }
  const int width = 960;
  struct Figure {
    std::string caption;
    Image image;
  };
  std::vector<Figure> figures;
  std::vector<const RunFiles*> runs{&*run};
  if (other) runs.push_back(&*other);
  double t_end = 0.0;
  for (const RunFiles* r : runs)
    if (!r->series.empty()) t_end = std::max(t_end, r->series.back().at("time"));
  auto over_time = [&](const char* name, double scale, double limit_value, const std::string& limit_label, const std::string& title,
                       const std::string& unit, const std::string& caption) {
    std::vector<PlotSeries> s;
    for (const RunFiles* r : runs) s.push_back({r->label, column(*r, name, scale), r == &*run ? kRunColour : kOtherColour, column(*r, "time")});
    if (std::isfinite(limit_value)) s.push_back({limit_label, {limit_value * scale, limit_value * scale}, kLimitColour, {0.0, t_end}, true});
    figures.push_back({caption, plot_lines({}, s, title, "time (s)", unit, width, 360)});
  };
  const ScoreFile& sc = run->score;
  const double ceiling = limit(sc, "force_n");
  bool touched = std::isfinite(ceiling);
  for (const RunFiles* r : runs) touched |= metric(r->score, "peak_force_n") > 0.0;
  if (touched)
    over_time("force", 1.0, ceiling, "ceiling " + format_number(ceiling, 3) + " N", "Tissue force (the largest in each 10 ms)", "N",
              "Tissue force over time" + std::string(std::isfinite(ceiling) ? ", with the ceiling (dashed)" : ""));
  const double damage_volume = limit(sc, "damage_volume_m3");
  bool damaged = std::isfinite(damage_volume);
  for (const RunFiles* r : runs)
    for (double v : column(*r, "damaged_volume")) damaged |= v > 0.0;
  if (damaged)
    over_time("damaged_volume", 1e6, damage_volume, "limit " + format_number(damage_volume * 1e6, 3) + " cm^3",
              "Tissue past the damage strain (" + format_number(limit(sc, "damage_strain"), 3) + ")", "cm^3",
              "Damaged tissue volume over time, with the limit (dashed)");
  const bool scope = std::any_of(sc.goals.begin(), sc.goals.end(), [](const GoalResult& g) { return g.type == "view"; });
  if (scope) {
    double bound = NAN;  // the goals' horizon bound, where they share one
    for (double h : sc.goal_horizons)
      if (std::isfinite(h)) bound = std::isnan(bound) || bound == h ? h : INFINITY;
    if (!std::isfinite(bound)) bound = NAN;
    over_time("horizon_tilt_deg", 1.0, bound, "level within " + format_number(bound, 3) + " deg", "Horizon tilt of the scope", "degrees",
              "The scope's horizon tilt over time" + std::string(std::isfinite(bound) ? ", with the goals' bound (dashed)" : ""));
  }
  // the tip's path over the scope's view, unless the scored instrument is the scope itself
  if (sc.instrument.empty() || sc.instrument != sc.scope_instrument)
    if (auto path = path_figure(*run, other ? &*other : nullptr, width))
      figures.push_back({"The instrument tip's path over the last frame of the scope view, goals numbered where they were met", std::move(*path)});
  if (auto keys = key_frames_figure(*run, width))
    figures.push_back({"The scope view at each goal (its target ringed) and at the result", std::move(*keys)});

  // the page
  const bool passed = sc.result == "passed";
  const double decided_s = static_cast<double>(sc.decided_tick) * run->tick_dt;
  std::string h = "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>lapsph report: " + html_escape(sc.task) + "</title>\n";
  h += "<style>body{font-family:sans-serif;max-width:1000px;margin:2em auto;color:#222}table{border-collapse:collapse;margin:1em 0}"
       "td,th{border:1px solid #bbb;padding:4px 10px;text-align:left}th{background:#eee}.passed{color:#1a7f37}.failed{color:#c62828}"
       ".no{color:#c62828}figure{margin:1.5em 0}img{max-width:100%}</style>\n</head>\n<body>\n";
  h += "<h1>" + html_escape(sc.task) + "</h1>\n";
  h += "<p class=\"" + std::string(passed ? "passed" : "failed") + "\" id=\"result\" data-result=\"" + html_escape(sc.result) + "\" data-reason=\"" +
       html_escape(sc.reason) + "\"><strong>" + (passed ? "PASSED" : "FAILED: " + html_escape(sc.reason)) + "</strong></p>\n";
  if (!sc.message.empty()) h += "<p id=\"message\">" + html_escape(sc.message) + "</p>\n";
  h += "<p>Scene <code>" + html_escape(sc.scene) + "</code>, run <code>" + html_escape(run->label) + "</code>" +
       (other ? ", set beside <code>" + html_escape(other->label) + "</code> (" + html_escape(other->score.result) +
                    (other->score.reason.empty() ? "" : ": " + html_escape(other->score.reason)) + ")"
              : "") +
       ". Decided at tick <span data-value=\"" + std::to_string(sc.decided_tick) + "\">" + std::to_string(sc.decided_tick) + "</span> (" +
       format_number(decided_s, 4) + " s).</p>\n";
  std::string heads = "<th>" + html_escape(run->label) + "</th>" + (other ? "<th>" + html_escape(other->label) + "</th>" : "");
  h += "<h2>Goals</h2>\n<table id=\"goals\">\n<tr><th>#</th><th>goal</th><th>type</th>" + heads + "</tr>\n";
  for (std::size_t g = 0; g < sc.goals.size(); ++g)
    h += "<tr data-goal=\"" + std::to_string(g) + "\"><td>" + std::to_string(g + 1) + "</td><td>" + html_escape(sc.goals[g].name) + "</td><td>" +
         html_escape(sc.goals[g].type) + "</td>" + goal_cell(*run, g) + (other ? goal_cell(*other, g) : "") + "</tr>\n";
  h += "</table>\n<h2>Metrics</h2>\n<table id=\"metrics\">\n<tr><th>metric</th>" + heads + "</tr>\n";
  for (const auto& [key, value] : sc.metrics)
    h += "<tr data-metric=\"" + html_escape(key) + "\"><td>" + html_escape(metric_label(key)) + "</td>" + metric_cell(value) +
         (other ? metric_cell(metric(other->score, key)) : "") + "</tr>\n";
  h += "</table>\n<h2>Limits</h2>\n<table id=\"limits\">\n";
  for (const auto& [key, value] : sc.limits)
    h += "<tr data-limit=\"" + html_escape(key) + "\"><td>" + html_escape(key) + "</td>" +
         (std::isfinite(value) ? metric_cell(value) : "<td data-value=\"null\">none</td>") + "</tr>\n";
  h += "</table>\n<h2>Figures</h2>\n";
  ReportFiles files;
  for (const Figure& f : figures) {
    auto png = encode_png(f.image);
    if (!png) return png.error();
    h += "<figure><img src=\"data:image/png;base64," + base64(*png) + "\" alt=\"" + html_escape(f.caption) + "\" width=\"" + std::to_string(f.image.width) +
         "\" height=\"" + std::to_string(f.image.height) + "\"><figcaption>" + html_escape(f.caption) + "</figcaption></figure>\n";
    ++files.images;
  }
  if (run->frames.empty()) h += "<p>This run drew no frames (its scene has no \"render\" section), so there is no scope view here.</p>\n";
  h += "<p><small>lapsph report from " + html_escape(run->score.path) + "</small></p>\n</body>\n</html>\n";

  files.html = o.out.empty() ? (fs::path(o.run) / "report.html").string() : o.out;
  files.png = fs::path(files.html).replace_extension(".png").string();
  if (const fs::path folder = fs::path(files.html).parent_path(); !folder.empty()) {
    std::error_code ec;
    fs::create_directories(folder, ec);
    if (ec) return bad_input(files.html, "--out", "cannot create its folder: " + ec.message());
  }
  if (Status st = write_file_atomically(files.html, h); !st) return st.error();

  // the PNG: the result and metrics as text, then the same figures
  std::vector<std::string> lines{sc.task + ": " + (passed ? "PASSED" : "FAILED (" + sc.reason + ")")};
  for (const std::string& l : wrap(sc.message, 100)) lines.push_back(l);
  lines.push_back("");
  for (const auto& [key, value] : sc.metrics)
    lines.push_back(metric_label(key) + ": " + (std::isfinite(value) ? format_number(value, 4) : "n/a") +
                    (other ? "   (" + other->label + ": " + (std::isfinite(metric(other->score, key)) ? format_number(metric(other->score, key), 4) : "n/a") + ")" : ""));
  std::vector<Image> stack{text_block(lines, width, 0.5)};
  for (const Figure& f : figures) stack.push_back(f.image);
  if (Status st = write_png(files.png, stack_images(stack)); !st) return st.error();
  return files;
}

}  // namespace lapsph
