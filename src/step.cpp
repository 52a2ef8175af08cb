// The tick, top to bottom. This is the only place the order of the stages is written.
//
//   for each substep (dt = tick_dt / substeps_per_tick):
//     velocity Verlet:   kick(dt/2)  drift(dt)  constraints  forces(x)  kick(dt/2)
//     symplectic Euler:  forces(x)   kick(dt)   drift(dt)    constraints
//
// Forces depend only on positions and the tick's Controls, so Verlet's forces at the start of a
// tick are recomputed from the State: a State saved at a tick boundary resumes bit for bit.
#include <chrono>

#include "lapsph/step.h"

namespace lapsph {
namespace {

class StageTimer {
 public:
  StageTimer(Scratch& s, StageId id) : s_(s), id_(static_cast<int>(id)), t0_(std::chrono::steady_clock::now()) {}
  ~StageTimer() {
    s_.timers.seconds[id_] += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
    ++s_.timers.calls[id_];
  }
  StageTimer(const StageTimer&) = delete;
  StageTimer& operator=(const StageTimer&) = delete;

 private:
  Scratch& s_;
  int id_;
  std::chrono::steady_clock::time_point t0_;
};

void forces(const Model& m, const Controls& c, const State& s, Scratch& w, ThreadPool& pool) {
  StageTimer t(w, StageId::kExternalForces);
  accumulate_external_forces(m, c, s, w, pool);
}

}  // namespace

const char* stage_name(StageId id) {
  switch (id) {
    case StageId::kExternalForces: return "external_forces";
    case StageId::kIntegrate: return "integrate";
    case StageId::kConstraints: return "constraints";
    case StageId::kOutput: return "output";
    case StageId::kCount: break;
  }
  return "?";
}

Scratch make_scratch(const Model& model) {
  Scratch s;
  s.force.assign(model.rest_position.size(), Vec3::Zero());
  return s;
}

void step_tick(const Model& m, const Controls& c, State& s, Scratch& w, ThreadPool& pool) {
  const double dt = m.substep_dt;
  const bool verlet = m.integrator == IntegratorKind::kVelocityVerlet;
  if (verlet) forces(m, c, s, w, pool);
  for (int k = 0; k < m.substeps_per_tick; ++k) {
    if (verlet) {
      { StageTimer t(w, StageId::kIntegrate); kick(m, w, 0.5 * dt, s, pool); drift(m, dt, s, pool); }
      { StageTimer t(w, StageId::kConstraints); apply_constraints(m, s, pool); }
      forces(m, c, s, w, pool);
      { StageTimer t(w, StageId::kIntegrate); kick(m, w, 0.5 * dt, s, pool); }
    } else {
      forces(m, c, s, w, pool);
      { StageTimer t(w, StageId::kIntegrate); kick(m, w, dt, s, pool); drift(m, dt, s, pool); }
      { StageTimer t(w, StageId::kConstraints); apply_constraints(m, s, pool); }
    }
  }
  ++s.tick;
}

}  // namespace lapsph
