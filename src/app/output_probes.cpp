// probes.csv: time, tick, then ux, uy, uz of every probe (displacement from rest, m), one row per tick;
// reactions.csv: time, tick, then fx, fy, fz of every fixed region's force on its bodies (N), then
// of every force probe's internal force on its region (N).
#include <algorithm>
#include <span>

#include "lapsph/app/output.h"
#include "output_files.h"

namespace lapsph {

Expected<std::unique_ptr<ProbeCsvWriter>> ProbeCsvWriter::open(const BuiltScene& scene, const std::string& path) {
  const RunConfig& config = scene.config;
  auto w = std::unique_ptr<ProbeCsvWriter>(new ProbeCsvWriter());
  w->path_ = path;
  w->out_.open(path, std::ios::trunc);
  if (!w->out_) return internal_error(path, "cannot open for writing");
  w->out_ << "time,tick";
  for (const ProbeModel& p : config.probes) w->out_ << ',' << p.name << "_ux," << p.name << "_uy," << p.name << "_uz";
  w->out_ << '\n';
  return w;
}

Status ProbeCsvWriter::write_row(const BuiltScene& scene, const State& state) {
  const Model& model = scene.model;
  const RunConfig& config = scene.config;

  if (state.tick == last_tick_) return Ok{};
  last_tick_ = state.tick;
  std::string row;
  append_number(row, state_time(model, state));
  row += ',' + std::to_string(state.tick);
  for (const ProbeModel& p : config.probes) {
    const Vec3 u = probe_displacement(p, model.rest_position, state.position);
    for (int c = 0; c < 3; ++c) row += ',', append_number(row, u[c]);
  }
  row += '\n';
  out_ << row;
  if (!out_) return internal_error(path_, "write failed (disk full?)");
  return Ok{};
}

Status ProbeCsvWriter::on_tick(const BuiltScene& scene, const State& state, const TickFindings&) { return write_row(scene, state); }
Status ProbeCsvWriter::on_frame(const BuiltScene& scene, const State& state, const TickFindings&) { return write_row(scene, state); }

Expected<std::unique_ptr<ReactionCsvWriter>> ReactionCsvWriter::open(const BuiltScene& scene, const std::string& path) {
  const Model& m = scene.model;
  auto w = std::unique_ptr<ReactionCsvWriter>(new ReactionCsvWriter());
  w->path_ = path;
  w->out_.open(path, std::ios::trunc);
  if (!w->out_) return internal_error(path, "cannot open for writing");
  w->out_ << "time,tick";
  for (std::size_t r = 0; r < m.fixed_names.size(); ++r) {
    const std::string& name = m.fixed_names[r];
    w->out_ << ',' << name << "_fx," << name << "_fy," << name << "_fz";
    ReactionStats st{.region = name};
    for (std::int32_t by : m.held_by) st.particles += by == static_cast<std::int32_t>(r) ? 1 : 0;
    w->stats_.push_back(st);
  }
  for (std::size_t p = 0; p < m.force_probe_names.size(); ++p) {
    const std::string& name = m.force_probe_names[p];
    w->out_ << ',' << name << "_fx," << name << "_fy," << name << "_fz";
    w->probe_stats_.push_back({.region = name, .particles = m.force_probe_begin[p + 1] - m.force_probe_begin[p]});
  }
  w->out_ << '\n';
  return w;
}

Status ReactionCsvWriter::write_row(const BuiltScene& scene, const State& state, const TickFindings& found) {
  if (state.tick == last_tick_) return Ok{};
  last_tick_ = state.tick;
  std::string row;
  append_number(row, state_time(scene.model, state));
  row += ',' + std::to_string(state.tick);
  auto columns = [&](std::vector<ReactionStats>& stats, std::span<const Vec3> forces) {
    for (std::size_t r = 0; r < stats.size(); ++r) {
      const Vec3 f = r < forces.size() ? forces[r] : Vec3::Zero();  // zero before the first tick
      for (int c = 0; c < 3; ++c) row += ',', append_number(row, f[c]);
      stats[r].peak = std::max(stats[r].peak, f.norm());
      stats[r].final = f;
    }
  };
  columns(stats_, found.reactions);
  columns(probe_stats_, found.force_probes);
  row += '\n';
  out_ << row;
  if (!out_) return internal_error(path_, "write failed (disk full?)");
  return Ok{};
}

Status ReactionCsvWriter::on_tick(const BuiltScene& scene, const State& state, const TickFindings& found) {
  return write_row(scene, state, found);
}
Status ReactionCsvWriter::on_frame(const BuiltScene& scene, const State& state, const TickFindings& found) {
  return write_row(scene, state, found);
}

}  // namespace lapsph
