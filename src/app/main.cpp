// The lapsph command line. Exit codes: 0 ok, 2 bad input, 1 internal failure.
#include <array>
#include <charconv>
#include <chrono>
#include <memory>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "lapsph/app/haptics.h"
#include "lapsph/app/output.h"
#include "lapsph/app/progress.h"
#include "lapsph/app/instructor_report.h"
#include "lapsph/app/report.h"
#include "lapsph/app/scene_json.h"
#include "lapsph/app/session.h"
#include "lapsph/app/tradeoff.h"
#include "lapsph/organ/prepare.h"
#include "lapsph/render/image.h"
#include "lapsph/version.h"

namespace fs = std::filesystem;
using namespace lapsph;

namespace {

constexpr int kExitOk = 0, kExitInternal = 1, kExitBadInput = 2;

const char* kUsage = R"(lapsph - point-based laparoscopy simulator (SPH soft tissue, particle instruments)

usage:
  lapsph run SCENE [--out DIR] [--duration S] [--threads N] [--realtime [--catch-up]]
      Run a scene. Outputs go to DIR (default out/<scene name>): probes.csv, particles.pvd with
      particles_NNNNNN.vtu, and summary.json, which is written last.
        --duration S   simulated seconds, overriding the scene's simulation.duration
        --threads N    worker threads (default: the number of cores); results are bit-identical
                       for every N
        --realtime     pace ticks against the wall clock and report missed deadlines
                       (default: as fast as possible). A tick that overruns its period makes the
                       next due at the end of the period under way: the periods it overran are
                       skipped (missed, and the simulation falls behind the wall clock by them)
        --catch-up     with --realtime: after an overrun, run the ticks back to back until the
                       schedule is caught up instead (each of them late until then)
        --resolution WxH   rendered frame size, overriding render.width and render.height
        --replay FILE  drive the instruments from a recording (a run's instruments.csv) instead of
                       the scene's keyframes; a recording cut off mid-row replays to its last whole tick
        --device igtl:PORT   drive the instruments live from an OpenIGTLink client (3D Slicer, PLUS):
                       TRANSFORM (or TDATA, QTDATA) messages named after an instrument give its pose,
                       STRING messages its jaw opening in degrees; each tick's device force goes back
                       as a SENSOR message. Runs in real time; recorded in instruments.csv, it replays
                       bit for bit. igtl:localhost:PORT listens on the loopback interface only
        --camera EX,EY,EZ,TX,TY,TZ   render through a free camera at eye E looking at target T (m,
                       patient frame) instead of the scene's camera, lit from the eye: to watch a
                       replay from another viewpoint (turns rendering on if the scene had none)
      A scene with instruments also writes instruments.csv: controls, contact and haptic force.
  lapsph mask-study SCENE [--out DIR] [--threads N] [--from S] [--duration S]
      Run a scene with an instrument twice, with and without the pressure mask (eq. 11), and compare
      the first instrument's contact force: prints its roughness (total variation per second, from
      S seconds on) and writes mask_study.csv and mask_study.png to DIR (default out/mask_study).
  lapsph tradeoff [--sweep ci|full] [--out DIR] [--threads N] [--scene FILE] [--duration S] [--index N | --list]
  lapsph tradeoff --merge PATH... [--out DIR]
      Measure the speed-accuracy trade: reference problems with known answers (cantilever, elastica,
      first bending frequency, the default scene's probes and grasper against its fine explicit run)
      over resolution x integrator x CFL x mode (default or accurate). Each case writes
      DIR/case_NNNN.csv (default out/tradeoff): error, wall seconds per simulated second,
      particles. Without --index every case runs, then
      the merge writes DIR/tradeoff.csv and the Pareto plot DIR/tradeoff.png.
        --index N      run case N alone ($SLURM_ARRAY_TASK_ID when set and --index is not given),
                       so that a job array or GNU parallel spreads a sweep over machines
        --list         print the sweep's cases and their indices
        --merge PATH   collect case files (or folders of them) into DIR/tradeoff.csv and .png
        --scene FILE   the default scene (default assets/scenes/default.json); --duration S its length
  lapsph validate SCENE
      Check a scene and print what it would build: bodies, particle counts, time steps, stages.
  lapsph prepare SOURCE --out MODEL.lapm SELECTION SAMPLING [SURFACE]
      Turn a CT or label map (.nii, .nii.gz, .nrrd, .nhdr, .mhd, .mha, or a DICOM folder) or a closed
      mesh (.stl, .obj, .ply, .gltf, .glb, .off) into a model file that scenes reference with
      "model": particles, volumes, display surface, skin weights, and the source and parameters.
        selection (a CT or label map; a mesh needs none):
          --label N                  the voxels of label N
          --window LO HI             voxels with LO <= value <= HI (HU for CT) ...
          --component largest|all|seed   ... then one 6-connected component (default largest)
          --seed X Y Z               the component holding this point (m, RAS patient frame)
          --series UID               a DICOM folder's series (SeriesInstanceUID)
          --allow-gaps               a DICOM series' missing slices filled by linear interpolation
                                     (else refused, naming the slice after the gap)
          --opening R, --closing R   morphological clean-up, radius in voxels
          --scale S                  mesh units to m (default 0.001: files in mm)
          --voxel M                  mesh voxelisation edge in m (default spacing / 4)
        sampling: --particles N (a target count) or --spacing M; --near-surface refines the
          surface layer (8x density); --lattice-anchor X Y Z (m) puts faces of the lattice's cells
          on the three axis planes through the point (default: the lattice centred on the organ)
        surface: --smoothing K (Taubin iterations, default 10), --blur S (Gaussian sigma on the
                 mask before extraction, voxels, default 1; 0: binary), --triangles T (decimate to T)
      A progress bar is drawn when stderr is a terminal.
  lapsph compare A.png B.png [--threshold T] [--max-abs N] [--max-fraction F] [--min-psnr DB]
                 [--min-ssim S] [--diff DIFF.png]
      Compare two images: prints max-abs-diff, the fraction of pixels differing by more than T (default
      0), PSNR and SSIM; writes |A - B| (x4) to DIFF.png; exits 3 when a given bound is exceeded.
  lapsph report RUN_DIR [--compare OTHER_RUN_DIR] [--out report.html]
      The instructor's report on a run of a scene with a task (its score.json, task.csv and frames):
      one self-contained HTML page (default RUN_DIR/report.html) and a PNG of the same figures beside
      it: the result and its reason, the metrics (beside OTHER_RUN_DIR's, for example an expert's),
      tissue force and damage over time, the tip's path over the scope view, and the frame at each goal.
  lapsph --version
  lapsph --help

exit codes: 0 ok, 2 bad input (the message names the file, the field and the reason), 1 internal failure,
            3 images differ beyond the given bounds (compare)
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
  bool catch_up = false;
  int width = 0, height = 0;  // --resolution overrides render.width/height
  std::string replay;         // --replay FILE: instruments from a recording
  std::string device;         // --device igtl:PORT: a live instrument
  std::optional<std::array<double, 6>> camera;  // --camera: a free camera's eye and target, m
  double from = 0.0;          // mask-study --from S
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
      if (v->empty()) { error = "--out: expected a folder, found an empty name"; return std::nullopt; }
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
    } else if (allow_options && s == "--resolution") {
      auto v = value("--resolution"); if (!v) return std::nullopt;
      int w = 0, h = 0;
      const auto x = v->find('x');
      bool ok = x != std::string::npos;
      if (ok) {
        auto a = std::from_chars(v->data(), v->data() + x, w);
        auto b = std::from_chars(v->data() + x + 1, v->data() + v->size(), h);
        ok = a.ec == std::errc() && a.ptr == v->data() + x && b.ec == std::errc() && b.ptr == v->data() + v->size();
      }
      if (!ok || w < 1 || h < 1 || w > 8192 || h > 8192) {
        error = "--resolution: expected WIDTHxHEIGHT with each from 1 to 8192 pixels, found '" + *v + "'";
        return std::nullopt;
      }
      r.width = w, r.height = h;
    } else if (allow_options && s == "--replay") {
      auto v = value("--replay"); if (!v) return std::nullopt;
      r.replay = *v;
    } else if (allow_options && s == "--device") {
      auto v = value("--device"); if (!v) return std::nullopt;
      r.device = *v;
    } else if (allow_options && s == "--camera") {
      auto v = value("--camera"); if (!v) return std::nullopt;
      std::array<double, 6> x{};
      const char* p = v->data();
      const char* end = v->data() + v->size();
      bool ok = true;
      for (std::size_t k = 0; k < 6 && ok; ++k) {
        auto res = std::from_chars(p, end, x[k]);
        ok = res.ec == std::errc() && std::isfinite(x[k]) && (k == 5 ? res.ptr == end : res.ptr < end && *res.ptr == ',');
        p = res.ptr + 1;
      }
      if (ok) ok = (Vec3(x[0], x[1], x[2]) - Vec3(x[3], x[4], x[5])).norm() > 0;
      if (!ok) {
        error = "--camera: expected EX,EY,EZ,TX,TY,TZ (an eye and a different target, m), found '" + *v + "'";
        return std::nullopt;
      }
      r.camera = x;
    } else if (allow_options && s == "--from") {
      auto v = value("--from"); if (!v) return std::nullopt;
      auto res = std::from_chars(v->data(), v->data() + v->size(), r.from);
      if (res.ec != std::errc() || res.ptr != v->data() + v->size() || !(r.from >= 0.0)) {
        error = "--from: expected a non-negative number of seconds, found '" + *v + "'";
        return std::nullopt;
      }
    } else if (allow_options && s == "--realtime") {
      r.realtime = true;
    } else if (allow_options && s == "--catch-up") {
      r.catch_up = true;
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
  if (r.catch_up && !r.realtime && r.device.empty()) { error = "--catch-up: it sets how --realtime paces; give --realtime too"; return std::nullopt; }
  return r;
}

int cmd_validate(const RunArgs& args) {
  auto built = load_and_build(args.scene, nullptr);
  if (!built) return report_error(built.error());
  std::cout << describe_model(*built) << "ok: " << args.scene << " is a valid scene\n";
  return kExitOk;
}

int cmd_run(const RunArgs& args) {
  SessionOptions o;
  o.scene = args.scene, o.out = args.out, o.duration = args.duration, o.threads = args.threads, o.realtime = args.realtime;
  o.catch_up = args.catch_up;
  o.width = args.width, o.height = args.height, o.replay = args.replay, o.camera = args.camera;
  o.device = args.device;
  auto session = run_session(o, std::cout, std::cerr);
  if (!session) return report_error(session.error());
  const RunReport& report = session->report;
  if (!report.ended_early.empty()) std::cout << "ended early: " << report.ended_early << "\n";
  const PacingReport& p = report.pacing;
  std::printf("%s: %lld ticks, %lld frames in %.3f s wall (%.0f ticks/s, target %.0f)\n",
              report.completed ? "completed" : "FAILED", static_cast<long long>(report.ticks),
              static_cast<long long>(report.frames), p.wall_seconds, p.achieved_tick_rate, p.target_tick_rate);
  if (p.realtime)
    std::printf("real time: %lld of %lld deadlines missed (%s: %lld periods skipped), worst %.3f ms late; frames %.1f/s (target %.1f); "
                "a tick busy %.2f ms (median), %.2f ms (99th percentile), %.2f ms at most\n",
                static_cast<long long>(p.deadlines_missed), static_cast<long long>(report.ticks + p.periods_skipped),
                p.catch_up ? "catching up" : "skipping", static_cast<long long>(p.periods_skipped), 1e3 * p.worst_lateness,
                p.achieved_frame_rate, p.target_frame_rate, 1e3 * p.tick_busy_median, 1e3 * p.tick_busy_p99, 1e3 * p.tick_busy_max);
  if (const auto& score = session->score)
    std::printf("task %s: %s%s%s: %s\n", score->task.c_str(), score->passed ? "passed" : "FAILED", score->passed ? "" : " - ",
                score->reason.c_str(), score->message.c_str());
  std::printf("state hash %016llx; outputs in %s\n", static_cast<unsigned long long>(report.final_hash), session->out.c_str());
  for (const std::string& w : session->warnings) std::cerr << "lapsph: warning: " << w << "\n";
  if (!report.completed) {
    std::cerr << "lapsph: error: " << args.scene << ": " << report.failure << "\n";
    return report.failure_is_bad_input ? kExitBadInput : kExitInternal;
  }
  return kExitOk;
}

bool parse_double(const std::string& flag, const std::string& text, double& out, std::string& error) {
  auto res = std::from_chars(text.data(), text.data() + text.size(), out);
  if (res.ec != std::errc() || res.ptr != text.data() + text.size() || !std::isfinite(out)) {
    error = flag + ": expected a number, found '" + text + "'";
    return false;
  }
  return true;
}

bool is_mesh_file(const std::string& path) {
  std::string ext = fs::path(path).extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext == ".stl" || ext == ".obj" || ext == ".ply" || ext == ".gltf" || ext == ".glb" || ext == ".off" || ext == ".dae" || ext == ".fbx";
}

int cmd_prepare(const std::vector<std::string>& a) {
  OrganRecipe r;
  std::string out, error;
  std::optional<std::string> component;
  bool has_seed = false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const std::string& s = a[i];
    auto values = [&](std::size_t n, double* into) {
      if (i + n >= a.size()) { error = s + ": expected " + std::to_string(n) + " value(s)"; return false; }
      for (std::size_t k = 0; k < n; ++k)
        if (!parse_double(s, a[++i], into[k], error)) return false;
      return true;
    };
    auto whole = [&](double lo, double hi, long long& into) {
      double x = 0;
      if (!values(1, &x)) return false;
      if (x != std::floor(x) || x < lo || x > hi) { error = s + ": expected a whole number from " + std::to_string(static_cast<long long>(lo)) + " to " + std::to_string(static_cast<long long>(hi)) + ", found '" + a[i] + "'"; return false; }
      into = static_cast<long long>(x);
      return true;
    };
    long long n = 0;
    double x[3] = {0, 0, 0};
    if (s == "--out" || s == "-o") {
      if (i + 1 >= a.size()) return usage_error("prepare: --out: expected a file");
      out = a[++i];
    } else if (s == "--label") {
      if (!whole(0, 1e6, n)) return usage_error("prepare: " + error);
      r.source.label = static_cast<int>(n);
    } else if (s == "--window") {
      if (!values(2, x)) return usage_error("prepare: " + error);
      if (!(x[0] <= x[1])) return usage_error("prepare: --window: expected LO <= HI");
      WindowSelection w;
      w.lo = x[0], w.hi = x[1];
      r.source.window = w;
    } else if (s == "--component") {
      if (i + 1 >= a.size()) return usage_error("prepare: --component: expected largest, all or seed");
      component = a[++i];
    } else if (s == "--seed") {
      if (!values(3, x)) return usage_error("prepare: " + error);
      has_seed = true;
      if (!r.source.window) r.source.window = WindowSelection{};
      r.source.window->seed = Vec3(x[0], x[1], x[2]);
    } else if (s == "--lattice-anchor") {
      if (!values(3, x)) return usage_error("prepare: " + error);
      r.lattice_anchor = Vec3(x[0], x[1], x[2]);
    } else if (s == "--allow-gaps") {
      r.source.allow_gaps = true;
    } else if (s == "--series") {
      if (i + 1 >= a.size()) return usage_error("prepare: --series: expected a SeriesInstanceUID");
      r.source.series = a[++i];
    } else if (s == "--opening" || s == "--closing") {
      if (!whole(0, 50, n)) return usage_error("prepare: " + error);
      (s == "--opening" ? r.source.opening : r.source.closing) = static_cast<int>(n);
    } else if (s == "--scale" || s == "--voxel" || s == "--spacing") {
      if (!values(1, x)) return usage_error("prepare: " + error);
      if (!(x[0] > 0)) return usage_error("prepare: " + s + ": expected a positive number, found '" + a[i] + "'");
      (s == "--scale" ? r.source.mesh_scale : s == "--voxel" ? r.source.voxel : r.spacing) = x[0];
    } else if (s == "--particles") {
      if (!whole(1, 2e9, n)) return usage_error("prepare: " + error);
      r.particles = n;
    } else if (s == "--near-surface") {
      r.near_surface = true;
    } else if (s == "--smoothing") {
      if (!whole(0, 1000, n)) return usage_error("prepare: " + error);
      r.smoothing = static_cast<int>(n);
    } else if (s == "--blur") {
      if (!values(1, x)) return usage_error("prepare: " + error);
      if (!(x[0] >= 0 && x[0] <= 10)) return usage_error("prepare: --blur: expected a sigma from 0 to 10 voxels, found '" + a[i] + "'");
      r.blur_voxels = x[0];
    } else if (s == "--triangles") {
      if (!whole(8, 1e8, n)) return usage_error("prepare: " + error);
      r.triangles = n;
    } else if (!s.empty() && s[0] == '-') {
      return usage_error("prepare: unknown option '" + s + "'");
    } else if (r.source.file.empty()) {
      r.source.file = s;
    } else {
      return usage_error("prepare: unexpected argument '" + s + "'");
    }
  }
  if (r.source.file.empty()) return usage_error("prepare: expected a CT, label map, DICOM folder or mesh");
  if (out.empty()) return usage_error("prepare: expected --out MODEL.lapm");
  if ((r.spacing > 0) == (r.particles > 0)) return usage_error("prepare: expected exactly one of --particles N or --spacing M");
  r.source.kind = is_mesh_file(r.source.file) ? OrganSource::kMesh : OrganSource::kVolume;
  if (r.source.kind == OrganSource::kVolume) {
    if (r.source.label.has_value() == r.source.window.has_value())
      return usage_error("prepare: a volume needs exactly one of --label N or --window LO HI");
    if (r.source.window) {
      const std::string c = component.value_or(has_seed ? "seed" : "largest");
      if (c != "largest" && c != "all" && c != "seed") return usage_error("prepare: --component: expected largest, all or seed, found '" + c + "'");
      r.source.window->component = c == "all" ? WindowSelection::kAll : c == "seed" ? WindowSelection::kSeed : WindowSelection::kLargest;
      if ((r.source.window->component == WindowSelection::kSeed) != has_seed)
        return usage_error("prepare: --component seed and --seed X Y Z go together");
    }
  } else if (r.source.label || r.source.window || r.source.opening || r.source.closing || !r.source.series.empty() || r.source.allow_gaps) {
    return usage_error("prepare: --label, --window, --series, --allow-gaps, --opening and --closing apply to volumes, not meshes");
  }

