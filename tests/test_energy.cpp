// Energy: the elastic force is minus the gradient of the discrete strain energy, velocity Verlet
// keeps an undamped vibration's energy bounded, and RK2 gains energy at the derived rate
// 1 + (w dt)^4 / 4 per step (README Physics notes 4).
#include <gtest/gtest.h>

#include <random>

#include "elastic_fixture.h"

using namespace lapsph;
using namespace lapsph::test;

namespace {

double energy_at(const Model& m, const std::vector<Vec3>& x) { return elastic_energy(m, forces_at(m, x)); }

// Runs `steps` steps of length dt with the model's integrator, the CFL guard out of the way.
struct Oscillation {
  std::vector<double> energy;  // after each step, J
};
Oscillation oscillate(Model m, IntegratorKind integrator, double dt, std::vector<Vec3> x0, int steps,
                      const std::function<double(const Model&, const State&, Scratch&)>& energy) {
  m.integrator = integrator;
  m.tick_dt = m.max_substep_dt = dt;
  m.min_substeps_per_tick = 1;
  m.cfl = 1e9;
  State s;
  s.position = std::move(x0);
  s.velocity.assign(s.position.size(), Vec3::Zero());
  Scratch w = make_scratch(m);
  ThreadPool pool(1);
  const Controls c = scripted_controls(m, 0.0);
  Oscillation o;
  for (int k = 0; k < steps; ++k) {
    step_tick(m, c, s, w, pool, nullptr);
    EXPECT_FALSE(w.failure.failed) << w.failure.message;
    o.energy.push_back(energy(m, s, w));
  }
  return o;
}

double kinetic(const Model& m, const State& s) {
  double k = 0;
  for (int i = 0; i < m.particle_count(); ++i) k += 0.5 * m.mass[i] * s.velocity[i].squaredNorm();
  return k;
}

}  // namespace

// f = -dE/dx checked by central differences on a random configuration of a corrected block with a
// boundary (where B varies): this is what makes the gather form of eqs. 6-7 energy-consistent. With
// the quadratic correction a pair's coefficients are not antisymmetric, and the force reads each
// pair's reverse coefficient: checked the same way.
TEST(EnergyConsistency, ElasticForceIsMinusTheEnergyGradient) {
  for (const char* correction : {R"({"correction": "linear"})", R"({"correction": "quadratic"})",
                                  R"({"correction": "quadratic", "quadrature": "second_order"})"})
  for (const char* material : {R"({"youngs_modulus": 10000, "poisson_ratio": 0.3, "density": 1000})",
                               R"({"model": "organ_hyperelastic", "preset": "liver"})"}) {
    Block b = make_block(5, 4, 4, 0.01, material, correction);
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> jitter(-4e-4, 4e-4);
    std::vector<Vec3> x = b.model.rest_position;
    for (Vec3& p : x) p += Vec3(jitter(rng), jitter(rng), jitter(rng));
    const Scratch w = forces_at(b.model, x);
    double worst = 0, scale = 0;
    for (int i : {0, 17, 40, 79}) {
      for (int c = 0; c < 3; ++c) {
        const double e = 1e-7;
        std::vector<Vec3> xp = x, xm = x;
        xp[i][c] += e, xm[i][c] -= e;
        const double grad = (energy_at(b.model, xp) - energy_at(b.model, xm)) / (2 * e);
        worst = std::max(worst, std::abs(w.force[i][c] + grad));
        scale = std::max(scale, std::abs(w.force[i][c]));
      }
    }
    std::printf("  %s %s: max |f + dE/dx| / max |f| = %.2e\n", correction, material, worst / scale);
    // measured 1.2e-9 (hookean) and 2.8e-10: the central difference's rounding floor, eps |E| / e;
    // a missing or wrong term is off by far more
    EXPECT_LT(worst, 3e-9 * scale);
  }
}

// A pair of particles is a spring along its axis; at small amplitude an exact harmonic oscillator
// of w^2 = k (1/m1 + 1/m2), with k measured from the force at a tiny stretch.
class PairOscillator : public ::testing::Test {
 protected:
  void SetUp() override {
    block = std::make_unique<Block>(make_block(2, 1, 1, 0.01, kSoft));
    const Model& m = block->model;
    std::vector<Vec3> x = m.rest_position;
    x[1].x() += 1e-7;
    k = -forces_at(m, x).force[1].x() / 1e-7;
    omega = std::sqrt(2 * k / m.mass[0]);
    stretched = m.rest_position;
    stretched[1].x() += amplitude;
  }
  double energy(const Model& m, const State& s) const {
    const double d = (s.position[1] - s.position[0]).x() - 0.01;
    return kinetic(m, s) + 0.5 * k * d * d;
  }
  std::unique_ptr<Block> block;
  double k = 0, omega = 0, amplitude = 1e-7;  // 1e-5 strain: nonlinearity ~1e-5, far below what is tested
  std::vector<Vec3> stretched;
};

