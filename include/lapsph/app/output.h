// The run's outputs, in the folder given by --out:
//   probes.csv               time and displacement of every probe, one row per tick
//   particles.pvd            ParaView collection of the frames below, with their times
//   particles_NNNNNN.vtu     VTK XML unstructured grid: particles as vertices, with point data
//   surfaces.pvd, surfaces_NNNNNN.vtp   the organs' display surfaces, skinned (eq. 12), per frame
//   frame_NNNNNN.png         rendered frames (a "render" section), and the video it names
//   instruments.csv          each instrument's controls, contact and haptic force, every tick
//   score.json               the task's result, goals and metrics (a "task" section; include/lapsph/app/task.h)
//   summary.json             counts, rates, stage timings, warnings, final state hash; written
//                            last and atomically, so a folder without it is not a finished run
#pragma once

#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "lapsph/app/loop.h"
#include "lapsph/render/render.h"

namespace lapsph {

// Prepares `dir` (creating it, removing a previous run's summary and frames) and checks it is
// writable. Nothing is written when the scene is invalid, since this runs after the build.
Status prepare_output_dir(const std::string& dir);

class ProbeCsvWriter final : public RunObserver {
 public:
  static Expected<std::unique_ptr<ProbeCsvWriter>> open(const BuiltScene& scene, const std::string& path);
  Status on_tick(const BuiltScene& scene, const State& state, const TickFindings&) override;
  Status on_frame(const BuiltScene& scene, const State& state, const TickFindings& found) override;  // writes the tick-0 row

 private:
  Status write_row(const BuiltScene& scene, const State& state);
  std::ofstream out_;
  std::string path_;
  std::int64_t last_tick_ = -1;
};

// What a fixed region did over a run: its force on the bodies it holds; or what a force probe read:
// the tissue's internal force on its region (summary.json).
struct ReactionStats {
  std::string region;                  // "fixed[k]", or the force probe's name
  std::int64_t particles = 0;          // held by it (a particle two regions select counts for the first), or probed
  double peak = 0.0;                   // N, largest |R| over the ticks
  Vec3 final = Vec3::Zero();           // N, R at the last tick
};

// reactions.csv: time, tick, then fx, fy, fz of every fixed region's reaction (N), then of every force
// probe's internal force (N), one row per tick.
class ReactionCsvWriter final : public RunObserver {
 public:
  static Expected<std::unique_ptr<ReactionCsvWriter>> open(const BuiltScene& scene, const std::string& path);
  Status on_tick(const BuiltScene& scene, const State& state, const TickFindings& found) override;
  Status on_frame(const BuiltScene& scene, const State& state, const TickFindings& found) override;  // writes the tick-0 row
  bool reads_particles_every_tick() const override { return false; }  // the reactions come in `found`
  const std::vector<ReactionStats>& stats() const { return stats_; }
  const std::vector<ReactionStats>& probe_stats() const { return probe_stats_; }

 private:
  Status write_row(const BuiltScene& scene, const State& state, const TickFindings& found);
  std::ofstream out_;
  std::string path_;
  std::int64_t last_tick_ = -1;
  std::vector<ReactionStats> stats_, probe_stats_;
};

class VtkSeriesWriter final : public RunObserver {
 public:
  // `surfaces`: the skinned organ surfaces (.vtp) instead of the particles (.vtu)
  VtkSeriesWriter(std::string dir, std::string stem, bool surfaces = false)
      : dir_(std::move(dir)), stem_(std::move(stem)), surfaces_(surfaces) {}
  Status on_frame(const BuiltScene& scene, const State& state, const TickFindings& found) override;
  bool reads_particles_every_tick() const override { return false; }  // frames only
  Status finish();  // writes the .pvd collection for the frames written so far
  const std::vector<std::string>& files() const { return files_; }

