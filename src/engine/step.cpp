// The tick, top to bottom. This is the only place the order of the stages is written.
//
//   forces(x, v)                                   external, elastic, hourglass
//   n = max(substeps from max_substep, tick / CFL limit of the current stiffness,
//           instrument travel / half the smallest particle radius)
//   for each of the n substeps (dt = tick / n):
//     velocity Verlet:   kick(dt/2)  drift(dt)  constraints  contact  forces  kick(dt/2)
//     symplectic Euler:  kick(dt)    drift(dt)  constraints  contact  forces
//     split:             kick(dt) with the explicit forces, the implicit volumetric solve,
//                        drift(dt)  constraints  contact  forces
//     RK2 (midpoint):    from (x0, v0): kick+drift(dt/2), constraints, forces at the midpoint,
//                        then kick+drift(dt) from (x0, v0), constraints, contact, forces
//   after each force pass inside the tick: if the stiffness rose past what dt can take, the rest of
//   the tick is split into shorter substeps
//   the supports' reaction forces (fixed regions) and the force probes' forces, from the last substep's force
//   grasps (jaws closing or opening), instruments to the tick's end controls, their reaction forces
//   check (after the first and the last force pass): the first particle whose F is non-finite or
//   absurdly strained (or inverted, when elasticity.inversion_clamp is 0) stops the run
//
// Every force depends only on the State and the tick's Controls, so a State saved at a tick
// boundary resumes bit for bit.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>

#include "lapsph/engine/elastic.h"
#include "lapsph/engine/error.h"
#include "lapsph/engine/rigid.h"
#include "lapsph/engine/step.h"

