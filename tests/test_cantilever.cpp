// Cantilever beams against beam theory (README Physics notes 5): small deflection under a tip load at two
// resolutions (convergence), large deflection against the elastica table, and the first bending
// frequency against Euler-Bernoulli; and the split integrator's statics against the explicit one's.
// Statics are solved by dynamic relaxation: mass-proportional damping near critical for the first
// mode, run until the tip has settled (checked).
#include <gtest/gtest.h>

#include <numbers>
#include <sstream>

#include "elastic_fixture.h"
#include "lapsph/app/tradeoff.h"

using namespace lapsph;

namespace {

constexpr double kL = 0.1, kT = 0.01, kE = 1e6, kRho = 1000;   // m, m, Pa, kg/m^3; L/t = 10
constexpr double kI = kT * kT * kT * kT / 12;                    // m^4

// The beam of src/app/tradeoff.cpp (BeamCase): clamped over 3 layers behind x = 0, square section,
// tip load spread over the last layer, nu = 0 so that beam theory's plane sections need no Poisson
// correction. (The constants above restate its geometry for the references.)
std::string cantilever(int across, double load, double damping, double duration, double ramp, const std::string& options = "") {
  return beam_scene({across, load, damping, duration, ramp, "velocity_verlet", 0.3, options});
}

using TipRecorder = BeamTipRecorder;

TipRecorder run(const std::string& text) {
  auto scene = parse_scene(text, "cantilever.json");
  EXPECT_TRUE(scene.ok()) << scene.error().what();
  auto built = build_scene(*scene);
  const Model* model = built ? &built->model : nullptr;
  EXPECT_TRUE(built.ok()) << built.error().what();
  State s = initial_state(*model);
  Scratch w = make_scratch(*model);
  ThreadPool pool(1);  // ctest runs tests side by side: one thread each keeps the cores honest
  SteadyClock clock;
  TipRecorder tip(*model);
  RunReport r = run_loop(*built, s, w, pool, {built->config.ticks_total, false}, clock, {&tip});
  EXPECT_TRUE(r.completed) << r.failure;
  return tip;
}

// Static tip deflection, after checking that the last 0.1 s moved it by less than 0.1 %.
double settled_deflection(const TipRecorder& tip) {
  const double end = -tip.history.back().z(), before = -tip.history[tip.history.size() - 21].z();
  EXPECT_LT(std::abs(end - before), 1e-3 * std::abs(end)) << "not settled";
  return end;
}

}  // namespace

// d = P L^3 / (3 E I) at d/L = 1 %, corrected (the default) and as the paper's seed discretisation
// (spiky kernel without correction, kernel-sum volumes). Measured (release build): corrected 38 % too
// soft at 4 particles across and 17 % at 6; seed 39 % too stiff at 4 and 9 % at 6. Both converge at
// about second order; at 6 across the kernel support spans a third of the thickness, so the bending
// strain gradient is smoothed. README Physics notes expect 2-5 % only at 10-20 across.
TEST(Cantilever, SmallDeflectionConvergesToBeamTheory) {
  const double P = 0.0025, exact = P * kL * kL * kL / (3 * kE * kI);
  struct Mode {
    const char* name;
    const char* options;
    double bound_at_6;
    bool converging;  // still far from the reference at 4 across, so 6 must be markedly closer
  };
  // The quadratic correction (README Physics notes 9), measured +11.1 % at 4 across and +6.0 % at
  // 6: what is left is mostly the particles' midpoint rule for the section's second moment (I is
  // short by 1/n^2: +2.9 % at 6). With the second-order quadrature (Physics notes 11) as well:
  // +2.4 % and +1.7 %, near the 3D beam's own shear compliance (+0.6 % over Euler-Bernoulli at
  // L/t = 10), so it is bounded, not asked to halve.
  for (const Mode& mode : {Mode{"linear correction", R"(, "correction": "linear")", 0.20, true},
                           Mode{"seed (uncorrected)", R"(, "correction": false, "volumes": "kernel_sum")", 0.12, true},
                           Mode{"quadratic correction", R"(, "correction": "quadratic", "quadrature": "midpoint")", 0.07, true},
                           Mode{"the default: quadratic + second-order quadrature", "", 0.025, false}}) {
    double error[2];
    const int across[2] = {4, 6};
    for (int k = 0; k < 2; ++k) {
      const double d = settled_deflection(run(cantilever(across[k], P, 50, 0.5, 0.05, mode.options)));
      error[k] = d / exact - 1;
      std::printf("  small deflection, %s, %d across: %.4e m vs P L^3/(3EI) = %.4e m, error %+.1f %%\n", mode.name, across[k], d, exact,
                  100 * error[k]);
    }
    if (mode.converging) EXPECT_LT(std::abs(error[1]), 0.6 * std::abs(error[0])) << mode.name << ": refinement must reduce the error markedly";
    else EXPECT_LT(std::abs(error[0]), 0.04) << mode.name << " at 4 across";
    EXPECT_LT(std::abs(error[1]), mode.bound_at_6) << mode.name;
  }
}

