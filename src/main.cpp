// The lapsph command line. Exit codes: 0 ok, 2 bad input, 1 internal failure.
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "lapsph/loop.h"
#include "lapsph/output.h"
#include "lapsph/report.h"
#include "lapsph/version.h"

namespace fs = std::filesystem;
using namespace lapsph;

namespace {

constexpr int kExitOk = 0, kExitInternal = 1, kExitBadInput = 2;

const char* kUsage = R"(lapsph - point-based laparoscopy simulator (SPH soft tissue, particle instruments)

usage:
  lapsph run SCENE [--out DIR] [--duration S] [--threads N] [--realtime]
      Run a scene. Outputs go to DIR (default out/<scene name>): probes.csv, particles.pvd with
      particles_NNNNNN.vtu, and summary.json, which is written last.
        --duration S   simulated seconds, overriding the scene's simulation.duration
        --threads N    worker threads (default: the number of cores); results are bit-identical
                       for every N
        --realtime     pace ticks against the wall clock and report missed deadlines
                       (default: as fast as possible)
  lapsph validate SCENE
      Check a scene and print what it would build: bodies, particle counts, time steps, stages.
  lapsph --version
  lapsph --help

exit codes: 0 ok, 2 bad input (the message names the file, the field and the reason), 1 internal failure
)";

int report_error(const Error& e) {
  std::cerr << "lapsph: error: " << e.what() << "\n";
  return e.kind == ErrorKind::kBadInput ? kExitBadInput : kExitInternal;
}

int usage_error(const std::string& what) {
  std::cerr << "lapsph: " << what << "\n(see lapsph --help)\n";
  return kExitBadInput;
}

struct RunArgs {
  std::string scene;
  std::string out;
  std::optional<double> duration;
  int threads = 0;
  bool realtime = false;
};

std::optional<RunArgs> parse_run_args(const std::vector<std::string>& a, bool allow_options, std::string& error) {
  RunArgs r;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const std::string& s = a[i];
    auto value = [&](const char* flag) -> std::optional<std::string> {
      if (i + 1 >= a.size()) { error = std::string(flag) + ": expected a value"; return std::nullopt; }
      return a[++i];
    };
    if (allow_options && s == "--out") {
      auto v = value("--out"); if (!v) return std::nullopt;
      r.out = *v;
    } else if (allow_options && s == "--duration") {
      auto v = value("--duration"); if (!v) return std::nullopt;
      double d = 0.0;
      auto res = std::from_chars(v->data(), v->data() + v->size(), d);
      if (res.ec != std::errc() || res.ptr != v->data() + v->size() || !(d > 0.0) || !std::isfinite(d)) {
        error = "--duration: expected a positive number of seconds, found '" + *v + "'";
        return std::nullopt;
      }
      r.duration = d;
    } else if (allow_options && s == "--threads") {
      auto v = value("--threads"); if (!v) return std::nullopt;
      int n = 0;
      auto res = std::from_chars(v->data(), v->data() + v->size(), n);
      if (res.ec != std::errc() || res.ptr != v->data() + v->size() || n < 1 || n > 256) {
        error = "--threads: expected an integer from 1 to 256, found '" + *v + "'";
        return std::nullopt;
      }
      r.threads = n;
    } else if (allow_options && s == "--realtime") {
      r.realtime = true;
    } else if (!s.empty() && s[0] == '-') {
      error = "unknown option '" + s + "'";
      return std::nullopt;
    } else if (r.scene.empty()) {
      r.scene = s;
    } else {
      error = "unexpected argument '" + s + "'";
      return std::nullopt;
    }
  }
  if (r.scene.empty()) { error = "expected a scene file"; return std::nullopt; }
  return r;
}

int cmd_validate(const RunArgs& args) {
  auto scene = load_scene(args.scene);
  if (!scene) return report_error(scene.error());
  auto model = build_model(*scene);
  if (!model) return report_error(model.error());
  std::cout << describe_model(*model) << "ok: " << args.scene << " is a valid scene\n";
  return kExitOk;
}