namespace lapsph {
namespace {

constexpr int kMaxSubstepsPerTick = 20000;  // beyond this a tick would take minutes: refuse instead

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
  { StageTimer t(w, StageId::kExternalForces); accumulate_external_forces(m, c, s, w, pool); }
  if (!m.elastic.enabled) return;
  { StageTimer t(w, StageId::kElasticity); accumulate_elastic_forces(m, s, w, pool); }
  if (m.elastic.settings.hourglass > 0.0) { StageTimer t(w, StageId::kHourglass); accumulate_hourglass_forces(m, s, w, pool); }
}

void constraints(const Model& m, State& s, Scratch& w, ThreadPool& pool) {
  StageTimer t(w, StageId::kConstraints);
  apply_constraints(m, s, pool);
}

void contact(const Model& m, const Controls& c, double f0, double f1, double dt, State& s, Scratch& w, ThreadPool& pool) {
  if (!m.contact.enabled) return;
  StageTimer t(w, StageId::kContact);
  resolve_contacts(m, c, f0, f1, dt, s, w, pool);
}

std::string num(double v) { return format_number(v, 3); }

void fail(Scratch& w, bool bad_input, std::int32_t particle, std::string message) {
  w.failure = {true, bad_input, particle, std::move(message)};
}

// Substeps for this tick from the stiffness just computed; false (and a failure) when refused.
bool choose_substeps(const Model& m, const State& s, Scratch& w, int& n) {
  n = m.min_substeps_per_tick;
  const double limit = stable_substep(m, w);
  w.stable_dt_last_tick = limit;
  if (!std::isfinite(limit)) return true;
  w.min_stable_dt = w.min_stable_dt > 0.0 ? std::min(w.min_stable_dt, limit) : limit;
  const double needed = std::ceil(m.tick_dt / limit - 1e-9);
  if (m.max_substep_dt > limit && m.step_policy == StepPolicy::kRefuse) {
    fail(w, true, -1,
         "simulation.max_substep: the step " + num(m.max_substep_dt) + " s exceeds the stable limit " + num(limit) +
             " s (CFL " + num(m.cfl) + " at the current stiffness) at tick " + std::to_string(s.tick) +
             "; use a max_substep of at most " + num(limit) + " s or \"step_policy\": \"adapt\"");
    return false;
  }
  if (needed > kMaxSubstepsPerTick) {
    fail(w, true, -1,
         "simulation: the stable step " + num(limit) + " s needs " + num(needed) + " substeps per tick (limit " +
             std::to_string(kMaxSubstepsPerTick) + "); use a softer material, a coarser spacing or a lower haptic_rate");
    return false;
  }
  n = std::max(n, static_cast<int>(needed));
  return true;
}

// Substeps that keep every instrument particle within half the smallest particle radius per
// substep, so that nothing passes through an instrument between two contact passes.
bool bound_tool_travel(const Model& m, const Controls& c, const State& s, Scratch& w, int& n) {
  if (m.instruments.empty() || !m.contact.enabled) return true;
  double r_min = std::numeric_limits<double>::infinity();
  for (double r : m.contact.radius) r_min = std::min(r_min, r);
  const double needed = std::ceil(tool_travel(m, c, s) / (0.5 * r_min) - 1e-9);
  if (needed > kMaxSubstepsPerTick) {
    fail(w, true, -1, "tick " + std::to_string(s.tick) + ": an instrument moves " + num(tool_travel(m, c, s)) +
                          " m in one tick, which needs more than " + std::to_string(kMaxSubstepsPerTick) +
                          " substeps; slow its keyframes down");
    return false;
  }
  n = std::max(n, static_cast<int>(needed));
  return true;
}

// What to do about a particle that broke at F: the law gave way (material_collapse), or the step was
// too long for the stiffness it reached.
std::string blow_up_advice(const Model& m, std::int32_t i, const Mat3& F) {
  const ElasticModel& e = m.elastic;
  const MaterialLaw& law = e.laws[static_cast<std::size_t>(e.material_of_body[static_cast<std::size_t>(m.body_of[i])])];
  const std::string collapse = material_collapse(law, F, e.settings.strain);
  if (!collapse.empty()) return "the material gave way: " + collapse;
  return "the simulation blew up; reduce simulation.cfl or max_substep, or add elasticity.damping";
}

// The first particle the last force pass marked as broken, with what was wrong.
bool check_deformation(const Model& m, const State& s, Scratch& w) {
  if (!m.elastic.enabled) return true;
  for (std::int32_t i = 0; i < m.particle_count(); ++i) {
    if (!w.bad[i]) continue;
    const Mat3& F = w.deformation[i];
    std::string what = !F.allFinite() ? "a non-finite deformation gradient"
                       : F.determinant() <= 0.0 ? "an inverted deformation gradient (det F = " + num(F.determinant()) + ")"
                                                : "a Green strain of norm " + num(strain(F, StrainMeasure::kGreen).norm());
    fail(w, false, i, "tick " + std::to_string(s.tick) + ": particle " + std::to_string(i) + " has " + what + ": " + blow_up_advice(m, i, F));
    return false;
  }
  return true;
}


// The substeps of a tick: substeps first..n-1 divide the fraction [start, 1] of the tick equally.
// Without a resplit (first = 0, start = 0) the fractions are k / n, bit for bit.
struct TickSegments {
  int n = 1;
  int first = 0;
  double start = 0.0;
  double fraction(int k) const {
    if (k >= n) return 1.0;
    return start + (1.0 - start) * (static_cast<double>(k - first) / (n - first));
  }
  double dt(const Model& m) const { return (1.0 - start) * m.tick_dt / (n - first); }
};

// After substep k's force pass: if the stiffness now needs a step shorter than dt by more than the
// CFL's margin allows (dt past the raw limit, or past twice the CFL limit), the rest of the tick is
// split into substeps that fit it. False (and a failure) when that would take too many.
bool resplit_tick(const Model& m, const State& s, Scratch& w, int k, double dt, TickSegments& seg) {
  if (!m.elastic.enabled) return true;
  std::int32_t stiffest = -1;
  const double limit = stable_substep(m, w, &stiffest);
  if (!std::isfinite(limit)) return true;
  w.min_stable_dt = w.min_stable_dt > 0.0 ? std::min(w.min_stable_dt, limit) : limit;
  const double margin = std::clamp(1.0 / m.cfl, 1.0, 2.0);
  if (dt <= margin * limit) return true;
  const double start = seg.fraction(k + 1);
  const double needed = std::ceil((1.0 - start) * m.tick_dt / limit - 1e-9);
  if (k + 1 + needed > kMaxSubstepsPerTick) {
    const Mat3& F = w.deformation[static_cast<std::size_t>(stiffest)];
    fail(w, false, stiffest,
         "tick " + std::to_string(s.tick) + ": particle " + std::to_string(stiffest) + " stiffened mid-tick (det F = " + num(F.determinant()) +
             ", Green strain of norm " + num(strain(F, StrainMeasure::kGreen).norm()) + ") to a stable step of " + num(limit) +
             " s, which needs more than " + std::to_string(kMaxSubstepsPerTick) + " substeps: " + blow_up_advice(m, stiffest, F));
    return false;
  }
  seg.first = k + 1, seg.start = start, seg.n = k + 1 + static_cast<int>(needed);
  ++w.mid_tick_resplits;
  return true;
}
}  // namespace