TEST_F(PairOscillator, VelocityVerletEnergyStaysBounded) {
  const double wdt = 0.5;
  Oscillation o = oscillate(block->model, IntegratorKind::kVelocityVerlet, wdt / omega, stretched, 4000,
                            [&](const Model& m, const State& s, Scratch&) { return energy(m, s); });
  const double e0 = 0.5 * k * amplitude * amplitude;
  double worst = 0, late = 0;
  for (std::size_t i = 0; i < o.energy.size(); ++i) {
    worst = std::max(worst, std::abs(o.energy[i] / e0 - 1));
    if (i >= 3000) late = std::max(late, std::abs(o.energy[i] / e0 - 1));
  }
  std::printf("  Verlet, w dt = %.2f, %zu steps (%.0f periods): max energy error %.4f (bound (w dt)^2/4 = %.4f), last quarter %.4f\n", wdt,
              o.energy.size(), 4000 * wdt / (2 * std::numbers::pi), worst, wdt * wdt / 4, late);
  EXPECT_LT(worst, wdt * wdt / 4 * 1.05);
  EXPECT_LT(late, wdt * wdt / 4 * 1.05) << "no drift: the error at the end is no larger than the bound";
}

TEST_F(PairOscillator, RK2GainsEnergyAtTheDerivedRate) {
  const double wdt = 0.5;
  const int steps = 400;
  Oscillation o = oscillate(block->model, IntegratorKind::kRK2, wdt / omega, stretched, steps,
                            [&](const Model& m, const State& s, Scratch&) { return energy(m, s); });
  // fit the growth over whole oscillations: the energy wobbles within a period
  const double e0 = 0.5 * k * amplitude * amplitude;
  const double measured = std::log(o.energy.back() / e0) / steps;
  const double derived = std::log(1 + std::pow(wdt, 4) / 4);
  std::printf("  RK2, w dt = %.2f: energy x%.1f over %d steps; growth per step %.5f, derived log(1 + (w dt)^4/4) = %.5f\n", wdt,
              o.energy.back() / e0, steps, measured, derived);
  EXPECT_NEAR(measured, derived, 0.05 * derived);
}

// Many modes at once: a block with a clamped base, kicked with random velocities, undamped, at the
// CFL step; total energy (kinetic + SPH strain energy) must neither drift nor grow.
TEST(Energy, VerletKeepsAMultiModeVibrationBounded) {
  Block b = make_block(5, 5, 5, 0.01, kSoft, "{}", R"(, "fixed": [{"region": {"type": "box", "center": [0, 0, -0.02], "size": [1, 1, 0.011]}}])");
  Model& m = b.model;
  State s = initial_state(m);
  std::mt19937 rng(3);
  std::normal_distribution<double> v(0, 0.01);
  for (int i = 0; i < m.particle_count(); ++i)
    if (!m.clamped[i]) s.velocity[i] = Vec3(v(rng), v(rng), v(rng));
  Scratch w = make_scratch(m);
  ThreadPool pool(1);
  SteadyClock clock;
  const double e0 = kinetic(m, s);
  std::vector<double> energy;
  const BuiltScene built{m, b.config};
  for (int tick = 0; tick < 200; ++tick) {
    run_loop(built, s, w, pool, {1, false}, clock, {});
    energy.push_back(kinetic(m, s) + elastic_energy(m, w));
  }
  double worst = 0;
  for (double e : energy) worst = std::max(worst, std::abs(e / e0 - 1));
  const double drift = std::abs(energy.back() - energy[energy.size() / 2]) / e0;
  std::printf("  multi-mode block, Verlet at CFL %.1f, %d substeps/tick: max energy error %.4f, drift over the second half %.4f\n", m.cfl,
              w.max_substeps, worst, drift);
  EXPECT_LT(worst, 0.05);
  EXPECT_LT(drift, 0.02);
}
