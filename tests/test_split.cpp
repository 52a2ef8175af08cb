// The split integrator (README Physics notes 7): explicit for the elastic force less its volumetric
// part, linearly implicit for the volumetric part. Checked here:
//   - the split is exact: the explicit part plus the volumetric force of the current pressure is
//     the whole elastic force, for every law;
//   - the implicit solve is consistent: over one substep from rest it moves the particles as the
//     explicit integrator does, to first order in dt;
//   - (statics against the explicit reference: tests/test_cantilever.cpp, labelled slow);
//   - its step is the shear wave's, and a nearly incompressible block runs far past the explicit
//     limit without blowing up;
//   - determinism: the same bits on 1, 2 and 3 threads, and when resumed from a saved state.
#include <gtest/gtest.h>

#include <random>
#include <sstream>

#include "elastic_fixture.h"
#include "test_scenes.h"

using namespace lapsph;
using namespace lapsph::test;

namespace {

// The mode of the real-time scenes that run the split integrator (linear correction, midpoint rule);
// the accurate mode where a test says so
std::string split_elasticity(bool accurate = false) { return accurate ? R"({"damping": 0})" : R"({"damping": 0, "correction": "linear"})"; }

Block split_block(const std::string& material, int n = 8, double dx = 0.005, bool accurate = false) {
  return make_block(n, n, n, dx, material, split_elasticity(accurate), "");
}

// A smooth nonlinear deformation: affine stretch-shear plus a bend.
std::vector<Vec3> deformed(const Model& m) {
  Mat3 A;
  A << 1.06, 0.04, -0.02, 0.01, 0.95, 0.03, -0.03, 0.02, 1.02;
  std::vector<Vec3> x;
  for (const Vec3& X : m.rest_position) x.push_back(A * X + Vec3(0, 0, 3.0 * X.x() * X.x()));
  return x;
}

Model with_integrator(Model m, IntegratorKind k) {
  m.integrator = k;
  return m;
}

}  // namespace

// f_explicit(split) + f_vol(pressure) = f_full, particle by particle. The operator that carries the
// volumetric force is stored in float (the solve's tolerance is 1e-3), so the bound is float
// rounding of each pair term, about 1e-7 of the largest force; 1e-5 leaves room for the sums.
TEST(Split, ExplicitPartPlusPressureForceIsTheWholeElasticForce) {
  for (const char* material : {R"({"youngs_modulus": 10000, "poisson_ratio": 0.49, "density": 1000})",
                               R"({"model": "organ_paper", "preset": "liver"})", R"({"model": "organ_hyperelastic", "preset": "liver"})",
                               R"({"model": "organ_hyperelastic", "preset": "kidney"})"}) {
    Block b = split_block(material);
    const std::vector<Vec3> x = deformed(b.model);
    const Scratch full = forces_at(with_integrator(b.model, IntegratorKind::kSymplecticEuler), x);
    const Model sm = with_integrator(b.model, IntegratorKind::kSplit);
    const Scratch part = forces_at(sm, x);
    double scale = 0, worst = 0, vol = 0;
    for (int i = 0; i < sm.particle_count(); ++i) {
      const Vec3 fv = volumetric_force(sm.elastic, part.volume, part.volume.pressure, i);
      scale = std::max(scale, full.force[i].norm());
      vol = std::max(vol, fv.norm());
      worst = std::max(worst, (part.force[i] + fv - full.force[i]).norm());
    }
    std::printf("  %-60s largest force %.3e N, volumetric part %.3e N, split error %.2e of it\n", material, scale, vol, worst / scale);
    EXPECT_GT(vol, 1e-3 * scale) << "the volumetric part must carry force: " << material;
    EXPECT_LT(worst, 1e-5 * scale) << material;
  }
}