int cmd_run(const RunArgs& args) {
  auto scene = load_scene(args.scene);
  if (!scene) return report_error(scene.error());
  if (args.duration) scene->simulation.duration = *args.duration;
  auto built = build_model(*scene);
  if (!built) return report_error(built.error());
  const Model& model = *built;

  const std::string out = args.out.empty() ? (fs::path("out") / model.scene_name).string() : args.out;
  if (Status st = prepare_output_dir(out); !st) return report_error(st.error());

  const int threads = args.threads ? args.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  ThreadPool pool(threads);
  State state = initial_state(model, *scene);
  Scratch scratch = make_scratch(model);

  std::vector<RunObserver*> observers;
  SummaryInfo info{kVersion, threads, {}};
  std::unique_ptr<ProbeCsvWriter> probes;
  if (model.stage_built("probe_output")) {
    auto w = ProbeCsvWriter::open(model, (fs::path(out) / "probes.csv").string());
    if (!w) return report_error(w.error());
    probes = std::move(w.value());
    observers.push_back(probes.get());
    info.outputs.push_back("probes.csv");
  }
  std::optional<VtkSeriesWriter> vtk;
  if (model.stage_built("particle_output")) {
    vtk.emplace(out, "particles");
    observers.push_back(&*vtk);
  }

  std::cout << "lapsph " << kVersion << ": running " << model.scene_name << ": " << model.particle_count()
            << " particles, " << model.ticks_total << " ticks, " << threads << " thread(s)"
            << (args.realtime ? ", real time" : "") << "\n";
  SteadyClock clock;
  RunReport report = run_loop(model, state, scratch, pool, {model.ticks_total, args.realtime}, clock, observers);
  probes.reset();  // flush and close probes.csv before the summary says the run is done

  if (vtk) {
    if (Status st = vtk->finish(); !st) return report_error(st.error());
    info.outputs.push_back("particles.pvd");
    for (const std::string& f : vtk->files()) info.outputs.push_back(f);
  }
  info.outputs.push_back("summary.json");
  if (Status st = write_summary((fs::path(out) / "summary.json").string(), model, report, info); !st)
    return report_error(st.error());

  const PacingReport& p = report.pacing;
  std::printf("%s: %lld ticks, %lld frames in %.3f s wall (%.0f ticks/s, target %.0f)\n",
              report.completed ? "completed" : "FAILED", static_cast<long long>(report.ticks),
              static_cast<long long>(report.frames), p.wall_seconds, p.achieved_tick_rate, p.target_tick_rate);
  if (p.realtime)
    std::printf("real time: %lld of %lld deadlines missed, worst %.3f ms late; frames %.1f/s (target %.1f)\n",
                static_cast<long long>(p.deadlines_missed), static_cast<long long>(report.ticks), 1e3 * p.worst_lateness,
                p.achieved_frame_rate, p.target_frame_rate);
  std::printf("state hash %016llx; outputs in %s\n", static_cast<unsigned long long>(report.final_hash), out.c_str());
  for (const std::string& w : model.warnings) std::cerr << "lapsph: warning: " << w << "\n";
  if (!report.completed) {
    std::cerr << "lapsph: error: " << model.scene_file << ": " << report.failure << "\n";
    return report.failure_is_bad_input ? kExitBadInput : kExitInternal;
  }
  return kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    std::vector<std::string> args(argv + 1, argv + argc);
    if (args.empty()) return usage_error("expected a command: run, validate, --help or --version");
    const std::string cmd = args[0];
    args.erase(args.begin());
    if (cmd == "--help" || cmd == "-h" || cmd == "help") { std::cout << kUsage; return kExitOk; }
    if (cmd == "--version") { std::cout << "lapsph " << kVersion << "\n"; return kExitOk; }
    if (cmd != "run" && cmd != "validate") return usage_error("unknown command '" + cmd + "'");
    std::string error;
    auto parsed = parse_run_args(args, cmd == "run", error);
    if (!parsed) return usage_error(cmd + ": " + error);
    return cmd == "run" ? cmd_run(*parsed) : cmd_validate(*parsed);
  } catch (const std::bad_alloc&) {
    std::cerr << "lapsph: error: out of memory\n";
    return kExitInternal;
  } catch (const std::exception& e) {
    std::cerr << "lapsph: internal error: " << e.what() << "\n";
    return kExitInternal;
  }
}
