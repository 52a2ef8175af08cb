// The extremes matrix: each case either runs stably or is refused with a clear message; never NaN
// and never a crash. Also: the stability guard acting on a step past the limit, and blow-up
// detection within one tick.
#include <gtest/gtest.h>

#include <limits>
#include <sstream>

#include "elastic_fixture.h"

using namespace lapsph;

namespace {

// A 6 x 6 x 6 cube (1 cm) clamped at its base, under gravity, 20 ms.
std::string cube(const std::string& material, const std::string& simulation = "", const std::string& elasticity = "{}",
                 double size = 0.06, double spacing = 0.01) {
  std::ostringstream s;
  s << R"({"format": "lapsph-scene", "version": 1, "simulation": {"duration": 0.02)" << simulation << R"(},
    "elasticity": )" << elasticity << R"(, "materials": {"m": )" << material << R"(},
    "bodies": [{"name": "cube", "material": "m", "spacing": )" << spacing << R"(,
                "shape": {"type": "box", "center": [0, 0, 0], "size": [)" << size << ", " << size << ", " << size << R"(]}}],
    "fixed": [{"region": {"type": "box", "center": [0, 0, )" << -size / 2 << R"(], "size": [1, 1, )" << 1.1 * spacing << "]}}]}";
  return s.str();
}

std::string hookean(double E, double nu) {
  std::ostringstream s;
  s << R"({"youngs_modulus": )" << E << R"(, "poisson_ratio": )" << nu << R"(, "density": 1000})";
  return s.str();
}

// Every position the outputs would see must be finite.
class FiniteCheck final : public RunObserver {
 public:
  Status on_tick(const BuiltScene&, const State& s, const TickFindings&) override {
    for (std::size_t i = 0; i < s.position.size(); ++i) finite &= s.position[i].allFinite() && s.velocity[i].allFinite();
    return Ok{};
  }
  bool finite = true;
};

struct Outcome {
  bool refused = false;  // by the scene checks
  std::string message;
  RunReport report;
  bool finite = true;
  double min_det_f = 0.0;  // smallest det F of the last force pass
};

Outcome attempt(const std::string& text, const std::function<void(Model&, State&)>& tweak = {}) {
  Outcome o;
  auto scene = parse_scene(text, "extreme.json");
  if (!scene) return {true, scene.error().what(), {}, true};
  auto built = build_scene(*scene);
  Model* model = built ? &built->model : nullptr;
  if (!model) return {true, built.error().what(), {}, true};
  State s = initial_state(*model);
  if (tweak) tweak(*model, s);
  Scratch w = make_scratch(*model);
  ThreadPool pool(2);
  SteadyClock clock;
  FiniteCheck check;
  o.report = run_loop(*built, s, w, pool, {built->config.ticks_total, false}, clock, {&check});
  o.finite = check.finite;  // what the outputs saw; the loop stops before a non-finite state is written
  o.message = o.report.failure;
  o.min_det_f = std::numeric_limits<double>::infinity();
  for (const Mat3& F : w.deformation) o.min_det_f = std::min(o.min_det_f, F.determinant());
  return o;
}

// Stable, or stopped with a message that names the tick, the particle and the quantity.
void expect_stable_or_clear(const Outcome& o, const std::string& label) {
  EXPECT_TRUE(o.finite) << label;
  if (o.refused) {
    std::printf("  %-28s refused: %s\n", label.c_str(), o.message.c_str());
    EXPECT_FALSE(o.message.empty());
  } else if (!o.report.completed) {
    std::printf("  %-28s stopped: %s\n", label.c_str(), o.message.c_str());
    EXPECT_NE(o.message.find("tick "), std::string::npos) << o.message;
  } else {
    std::printf("  %-28s stable: %lld ticks, up to %d substeps per tick\n", label.c_str(), static_cast<long long>(o.report.ticks),
                o.report.max_substeps);
  }
}

}  // namespace

TEST(Extremes, NearlyIncompressible) {
  for (double nu : {0.49, 0.499}) {
    Outcome o = attempt(cube(hookean(1e4, nu)));
    expect_stable_or_clear(o, "nu = " + std::to_string(nu));
    EXPECT_TRUE(o.report.completed) << "nearly incompressible material runs with more substeps";
  }
}

TEST(Extremes, YoungsModulusFrom100PaTo10MPa) {
  for (double E : {1e2, 1e3, 1e4, 1e5, 1e6, 1e7}) {
    Outcome o = attempt(cube(hookean(E, 0.45)));
    expect_stable_or_clear(o, "E = " + std::to_string(static_cast<long long>(E)) + " Pa");
    // every one runs: a softer material only has slower waves (1 substep a tick at 100 Pa), a
    // stiffer one more substeps (65 at 10 MPa)
    EXPECT_FALSE(o.refused) << o.message;
    EXPECT_TRUE(o.report.completed) << E << ": " << o.message;
  }
}