// One substep from rest under a prescribed deformation: the implicit volumetric update differs from
// the explicit kick only by the pressure's change over the step (k dt J v, itself O(dt^2) from
// rest), so the relative difference of the velocities is O(dt^2) (solved to the finest tolerance,
// 1e-6, so that it does not hide it): halving dt must quarter it (measured ratio 4.0; bound 3). The
// Model asks for 1e-12, past what the float operator resolves: before the solve stopped at
// kFinestTolerance, steps taken on the rounding there ran the pressure to infinity.
TEST(Split, OneSubstepAgreesWithTheExplicitKickToFirstOrder) {
  Block b = split_block(R"({"model": "organ_paper", "preset": "liver"})");
  Model sm = with_integrator(b.model, IntegratorKind::kSplit);
  sm.implicit_tolerance = 1e-12;  // asks for more than the float operator resolves: solved to kFinestTolerance
  sm.implicit_max_iterations = 1000;
  const Model em = with_integrator(b.model, IntegratorKind::kSymplecticEuler);
  const std::vector<Vec3> x = deformed(b.model);
  auto velocity_after = [&](const Model& m, double dt) {
    State s = still_at(x);
    Scratch w = make_scratch(m);
    ThreadPool pool(1);
    for (Vec3& f : w.force) f.setZero();
    if (m.integrator == IntegratorKind::kSplit) prepare_volumetric(m, s, w);
    accumulate_elastic_forces(m, s, w, pool);
    kick(m, w, dt, s, pool);
    if (m.integrator == IntegratorKind::kSplit) solve_volumetric(m, dt, s, w, pool);
    return s.velocity;
  };
  double rel[2];
  const double dts[2] = {4e-6, 2e-6};
  for (int k = 0; k < 2; ++k) {
    const auto vs = velocity_after(sm, dts[k]), ve = velocity_after(em, dts[k]);
    double diff = 0, norm = 0;
    for (std::size_t i = 0; i < vs.size(); ++i) diff += (vs[i] - ve[i]).squaredNorm(), norm += ve[i].squaredNorm();
    rel[k] = std::sqrt(diff / norm);
    std::printf("  dt %.0e s: split vs explicit velocity after one substep differ by %.3e (relative)\n", dts[k], rel[k]);
  }
  EXPECT_LT(rel[0], 0.05);
  EXPECT_GT(rel[0] / rel[1], 3.0) << "the relative difference must shrink like dt^2";
}

// The solve sums the force it applies, f_vol(sigma0) + sum of alpha f_vol(p) over its steps, inside its
// own passes instead of a pass over the solved pressure (src/engine/volume_solve.cpp). It must be
// f_vol(sigma) of the pressure the CG ended at, and the force pass's f_vol of the solve's start that
// of the start (sigma0 plus the State's last increment).
// Both sides come from the float operator; the running sum adds float rounding of each step's
// force, about 1e-7 of the largest each (measured 4e-7), so 1e-5 of the largest force bounds it;
// dropping the last step's term is off by 6e-3 (measured), and half of sigma0's force by 1.2.
TEST(Split, TheAppliedPressureForceIsThatOfTheSolvedPressure) {
  Block b = split_block(R"({"model": "organ_paper", "preset": "liver"})");
  Model m = with_integrator(b.model, IntegratorKind::kSplit);
  m.implicit_tolerance = 1e-3;
  State s = still_at(deformed(m));
  // a last increment, varying over the block, for the solve to start from
  for (int i = 0; i < m.particle_count(); ++i) s.pressure_increment.push_back(50.0 * std::sin(300.0 * m.rest_position[i].x()));
  Scratch w = make_scratch(m);
  ThreadPool pool(2);
  for (Vec3& f : w.force) f.setZero();
  prepare_volumetric(m, s, w);
  accumulate_elastic_forces(m, s, w, pool);
  for (int i = 0; i < m.particle_count(); ++i)
    ASSERT_EQ(w.volume.start_pressure[i], w.volume.pressure[i] + s.pressure_increment[i]) << "the start is sigma0 plus the increment";
  const std::vector<Vec3> before = s.velocity;
  const double dt = 2e-4;
  solve_volumetric(m, dt, s, w, pool, SplitPasses::kKickSolveDrift);
  ASSERT_GE(w.volume.iterations_total, 3) << "a solve of several steps";
  double scale = 0, start_error = 0, solved_error = 0, kick_error = 0;
  for (int i = 0; i < m.particle_count(); ++i) scale = std::max(scale, w.volume.solved_force[i].norm());
  for (int i = 0; i < m.particle_count(); ++i) {
    start_error = std::max(start_error, (w.volume.start_force[i].head<3>() - volumetric_force(m.elastic, w.volume, w.volume.start_pressure, i)).norm());
    solved_error = std::max(solved_error, (w.volume.solved_force[i].head<3>() - volumetric_force(m.elastic, w.volume, w.volume.sigma, i)).norm());
    // the fused kick: v = v0 + dt M^-1 (f_explicit + f_vol(sigma))
    const Vec3 expected = before[i] + dt * m.inverse_mass[i] * (w.force[i] + w.volume.solved_force[i].head<3>());
    kick_error = std::max(kick_error, (s.velocity[i] - expected).norm() / std::max(1e-300, expected.norm() + before[i].norm()));
  }
  std::printf("  %lld CG steps; largest pressure force %.3e N; f_vol(start) off by %.2e of it, f_vol(sigma) by %.2e; velocity %.1e\n",
              static_cast<long long>(w.volume.iterations_total), scale, start_error / scale, solved_error / scale, kick_error);
  EXPECT_GT(scale, 0.0);
  EXPECT_LT(start_error, 1e-5 * scale);
  EXPECT_LT(solved_error, 1e-5 * scale);
  EXPECT_LT(kick_error, 1e-12);
}