 private:
  std::string dir_, stem_;
  bool surfaces_ = false;
  std::vector<std::string> files_;
  std::vector<double> times_;
};

// What the renderer reports for the summary (empty when the scene renders nothing).
struct RenderInfo {
  bool rendered = false;
  std::string gl_renderer, gl_version;
  std::string skinning;               // "cpu" or "gpu" (render.skinning)
  int width = 0, height = 0;
  std::vector<double> frame_seconds;  // skinning + upload + draw + read-back, per frame
  std::vector<double> skin_seconds, draw_seconds;
  std::string video, video_codec, video_note;
};

class VideoOutput;

// Renders every frame; writes frame_NNNNNN.png and adds the frame to the video.
class FrameWriter final : public RunObserver {
 public:
  static Expected<std::unique_ptr<FrameWriter>> open(const BuiltScene& scene, const std::string& dir, Renderer& renderer, RenderInfo& info);
  ~FrameWriter() override;
  Status on_frame(const BuiltScene& scene, const State& state, const TickFindings& found) override;
  void release_thread() override { renderer_.release_thread(); }
  bool reads_particles_every_tick() const override { return false; }  // frames only
  bool reads_contact_grid() const override { return draws_grid_; }      // render.grid
  // Closes the video and writes frames.csv: each frame's tick and the camera that drew it (eye,
  // forward, up, vertical field of view), so that a point of the scene can be found in a frame.
  Status finish();
  const std::vector<std::string>& files() const { return files_; }
  const Image& last_frame() const { return image_; }

 private:
  FrameWriter(std::string dir, Renderer& renderer, RenderInfo& info);
  std::string dir_;
  Renderer& renderer_;
  RenderInfo& info_;
  bool png_ = true;
  bool draws_grid_ = false;
  std::unique_ptr<VideoOutput> video_;
  std::vector<std::string> files_;
  Image image_;
  std::string frames_csv_;  // the rows of frames.csv so far
  std::int64_t frame_count_ = 0;
};

// One .vtu with particle positions and point data (displacement, velocity, body, clamped).
Status write_vtu(const std::string& path, const Model& model, const State& state);

// One .vtp with every organ's display surface skinned to its particles (eq. 12), with the vertex
// displacement and each triangle's body.
Status write_surfaces_vtp(const std::string& path, const BuiltScene& scene, const State& state);

// What the instruments did over a run, per instrument (for the summary and instructors).
struct InstrumentStats {
  std::string name;
  std::int64_t ticks_in_contact = 0;
  std::int64_t ticks_clamped = 0;      // the contact force exceeded haptics.max_force
  double peak_contact_force = 0.0;     // N, before the safety filter
  double peak_haptic_force = 0.0;      // N, sent to the device
  double contact_roughness = 0.0;      // N/s, total variation per second of the contact force
  double haptic_roughness = 0.0;       // N/s, the same for the device force
  double path_length = 0.0;            // m, travelled by the instrument's origin
  std::int32_t most_grasped = 0;       // organ particles held at once
  std::int32_t grasp_losses = 0;       // grasps that slipped out of the jaws
  std::int64_t rigid_contact_ticks = 0;  // ticks touching another instrument or the environment
};

// instruments.csv: one row per instrument per tick from tick 0 (see include/lapsph/app/haptics.h); a
// recording that ReplayDevice reads back. Also gathers InstrumentStats.
class InstrumentCsvWriter final : public RunObserver {
 public:
  static Expected<std::unique_ptr<InstrumentCsvWriter>> open(const BuiltScene& scene, const std::string& path);
  Status on_tick(const BuiltScene& scene, const State& state, const TickFindings&) override;
  Status on_frame(const BuiltScene& scene, const State& state, const TickFindings& found) override;  // writes the tick-0 rows
  bool reads_particles_every_tick() const override { return false; }  // the instruments and grasps only
  const std::vector<InstrumentStats>& stats() const { return stats_; }

 private:
  Status write_rows(const Model& model, const State& state);
  std::ofstream out_;
  std::string path_;
  std::int64_t last_tick_ = -1;
  std::vector<InstrumentStats> stats_;
  std::vector<ToolState> previous_;
  double max_force_ = 0.0;  // N, haptics.max_force: a contact force past it counts as clamped
};

struct SummaryInfo {
  std::string version;
  int threads = 1;
  std::vector<std::string> outputs;   // files written, relative to the folder
  RenderInfo render;
  std::vector<InstrumentStats> instruments;
  std::vector<ReactionStats> reactions;
  std::vector<ReactionStats> force_probes;
  std::string ended_early;            // a replay that ended at its recording's last whole record
  std::string device_json;            // a live device's counts, a JSON object ("" none)
};

// summary.json, written to a temporary file and renamed into place.
Status write_summary(const std::string& path, const BuiltScene& scene, const RunReport& report,
                     const SummaryInfo& info);

}  // namespace lapsph