// The elastica (tip load, alpha = P L^2 / (E I)): tip y/L = 0.3017 at alpha 1, 0.7138 at alpha 5.
// At 6 across, measured 14 % and 6 % high with the linear correction; the tolerances bound those
// with margin for the solve. With the quadratic correction and second-order quadrature, +1.7 % and
// +1.8 %: within the 2 % asked at 10 across, at 6 (asserted: 2.5 %).
TEST(Cantilever, LargeDeflectionFollowsTheElastica) {
  const double alpha[2] = {1, 5}, table[2] = {0.3017, 0.7138};
  struct Mode {
    const char* name;
    const char* options;
    double tolerance[2];
  };
  for (const Mode& mode : {Mode{"linear correction", R"(, "correction": "linear")", {0.18, 0.09}},
                           Mode{"the default: quadratic + second-order quadrature", "", {0.025, 0.025}}}) {
    for (int k = 0; k < 2; ++k) {
      const double P = alpha[k] * kE * kI / (kL * kL);
      const double y = settled_deflection(run(cantilever(6, P, 50, 0.5, 0.1, mode.options))) / kL;
      std::printf("  elastica alpha %.0f, %s: tip y/L = %.4f vs %.4f, error %+.1f %%\n", alpha[k], mode.name, y, table[k], 100 * (y / table[k] - 1));
      EXPECT_NEAR(y, table[k], mode.tolerance[k] * table[k]) << mode.name;
    }
  }
}

// f1 = 1.8751^2 / (2 pi L^2) sqrt(E I / (rho A)). Released from a step load without damping, the
// tip oscillates about its static deflection; the period is timed between upward mean crossings.
// The SPH beam is softer (above), so its frequency is lower by about sqrt(stiffness ratio); the
// test checks both: against beam theory within 20 %, and consistency with its own statics within 3 %.
TEST(Cantilever, FirstBendingFrequency) {
  const double A = kT * kT, f1 = 1.8751 * 1.8751 / (2 * std::numbers::pi * kL * kL) * std::sqrt(kE * kI / (kRho * A));
  const double P = 0.0025;
  // The linear correction is 38 % too soft at 4 across, so its frequency is about 17 % low, and
  // within 2.2 % of what its statics predict (measured; asserted 3 %). The default (accurate) mode is
  // 2.4 % too soft: measured 4.1 % low, 3.6 % below what its statics predict (asserted 5 %; the gap
  // is 2.1 % at 6 across in the tradeoff sweep, so it shrinks with refinement; its cause is not
  // pinned down).
  struct Mode {
    const char* name;
    const char* options;
    double tolerance, consistency;
  };
  for (const Mode& mode : {Mode{"linear correction", R"(, "correction": "linear")", 0.2, 0.03}, Mode{"the default (accurate mode)", "", 0.05, 0.05}}) {
    TipRecorder tip = run(cantilever(4, P, 0, 0.7, 0, mode.options));
    std::vector<double> z;
    for (const Vec3& u : tip.history) z.push_back(u.z());
    double mean = 0;
    for (double v : z) mean += v;
    mean /= static_cast<double>(z.size());
    std::vector<double> crossings;  // times of upward crossings of the mean, linearly interpolated
    for (std::size_t k = 1; k < z.size(); ++k)
      if (z[k - 1] < mean && z[k] >= mean) crossings.push_back(0.005 * (static_cast<double>(k) - 1 + (mean - z[k - 1]) / (z[k] - z[k - 1])));
    ASSERT_GE(crossings.size(), 3u);
    const double period = (crossings.back() - crossings.front()) / static_cast<double>(crossings.size() - 1);
    const double f = 1 / period;
    const double static_ratio = (-mean) / (P * kL * kL * kL / (3 * kE * kI));  // SPH compliance / beam theory
    std::printf("  first bending frequency, %s, 4 across: %.3f Hz vs Euler-Bernoulli %.3f Hz (%+.1f %%); from its statics %.3f Hz\n", mode.name,
                f, f1, 100 * (f / f1 - 1), f1 / std::sqrt(static_ratio));
    EXPECT_NEAR(f, f1, mode.tolerance * f1) << mode.name;
    EXPECT_NEAR(f, f1 / std::sqrt(static_ratio), mode.consistency * f) << mode.name;
  }
}