// The same bits for 1, 2 and 3 threads: the elastic beam at 2.5 mm (2,560 particles, so the SPH
// loops and the solve's reduction blocks split across threads), and resumed from a saved state.
TEST(Split, DeterministicAcrossThreadsAndResumable) {
  const std::string text = edit(edit(kBeamScene, "\"spacing\": 0.01", "\"spacing\": 0.0025"), "\"max_substep\": 0.00025",
                                "\"integrator\": \"split\"");
  auto scene = parse_scene(text, "t.json");
  ASSERT_TRUE(scene.ok()) << scene.error().what();
  auto built = build_scene(*scene);
  ASSERT_TRUE(built.ok()) << built.error().what();
  const Model& m = built->model;
  ASSERT_EQ(m.integrator, IntegratorKind::kSplit);
  SteadyClock clock;
  auto run = [&](int threads, State s, std::int64_t ticks) {
    Scratch w = make_scratch(m);
    ThreadPool pool(threads);
    RunReport r = run_loop(*built, s, w, pool, {ticks, false}, clock, {});
    EXPECT_TRUE(r.completed) << r.failure;
    EXPECT_GT(w.volume.iterations_total, 0) << "the solve must iterate";
    return s;
  };
  const State one = run(1, initial_state(m), 10);
  EXPECT_EQ(state_hash(one), state_hash(run(2, initial_state(m), 10)));
  EXPECT_EQ(state_hash(one), state_hash(run(3, initial_state(m), 10)));
  const State half = run(2, initial_state(m), 4);
  EXPECT_EQ(state_hash(one), state_hash(run(2, half, 6))) << "a saved state resumes bit for bit";
}