const char* stage_name(StageId id) {
  switch (id) {
    case StageId::kExternalForces: return "external_forces";
    case StageId::kElasticity: return "elasticity";
    case StageId::kHourglass: return "hourglass";
    case StageId::kIntegrate: return "integrate";
    case StageId::kVolumeSolve: return "volume_solve";
    case StageId::kConstraints: return "constraints";
    case StageId::kContact: return "contact";
    case StageId::kHaptics: return "haptics";
    case StageId::kOutput: return "output";
    case StageId::kCount: break;
  }
  return "?";
}

Scratch make_scratch(const Model& model) {
  const std::size_t n = model.rest_position.size();
  Scratch s;
  s.force.assign(n, Vec3::Zero());
  s.reaction.assign(model.fixed_names.size(), Vec3::Zero());
  s.probe_external.assign(model.force_probe_particles.size(), Vec3::Zero());
  s.probe_force.assign(model.force_probe_names.size(), Vec3::Zero());
  if (model.elastic.enabled) {
    s.displacement.assign(n, Vec4::Zero());
    s.deformation.assign(n, Mat3::Identity());
    s.piola_b.assign(n, Mat43::Zero());
    s.wave_modulus.assign(n, 0.0);
    s.bad.assign(n, 0);
    s.held_deformation.assign(n, Mat3::Identity());
    s.is_held.assign(n, 0);
    if (model.elastic.settings.xsph > 0.0) s.smoothed_velocity.assign(n, Vec3::Zero());
    if (!model.elastic.hessian.empty()) s.quadrature_q.assign(3 * n, Mat3::Zero()), s.quadrature_energy.assign(n, 0.0);
  }
  if (model.integrator == IntegratorKind::kSplit && model.elastic.enabled) {
    VolumeSolveScratch& v = s.volume;
    v.pressure.assign(n, 0.0), v.tangent.assign(n, 1.0), v.gradient.assign(n, Mat43::Zero());
    v.inverse_mass.assign(n, Vec4::Zero());
    v.normal.assign(n, Vec4::Zero());
    v.q.assign(n, Vec4::Zero()), v.y.assign(n, Vec4f::Zero()), v.velocity.assign(n, Vec4f::Zero());
    v.direction_velocity.assign(n, Vec4f::Zero()), v.direction_force.assign(n, Vec4f::Zero());
    v.start_force.assign(n, Vec4::Zero()), v.force_change.assign(n, Vec4f::Zero()), v.solved_force.assign(n, Vec4::Zero());
    v.q_f.assign(n, Vec4f::Zero()), v.volume_inverse_mass_f.assign(n, Vec4f::Zero());
    v.p_f.assign(n, 0.0f);
    for (auto* a : {&v.diagonal_mass, &v.inverse_diagonal, &v.compliance, &v.sigma, &v.r, &v.z, &v.p, &v.Ap, &v.start_pressure}) a->assign(n, 0.0);
    init_volumetric(model, s);
  }
  if (model.integrator == IntegratorKind::kRK2) {
    s.start_position.assign(n, Vec3::Zero());
    s.start_velocity.assign(n, Vec3::Zero());
  }
  begin_contact_tick(model, s);
  return s;
}