  const auto start = std::chrono::steady_clock::now();
  ProgressBar bar(stderr, "preparing " + fs::path(r.source.file).filename().string());
  auto organ = prepare_organ(r, "lapsph prepare", "", [&](const std::string& stage, double f) { bar.update(stage, f); });
  bar.finish();
  if (!organ) return report_error(organ.error());
  for (const std::string& note : organ->notes) std::fprintf(stderr, "lapsph: warning: %s\n", note.c_str());
  if (Status st = write_prepared(out, *organ); !st) return report_error(st.error());
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  double sampled = 0;
  for (double v : organ->volumes) sampled += v;
  std::printf("organ: %lld voxels, %.1f mL\n", static_cast<long long>(organ->organ_voxels), organ->organ_volume * 1e6);
  std::printf("particles: %zu at %.2f mm%s, volumes sum to %.1f mL (%+.2f %%)\n", organ->points.size(), organ->spacing * 1e3,
              r.near_surface ? " (refined near the surface)" : "", sampled * 1e6, 100 * (sampled / organ->organ_volume - 1));
  std::printf("surface: %zu vertices, %zu triangles, %lld open or flipped edges, encloses %.1f mL\n", organ->surface.vertices.size(),
              organ->surface.triangles.size(), static_cast<long long>(organ->surface.open_or_inconsistent_edges()),
              organ->surface.enclosed_volume() * 1e6);
  std::printf("skin weights: %zu weights, %d vertices bound to their nearest particles (none within h = %.2f mm)\n",
              organ->skin.weight.size(), organ->skin.fallback_vertices, organ->skin_h * 1e3);
  std::printf("wrote %s in %.2f s\n", out.c_str(), seconds);
  return kExitOk;
}