// Each solve starts from sigma0 plus the increment the last one added to its own sigma0
// (State::pressure_increment): the pressure changes smoothly from substep to substep, so that
// start is closer. The loaded beam of the paper's liver law at 5 mm (split, 3 substeps a tick), as
// run, against the same run with the increment dropped before every tick (so each tick's first
// solve starts from sigma0): the increment is the last solve's sigma - sigma0 bit for bit; the runs agree to the
// solve's tolerance, and the carried start takes fewer iterations. And it is part of the State: a
// run resumed without it takes other iterations and ends elsewhere.
TEST(Split, EachSolveStartsFromTheLastOnesIncrement) {
  const std::string text = edit(edit(edit(kBeamScene, "\"spacing\": 0.01", "\"spacing\": 0.005"), "\"max_substep\": 0.00025,",
                                     "\"integrator\": \"split\", \"implicit_tolerance\": 1e-3,"),
                                R"({"model": "hookean", "youngs_modulus": 10000, "poisson_ratio": 0.45, "density": 1000})",
                                R"({"model": "organ_paper", "preset": "liver"})");
  auto scene = parse_scene(text, "t.json");
  ASSERT_TRUE(scene.ok()) << scene.error().what();
  auto built = build_scene(*scene);
  ASSERT_TRUE(built.ok()) << built.error().what();
  const Model& m = built->model;
  ASSERT_EQ(m.integrator, IntegratorKind::kSplit);
  ThreadPool pool(2);
  struct Result {
    State state;
    std::int64_t iterations = 0;
    double increment_error = 0.0, largest_increment = 0.0;
  };
  auto run = [&](State s, int ticks, bool carry) {
    Result r;
    Scratch w = make_scratch(m);
    for (int t = 0; t < ticks; ++t) {
      if (!carry) s.pressure_increment.clear();
      step_tick(m, scripted_controls(m, state_time(m, s)), s, w, pool, nullptr);
      EXPECT_FALSE(w.failure.failed) << w.failure.message;
      for (int i = 0; i < m.particle_count(); ++i) {
        r.increment_error = std::max(r.increment_error, std::abs(s.pressure_increment[i] - (w.volume.sigma[i] - w.volume.pressure[i])));
        r.largest_increment = std::max(r.largest_increment, std::abs(s.pressure_increment[i]));
      }
    }
    r.iterations = w.volume.iterations_total;
    r.state = std::move(s);
    return r;
  };
  const int ticks = 40;
  const Result carried = run(initial_state(m), ticks, true), fresh = run(initial_state(m), ticks, false);
  double diff = 0.0, travel = 0.0;
  for (int i = 0; i < m.particle_count(); ++i) {
    diff = std::max(diff, (carried.state.position[i] - fresh.state.position[i]).norm());
    travel = std::max(travel, (carried.state.position[i] - m.rest_position[i]).norm());
  }
  std::printf("  %d ticks: %lld CG iterations from the last increment, %lld from sigma0; largest increment %.3g Pa; "
              "the runs differ by %.2e m of %.2e m travelled\n",
              ticks, static_cast<long long>(carried.iterations), static_cast<long long>(fresh.iterations), carried.largest_increment, diff, travel);
  EXPECT_EQ(carried.increment_error, 0.0);
  EXPECT_GT(carried.largest_increment, 0.0);
  EXPECT_LT(carried.iterations, fresh.iterations);
  EXPECT_LT(diff, 1e-4 * travel);  // measured 2.7e-6: each solve stops at a relative residual of 1e-3
  // part of the State: resumed without it, the run goes elsewhere
  const Result first = run(initial_state(m), ticks / 2, true);
  State dropped = first.state;
  dropped.pressure_increment.clear();
  EXPECT_EQ(state_hash(run(first.state, ticks / 2, true).state), state_hash(carried.state));
  EXPECT_NE(state_hash(run(dropped, ticks / 2, true).state), state_hash(carried.state));
}

// A nearly incompressible block (nu = 0.499) released from a 10 % simple shear (isochoric, as
// tissue deforms): the split step is the shear wave's (16x the explicit bulk limit at this nu), and
// it oscillates without a non-finite value, an inverted particle or a gain of energy: kinetic plus
// strain energy at the end stays within the symplectic Euler's bounded oscillation of the start
// (the implicit volumetric part only damps).
TEST(Split, NearlyIncompressibleBlockRunsAtTheShearStep) {
  const std::string text = R"({"format": "lapsph-scene", "version": 1,
    "simulation": {"duration": 0.05, "gravity": [0, 0, 0], "integrator": "split"},
    "elasticity": {"damping": 0},
    "materials": {"m": {"youngs_modulus": 10000, "poisson_ratio": 0.499, "density": 1000}},
    "bodies": [{"name": "cube", "material": "m", "spacing": 0.005,
                "shape": {"type": "box", "center": [0, 0, 0], "size": [0.04, 0.04, 0.04]}}],
    "fixed": [{"region": {"type": "box", "center": [0, 0, -0.02], "size": [1, 1, 0.0055]}}]})";
  auto scene = parse_scene(text, "cube.json");
  ASSERT_TRUE(scene.ok()) << scene.error().what();
  auto built = build_scene(*scene);
  ASSERT_TRUE(built.ok()) << built.error().what();
  const Model& m = built->model;
  const double split_dt = rest_stable_substep(m);
  const double explicit_dt = rest_stable_substep(m, IntegratorKind::kSymplecticEuler);
  std::printf("  nu 0.499: rest stable step %.3e s split, %.3e s explicit (ratio %.1f)\n", split_dt, explicit_dt, split_dt / explicit_dt);
  EXPECT_GT(split_dt / explicit_dt, 12.0) << "sqrt((1 - nu) / (1 - 2 nu)) = 15.8 at nu = 0.499";
  State s = initial_state(m);
  auto energy = [&](const State& st) {
    double kinetic = 0;
    for (int i = 0; i < m.particle_count(); ++i) kinetic += 0.5 * m.mass[i] * st.velocity[i].squaredNorm();
    return kinetic + elastic_energy(m, forces_at(m, st.position));
  };
  for (int i = 0; i < m.particle_count(); ++i) s.position[i].x() += 0.1 * (m.rest_position[i].z() + 0.0175);
  const double initial = energy(s);
  Scratch w = make_scratch(m);
  ThreadPool pool(2);
  SteadyClock clock;
  RunReport r = run_loop(*built, s, w, pool, {built->config.ticks_total, false}, clock, {});
  EXPECT_TRUE(r.completed) << r.failure;
  for (int i = 0; i < m.particle_count(); ++i) ASSERT_TRUE(s.position[i].allFinite());
  const double end = energy(s);
  std::printf("  released from 10 %% shear: %d substeps per tick at most, %lld CG iterations, energy %.4e J (initial %.4e)\n",
              r.max_substeps, static_cast<long long>(w.volume.iterations_total), end, initial);
  EXPECT_LE(r.max_substeps, 4) << "the explicit integrators need 28";
  EXPECT_LT(end, 1.05 * initial);
}