// Released from 50 % uniaxial compression (an affine initial state), undamped, at the default CFL
// 0.3. With the laws as written (inversion_clamp 0, stiffening_cap 0), the paper's tensor has
// eta < 0 for tr E < -0.276: it inverts, and the right outcome is a clean stop that names the tick,
// the particle and the broken deformation gradient, never a refusal (the scene is valid) and never a
// non-finite output. St.Venant-Kirchhoff at 50 % lies past the stretch (1/sqrt 3) where its
// stress turns back, so a particle compressed further resists less: with the linear correction one
// collapses (tick 15) and it stops the same way; in the accurate mode (the default) the block springs
// back before that happens, and it completes with no particle inverted. The hyperelastic law does not invert, but its spring-back
// stiffens it 20-fold within a tick: the mid-tick step check splits those ticks and it completes
// (with that check removed it stopped on a non-finite F). With the default clamp (Irving et al.
// 2004) every law completes the 0.02 s with no particle left inverted, except the hyperelastic law
// with the linear correction: its spring-back passes particles through inversion (det F -0.32 at
// the last tick), and run on, the law's uncapped stiffening runs away in both modes (ticks 28 and
// 32). With the clamp and the stiffening cap (10) every law springs back for 0.1 s with no particle
// inverted at any tick, in both modes (smallest det F 0.07-0.32). That needs the guard's stiffening
// term for the hyperelastic law (materials.cpp, isochoric_curvature_modulus): without it, its
// steps were too long, and the capped hyperelastic liver inverted (det F -0.10 and -0.65).
struct Trace {
  bool failed = false;
  std::string message;
  double min_det_f = std::numeric_limits<double>::infinity();  // over every tick's last force pass
  std::int64_t tick_of_min = -1;
};
Trace trace(const std::string& text, const std::function<void(Model&, State&)>& tweak, int ticks) {
  Trace t;
  auto scene = parse_scene(text, "extreme.json");
  if (!scene) return {true, scene.error().what()};
  auto built = build_scene(*scene);
  if (!built) return {true, built.error().what()};
  Model& m = built->model;
  State s = initial_state(m);
  tweak(m, s);
  Scratch w = make_scratch(m);
  ThreadPool pool(2);
  while (s.tick < ticks && !w.failure.failed) {
    step_tick(m, scripted_controls(m, state_time(m, s)), s, w, pool, nullptr);
    for (const Mat3& F : w.deformation)
      if (F.determinant() < t.min_det_f) t.min_det_f = F.determinant(), t.tick_of_min = s.tick;
  }
  t.failed = w.failure.failed, t.message = w.failure.message;
  return t;
}

TEST(Extremes, HalfCompression) {
  auto squeeze = [](Model& m, State& s) {
    // about the clamped base layer (z = -0.025), so the clamp agrees with the affine state
    for (int i = 0; i < m.particle_count(); ++i) s.position[i].z() = 0.5 * (m.rest_position[i].z() + 0.025) - 0.025;
  };
  for (const bool linear : {false, true}) {
    auto elasticity = [&](const std::string& keys) {  // the scene's elasticity section, in this mode
      const std::string mode = linear ? R"("correction": "linear")" : "";
      return "{" + mode + (!mode.empty() && !keys.empty() ? ", " : "") + keys + "}";
    };
    for (const char* material : {R"({"youngs_modulus": 10000, "poisson_ratio": 0.3, "density": 1000})",
                                 R"({"model": "organ_paper", "preset": "liver"})", R"({"model": "organ_hyperelastic", "preset": "liver"})"}) {
      const bool hyperelastic = std::string(material).find("hyperelastic") != std::string::npos;
      const bool paper = std::string(material).find("organ_paper") != std::string::npos;
      const std::string label = std::string("50 % compression ") + (paper ? "paper liver" : hyperelastic ? "hyperelastic liver" : "hookean") +
                                (linear ? ", linear correction" : ", accurate mode");
      Outcome o = attempt(cube(material, R"(, "gravity": [0, 0, 0])", elasticity(R"("inversion_clamp": 0, "stiffening_cap": 0)")), squeeze);
      expect_stable_or_clear(o, label + ", unclamped");
      EXPECT_FALSE(o.refused) << o.message;
      if (hyperelastic) {
        EXPECT_TRUE(o.report.completed) << o.message;
        EXPECT_GT(o.report.mid_tick_resplits, 0) << "the spring-back stiffened it mid-tick";
      } else if (paper || linear) {
        EXPECT_FALSE(o.report.completed) << label;
        EXPECT_FALSE(o.report.failure_is_bad_input) << o.message;
        EXPECT_NE(o.message.find("particle "), std::string::npos) << o.message;
        EXPECT_NE(o.message.find("an inverted deformation gradient"), std::string::npos) << o.message;
      } else {
        EXPECT_TRUE(o.report.completed) << label << ": " << o.message;
        EXPECT_GT(o.min_det_f, 0.0) << label;
      }
      Outcome robust = attempt(cube(material, R"(, "gravity": [0, 0, 0])", elasticity("")), squeeze);
      expect_stable_or_clear(robust, label + ", clamped");
      EXPECT_TRUE(robust.report.completed) << robust.message;
      if (!(hyperelastic && linear)) {
        EXPECT_GT(robust.min_det_f, 0.0) << label << ": no particle is left inverted";
      }
      const Trace capped = trace(cube(material, R"(, "gravity": [0, 0, 0])", elasticity(R"("stiffening_cap": 10)")), squeeze, 100);
      std::printf("  %-28s clamped and capped, 0.1 s: smallest det F %.3f (tick %lld)\n", label.c_str(), capped.min_det_f,
                  static_cast<long long>(capped.tick_of_min));
      EXPECT_FALSE(capped.failed) << label << ": " << capped.message;
      EXPECT_GT(capped.min_det_f, 0.0) << label << ", clamped and capped: no particle inverts over 0.1 s";
    }
  }
}

