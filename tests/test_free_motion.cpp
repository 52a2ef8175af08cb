// Motion without elasticity, against exact solutions: free fall, clamping, step and ramped loads.
#include <gtest/gtest.h>

#include "lapsph/app/loop.h"
#include "lapsph/engine/step.h"
#include "test_scenes.h"

using namespace lapsph;
using lapsph::test::edit;

namespace {

// A 6 x 6 x 6 free cube with an initial velocity; `extra` goes before "outputs".
std::string cube_scene(const std::string& sim, const std::string& extra = "") {
  return R"({"format": "lapsph-scene", "version": 1, "simulation": )" + sim + R"(,
    "materials": {"m": {"youngs_modulus": 1e4, "poisson_ratio": 0.4, "density": 1000}},
    "bodies": [{"name": "cube", "material": "m", "spacing": 0.01, "velocity": [0.3, -0.2, 1.5],
                "shape": {"type": "box", "center": [0.1, 0.2, 0.3], "size": [0.06, 0.06, 0.06]}}])" +
         extra + R"(, "outputs": {"frame_rate": 100}})";
}

struct Simulated {
  BuiltScene built;
  State start, end;
  const Model& model() const { return built.model; }
};

Simulated run(const std::string& text, int threads = 1) {
  auto scene = parse_scene(text, "t.json");
  EXPECT_TRUE(scene.ok()) << scene.error().what();
  auto built = build_scene(*scene);
  EXPECT_TRUE(built.ok()) << built.error().what();
  Simulated r{*built, initial_state(built->model), {}};
  r.end = r.start;
  Scratch scratch = make_scratch(r.model());
  ThreadPool pool(threads);
  SteadyClock clock;
  RunReport rep = run_loop(r.built, r.end, scratch, pool, {r.built.config.ticks_total, false}, clock, {});
  EXPECT_TRUE(rep.completed) << rep.failure;
  return r;
}

const Vec3 kV0(0.3, -0.2, 1.5);
const Vec3 kG(0.5, 0.0, -9.81);

}  // namespace

// Velocity Verlet integrates a constant acceleration exactly, so the only error is rounding:
// 2000 substeps of additions to coordinates of order 1 m, a few ulp (2e-16) each, stay below 1e-11 m.
TEST(FreeFall, VelocityVerletMatchesTheExactParabola) {
  Simulated r = run(cube_scene(R"({"duration": 0.5, "max_substep": 2.5e-4, "gravity": [0.5, 0, -9.81]})"));
  const double t = state_time(r.model(), r.end);
  ASSERT_DOUBLE_EQ(t, 0.5);
  double worst = 0;
  for (std::int32_t i = 0; i < r.model().particle_count(); ++i) {
    const Vec3 exact = r.model().rest_position[i] + kV0 * t + 0.5 * kG * t * t;
    worst = std::max(worst, (r.end.position[i] - exact).norm());
    EXPECT_LT((r.end.velocity[i] - (kV0 + kG * t)).norm(), 1e-12);
  }
  std::printf("  free fall, velocity Verlet: worst position error %.3g m after %.1f s\n", worst, t);
  EXPECT_LT(worst, 1e-11);
}

// Symplectic Euler (kick then drift) gives x_n = x0 + v0 t + g dt^2 n(n+1)/2, which is the parabola
// plus g dt t / 2: first order, as it should be.
TEST(FreeFall, SymplecticEulerMatchesItsDiscreteSolution) {
  Simulated r = run(cube_scene(R"({"duration": 0.2, "max_substep": 5e-4, "integrator": "symplectic_euler", "gravity": [0.5, 0, -9.81]})"));
  const double dt = r.model().max_substep_dt;
  const double n = static_cast<double>(r.end.tick * r.model().min_substeps_per_tick);
  const double t = n * dt;
  for (std::int32_t i = 0; i < r.model().particle_count(); ++i) {
    const Vec3 discrete = r.model().rest_position[i] + kV0 * t + kG * dt * dt * n * (n + 1) / 2;
    EXPECT_LT((r.end.position[i] - discrete).norm(), 1e-11);
  }
  const Vec3 exact = r.model().rest_position[0] + kV0 * t + 0.5 * kG * t * t;
  EXPECT_NEAR((r.end.position[0] - exact).norm(), 0.5 * kG.norm() * dt * t, 1e-11);
}