namespace {

// Steps a perturbed block at one fixed substep per tick of `dt`, the guard out of the way (a CFL
// number far past any the scene parser accepts): stayed near rest, or blew up.
bool runs_at(Model m, double dt, int ticks) {
  m.tick_dt = dt, m.max_substep_dt = dt, m.min_substeps_per_tick = 1, m.cfl = 1e3;
  State s = initial_state(m);
  std::uint64_t seed = 12345;
  auto noise = [&] {
    seed = seed * 6364136223846793005ull + 1442695040888963407ull;
    return (static_cast<double>(seed >> 11) / 9007199254740992.0 - 0.5) * 1e-7;
  };
  for (int i = 0; i < m.particle_count(); ++i)
    if (m.inverse_mass[i] > 0) s.position[i] += Vec3(noise(), noise(), noise());
  Scratch w = make_scratch(m);
  ThreadPool pool(1);
  const Controls c = scripted_controls(m, 0.0);
  for (int t = 0; t < ticks; ++t) {
    step_tick(m, c, s, w, pool, nullptr);
    EXPECT_EQ(w.substeps_last_tick, 1) << "the guard must not subdivide the step under test";
    if (w.failure.failed) return false;
  }
  for (int i = 0; i < m.particle_count(); ++i)
    if ((s.position[i] - m.rest_position[i]).norm() > 1e-4) return false;  // grew a thousandfold: unstable
  return true;
}

}  // namespace

// The pressure solve holds the particles a grasp or an instrument holds this tick (zero inverse mass
// along the held axes, or along the instrument's normal). prepare_volumetric sets only those and puts
// back what the last tick held; after a grasp lets go and a push moves to other particles, the solve's
// entries must be bit for bit those a fresh scratch prepares from the same state. A particle left
// held after its release would stay still in the solve.
TEST(Split, TheSolveFreesWhatAGraspOrAPushNoLongerHolds) {
  Block b = split_block(R"({"youngs_modulus": 10000, "poisson_ratio": 0.45, "density": 1000})", 4, 0.01);
  Model m = with_integrator(b.model, IntegratorKind::kSplit);
  m.fixed_axes[0] = 4, m.fixed_axes[1] = 7, m.inverse_mass[1] = 0.0;  // a roller along z, and a clamp
  State s = initial_state(m);
  Scratch w = make_scratch(m);
  auto hold = [&](std::vector<std::int32_t> grasped, std::vector<std::int32_t> pushed) {
    s.grasped.clear();
    for (std::int32_t j : grasped) s.grasped.push_back({0, j, Vec3::Zero()});
    s.tool_contact = pushed;
    s.tool_contact_normal.assign(pushed.size(), Vec3(0.0, 0.6, 0.8));
    prepare_volumetric(m, s, w);
  };
  hold({3, 5, 9}, {0, 1, 7, 11, 20});
  ASSERT_EQ(w.volume.pushed, (std::vector<std::int32_t>{7, 11, 20})) << "the roller's and the clamp's particles are held whole, the others along n";
  EXPECT_TRUE(w.volume.inverse_mass[3].isZero());
  hold({5}, {12, 3});  // the grasp lets go of 3 and 9; the push moves on
  Scratch fresh = make_scratch(m);
  prepare_volumetric(m, s, fresh);
  EXPECT_EQ(w.volume.pushed, fresh.volume.pushed);
  for (std::int32_t i = 0; i < m.particle_count(); ++i) {
    ASSERT_TRUE(w.volume.inverse_mass[i] == fresh.volume.inverse_mass[i]) << "particle " << i;
    ASSERT_TRUE(w.volume.volume_inverse_mass_f[i] == fresh.volume.volume_inverse_mass_f[i]) << "particle " << i;
    ASSERT_TRUE(w.volume.normal[i] == fresh.volume.normal[i]) << "particle " << i;
  }
  EXPECT_FALSE(w.volume.inverse_mass[9].isZero()) << "released";
}