void step_tick(const Model& m, const Controls& c, State& s, Scratch& w, ThreadPool& pool, RigidWorld* rigid) {
  if (!m.instruments.empty() && !rigid) {
    fail(w, false, -1, "internal: step_tick needs the Bullet world of the model's instruments (RigidWorld::create)");
    return;
  }
  if (m.integrator == IntegratorKind::kSplit) prepare_volumetric(m, s, w), w.volume.iterations_last_tick = 0;
  set_grasp_rotations(m, s, w.contact);
  forces(m, c, s, w, pool);
  if (!check_deformation(m, s, w)) return;
  int n = 1;
  if (!choose_substeps(m, s, w, n)) return;
  if (!bound_tool_travel(m, c, s, w, n)) return;
  begin_contact_tick(m, w);
  // The tick is one segment of n equal substeps, until a force pass finds the stiffness risen past
  // what the step can take (a grasp, a release, tissue stiffening under the jaws): then what is
  // left of the tick becomes a new segment of shorter substeps (resplit_tick).
  TickSegments seg{n};
  for (int k = 0; k < seg.n; ++k) {
    const double dt = seg.dt(m);
    const double f0 = seg.fraction(k), f1 = seg.fraction(k + 1);
    switch (m.integrator) {
      case IntegratorKind::kVelocityVerlet:
        { StageTimer t(w, StageId::kIntegrate); kick(m, w, 0.5 * dt, s, pool); drift(m, dt, s, w, pool); }
        constraints(m, s, w, pool);
        contact(m, c, f0, f1, dt, s, w, pool);
        forces(m, c, s, w, pool);
        { StageTimer t(w, StageId::kIntegrate); kick(m, w, 0.5 * dt, s, pool); }
        if (k + 1 < seg.n && !resplit_tick(m, s, w, k, dt, seg)) return;
        break;
      case IntegratorKind::kSymplecticEuler:
        { StageTimer t(w, StageId::kIntegrate); kick(m, w, dt, s, pool); drift(m, dt, s, w, pool); }
        constraints(m, s, w, pool);
        contact(m, c, f0, f1, dt, s, w, pool);
        if (k + 1 < seg.n) {
          forces(m, c, s, w, pool);
          if (!resplit_tick(m, s, w, k, dt, seg)) return;
        }
        break;
      case IntegratorKind::kSplit:
        if (split_fuses_kick_and_drift(m)) {  // kick, solve, drift: the solve's first and last passes kick and drift
          StageTimer t(w, StageId::kVolumeSolve);
          solve_volumetric(m, dt, s, w, pool, SplitPasses::kKickSolveDrift);
        } else {
          { StageTimer t(w, StageId::kIntegrate); kick(m, w, dt, s, pool); }
          { StageTimer t(w, StageId::kVolumeSolve); solve_volumetric(m, dt, s, w, pool); }
          { StageTimer t(w, StageId::kIntegrate); drift(m, dt, s, w, pool); }
        }
        constraints(m, s, w, pool);
        contact(m, c, f0, f1, dt, s, w, pool);
        if (k + 1 < seg.n) {
          prepare_volumetric(m, s, w), forces(m, c, s, w, pool);
          if (!resplit_tick(m, s, w, k, dt, seg)) return;
        }
        break;
      case IntegratorKind::kRK2:
        {
          StageTimer t(w, StageId::kIntegrate);
          w.start_position = s.position;
          w.start_velocity = s.velocity;
          drift(m, 0.5 * dt, s, w, pool);  // x0 + dt/2 v0^
          kick(m, w, 0.5 * dt, s, pool);   // v0 + dt/2 a(x0)
        }
        constraints(m, s, w, pool);
        forces(m, c, s, w, pool);
        {
          StageTimer t(w, StageId::kIntegrate);
          s.position = w.start_position;
          drift(m, dt, s, w, pool);        // x0 + dt v_mid^
          s.velocity = w.start_velocity;
          kick(m, w, dt, s, pool);         // v0 + dt a(x_mid)
        }
        constraints(m, s, w, pool);
        contact(m, c, f0, f1, dt, s, w, pool);
        if (k + 1 < seg.n) {
          forces(m, c, s, w, pool);
          if (!resplit_tick(m, s, w, k, dt, seg)) return;
        }
        break;
    }
  }
  support_reactions(m, w);
  force_probe_forces(m, w);
  w.substeps_last_tick = seg.n;
  w.max_substeps = std::max(w.max_substeps, seg.n);
  if (!m.instruments.empty()) {
    StageTimer t(w, StageId::kHaptics);
    update_grasps(m, c, s, w);
    for (std::size_t i = 0; i < m.instruments.size(); ++i) s.tools[i].controls = c.tool_end[i];
    update_tool_forces(m, rigid, s, w);
  }
  ++s.tick;
  check_deformation(m, s, w);
}

}  // namespace lapsph