int cmd_compare(const std::vector<std::string>& a) {
  std::vector<std::string> files;
  std::string diff_path, error;
  double threshold = 0, max_abs = -1, max_fraction = -1, min_psnr = -1, min_ssim = -2;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const std::string& s = a[i];
    auto number = [&](double& into) {
      if (i + 1 >= a.size()) { error = s + ": expected a value"; return false; }
      return parse_double(s, a[++i], into, error);
    };
    if (s == "--diff") {
      if (i + 1 >= a.size()) return usage_error("compare: --diff: expected a file");
      diff_path = a[++i];
    } else if (s == "--threshold" || s == "--max-abs" || s == "--max-fraction" || s == "--min-psnr" || s == "--min-ssim") {
      double& into = s == "--threshold" ? threshold : s == "--max-abs" ? max_abs : s == "--max-fraction" ? max_fraction : s == "--min-psnr" ? min_psnr : min_ssim;
      if (!number(into)) return usage_error("compare: " + error);
    } else if (!s.empty() && s[0] == '-') {
      return usage_error("compare: unknown option '" + s + "'");
    } else {
      files.push_back(s);
    }
  }
  if (files.size() != 2) return usage_error("compare: expected two images, A.png and B.png");
  auto A = read_png(files[0]);
  if (!A) return report_error(A.error());
  auto B = read_png(files[1]);
  if (!B) return report_error(B.error());
  auto d = compare_images(*A, *B, static_cast<int>(threshold));
  if (!d) return report_error(bad_input(files[1], "", d.error().message));
  std::printf("max_abs_diff %d\nfraction_differing %.6f\npsnr_db %s\nssim %.6f\n", d->max_abs, d->fraction_differing,
              std::isinf(d->psnr_db) ? "inf" : std::to_string(d->psnr_db).c_str(), d->ssim);
  if (!diff_path.empty())
    if (Status st = write_png(diff_path, d->diff); !st) return report_error(st.error());
  std::vector<std::string> over;
  if (max_abs >= 0 && d->max_abs > max_abs) over.push_back("max_abs_diff " + std::to_string(d->max_abs) + " > " + std::to_string(static_cast<int>(max_abs)));
  if (max_fraction >= 0 && d->fraction_differing > max_fraction) over.push_back("fraction_differing " + std::to_string(d->fraction_differing) + " > " + std::to_string(max_fraction));
  if (min_psnr >= 0 && d->psnr_db < min_psnr) over.push_back("psnr_db " + std::to_string(d->psnr_db) + " < " + std::to_string(min_psnr));
  if (min_ssim > -2 && d->ssim < min_ssim) over.push_back("ssim " + std::to_string(d->ssim) + " < " + std::to_string(min_ssim));
  for (const std::string& o : over) std::fprintf(stderr, "lapsph: compare: %s\n", o.c_str());
  return over.empty() ? kExitOk : 3;
}