// The measured stability limit (validate prints it) is the real one: power iteration gives
// omega_max of the force Jacobian, and a step 5 % past 2 / omega_max blows up from a 1e-7 m
// perturbation within 400 steps while one 5 % below stays at rest, for velocity Verlet and for
// the split integrator's explicit part. The heuristic guard is the same limit times a constant
// (printed: about 0.6 of dx / c_p for velocity Verlet). In the accurate mode (quadratic correction,
// second-order quadrature) the same holds for velocity Verlet; for the split integrator the real
// limit lies further out: 1.3x runs and 1.5x blows up (measured), so the guard is on the safe side
// there. (The power iteration sees the explicit force alone; the step also has the implicit
// solve, which acts on the same modes. Why that matters in this mode and not in the linear one is
// not pinned down.)
TEST(Split, MeasuredStabilityLimitIsTheRealOne) {
  for (const bool accurate : {false, true}) {
    for (IntegratorKind k : {IntegratorKind::kVelocityVerlet, IntegratorKind::kSplit}) {
      Block b = split_block(R"({"youngs_modulus": 10000, "poisson_ratio": 0.45, "density": 1000})", 6, 0.01, accurate);
      Model m = with_integrator(b.model, k);
      for (int i = 0; i < m.particle_count(); ++i)  // clamp the bottom layer
        if (m.rest_position[i].z() < -0.02) m.inverse_mass[i] = 0, m.clamped[i] = 1, m.fixed_axes[i] = 7;
      ThreadPool pool(1);
      const double limit = 2.0 / rest_max_frequency(m, pool)[0];
      const double past = accurate && k == IntegratorKind::kSplit ? 1.5 : 1.05;
      const bool below = runs_at(m, 0.95 * limit, 400), above = runs_at(m, past * limit, 400);
      std::printf("  %s, %s: measured limit %.4e s, the guard's dx / c_p (CFL 1) %.4e s; 0.95x %s, %.2fx %s\n",
                  k == IntegratorKind::kSplit ? "split" : "velocity Verlet", accurate ? "accurate mode" : "linear correction", limit,
                  rest_stable_substep(m) / m.cfl, below ? "runs" : "blows up", past, above ? "runs" : "blows up");
      EXPECT_TRUE(below);
      EXPECT_FALSE(above);
      // "stability": "measured" puts the guard's rest step at cfl times that limit
      Model measured = m;
      measure_stability(measured, pool);
      EXPECT_NEAR(rest_stable_substep(measured) / measured.cfl, limit, 1e-9 * limit);
    }
  }
}

namespace {

// A ball probe (R = 5 mm) pressed 1.5 mm into a 3 x 2 x 1.2 cm pad of 10 kPa, nu = 0.45 tissue held
// at its base, over 0.2 s, then held: the mean contact force over the hold (0.25-0.3 s), N.
std::string press_scene(const std::string& integrator, double max_substep) {
  std::ostringstream s;
  s.precision(17);
  s << R"({"format": "lapsph-scene", "version": 1,
    "simulation": {"duration": 0.3, "gravity": [0, 0, 0], "integrator": ")" << integrator << R"(", "max_substep": )" << max_substep
    << (integrator == "split" ? R"(, "cfl": 0.9)" : "") << R"(},
    "elasticity": {"damping": 10, "correction": "linear"},
    "materials": {"tissue": {"model": "hookean", "youngs_modulus": 10000, "poisson_ratio": 0.45, "density": 1000}},
    "bodies": [{"name": "pad", "material": "tissue", "spacing": 0.002,
                "shape": {"type": "box", "center": [0, 0, -0.006], "size": [0.03, 0.02, 0.012]}}],
    "fixed": [{"body": "pad", "region": {"type": "box", "center": [0, 0, -0.0115], "size": [1, 1, 0.0015]}}],
    "contact": {"pressure_mask": true},
    "instruments": [{"name": "probe", "spacing": 0.001, "friction": 0.2,
      "parts": [{"sphere": {"radius": 0.005, "center": [0, 0, 0.003]}}],
      "trocar": [0, 0, 0.1], "direction": [0, 0, -1], "up": [0, 1, 0],
      "keyframes": [{"time": 0.0, "insertion": 0.091}, {"time": 0.2, "insertion": 0.0935}]}]})";
  return s.str();
}

