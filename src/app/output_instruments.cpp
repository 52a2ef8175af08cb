// instruments.csv and the per-instrument statistics of the run summary.
#include <algorithm>

#include "lapsph/app/haptics.h"
#include "lapsph/app/output.h"

namespace lapsph {

Expected<std::unique_ptr<InstrumentCsvWriter>> InstrumentCsvWriter::open(const BuiltScene& scene, const std::string& path) {
  auto w = std::unique_ptr<InstrumentCsvWriter>(new InstrumentCsvWriter());
  w->max_force_ = scene.config.haptics.max_force;
  w->path_ = path;
  w->out_.open(path, std::ios::trunc | std::ios::binary);
  if (!w->out_) return internal_error(path, "cannot open for writing");
  w->out_ << instruments_csv_header();
  for (const InstrumentModel& t : scene.model.instruments) w->stats_.push_back({.name = t.name});
  return w;
}

Status InstrumentCsvWriter::write_rows(const Model& model, const State& state) {
  if (state.tick == last_tick_) return Ok{};
  last_tick_ = state.tick;
  out_ << instruments_csv_rows(model, state);
  out_.flush();  // a run cut off mid-way leaves a recording that replays up to its last whole tick
  if (!out_) return internal_error(path_, "write failed (disk full?)");
  for (std::size_t t = 0; t < model.instruments.size(); ++t) {
    const ToolState& now = state.tools[t];
    InstrumentStats& st = stats_[t];
    st.ticks_in_contact += now.contacts > 0 ? 1 : 0;
    st.ticks_clamped += now.contact_force.norm() > max_force_ ? 1 : 0;
    st.rigid_contact_ticks += now.rigid_contacts > 0 ? 1 : 0;
    st.peak_contact_force = std::max(st.peak_contact_force, now.contact_force.norm());
    st.peak_haptic_force = std::max(st.peak_haptic_force, now.haptic_force.norm());
    std::int32_t held = 0;
    for (const GraspedParticle& g : state.grasped) held += g.tool == static_cast<std::int32_t>(t) ? 1 : 0;
    st.most_grasped = std::max(st.most_grasped, held);
    st.grasp_losses = now.grasp_losses;
    if (previous_.size() == model.instruments.size()) {
      const ToolState& before = previous_[t];
      const double dt = model.tick_dt, ticks = static_cast<double>(std::max<std::int64_t>(1, state.tick));
      // running means of |dF| / dt over the ticks so far
      st.contact_roughness += ((now.contact_force - before.contact_force).norm() / dt - st.contact_roughness) / ticks;
      st.haptic_roughness += ((now.haptic_force - before.haptic_force).norm() / dt - st.haptic_roughness) / ticks;
      const InstrumentModel& tool = model.instruments[t];
      st.path_length += (tool_pose(tool, now.controls).origin - tool_pose(tool, before.controls).origin).norm();
    }
  }
  previous_ = state.tools;
  return Ok{};
}

Status InstrumentCsvWriter::on_tick(const BuiltScene& scene, const State& state, const TickFindings&) { return write_rows(scene.model, state); }
Status InstrumentCsvWriter::on_frame(const BuiltScene& scene, const State& state, const TickFindings&) { return write_rows(scene.model, state); }

}  // namespace lapsph