TEST(FreeFall, ClampedParticlesStayExactlyAtRest) {
  // the cube flies off at 1.5 m/s from a clamped layer: without elasticity it tears freely
  Simulated r = run(cube_scene(R"({"duration": 0.1})",
                         R"(, "elasticity": {"enabled": false}, "fixed": [{"region": {"type": "box", "center": [0.1, 0.2, 0.275], "size": [1, 1, 0.011]}}])"));
  int clamped = 0;
  for (std::int32_t i = 0; i < r.model().particle_count(); ++i) {
    if (!r.model().clamped[i]) continue;
    ++clamped;
    EXPECT_EQ(r.end.position[i], r.model().rest_position[i]);
    EXPECT_EQ(r.end.velocity[i], Vec3::Zero());
  }
  EXPECT_EQ(clamped, 36);
}

// A step load over the whole body with no gravity: x = X + v0 t + F t^2 / (2 M), exact for Verlet.
TEST(Loads, StepLoadAcceleratesTheBodyAsFOverM) {
  Simulated r = run(cube_scene(R"({"duration": 0.1, "gravity": [0, 0, 0]})",
                         R"(, "loads": [{"region": {"type": "sphere", "center": [0.1, 0.2, 0.3], "radius": 1}, "force": [0.2, 0, -0.4]}])"));
  const double M = r.built.config.bodies[0].mass;
  const Vec3 a = Vec3(0.2, 0, -0.4) / M;
  const double t = 0.1;
  for (std::int32_t i = 0; i < r.model().particle_count(); ++i)
    EXPECT_LT((r.end.position[i] - (r.model().rest_position[i] + kV0 * t + 0.5 * a * t * t)).norm(), 1e-12);
}

// A ramped load: the script sets the factor at the start of each tick, so within a tick the force is
// constant and Verlet is exact piece by piece. The continuous ramp x = a t^3 / (6 T) differs by the
// half-tick lag of that sampling, bounded by a (tick / T) t^2 / 2.
TEST(Loads, RampedLoadFollowsItsScript) {
  const double T = 0.05, t = 0.04;
  Simulated r = run(cube_scene(R"({"duration": 0.04, "gravity": [0, 0, 0]})",
                         R"(, "loads": [{"region": {"type": "sphere", "center": [0.1, 0.2, 0.3], "radius": 1}, "force": [0, 0, -1], "ramp": 0.05}])"));
  const double a = -1.0 / r.built.config.bodies[0].mass;
  double x = 0, v = 0;  // per-tick exact integration of the piecewise-constant script
  for (int k = 0; k < 40; ++k) {
    const double ak = a * std::min(1.0, k * 1e-3 / T);
    x += v * 1e-3 + 0.5 * ak * 1e-6;
    v += ak * 1e-3;
  }
  const double uz = r.end.position[0].z() - r.model().rest_position[0].z() - kV0.z() * t;
  EXPECT_NEAR(uz, x, 1e-12);
  const double continuous = a * t * t * t / (6 * T);
  EXPECT_LE(std::abs(uz - continuous), std::abs(a) * (1e-3 / T) * t * t / 2);
  EXPECT_GT(std::abs(uz - continuous), 0.0) << "the tick sampling is visible, so the bound is what is tested";
}

TEST(Controls, ScriptRampsEachLoadFromItsStart) {
  Model m;
  m.loads.resize(2);
  m.loads[0].ramp = 0.1;
  m.loads[1].start = 0.05;
  EXPECT_EQ(scripted_controls(m, 0.0).load_factor, (std::vector<double>{0.0, 0.0}));
  EXPECT_EQ(scripted_controls(m, 0.05).load_factor, (std::vector<double>{0.5, 1.0}));
  EXPECT_EQ(scripted_controls(m, 0.2).load_factor, (std::vector<double>{1.0, 1.0}));
}
