// The haptic device side: the safety filter, the devices and instruments.csv (see
// include/lapsph/app/haptics.h). The safety practice is written up in README.md ("Physics notes").
#include "lapsph/app/haptics.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

namespace lapsph {

void haptic_filter(const HapticsDesc& limits, const Vec3& raw, bool touching, bool valid, double dt, ToolState& tool) {
  if (!valid || !raw.allFinite()) {
    double g1 = tool.gain - dt / limits.fade;
    const double g0 = tool.gain;
    if (g1 < 1e-9) g1 = 0.0;  // the last step of the fade lands on zero exactly
    tool.haptic_force = g0 > 0.0 ? Vec3(tool.haptic_force * (g1 / g0)) : Vec3::Zero();
    tool.gain = g1;
    return;
  }
  tool.engaged = touching ? (tool.engaged < 0.0 ? 0.0 : tool.engaged + dt) : -1.0;
  Vec3 target = touching ? raw : Vec3::Zero();
  if (touching && limits.ramp > 0.0) target *= std::min(1.0, (tool.engaged + dt) / limits.ramp);
  if (const double f = target.norm(); f > limits.max_force) target *= limits.max_force / f;
  Vec3 step = target - tool.haptic_force;
  if (const double d = step.norm(), dmax = limits.max_rate * dt; d > dmax) step *= dmax / d;
  tool.haptic_force += step;
}

void filter_haptics(const HapticsDesc& limits, const Model& m, State& s) {
  for (std::size_t t = 0; t < m.instruments.size(); ++t) {
    ToolState& tool = s.tools[t];
    const bool holding = std::any_of(s.grasped.begin(), s.grasped.end(), [&](const GraspedParticle& g) { return g.tool == static_cast<std::int32_t>(t); });
    haptic_filter(limits, tool.contact_force, tool.contacts > 0 || tool.rigid_contacts > 0 || holding, true, m.tick_dt, tool);
  }
}

double roughness(const std::vector<Vec3>& force, double dt) {
  if (force.size() < 2) return 0.0;
  double tv = 0.0;
  for (std::size_t k = 1; k < force.size(); ++k) tv += (force[k] - force[k - 1]).norm();
  return tv / (static_cast<double>(force.size() - 1) * dt);
}

bool ScriptedDevice::read(const Model& model, std::int64_t tick, std::vector<ToolControls>& controls) {
  controls.clear();
  for (const InstrumentModel& tool : model.instruments)
    controls.push_back(scripted_tool_controls(tool, static_cast<double>(tick + 1) * model.tick_dt));
  return true;
}

void ScriptedDevice::write(std::int64_t, const std::vector<Vec3>& force) { sent.push_back(force); }

// ---- instruments.csv ------------------------------------------------------------------------

std::string instruments_csv_header() {
  return "tick,time,instrument,insertion,pitch,yaw,roll,jaw,contact_fx,contact_fy,contact_fz,haptic_fx,haptic_fy,haptic_fz,"
         "contacts,rigid_contacts\n";
}

std::string instruments_csv_rows(const Model& model, const State& state) {
  std::string out;
  char buf[512];
  for (std::size_t t = 0; t < model.instruments.size(); ++t) {
    const ToolState& s = state.tools[t];
    const ToolControls& c = s.controls;
    std::snprintf(buf, sizeof buf, "%lld,%.17g,%s,%.17g,%.17g,%.17g,%.17g,%.17g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%d,%d\n",
                  static_cast<long long>(state.tick), state_time(model, state), model.instruments[t].name.c_str(), c.insertion,
                  c.pitch, c.yaw, c.roll, c.jaw, s.contact_force.x(), s.contact_force.y(), s.contact_force.z(),
                  s.haptic_force.x(), s.haptic_force.y(), s.haptic_force.z(), s.contacts, s.rigid_contacts);
    out += buf;
  }
  return out;
}

Expected<ReplayDevice> ReplayDevice::open(const std::string& path, const Model& model) {
  // a recording may be gzip-compressed (instruments.csv.gz); 1 GiB of text is some 80 hours at 1 kHz
  auto text = read_file_maybe_gzip(path, std::uint64_t{1} << 30);
  if (!text) return bad_input(path, "", "cannot be read (a recording: the instruments.csv of a run): " + text.error().message);
  const std::string& all = *text;
  const std::string header = instruments_csv_header();
  if (all.compare(0, header.size(), header) != 0)
    return bad_input(path, "line 1", "expected the instruments.csv header \"" + header.substr(0, header.size() - 1) + "\"");
  ReplayDevice d;
  const std::size_t tools = model.instruments.size();
  std::vector<ToolControls> row;
  std::size_t pos = header.size();
  int line = 1;
  while (pos < all.size()) {
    const std::size_t end = all.find('\n', pos);
    ++line;
    if (end == std::string::npos) { d.truncated_ = true; break; }  // the last row was cut off
    const std::string l = all.substr(pos, end - pos);
    pos = end + 1;
    std::vector<std::string> f;
    std::stringstream ls(l);
    for (std::string cell; std::getline(ls, cell, ',');) f.push_back(cell);
    const std::string where = "line " + std::to_string(line);
    if (f.size() != 16) {
      if (pos >= all.size()) { d.truncated_ = true; break; }
      return bad_input(path, where, "expected 16 comma-separated fields, found " + std::to_string(f.size()));
    }
    const std::size_t t = row.size();
    const long long tick = std::atoll(f[0].c_str());
    if (tick != static_cast<long long>(d.rows_.size()))
      return bad_input(path, where, "expected tick " + std::to_string(d.rows_.size()) + ", found " + f[0]);
    if (t >= tools || f[2] != model.instruments[t].name)
      return bad_input(path, where, "expected instrument \"" + (t < tools ? model.instruments[t].name : std::string("(none)")) +
                                        "\" of the scene, found \"" + f[2] + "\"");
    ToolControls c;
    double* fields[5] = {&c.insertion, &c.pitch, &c.yaw, &c.roll, &c.jaw};
    for (int k = 0; k < 5; ++k) {
      char* stop = nullptr;
      *fields[k] = std::strtod(f[3 + k].c_str(), &stop);
      if (stop == f[3 + k].c_str() || *stop != '\0' || !std::isfinite(*fields[k]))
        return bad_input(path, where, "field " + std::to_string(4 + k) + ": expected a finite number, found \"" + f[3 + k] + "\"");
    }
    row.push_back(c);
    if (row.size() == tools) d.rows_.push_back(std::move(row)), row.clear();
  }
  if (!row.empty()) d.truncated_ = true;  // a tick with only some of its instruments
  if (d.rows_.size() < 2) return bad_input(path, "", "holds " + std::to_string(d.rows_.size()) + " whole tick(s); a replay needs at least 2");
  return d;
}

bool ReplayDevice::start(const Model&, std::int64_t tick, std::vector<ToolControls>& controls) {
  if (tick < 0 || tick >= static_cast<std::int64_t>(rows_.size())) return false;
  controls = rows_[static_cast<std::size_t>(tick)];
  return true;
}

bool ReplayDevice::read(const Model&, std::int64_t tick, std::vector<ToolControls>& controls) {
  if (tick + 1 >= static_cast<std::int64_t>(rows_.size())) return false;
  controls = rows_[static_cast<std::size_t>(tick + 1)];
  return true;
}

}  // namespace lapsph
