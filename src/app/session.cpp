// A session: what `lapsph run` wires (see include/lapsph/app/session.h).
#include "lapsph/app/session.h"

#include "lapsph/app/igtl_device.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string_view>
#include <thread>

#include "lapsph/app/haptics.h"
#include "lapsph/app/output.h"
#include "lapsph/app/progress.h"
#include "lapsph/app/scene_json.h"
#include "lapsph/app/task.h"
#include "lapsph/engine/step.h"
#include "lapsph/render/image.h"
#include "lapsph/render/render.h"
#include "lapsph/version.h"

namespace fs = std::filesystem;

namespace lapsph {
namespace {

// Draws one progress bar per organ while a scene's organs are prepared.
struct OrganProgress {
  std::unique_ptr<ProgressBar> bar;
  std::string body;
  void operator()(const std::string& name, const std::string& stage, double fraction) {
    if (!bar || name != body) bar = std::make_unique<ProgressBar>(stderr, "preparing " + name), body = name;
    bar->update(stage, fraction);
    if (fraction >= 1.0) bar.reset();
  }
};

// The scene as the options change it: duration, resolution, and a free camera for replay, lit from
// the eye and reaching the target at half strength or more. The free camera only draws the frames:
// the scene's laparoscope stays what a task's view goals judge.
void apply_overrides(const SessionOptions& o, SceneDesc& scene) {
  if (o.duration) scene.simulation.duration = *o.duration;
  if (o.width) scene.render.width = o.width, scene.render.height = o.height;
  if (!o.camera) return;
  const auto& x = *o.camera;
  CameraDesc c = scene.render.camera;
  c.kind = CameraDesc::kFree;
  c.eye = Vec3(x[0], x[1], x[2]), c.target = Vec3(x[3], x[4], x[5]);
  const Vec3 forward = (c.target - c.eye).normalized();
  if ((c.up - c.up.dot(forward) * forward).norm() < 1e-3 * c.up.norm())
    c.up = std::abs(forward.z()) < 0.9 ? Vec3::UnitZ() : Vec3::UnitY();
  c.light_range = std::max(c.light_range, (c.target - c.eye).norm());
  if (!scene.render.enabled) scene.render.camera = c;  // the scene has no laparoscope of its own
  scene.render.enabled = true;
  scene.render.viewer = c;
}

}  // namespace

Expected<BuiltScene> load_and_build(const std::string& scene_file, const SessionOptions* overrides) {
  auto scene = load_scene(scene_file);
  if (!scene) return scene.error();
  if (overrides) apply_overrides(*overrides, *scene);
  OrganProgress progress;
  BuildLimits limits;
  limits.progress = [&progress](const std::string& name, const std::string& stage, double f) {
    progress(name, stage, f);
  };
  return build_scene(*scene, limits);
}

Expected<SessionResult> run_session(const SessionOptions& options, std::ostream& log, std::ostream& warn) {
  auto built = load_and_build(options.scene, &options);
  if (!built) return built.error();
  const BuiltScene& scene = *built;
  const Model& model = scene.model;
  const RunConfig& config = scene.config;

  SessionResult result;
  result.out = options.out.empty() ? (fs::path("out") / config.scene_name).string() : options.out;
  const std::string& out = result.out;
  if (Status st = prepare_output_dir(out); !st) return st.error();

  result.threads =
      options.threads ? options.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  ThreadPool pool(result.threads);
  State state = initial_state(model);
  Scratch scratch = make_scratch(model);
  result.warnings = config.warnings;

  std::vector<RunObserver*> observers;
  SummaryInfo info;
  info.version = kVersion;
  info.threads = result.threads;
  std::unique_ptr<ProbeCsvWriter> probes;
  if (config.stage_built("probe_output")) {
    auto w = ProbeCsvWriter::open(scene, (fs::path(out) / "probes.csv").string());
    if (!w) return w.error();
    probes = std::move(w.value());
    observers.push_back(probes.get());
    info.outputs.push_back("probes.csv");
  }
  std::unique_ptr<ReactionCsvWriter> reactions;
  if (config.stage_built("reaction_output")) {
    auto w = ReactionCsvWriter::open(scene, (fs::path(out) / "reactions.csv").string());
    if (!w) return w.error();
    reactions = std::move(w.value());
    observers.push_back(reactions.get());
    info.outputs.push_back("reactions.csv");
  }
  // the instruments' recording is read whole before instruments.csv is written (it may be that file)
  std::optional<ReplayDevice> replay;
  const std::string replay_path = options.replay.empty() ? config.haptics.replay : options.replay;
  if (!replay_path.empty()) {
    auto r = ReplayDevice::open(replay_path, model);
    if (!r) return r.error();
    replay = std::move(*r);
    if (replay->truncated())
      warn << "lapsph: warning: " << replay_path << ": the recording was cut off; it replays up to tick "
           << replay->last_tick() << "\n";
  }
  // a live device (OpenIGTLink): the session then runs in real time
  std::unique_ptr<IgtlDevice> live;
  const std::string device = options.device.empty() ? config.haptics.device : options.device;
  if (!device.empty()) {
    const std::string field = options.device.empty() ? "haptics.device" : "--device";
    if (replay) return bad_input(options.scene, field, "a run is driven by a recording (--replay) or a live device, not both");
    if (model.instruments.empty()) return bad_input(options.scene, field, "the scene has no instrument for the device to drive");
    std::string spec = device.rfind("igtl:", 0) == 0 ? device.substr(5) : std::string();
    const bool loopback = spec.rfind("localhost:", 0) == 0;
    if (loopback) spec.erase(0, 10);
    char* end = nullptr;
    const long port = spec.empty() ? -1 : std::strtol(spec.c_str(), &end, 10);
    if (device.rfind("igtl:", 0) != 0 || spec.empty() || *end != '\0' || port < 0 || port > 65535)
      return bad_input(options.scene, field, "expected igtl:PORT or igtl:localhost:PORT with a port from 0 to 65535, found \"" + device + "\"");
    IgtlOptions io;
    io.port = static_cast<int>(port), io.scale = config.haptics.device_scale, io.timeout = config.haptics.device_timeout, io.fade = config.haptics.fade;
    auto d = IgtlDevice::open(model, io, loopback);
    if (!d) return d.error();
    live = std::move(*d);
    log << "lapsph: OpenIGTLink server on " << (loopback ? "127.0.0.1" : "every interface") << ", port " << live->port() << "\n";
  }
  std::unique_ptr<InstrumentCsvWriter> instruments;
  if (!model.instruments.empty()) {
    auto w = InstrumentCsvWriter::open(scene, (fs::path(out) / "instruments.csv").string());
    if (!w) return w.error();
    instruments = std::move(w.value());
    observers.push_back(instruments.get());
    info.outputs.push_back("instruments.csv");
  }
  std::optional<TaskTracker> task;  // scored from every tick, written as score.json
  if (config.task) {
    task.emplace(scene);
    observers.push_back(&*task);
  }
  std::optional<VtkSeriesWriter> vtk, surfaces;
  if (config.stage_built("particle_output")) {
    vtk.emplace(out, "particles");
    observers.push_back(&*vtk);
  }
  if (config.stage_built("surface_output")) {
    surfaces.emplace(out, "surfaces", true);
    observers.push_back(&*surfaces);
  }
  // rendering: when EGL or the shaders cannot start, the simulation still runs, with rendering off
  std::unique_ptr<Renderer> renderer;
  std::unique_ptr<FrameWriter> frames;
  std::vector<std::string> render_warnings;
  if (config.stage_built("renderer")) {
    // in real time llvmpipe rasterizes on the output thread alone, below the tick's priority: its
    // own rasterizer threads (one per core) would take the cores from the tick. A user's
    // LP_NUM_THREADS stands.
    if (options.realtime || live) ::setenv("LP_NUM_THREADS", "0", 0);
    auto r = Renderer::create(scene, config.render, default_shader_dir());
    if (!r) {
      render_warnings.push_back("rendering is off: " + r.error().what());
    } else {
      renderer = std::move(*r);
      auto w = FrameWriter::open(scene, out, *renderer, info.render);
      if (!w) return w.error();
      frames = std::move(*w);
      observers.push_back(frames.get());
      if (!info.render.video_note.empty()) render_warnings.push_back(info.render.video_note);
      log << "rendering " << config.render.width << "x" << config.render.height << " on " << renderer->gl_renderer()
          << " (" << renderer->gl_version() << ")\n";
    }
  }

  for (const std::string& w : render_warnings) warn << "lapsph: warning: " << w << "\n";

  log << "lapsph " << kVersion << ": running " << config.scene_name << ": " << model.particle_count() << " particles, "
      << config.ticks_total << " ticks, " << result.threads << " thread(s)" << (options.realtime || live ? ", real time" : "")
      << "\n";
  SteadyClock clock;
  const bool realtime = options.realtime || live;
  HapticDevice* driver = replay ? static_cast<HapticDevice*>(&*replay) : live.get();
  // the tissue settles under the instruments where the driver starts them (a recording's first row)
  std::vector<ToolControls> first_pose;
  const bool driver_places = driver && !model.instruments.empty() && driver->start(model, 0, first_pose);
  if (TickFailure f; !settle(model, state, pool, f, driver_places ? &first_pose : nullptr)) {
    // the field is the error's path: the message goes without it; a blow-up is lapsph's failure
    // (exit 1), as in the run, unless the scene asked for what failed
    constexpr std::string_view kField = "simulation.settle: ";
    Error e = bad_input(options.scene, "simulation.settle", f.message.starts_with(kField) ? f.message.substr(kField.size()) : f.message);
    if (!f.bad_input) e.kind = ErrorKind::kInternal;
    return e;
  }
  LoopOptions loop{config.ticks_total, realtime, driver, realtime};
  loop.realtime_catch_up = options.catch_up;
  if (task && config.task->desc.end_run) loop.stop = task->decided_flag();
  result.report = run_loop(scene, state, scratch, pool, loop, clock, observers);
  const RunReport& report = result.report;
  probes.reset();  // flush and close probes.csv before the summary says the run is done
  if (reactions) info.reactions = reactions->stats(), info.force_probes = reactions->probe_stats(), reactions.reset();
  if (instruments) info.instruments = instruments->stats(), instruments.reset();
  info.ended_early = report.ended_early;
  if (live) {
    const IgtlStats& d = live->stats();
    info.device_json = "{\"kind\": \"igtl\", \"port\": " + std::to_string(live->port()) + ", \"connections\": " + std::to_string(d.connections) +
                       ", \"messages\": " + std::to_string(d.messages) + ", \"poses\": " + std::to_string(d.poses) +
                       ", \"malformed\": " + std::to_string(d.malformed) + ", \"unknown\": " + std::to_string(d.unknown) +
                       ", \"off_trocar\": " + std::to_string(d.off_trocar) + ", \"timeouts\": " + std::to_string(d.timeouts) +
                       ", \"forces_sent\": " + std::to_string(d.forces_sent) + "}";
    log << "lapsph: OpenIGTLink: " << d.connections << " connection(s), " << d.messages << " messages, " << d.poses << " poses, "
        << d.malformed << " malformed, " << d.unknown << " unknown, " << d.off_trocar << " off the trocar, " << d.timeouts << " timeout(s)\n";
    for (const std::string& l : live->log()) warn << "lapsph: warning: OpenIGTLink: " << l << "\n";
    result.device_stats = d;
  }

  if (frames) {
    if (Status st = frames->finish(); !st) return st.error();
    info.outputs.push_back("frames.csv");
    for (const std::string& f : frames->files()) info.outputs.push_back(f);
    if (!info.render.video.empty()) info.outputs.push_back(info.render.video);
  }
  for (auto* series : {&vtk, &surfaces}) {
    if (!*series) continue;
    if (Status st = (*series)->finish(); !st) return st.error();
    info.outputs.push_back(series == &vtk ? "particles.pvd" : "surfaces.pvd");
    for (const std::string& f : (*series)->files()) info.outputs.push_back(f);
  }
  if (task) {
    result.score = task->finish(scene, state, result.report.failure);
    if (Status st = write_score((fs::path(out) / "score.json").string(), scene, *result.score); !st) return st.error();
    info.outputs.push_back("score.json");
    if (Status st = write_task_series((fs::path(out) / "task.csv").string(), scene, *result.score); !st) return st.error();
    info.outputs.push_back("task.csv");
  }
  info.outputs.push_back("summary.json");
  if (Status st = write_summary((fs::path(out) / "summary.json").string(), scene, report, info); !st) return st.error();
  return result;
}

}  // namespace lapsph