void print_tradeoff(const std::vector<TradeoffRow>& rows) {
  std::printf("| case | problem | metric | integrator | CFL | across | particles | cost (wall s / sim s) | substeps/tick | error | vs explicit | note |\n");
  std::printf("| ---: | --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |\n");
  auto pct = [](double v) { return std::isfinite(v) ? std::to_string(100 * v).substr(0, 6) + " %" : std::string("-"); };
  for (const TradeoffRow& r : rows)
    std::printf("| %d | %s | %s | %s | %.2g | %d | %d | %.3g | %.3g | %s | %s | %s |\n", r.index, r.problem.c_str(), r.metric.c_str(), r.integrator.c_str(),
                r.cfl, r.across, r.particles, r.cost, r.substeps_per_tick, pct(r.error).c_str(), pct(r.vs_explicit).c_str(), r.note.c_str());
}

int cmd_tradeoff(const std::vector<std::string>& a) {
  TradeoffOptions o;
  std::optional<int> index;
  bool list = false, merge = false;
  std::vector<std::string> merge_inputs;
  std::string error;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const std::string& s = a[i];
    auto value = [&]() -> std::optional<std::string> {
      if (i + 1 >= a.size()) return std::nullopt;
      return a[++i];
    };
    if (s == "--sweep" || s == "--out" || s == "--scene") {
      auto v = value();
      if (!v) return usage_error("tradeoff: " + s + ": expected a value");
      (s == "--sweep" ? o.sweep : s == "--out" ? o.out : o.scene) = *v;
    } else if (s == "--threads" || s == "--index") {
      auto v = value();
      int n = -1;
      if (!v || std::from_chars(v->data(), v->data() + v->size(), n).ptr != v->data() + v->size() || n < 0 || (s == "--threads" && n < 1))
        return usage_error("tradeoff: " + s + ": expected a " + (s == "--threads" ? "positive" : "non-negative") + " whole number");
      if (s == "--threads") o.threads = n;
      else index = n;
    } else if (s == "--duration") {
      auto v = value();
      if (!v || !parse_double(s, *v, o.default_duration, error) || !(o.default_duration > 0)) return usage_error("tradeoff: --duration: expected a positive number of seconds");
    } else if (s == "--list") {
      list = true;
    } else if (s == "--merge") {
      merge = true;
    } else if (merge && !s.empty() && s[0] != '-') {
      merge_inputs.push_back(s);
    } else {
      return usage_error("tradeoff: unknown option '" + s + "'");
    }
  }
  if (merge) {
    if (merge_inputs.empty()) return usage_error("tradeoff: --merge: expected case files or folders");
    auto rows = merge_tradeoff(merge_inputs, o.out);
    if (!rows) return report_error(rows.error());
    print_tradeoff(*rows);
    std::printf("wrote %s/tradeoff.csv and tradeoff.png\n", o.out.c_str());
    return kExitOk;
  }
  auto sweep = tradeoff_sweep(o.sweep);
  if (!sweep) return report_error(sweep.error());
  if (list) {
    for (std::size_t k = 0; k < sweep->size(); ++k) {
      const TradeoffCase& c = (*sweep)[k];
      std::printf("%zu %s across=%d %s cfl=%g%s%s\n", k, c.problem.c_str(), c.across, c.integrator.c_str(), c.cfl, c.accurate ? " accurate" : "",
                  c.reference ? " (reference)" : "");
    }
    return kExitOk;
  }
  if (const char* slurm = std::getenv("SLURM_ARRAY_TASK_ID"); !index && slurm && *slurm) {
    int n = -1;
    const std::string v = slurm;
    if (std::from_chars(v.data(), v.data() + v.size(), n).ptr != v.data() + v.size() || n < 0)
      return usage_error("tradeoff: SLURM_ARRAY_TASK_ID: expected a non-negative whole number, found '" + v + "'");
    index = n;
  }
  if (index) {
    auto rows = run_tradeoff_case(o, *index);
    if (!rows) return report_error(rows.error());
    print_tradeoff(*rows);
    return kExitOk;
  }
  for (std::size_t k = 0; k < sweep->size(); ++k) {
    std::fprintf(stderr, "tradeoff: case %zu of %zu\n", k + 1, sweep->size());
    auto rows = run_tradeoff_case(o, static_cast<int>(k));
    if (!rows) return report_error(rows.error());
  }
  auto rows = merge_tradeoff({o.out}, o.out);
  if (!rows) return report_error(rows.error());
  print_tradeoff(*rows);
  std::printf("wrote %s/tradeoff.csv and tradeoff.png\n", o.out.c_str());
  return kExitOk;
}