double held_probe_force(const std::string& integrator, double max_substep, int* substeps) {
  auto scene = parse_scene(press_scene(integrator, max_substep), "press.json");
  EXPECT_TRUE(scene.ok()) << scene.error().what();
  auto built = build_scene(*scene);
  EXPECT_TRUE(built.ok()) << built.error().what();
  const Model& m = built->model;
  struct Force final : RunObserver {
    double sum = 0;
    int count = 0;
    Status on_tick(const BuiltScene& b, const State& st, const TickFindings&) override {
      const double t = state_time(b.model, st);
      if (t >= 0.25 - 1e-9) sum += st.tools[0].contact_force.z(), ++count;
      return Ok{};
    }
  } force;
  State st = initial_state(m);
  Scratch w = make_scratch(m);
  ThreadPool pool(1);
  SteadyClock clock;
  RunReport r = run_loop(*built, st, w, pool, {built->config.ticks_total, false}, clock, {&force});
  EXPECT_TRUE(r.completed) << r.failure;
  *substeps = r.max_substeps;
  return force.sum / std::max(1, force.count);
}

}  // namespace

// The force the trainee feels does not depend on how the tick is divided (issue: within 10 % over
// 1x to 4x the substeps). The split integrator holds the particles an instrument pushes in its
// pressure solve, so the pressure they carry reaches the instrument; left free, they relieved it
// (on the mask_drag pad the held force was 13 % low at 2 substeps a tick before that). Measured
// now: within 0.2 % at 1x, 2x and 4x the guard's 2 substeps, and of velocity Verlet at its 12;
// bounds 3 % and 5 %.
TEST(Split, InstrumentForceDoesNotDependOnTheSubsteps) {
  int n_ref = 0;
  const double reference = held_probe_force("velocity_verlet", 1e-3, &n_ref);
  ASSERT_GT(reference, 1e-3) << "the probe must press";
  double first = 0;
  for (double max_substep : {1e-3, 2.5e-4, 1.25e-4}) {  // the guard's 2 substeps, then 4 and 8
    int n = 0;
    const double f = held_probe_force("split", max_substep, &n);
    std::printf("  split, %d substeps a tick: held force %.5f N (velocity Verlet, %d substeps: %.5f N, %+.2f %%)\n", n, f, n_ref, reference,
                100 * (f / reference - 1));
    if (first == 0) first = f;
    EXPECT_NEAR(f, first, 0.03 * first);
    EXPECT_NEAR(f, reference, 0.05 * reference);
  }
}

// The particles an instrument pushes are part of the State (the solve holds them), so a run resumed
// from a saved State in mid-press repeats the straight run bit for bit.
TEST(Split, ResumedMidPressIsBitIdentical) {
  auto scene = parse_scene(press_scene("split", 1e-3), "press.json");
  ASSERT_TRUE(scene.ok()) << scene.error().what();
  auto built = build_scene(*scene);
  ASSERT_TRUE(built.ok()) << built.error().what();
  const Model& m = built->model;
  SteadyClock clock;
  auto run = [&](State s, std::int64_t ticks) {
    Scratch w = make_scratch(m);
    ThreadPool pool(2);
    RunReport r = run_loop(*built, s, w, pool, {ticks, false}, clock, {});
    EXPECT_TRUE(r.completed) << r.failure;
    return s;
  };
  const State straight = run(initial_state(m), 150);
  const State half = run(initial_state(m), 120);
  ASSERT_FALSE(half.tool_contact.empty()) << "the probe must be pushing at the save";
  EXPECT_EQ(state_hash(run(half, 30)), state_hash(straight));
}