namespace {

// A clamped cantilever (L = 0.1 m, 1 cm square, 4 across) of nearly incompressible hookean
// material, tip-loaded, settled by damping: the mean tip deflection. In the linear correction,
// the mode of the real-time scenes, which run the split integrator.
double settled_tip(const std::string& integrator, int* substeps) {
  const double dx = 0.0025;
  std::ostringstream s;
  s.precision(17);
  s << R"({"format": "lapsph-scene", "version": 1,
    "simulation": {"duration": 0.5, "haptic_rate": 200, "gravity": [0, 0, 0], "integrator": ")" << integrator << R"("},
    "elasticity": {"damping": 35, "correction": "linear"},  // about critical for the first bending mode (2.8 Hz)
    "materials": {"m": {"youngs_modulus": 300000, "poisson_ratio": 0.49, "density": 1000}},
    "bodies": [{"name": "beam", "material": "m", "spacing": )" << dx << R"(,
      "shape": {"type": "box", "center": [)" << (0.1 - 3 * dx) / 2 << R"(, 0, 0], "size": [)" << 0.1 + 3 * dx << R"(, 0.01, 0.01]}}],
    "fixed": [{"region": {"type": "box", "center": [)" << -1.5 * dx << ", 0, 0], \"size\": [" << 3.2 * dx << R"(, 1, 1]}}],
    "loads": [{"region": {"type": "box", "center": [)" << 0.1 - 0.5 * dx << ", 0, 0], \"size\": [" << 0.9 * dx << R"(, 1, 1]},
               "force": [0, 0, -0.002], "ramp": 0.05}]})";
  auto scene = parse_scene(s.str(), "beam.json");
  EXPECT_TRUE(scene.ok()) << scene.error().what();
  auto built = build_scene(*scene);
  EXPECT_TRUE(built.ok()) << built.error().what();
  const Model& m = built->model;
  State st = initial_state(m);
  Scratch w = make_scratch(m);
  ThreadPool pool(1);
  SteadyClock clock;
  RunReport r = run_loop(*built, st, w, pool, {built->config.ticks_total, false}, clock, {});
  EXPECT_TRUE(r.completed) << r.failure;
  *substeps = r.max_substeps;
  double xmax = -1, z = 0;
  int count = 0;
  for (const Vec3& X : m.rest_position) xmax = std::max(xmax, X.x());
  for (int i = 0; i < m.particle_count(); ++i)
    if (m.rest_position[i].x() > xmax - 1e-9) z += st.position[i].z() - m.rest_position[i].z(), ++count;
  return -z / count;
}

}  // namespace

// Same spacing, same law: the split integrator reaches the explicit integrator's static deflection
// (within 2 %, the issue's bar; both solve the same equilibrium, so the difference is what the
// damped relaxation and the solve's tolerance leave), with several times fewer substeps.
TEST(Cantilever, SplitIntegratorMatchesTheExplicitStatics) {
  int n_explicit = 0, n_split = 0;
  const double d_explicit = settled_tip("velocity_verlet", &n_explicit);
  const double d_split = settled_tip("split", &n_split);
  std::printf("  cantilever, nu = 0.49: tip %.4e m explicit (%d substeps per tick), %.4e m split (%d), difference %+.2f %%\n",
              d_explicit, n_explicit, d_split, n_split, 100 * (d_split / d_explicit - 1));
  EXPECT_GT(d_explicit, 1e-4) << "the beam must bend";
  EXPECT_NEAR(d_split, d_explicit, 0.02 * d_explicit);
  EXPECT_LT(3 * n_split, n_explicit) << "nu = 0.49: the shear step is about 4x the bulk step";
}