int cmd_mask_study(const RunArgs& args) {
  auto scene = load_scene(args.scene);
  if (!scene) return report_error(scene.error());
  if (args.duration) scene->simulation.duration = *args.duration;
  const std::string out = args.out.empty() ? "out/mask_study" : args.out;
  if (Status st = prepare_output_dir(out); !st) return report_error(st.error());
  const int threads = args.threads ? args.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  auto study = run_mask_study(*scene, threads, args.from);
  if (!study) return report_error(study.error());
  if (Status st = write_mask_study(out, scene->name, *study); !st) return report_error(st.error());
  std::printf("contact force of %s from %.3f s on:\n", scene->instruments[0].name.c_str(), study->from);
  std::printf("  with the pressure mask:    roughness %.4f N/s, mean |F| %.4f N\n", study->roughness_with, study->mean_with);
  std::printf("  without the pressure mask: roughness %.4f N/s, mean |F| %.4f N\n", study->roughness_without, study->mean_without);
  std::printf("  ratio %.2f; wrote %s/mask_study.csv and mask_study.png\n", study->roughness_without / study->roughness_with, out.c_str());
  return kExitOk;
}

int cmd_report(const std::vector<std::string>& a) {
  ReportOptions o;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const std::string& s = a[i];
    if (s == "--compare" || s == "--out") {
      if (i + 1 >= a.size() || a[i + 1].empty()) return usage_error("report: " + s + ": expected a " + (s == "--out" ? "file" : "run folder"));
      (s == "--out" ? o.out : o.compare) = a[++i];
    } else if (!s.empty() && s[0] == '-') {
      return usage_error("report: unknown option '" + s + "'");
    } else if (o.run.empty()) {
      o.run = s;
    } else {
      return usage_error("report: expected one run folder, found a second, '" + s + "'");
    }
  }
  if (o.run.empty()) return usage_error("report: expected a run folder (a run's --out)");
  auto files = write_report(o);
  if (!files) return report_error(files.error());
  std::printf("wrote %s (%d figures) and %s\n", files->html.c_str(), files->images, files->png.c_str());
  return kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    std::vector<std::string> args(argv + 1, argv + argc);
    if (args.empty()) return usage_error("expected a command: run, validate, prepare, --help or --version");
    const std::string cmd = args[0];
    args.erase(args.begin());
    if (cmd == "--help" || cmd == "-h" || cmd == "help") { std::cout << kUsage; return kExitOk; }
    if (cmd == "--version") { std::cout << "lapsph " << kVersion << "\n"; return kExitOk; }
    if (cmd == "prepare") return cmd_prepare(args);
    if (cmd == "compare") return cmd_compare(args);
    if (cmd == "tradeoff") return cmd_tradeoff(args);
    if (cmd == "report") return cmd_report(args);
    if (cmd != "run" && cmd != "validate" && cmd != "mask-study") return usage_error("unknown command '" + cmd + "'");
    std::string error;
    auto parsed = parse_run_args(args, cmd != "validate", error);
    if (!parsed) return usage_error(cmd + ": " + error);
    if (cmd == "mask-study") return cmd_mask_study(*parsed);
    return cmd == "run" ? cmd_run(*parsed) : cmd_validate(*parsed);
  } catch (const std::bad_alloc&) {
    std::cerr << "lapsph: error: out of memory\n";
    return kExitInternal;
  } catch (const std::exception& e) {
    std::cerr << "lapsph: internal error: " << e.what() << "\n";
    return kExitInternal;
  }
}