// The guard: at 0.9x the stable limit a fixed step runs; at 2x it is refused with the field named,
// or (policy adapt) the tick is split into enough substeps.
TEST(Extremes, StepAroundTheStableLimit) {
  auto scene = parse_scene(cube(hookean(1e4, 0.45)), "x.json");
  const double limit = build_scene(*scene)->config.rest_stable_dt;
  auto with_step = [&](double factor, const char* policy) {
    std::ostringstream s;
    s << R"(, "max_substep": )" << factor * limit << R"(, "step_policy": ")" << policy << "\"";
    return attempt(cube(hookean(1e4, 0.45), s.str()));
  };
  Outcome ok = with_step(0.9, "refuse");
  expect_stable_or_clear(ok, "0.9x stable step, refuse");
  EXPECT_TRUE(ok.report.completed);
  Outcome refused = with_step(2.0, "refuse");
  expect_stable_or_clear(refused, "2x stable step, refuse");
  EXPECT_TRUE(refused.refused);
  EXPECT_NE(refused.message.find("extreme.json: simulation.max_substep: the step"), std::string::npos) << refused.message;
  EXPECT_NE(refused.message.find("exceeds the stable limit"), std::string::npos);
  Outcome adapted = with_step(2.0, "adapt");
  expect_stable_or_clear(adapted, "2x stable step, adapt");
  EXPECT_TRUE(adapted.report.completed);
  EXPECT_GE(adapted.report.max_substeps, static_cast<int>(std::ceil(1e-3 / limit))) << "the guard split the tick";
}

// The organ tensor stiffens with tr eps (eq. 10): a step stable at rest is not stable stretched.
// With policy refuse the run stops at the first tick whose stiffness needs a shorter step.
TEST(Extremes, StiffeningIsCaughtDuringTheRun) {
  const std::string liver = R"({"model": "organ_paper", "preset": "liver"})";
  auto scene = parse_scene(cube(liver, R"(, "gravity": [0, 0, 0])", "{}", 0.05, 0.005), "x.json");
  const double limit = build_scene(*scene)->config.rest_stable_dt;
  std::ostringstream sim;
  sim << R"(, "gravity": [0, 0, 0], "max_substep": )" << 0.9 * limit << R"(, "step_policy": "refuse")";
  Outcome o = attempt(cube(liver, sim.str(), "{}", 0.05, 0.005), [](Model& m, State& s) {
    for (int i = 0; i < m.particle_count(); ++i) s.position[i] = m.rest_position[i] * 1.05;  // tr E = 0.15
  });
  expect_stable_or_clear(o, "stretched liver, refuse");
  EXPECT_FALSE(o.report.completed);
  EXPECT_TRUE(o.report.failure_is_bad_input);
  EXPECT_NE(o.message.find("simulation.max_substep"), std::string::npos) << o.message;
  EXPECT_NE(o.message.find("at tick 0"), std::string::npos) << o.message;
}

