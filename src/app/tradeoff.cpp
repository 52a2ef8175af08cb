// `lapsph tradeoff` (see include/lapsph/app/tradeoff.h).
#include "lapsph/app/tradeoff.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <numbers>
#include <sstream>
#include <thread>

#include "lapsph/app/loop.h"
#include "lapsph/app/scene_json.h"
#include "lapsph/engine/step.h"
#include "lapsph/render/image.h"

namespace fs = std::filesystem;

namespace lapsph {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// The beams of README Physics notes 5 (tests/test_cantilever.cpp): L = 0.1 m, 1 cm square, E = 1 MPa,
// nu = 0, rho = 1000 kg/m^3, clamped over 3 layers behind x = 0, the load over the last layer.
constexpr double kL = 0.1, kT = 0.01, kE = 1e6, kRho = 1000, kI = kT * kT * kT * kT / 12;
constexpr double kSmallLoad = 0.0025;   // N: d/L = 1 %
constexpr double kElasticaAlpha = 5.0, kElasticaTipY = 0.7138;  // tip y/L of the elastica at alpha = 5
constexpr double kBeamTick = 0.005;     // s: the beams tick at 200 Hz

// The default scene's probe displacements and the first instrument's contact force, every tick.
class SceneRecorder final : public RunObserver {
 public:
  Status on_tick(const BuiltScene& b, const State& s, const TickFindings&) override {
    for (const ProbeModel& p : b.config.probes) u.push_back(probe_displacement(p, b.model.rest_position, s.position));
    if (!s.tools.empty()) peak_force = std::max(peak_force, s.tools[0].contact_force.norm());
    ++ticks;
    return Ok{};
  }
  std::vector<Vec3> u;  // (ticks) (probes)
  double peak_force = 0.0;
  std::int64_t ticks = 0;
};

struct Run {
  RunReport report;
  int particles = 0;
  double wall = 0.0, simulated = 0.0;
  std::string failure;  // "" or why the case has no value
};

Run run_scene(const BuiltScene& built, int threads, RunObserver& observer) {
  Run r;
  const Model& model = built.model;
  State s = initial_state(model);
  Scratch w = make_scratch(model);
  ThreadPool pool(threads);
  if (TickFailure f; !settle(model, s, pool, f)) {  // before the clock: settling is set-up, not the run
    r.failure = f.message;
    return r;
  }
  SteadyClock clock;
  const auto t0 = std::chrono::steady_clock::now();
  r.report = run_loop(built, s, w, pool, {built.config.ticks_total, false}, clock, {&observer});
  r.wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  r.particles = model.particle_count();
  r.simulated = r.report.pacing.simulated_seconds;
  if (!r.report.completed) r.failure = r.report.failure;
  return r;
}

TradeoffRow row_of(const TradeoffCase& c, int index, const Run& r, const std::string& metric) {
  TradeoffRow row;
  row.index = index, row.problem = c.problem, row.metric = metric, row.integrator = c.integrator;
  row.mode = c.accurate ? "accurate" : "linear";
  row.cfl = c.cfl, row.across = c.across, row.particles = r.particles, row.reference = c.reference;
  row.simulated_seconds = r.simulated, row.wall_seconds = r.wall;
  row.cost = r.simulated > 0 ? r.wall / r.simulated : kNaN;
  row.substeps_per_tick = r.report.ticks > 0 ? static_cast<double>(r.report.substeps) / static_cast<double>(r.report.ticks) : kNaN;
  row.value = row.expected = row.error = row.vs_explicit = kNaN;
  if (!r.failure.empty()) row.note = "failed: " + r.failure;
  return row;
}

double relative(double value, double expected) { return std::abs(value - expected) / std::abs(expected); }

// Static value of a settled signal: its end, noting when the last 0.1 s still moved it by 0.1 % or more.
double settled(const std::vector<double>& z, std::string& note) {
  const std::size_t back = static_cast<std::size_t>(std::lround(0.1 / kBeamTick));
  if (z.size() <= back) return kNaN;
  const double end = z.back(), before = z[z.size() - 1 - back];
  if (std::abs(end - before) >= 1e-3 * std::abs(end)) note = "not settled: the last 0.1 s moved the tip " + std::to_string(100 * std::abs(end - before) / std::abs(end)) + " %";
  return end;
}

Expected<BuiltScene> build_text(const std::string& text) {
  auto scene = parse_scene(text, "tradeoff-beam.json");
  if (!scene) return scene.error();
  return build_scene(*scene);
}

BeamCase beam_of(const TradeoffCase& c, double load, double damping, double duration, double ramp) {
  return {c.across, load, damping, duration, ramp, c.integrator, c.cfl,
          c.accurate ? R"(, "correction": "quadratic", "quadrature": "second_order")" : R"(, "correction": "linear")"};
}

std::vector<double> tip_z(const BeamTipRecorder& tip) {
  std::vector<double> z;
  for (const Vec3& u : tip.history) z.push_back(u.z());
  return z;
}

Expected<std::vector<TradeoffRow>> run_beam(const TradeoffCase& c, int index, int threads) {
  std::vector<TradeoffRow> rows;
  if (c.problem == "cantilever" || c.problem == "elastica") {
    const bool small = c.problem == "cantilever";
    const double P = small ? kSmallLoad : kElasticaAlpha * kE * kI / (kL * kL);
    auto built = build_text(beam_scene(beam_of(c, P, 50, 0.5, small ? 0.05 : 0.1)));
    if (!built) return built.error();
    BeamTipRecorder tip(built->model);
    const Run r = run_scene(*built, threads, tip);
    TradeoffRow row = row_of(c, index, r, small ? "tip_deflection_m" : "tip_y_over_L");
    if (r.failure.empty()) {
      const double d = -settled(tip_z(tip), row.note);
      row.value = small ? d : d / kL;
      row.expected = small ? P * kL * kL * kL / (3 * kE * kI) : kElasticaTipY;
      row.error = relative(row.value, row.expected);
    }
    rows.push_back(row);
    return rows;
  }
  // bending_frequency: released from a step load without damping; the period is timed between
  // upward crossings of the mean, and the damping is the mean log decrement of the peaks about it
  auto built = build_text(beam_scene(beam_of(c, kSmallLoad, 0, 0.7, 0)));
  if (!built) return built.error();
  BeamTipRecorder tip(built->model);
  const Run r = run_scene(*built, threads, tip);
  TradeoffRow row = row_of(c, index, r, "first_frequency_hz");
  row.expected = 1.8751 * 1.8751 / (2 * std::numbers::pi * kL * kL) * std::sqrt(kE * kI / (kRho * kT * kT));
  if (r.failure.empty()) {
    const std::vector<double> z = tip_z(tip);
    double mean = 0;
    for (double v : z) mean += v;
    mean /= static_cast<double>(z.size());
    std::vector<double> crossings, peaks;
    double peak = 0;
    for (std::size_t k = 1; k < z.size(); ++k) {
      peak = std::max(peak, std::abs(z[k] - mean));
      if (z[k - 1] < mean && z[k] >= mean) {
        crossings.push_back(kBeamTick * (static_cast<double>(k) - 1 + (mean - z[k - 1]) / (z[k] - z[k - 1])));
        peaks.push_back(peak), peak = 0;
      }
    }
    if (crossings.size() >= 3) {
      row.value = static_cast<double>(crossings.size() - 1) / (crossings.back() - crossings.front());
      row.error = relative(row.value, row.expected);
      double decrement = 0;  // the first "peak" is the half period before the first crossing: skipped
      for (std::size_t k = 2; k < peaks.size(); ++k) decrement += std::log(peaks[k - 1] / peaks[k]);
      char buf[96];
      std::snprintf(buf, sizeof buf, "numerical damping: log decrement %.4f per period", peaks.size() > 2 ? decrement / static_cast<double>(peaks.size() - 2) : 0.0);
      row.note = buf;
    } else {
      row.note = "fewer than 3 periods";
    }
  }
  rows.push_back(row);
  return rows;
}

std::string case_file(const std::string& out, int index, const char* suffix) {
  char name[48];
  std::snprintf(name, sizeof name, "case_%04d%s", index, suffix);
  return (fs::path(out) / name).string();
}

Expected<std::vector<TradeoffRow>> run_default(const TradeoffOptions& o, const TradeoffCase& c, int index, int threads, double duration) {
  auto scene = load_scene(o.scene);
  if (!scene) return scene.error();
  const std::map<std::string, IntegratorKind> kinds = {{"velocity_verlet", IntegratorKind::kVelocityVerlet},
                                                       {"symplectic_euler", IntegratorKind::kSymplecticEuler},
                                                       {"rk2", IntegratorKind::kRK2},
                                                       {"split", IntegratorKind::kSplit}};
  if (!kinds.count(c.integrator)) return bad_input("", "integrator", "no integrator named '" + c.integrator + "'");
  scene->simulation.integrator = kinds.at(c.integrator);
  scene->simulation.cfl = c.cfl;
  scene->simulation.duration = duration;
  scene->render.enabled = false;
  scene->outputs.probes_csv = scene->outputs.particles_vtk = scene->outputs.surfaces_vtk = false;
  auto built = build_scene(*scene);
  if (!built) return built.error();
  SceneRecorder rec;
  const Run r = run_scene(*built, threads, rec);
  const std::size_t probes = built->config.probes.size();
  // the probes' history, for the merge to compare with the reference case's
  std::ofstream csv(case_file(o.out, index, "_probes.csv"), std::ios::trunc);
  if (!csv) return internal_error(case_file(o.out, index, "_probes.csv"), "cannot open for writing");
  char buf[40];
  for (std::int64_t t = 0; t < rec.ticks; ++t) {
    csv << t + 1;
    for (std::size_t p = 0; p < probes; ++p)
      for (int k = 0; k < 3; ++k) std::snprintf(buf, sizeof buf, ",%.17g", rec.u[static_cast<std::size_t>(t) * probes + p][k]), csv << buf;
    csv << '\n';
  }
  if (!csv) return internal_error(case_file(o.out, index, "_probes.csv"), "write failed (disk full?)");
  std::vector<TradeoffRow> rows;
  TradeoffRow p = row_of(c, index, r, "probe_displacement_m"), g = row_of(c, index, r, "grasper_peak_force_n");
  p.problem = "default_probes", g.problem = "default_grasper";
  if (r.failure.empty()) {
    double largest = 0;
    for (const Vec3& u : rec.u) largest = std::max(largest, u.norm());
    p.value = largest, g.value = rec.peak_force;
  }
  rows.push_back(p);
  if (!built->model.instruments.empty()) rows.push_back(g);
  return rows;
}

std::string number(double v) {
  if (!std::isfinite(v)) return "";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

std::vector<std::string> split_csv(const std::string& line) {
  std::vector<std::string> f;
  std::string cur;
  for (char ch : line) {
    if (ch == ',') f.push_back(cur), cur.clear();
    else if (ch != '\r') cur += ch;
  }
  f.push_back(cur);
  return f;
}

double parse_number(const std::string& s) {
  if (s.empty()) return kNaN;
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  return end && *end == '\0' ? v : kNaN;
}

// (ticks) (probes x 3) from case_NNNN_probes.csv
Expected<std::vector<std::vector<double>>> read_probes(const std::string& path) {
  std::ifstream in(path);
  if (!in) return bad_input(path, "", "the probes of a default-scene case are missing (run its case first)");
  std::vector<std::vector<double>> rows;
  for (std::string line; std::getline(in, line);) {
    if (line.empty()) continue;
    const auto f = split_csv(line);
    std::vector<double> v;
    for (std::size_t k = 1; k < f.size(); ++k) v.push_back(parse_number(f[k]));
    rows.push_back(std::move(v));
  }
  return rows;
}

// Largest difference of the probes over the common ticks, over the reference's largest displacement.
double probe_error(const std::vector<std::vector<double>>& a, const std::vector<std::vector<double>>& ref) {
  double diff = 0, largest = 0;
  const std::size_t ticks = std::min(a.size(), ref.size());
  for (std::size_t t = 0; t < ticks; ++t)
    for (std::size_t k = 0; k + 2 < std::min(a[t].size(), ref[t].size()); k += 3) {
      const Vec3 u(a[t][k], a[t][k + 1], a[t][k + 2]), r(ref[t][k], ref[t][k + 1], ref[t][k + 2]);
      diff = std::max(diff, (u - r).norm()), largest = std::max(largest, r.norm());
    }
  return ticks && largest > 0 ? diff / largest : kNaN;
}

void plot(const std::vector<TradeoffRow>& rows, const std::string& path, Status& status) {
  std::vector<std::string> metrics;
  for (const TradeoffRow& r : rows)
    if (std::find(metrics.begin(), metrics.end(), r.problem + ": " + r.metric) == metrics.end()) metrics.push_back(r.problem + ": " + r.metric);
  const std::map<std::string, std::array<std::uint8_t, 3>> colour = {
      {"velocity_verlet", {30, 90, 200}}, {"split", {220, 60, 40}}, {"symplectic_euler", {40, 150, 60}}, {"rk2", {140, 60, 160}},
      {"velocity_verlet accurate", {0, 170, 200}}, {"split accurate", {240, 150, 0}}};
  auto curve = [](const TradeoffRow& r) { return r.mode == "linear" ? r.integrator : r.integrator + " " + r.mode; };
  std::vector<Image> panels;
  for (const std::string& m : metrics) {
    std::vector<ScatterSeries> series;
    std::vector<std::string> integrators;
    for (const TradeoffRow& r : rows)
      if (r.problem + ": " + r.metric == m && std::find(integrators.begin(), integrators.end(), curve(r)) == integrators.end())
        integrators.push_back(curve(r));
    for (const std::string& in : integrators) {
      std::vector<std::pair<double, double>> pts;
      for (const TradeoffRow& r : rows)
        if (r.problem + ": " + r.metric == m && curve(r) == in && std::isfinite(r.cost) && std::isfinite(r.error) && r.error > 0)
          pts.push_back({r.cost, r.error});
      std::sort(pts.begin(), pts.end());
      ScatterSeries front{in + ": front", {}, {}, colour.count(in) ? colour.at(in) : std::array<std::uint8_t, 3>{0, 0, 0}, true};
      ScatterSeries all{"", {}, {}, front.rgb, false};  // the dominated cases, hollow
      double best = std::numeric_limits<double>::infinity();
      for (const auto& [x, y] : pts) {
        all.x.push_back(x), all.y.push_back(y);
        if (y < best * (1 - 1e-3)) best = y, front.x.push_back(x), front.y.push_back(y);  // better by more than rounding
      }
      series.push_back(all), series.push_back(front);
    }
    bool any = false;
    for (const ScatterSeries& ss : series) any |= !ss.x.empty();
    if (any) panels.push_back(plot_loglog(series, m, "cost: wall s per simulated s (1 = real time)", "relative error"));
  }
  if (!panels.empty()) status = write_png(path, stack_images(panels));
}

}  // namespace

std::string beam_scene(const BeamCase& b) {
  const double dx = kT / b.across;
  std::ostringstream s;
  s.precision(17);
  s << R"({"format": "lapsph-scene", "version": 1, "name": "beam",
    "simulation": {"duration": )" << b.duration << R"(, "haptic_rate": 200, "gravity": [0, 0, 0], "integrator": ")" << b.integrator
    << R"(", "cfl": )" << b.cfl << R"(},
    "elasticity": {"damping": )" << b.damping << b.elasticity << R"(},
    "materials": {"m": {"youngs_modulus": )" << kE << R"(, "poisson_ratio": 0.0, "density": )" << kRho << R"(}},
    "bodies": [{"name": "beam", "material": "m", "spacing": )" << dx << R"(,
      "shape": {"type": "box", "center": [)" << (kL - 3 * dx) / 2 << R"(, 0, 0], "size": [)" << kL + 3 * dx << ", " << kT << ", " << kT << R"(]}}],
    "fixed": [{"region": {"type": "box", "center": [)" << -1.5 * dx << ", 0, 0], \"size\": [" << 3.2 * dx << R"(, 1, 1]}}],
    "loads": [{"region": {"type": "box", "center": [)" << kL - 0.5 * dx << ", 0, 0], \"size\": [" << 0.9 * dx << R"(, 1, 1]},
               "force": [0, 0, )" << -b.load << R"(], "ramp": )" << b.ramp << R"(}],
    "outputs": {"probes_csv": false, "particles_vtk": false, "surfaces_vtk": false}})";
  return s.str();
}

BeamTipRecorder::BeamTipRecorder(const Model& m) {
  double xmax = -1e9;
  for (const Vec3& X : m.rest_position) xmax = std::max(xmax, X.x());
  for (int i = 0; i < m.particle_count(); ++i)
    if (m.rest_position[i].x() > xmax - 1e-9) tip_.push_back(i);
}

Status BeamTipRecorder::on_tick(const BuiltScene& b, const State& s, const TickFindings&) {
  Vec3 u = Vec3::Zero();
  for (int i : tip_) u += s.position[i] - b.model.rest_position[i];
  history.push_back(u / static_cast<double>(tip_.size()));
  return Ok{};
}

Expected<std::vector<TradeoffCase>> tradeoff_sweep(const std::string& name) {
  std::vector<TradeoffCase> cases;
  if (name == "ci") {
    for (const char* p : {"cantilever", "bending_frequency"})
      for (auto [in, cfl] : {std::pair{"velocity_verlet", 0.3}, std::pair{"split", 0.9}}) cases.push_back({p, 4, in, cfl, false});
    cases.push_back({"default", 0, "velocity_verlet", 0.15, true});
    cases.push_back({"default", 0, "velocity_verlet", 0.3, false});
    cases.push_back({"default", 0, "split", 0.9, false});
    cases.push_back({"cantilever", 4, "velocity_verlet", 0.6, false, true});
    return cases;
  }
  if (name == "full") {
    for (const char* p : {"cantilever", "elastica", "bending_frequency"})
      for (int across : {4, 6, 8, 10})
        for (auto [in, cfl] : {std::pair{"velocity_verlet", 0.3}, std::pair{"velocity_verlet", 0.6}, std::pair{"split", 0.3}, std::pair{"split", 0.9}})
          cases.push_back({p, across, in, cfl, false});
    cases.push_back({"default", 0, "velocity_verlet", 0.15, true});
    for (auto [in, cfl] : {std::pair{"velocity_verlet", 0.3}, std::pair{"velocity_verlet", 0.6}, std::pair{"split", 0.3}, std::pair{"split", 0.6},
                           std::pair{"split", 0.9}})
      cases.push_back({"default", 0, in, cfl, false});
    // the accurate mode, after the cases above so that their indices stay
    for (const char* p : {"cantilever", "elastica", "bending_frequency"})
      for (int across : {4, 6})
        for (auto [in, cfl] : {std::pair{"velocity_verlet", 0.6}, std::pair{"split", 0.9}}) cases.push_back({p, across, in, cfl, false, true});
    return cases;
  }
  return bad_input("", "--sweep", "expected ci or full, found '" + name + "'");
}

Expected<std::vector<TradeoffRow>> run_tradeoff_case(const TradeoffOptions& o, int index) {
  auto sweep = tradeoff_sweep(o.sweep);
  if (!sweep) return sweep.error();
  if (index < 0 || index >= static_cast<int>(sweep->size()))
    return bad_input("", "--index", "expected a case from 0 to " + std::to_string(sweep->size() - 1) + " of the " + o.sweep + " sweep, found " + std::to_string(index));
  const TradeoffCase& c = (*sweep)[static_cast<std::size_t>(index)];
  const int threads = o.threads ? o.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  std::error_code ec;
  fs::create_directories(o.out, ec);
  if (ec) return internal_error(o.out, "cannot create the folder: " + ec.message());
  const double duration = o.default_duration > 0 ? o.default_duration : (o.sweep == "ci" ? 0.25 : 0.3);
  auto rows = c.problem == "default" ? run_default(o, c, index, threads, duration) : run_beam(c, index, threads);
  if (!rows) return rows.error();
  const std::string path = case_file(o.out, index, ".csv");
  std::ofstream csv(path, std::ios::trunc);
  csv << tradeoff_csv_header();
  for (const TradeoffRow& r : *rows) csv << tradeoff_csv_row(r);
  if (!csv) return internal_error(path, "write failed (disk full?)");
  return rows;
}

std::string tradeoff_csv_header() {
  return "case,problem,metric,integrator,mode,cfl,across,particles,reference,simulated_s,wall_s,cost,substeps_per_tick,value,expected,error,vs_explicit,note\n";
}

std::string tradeoff_csv_row(const TradeoffRow& r) {
  std::string note = r.note;
  std::replace(note.begin(), note.end(), ',', ';');
  std::replace(note.begin(), note.end(), '\n', ' ');
  return std::to_string(r.index) + "," + r.problem + "," + r.metric + "," + r.integrator + "," + r.mode + "," + number(r.cfl) + "," + std::to_string(r.across) + "," +
         std::to_string(r.particles) + "," + (r.reference ? "1" : "0") + "," + number(r.simulated_seconds) + "," + number(r.wall_seconds) + "," +
         number(r.cost) + "," + number(r.substeps_per_tick) + "," + number(r.value) + "," + number(r.expected) + "," + number(r.error) + "," +
         number(r.vs_explicit) + "," + note + "\n";
}

Expected<std::vector<TradeoffRow>> merge_tradeoff(const std::vector<std::string>& inputs, const std::string& out) {
  std::vector<std::string> files;
  for (const std::string& in : inputs) {
    std::error_code ec;
    if (fs::is_directory(in, ec)) {
      std::vector<std::string> found;
      for (const auto& e : fs::directory_iterator(in, ec)) {
        const std::string name = e.path().filename().string();
        if (name.starts_with("case_") && name.ends_with(".csv") && !name.ends_with("_probes.csv")) found.push_back(e.path().string());
      }
      std::sort(found.begin(), found.end());
      files.insert(files.end(), found.begin(), found.end());
    } else if (fs::is_regular_file(in, ec)) {
      files.push_back(in);
    } else {
      return bad_input(in, "", "no such case file or folder");
    }
  }
  if (files.empty()) return bad_input(inputs.empty() ? out : inputs.front(), "", "no case_NNNN.csv to merge");
  std::vector<TradeoffRow> rows;
  std::map<int, std::string> probes_of;  // case -> its probes file
  const std::vector<std::string> header = split_csv(tradeoff_csv_header().substr(0, tradeoff_csv_header().size() - 1));
  for (const std::string& f : files) {
    std::ifstream in(f);
    std::string line;
    if (!std::getline(in, line) || split_csv(line) != header) return bad_input(f, "", "not a tradeoff case file (its header differs)");
    for (int n = 2; std::getline(in, line); ++n) {
      if (line.empty()) continue;
      const auto v = split_csv(line);
      if (v.size() != header.size()) return bad_input(f, "line " + std::to_string(n), "expected " + std::to_string(header.size()) + " fields, found " + std::to_string(v.size()));
      TradeoffRow r;
      r.index = std::atoi(v[0].c_str()), r.problem = v[1], r.metric = v[2], r.integrator = v[3], r.mode = v[4], r.cfl = parse_number(v[5]);
      r.across = std::atoi(v[6].c_str()), r.particles = std::atoi(v[7].c_str()), r.reference = v[8] == "1";
      r.simulated_seconds = parse_number(v[9]), r.wall_seconds = parse_number(v[10]), r.cost = parse_number(v[11]);
      r.substeps_per_tick = parse_number(v[12]), r.value = parse_number(v[13]), r.expected = parse_number(v[14]);
      r.error = parse_number(v[15]), r.vs_explicit = parse_number(v[16]), r.note = v[17];
      rows.push_back(r);
      probes_of[r.index] = (fs::path(f).parent_path() / (fs::path(f).stem().string() + "_probes.csv")).string();
    }
  }
  std::stable_sort(rows.begin(), rows.end(), [](const TradeoffRow& a, const TradeoffRow& b) { return a.index < b.index; });
  // the default scene's errors, against the reference case
  for (TradeoffRow& r : rows) {
    if (!r.problem.starts_with("default_") || !std::isfinite(r.value)) continue;
    const auto ref = std::find_if(rows.begin(), rows.end(), [&](const TradeoffRow& x) { return x.reference && x.problem == r.problem; });
    if (ref == rows.end()) {
      r.note = "no reference case in the merge";
      continue;
    }
    r.expected = ref->value;
    if (r.problem == "default_grasper") {
      r.error = relative(r.value, r.expected);
    } else {
      auto a = read_probes(probes_of[r.index]);
      auto b = read_probes(probes_of[ref->index]);
      if (!a) return a.error();
      if (!b) return b.error();
      r.error = probe_error(*a, *b);
    }
  }
  // against the explicit integrator at the same problem and resolution, at its smallest CFL
  for (TradeoffRow& r : rows) {
    const TradeoffRow* best = nullptr;
    for (const TradeoffRow& x : rows)
      if (x.integrator == "velocity_verlet" && x.problem == r.problem && x.metric == r.metric && x.across == r.across && x.mode == r.mode &&
          std::isfinite(x.value) &&
          (!best || x.cfl < best->cfl))
        best = &x;
    r.vs_explicit = best && std::isfinite(r.value) ? relative(r.value, best->value) : kNaN;
  }
  std::error_code ec;
  fs::create_directories(out, ec);
  const std::string path = (fs::path(out) / "tradeoff.csv").string();
  std::ofstream csv(path, std::ios::trunc);
  csv << tradeoff_csv_header();
  for (const TradeoffRow& r : rows) csv << tradeoff_csv_row(r);
  if (!csv) return internal_error(path, "write failed (disk full?)");
  Status st = Ok{};
  plot(rows, (fs::path(out) / "tradeoff.png").string(), st);
  if (!st) return st.error();
  return rows;
}

}  // namespace lapsph
