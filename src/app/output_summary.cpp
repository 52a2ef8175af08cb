// summary.json: the run's record, written last (atomically) so its presence means the run ended.
#include <cmath>
#include <algorithm>
#include <cstdio>

#include "lapsph/app/output.h"
#include "lapsph/version.h"
#include "output_files.h"

namespace lapsph {
namespace {

std::string quote(const std::string& text) { return json_string(text); }
std::string number(double v) { return json_number(v); }

}  // namespace

Status write_summary(const std::string& path, const BuiltScene& scene, const RunReport& r, const SummaryInfo& info) {
  const Model& model = scene.model;
  const RunConfig& config = scene.config;
  char hash[32];
  std::snprintf(hash, sizeof hash, "%016llx", static_cast<unsigned long long>(r.final_hash));
  std::string s = "{\n";
  s += "  \"lapsph_version\": " + quote(info.version) + ",\n";
  s += "  \"cpu_target\": " + quote(kCpuTarget) + ",\n";
  s += "  \"scene\": " + quote(config.scene_file) + ",\n";
  s += "  \"scene_name\": " + quote(config.scene_name) + ",\n";
  s += "  \"status\": " + quote(r.completed ? "completed" : "failed") + ",\n";
  s += "  \"failure\": " + quote(r.failure) + ",\n";
  s += "  \"threads\": " + std::to_string(info.threads) + ",\n";
  s += "  \"particles\": " + std::to_string(model.particle_count()) + ",\n";
  s += "  \"bodies\": [";
  for (std::size_t b = 0; b < model.bodies.size(); ++b) {
    const BodyModel& body = model.bodies[b];
    const BodyInfo& info = config.bodies[b];
    s += std::string(b ? "," : "") + "\n    {\"name\": " + quote(body.name) + ", \"particles\": " + std::to_string(body.count) +
         ", \"spacing\": " + number(body.spacing) + ", \"volume\": " + number(info.sampled_volume) +
         ", \"shape_volume\": " + number(info.shape_volume) + ", \"mass\": " + number(info.mass) + "}";
  }
  s += "\n  ],\n";
  s += "  \"ticks\": " + std::to_string(r.ticks) + ",\n";
  s += "  \"frames\": " + std::to_string(r.frames) + ",\n";
  s += "  \"substeps\": " + std::to_string(r.substeps) + ",\n";
  s += "  \"tick_dt\": " + number(model.tick_dt) + ",\n";
  s += "  \"max_substep_dt\": " + number(model.max_substep_dt) + ",\n";
  s += "  \"rest_stable_dt\": " + number(config.rest_stable_dt) + ",\n";
  s += "  \"min_stable_dt\": " + number(r.min_stable_dt) + ",\n";
  s += "  \"max_substeps_per_tick\": " + std::to_string(r.max_substeps) + ",\n";
  s += "  \"mid_tick_resplits\": " + std::to_string(r.mid_tick_resplits) + ",\n";
  if (model.integrator == IntegratorKind::kSplit)
    s += "  \"implicit_solve\": {\"iterations\": " + std::to_string(r.implicit_iterations) +
         ", \"max_per_substep\": " + std::to_string(r.implicit_max_iterations) +
         ", \"unconverged_substeps\": " + std::to_string(r.implicit_unconverged) + "},\n";
  s += "  \"simulated_seconds\": " + number(r.pacing.simulated_seconds) + ",\n";
  s += "  \"final_state_hash\": " + quote(hash) + ",\n";
  const PacingReport& p = r.pacing;
  s += "  \"pacing\": {\"mode\": " + quote(p.realtime ? "realtime" : "as_fast_as_possible") +
       ", \"wall_seconds\": " + number(p.wall_seconds) + ", \"target_tick_rate\": " + number(p.target_tick_rate) +
       ", \"achieved_tick_rate\": " + number(p.achieved_tick_rate) + ", \"target_frame_rate\": " + number(p.target_frame_rate) +
       ", \"achieved_frame_rate\": " + number(p.achieved_frame_rate) + ", \"deadlines_missed\": " +
       std::to_string(p.deadlines_missed) + ", \"deadlines\": " + std::to_string(r.ticks + p.periods_skipped) +
       ", \"overrun\": " + quote(p.catch_up ? "catch_up" : "skip") + ", \"periods_skipped\": " + std::to_string(p.periods_skipped) +
       ", \"worst_lateness\": " + number(p.worst_lateness) +
       ", \"outputs_on_thread\": " + (p.outputs_on_thread ? "true" : "false") + ", \"frames_dropped\": " +
       std::to_string(p.frames_dropped) + ", \"output_waits\": " + std::to_string(p.output_waits) +
       ", \"stalls\": " + std::to_string(p.stalls) + ", \"lowest_device_gain\": " + number(p.lowest_gain) + ", \"tick_busy\": {\"median\": " + number(p.tick_busy_median) +
       ", \"p99\": " + number(p.tick_busy_p99) + ", \"max\": " + number(p.tick_busy_max) + "}},\n";
  s += "  \"stages\": [";
  for (std::size_t k = 0; k < config.stages.size(); ++k) {
    const Stage& st = config.stages[k];
    s += std::string(k ? "," : "") + "\n    {\"name\": " + quote(st.name) + ", \"built\": " + (st.built ? "true" : "false") +
         ", \"reason\": " + quote(st.reason) + "}";
  }
  s += "\n  ],\n";
  s += "  \"timings\": {";
  for (int k = 0; k < static_cast<int>(StageId::kCount); ++k) {
    const double sec = r.timers.seconds[k];
    const auto calls = r.timers.calls[k];
    s += std::string(k ? "," : "") + "\n    " + quote(stage_name(static_cast<StageId>(k))) + ": {\"seconds\": " + number(sec) +
         ", \"calls\": " + std::to_string(calls) + ", \"ms_per_call\": " + number(calls ? 1e3 * sec / static_cast<double>(calls) : 0.0) + "}";
  }
  s += "\n  },\n";
  if (info.render.rendered) {
    const RenderInfo& ri = info.render;
    auto stats = [&](const std::vector<double>& v) {
      double total = 0, worst = 0;
      for (double x : v) total += x, worst = std::max(worst, x);
      return "{\"mean_ms\": " + number(v.empty() ? 0.0 : 1e3 * total / static_cast<double>(v.size())) + ", \"max_ms\": " + number(1e3 * worst) + "}";
    };
    s += "  \"render\": {\"gl_renderer\": " + quote(ri.gl_renderer) + ", \"gl_version\": " + quote(ri.gl_version) +
         ", \"skinning\": " + quote(ri.skinning) + ", \"width\": " + std::to_string(ri.width) + ", \"height\": " + std::to_string(ri.height) +
         ", \"frames\": " + std::to_string(ri.frame_seconds.size()) + ", \"frame_time\": " + stats(ri.frame_seconds) +
         ", \"skin_time\": " + stats(ri.skin_seconds) + ", \"draw_and_readback_time\": " + stats(ri.draw_seconds) +
         ", \"video\": " + quote(ri.video) + ", \"video_codec\": " + quote(ri.video_codec) + ", \"video_note\": " + quote(ri.video_note) + "},\n";
  }
  if (!info.instruments.empty()) {
    s += "  \"instruments\": [";
    for (std::size_t k = 0; k < info.instruments.size(); ++k) {
      const InstrumentStats& t = info.instruments[k];
      s += std::string(k ? "," : "") + "\n    {\"name\": " + quote(t.name) + ", \"ticks_in_contact\": " + std::to_string(t.ticks_in_contact) +
           ", \"ticks_clamped\": " + std::to_string(t.ticks_clamped) + ", \"peak_contact_force\": " + number(t.peak_contact_force) +
           ", \"peak_haptic_force\": " + number(t.peak_haptic_force) + ", \"contact_roughness\": " + number(t.contact_roughness) +
           ", \"haptic_roughness\": " + number(t.haptic_roughness) + ", \"path_length\": " + number(t.path_length) +
           ", \"most_grasped\": " + std::to_string(t.most_grasped) + ", \"grasp_losses\": " + std::to_string(t.grasp_losses) + ", \"rigid_contact_ticks\": " + std::to_string(t.rigid_contact_ticks) + "}";
    }
    s += "\n  ],\n";
    s += "  \"haptic_limits\": {\"max_force\": " + number(config.haptics.max_force) + ", \"max_rate\": " + number(config.haptics.max_rate) +
         ", \"ramp\": " + number(config.haptics.ramp) + ", \"fade\": " + number(config.haptics.fade) + "},\n";
  }
  auto region_forces = [&](const char* key, const std::vector<ReactionStats>& list) {
    if (list.empty()) return;
    s += std::string("  \"") + key + "\": [";
    for (std::size_t k = 0; k < list.size(); ++k) {
      const ReactionStats& r = list[k];
      s += std::string(k ? "," : "") + "\n    {\"region\": " + quote(r.region) + ", \"particles\": " + std::to_string(r.particles) +
           ", \"peak_n\": " + number(r.peak) + ", \"final_n\": [" + number(r.final.x()) + ", " + number(r.final.y()) + ", " +
           number(r.final.z()) + "]}";
    }
    s += "\n  ],\n";
  };
  region_forces("reactions", info.reactions);
  region_forces("force_probes", info.force_probes);
  if (!info.ended_early.empty()) s += "  \"ended_early\": " + quote(info.ended_early) + ",\n";
  if (!info.device_json.empty()) s += "  \"device\": " + info.device_json + ",\n";
  s += "  \"warnings\": [";
  for (std::size_t k = 0; k < config.warnings.size(); ++k) s += std::string(k ? ", " : "") + quote(config.warnings[k]);
  s += "],\n";
  s += "  \"outputs\": [";
  for (std::size_t k = 0; k < info.outputs.size(); ++k) s += std::string(k ? ", " : "") + quote(info.outputs[k]);
  s += "]\n}\n";
  return write_file_atomically(path, s);
}

}  // namespace lapsph