TEST(Extremes, TinyAndFullyClampedBodies) {
  const std::string soft = hookean(1e4, 0.3);
  Outcome one = attempt(cube(soft, "", "{}", 0.01, 0.01));
  expect_stable_or_clear(one, "one particle");
  EXPECT_TRUE(one.report.completed);
  // two free particles side by side (no clamp: the 2 x 1 x 1 box has no base layer of its own)
  Outcome two = attempt(R"({"format": "lapsph-scene", "version": 1, "simulation": {"duration": 0.02},
    "materials": {"m": )" + soft + R"(},
    "bodies": [{"name": "pair", "material": "m", "spacing": 0.01,
                "shape": {"type": "box", "center": [0, 0, 0], "size": [0.02, 0.01, 0.01]}}]})");
  expect_stable_or_clear(two, "two particles");
  EXPECT_TRUE(two.report.completed);
  std::string all_fixed = cube(soft);
  all_fixed.replace(all_fixed.find("\"size\": [1, 1, 0.011]"), 21, "\"size\": [1, 1, 1]");
  Outcome fixed = attempt(all_fixed);
  expect_stable_or_clear(fixed, "every particle clamped");
  EXPECT_TRUE(fixed.report.completed);
}

// A step far past the limit (cfl 3, set behind the parser's back) must be caught within a tick of
// going wrong, with tick, particle and quantity, and no non-finite number may reach an output.
TEST(Extremes, BlowUpIsDetectedAndNothingNonFiniteIsWritten) {
  std::string text = cube(hookean(1e5, 0.3));
  text.replace(text.find("\"duration\": 0.02"), 16, "\"duration\": 0.50");
  Outcome o = attempt(text, [](Model& m, State& s) {
    m.cfl = 3.0;
    s.position[100].x() += 1e-4;
  });
  expect_stable_or_clear(o, "cfl 3 (unstable)");
  EXPECT_FALSE(o.report.completed);
  EXPECT_TRUE(o.finite);
  EXPECT_NE(o.message.find("particle"), std::string::npos) << o.message;
  EXPECT_TRUE(o.message.find("deformation gradient") != std::string::npos || o.message.find("strain") != std::string::npos ||
              o.message.find("non-finite") != std::string::npos)
      << o.message;
}

// The same matrix under the split integrator at CFL 0.9 of its measured limit (the default scene's
// integrator), and 5 ms ticks (a 200 Hz haptic rate) under both integrators: every case completes,
// nothing non-finite is seen, and from 50 % compression with the default inversion clamp each law
// springs back with no particle left inverted.
TEST(Extremes, TheSplitIntegratorRunsTheWholeMatrix) {
  const std::string split = R"(, "integrator": "split", "cfl": 0.9)";
  auto expect_completes = [](const Outcome& o, const std::string& label) {
    expect_stable_or_clear(o, label);
    EXPECT_FALSE(o.refused) << label << ": " << o.message;
    EXPECT_TRUE(o.report.completed) << label << ": " << o.message;
  };
  for (double nu : {0.49, 0.499}) expect_completes(attempt(cube(hookean(1e4, nu), split)), "split, nu = " + std::to_string(nu));
  for (double E : {1e2, 1e3, 1e4, 1e5, 1e6, 1e7})
    expect_completes(attempt(cube(hookean(E, 0.45), split)), "split, E = " + std::to_string(static_cast<long long>(E)) + " Pa");
  auto squeeze = [](Model& m, State& s) {
    for (int i = 0; i < m.particle_count(); ++i) s.position[i].z() = 0.5 * (m.rest_position[i].z() + 0.025) - 0.025;
  };
  for (const char* material : {R"({"youngs_modulus": 10000, "poisson_ratio": 0.3, "density": 1000})",
                               R"({"model": "organ_paper", "preset": "liver"})", R"({"model": "organ_hyperelastic", "preset": "liver"})"}) {
    Outcome o = attempt(cube(material, split + R"(, "gravity": [0, 0, 0])"), squeeze);
    expect_completes(o, std::string("split, 50 % compression ") + material);
    EXPECT_GT(o.min_det_f, 0.0) << material << ": no particle is left inverted";
  }
  const std::string soft = hookean(1e4, 0.3);
  expect_completes(attempt(cube(soft, split, "{}", 0.01, 0.01)), "split, one particle");
  std::string all_fixed = cube(soft, split);
  all_fixed.replace(all_fixed.find("\"size\": [1, 1, 0.011]"), 21, "\"size\": [1, 1, 1]");
  expect_completes(attempt(all_fixed), "split, every particle clamped");
  for (const std::string& integrator : {std::string(), split}) {
    std::string slow_ticks = cube(R"({"model": "organ_paper", "preset": "liver"})", integrator + R"(, "haptic_rate": 200)");
    slow_ticks.replace(slow_ticks.find("\"duration\": 0.02"), 16, "\"duration\": 0.10");
    const Outcome o = attempt(slow_ticks);
    expect_completes(o, integrator.empty() ? "5 ms ticks, velocity Verlet" : "5 ms ticks, split");
    EXPECT_GE(o.report.max_substeps, 2) << "a 5 ms tick is longer than either integrator's stable step here";
  }
}
