// probes.csv: time, tick, then ux, uy, uz of every probe (displacement from rest, m), one row per tick.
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
    const Vec3 u = state.position[p.particle] - model.rest_position[p.particle];
    for (int c = 0; c < 3; ++c) row += ',', append_number(row, u[c]);
  }
  row += '\n';
  out_ << row;
  if (!out_) return internal_error(path_, "write failed (disk full?)");
  return Ok{};
}

Status ProbeCsvWriter::on_tick(const BuiltScene& scene, const State& state, const TickFindings&) { return write_row(scene, state); }
Status ProbeCsvWriter::on_frame(const BuiltScene& scene, const State& state, const TickFindings&) { return write_row(scene, state); }

}  // namespace lapsph
