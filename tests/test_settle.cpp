// Settling before tick 0 (simulation.settle, src/engine/settle.cpp): the run starts from the
// bodies' rest under gravity, not from their built shape.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "lapsph/engine/rigid.h"
#include "lapsph/engine/step.h"
#include "test_scenes.h"

using namespace lapsph;
using namespace lapsph::test;

namespace {

// The beam of kBeamScene under gravity alone (no load), undamped in the run. Its first bending
// mode: 1.875^2 / (2 pi L^2) sqrt(E I / (rho A)) = 2.0 Hz for L = 0.1 m, a = 0.04 m, E = 10 kPa,
// so critical mass damping is 2 omega = 25 1/s.
std::string beam(const std::string& settle, double damping) {
  std::string s = edit(kBeamScene, "\"gravity\": [0, 0, -9.81]}", "\"gravity\": [0, 0, -9.81]" + settle + "}");
  s = edit(s, R"("loads": [{"body": "beam", "region": {"type": "sphere", "center": [0.045, 0, 0], "radius": 0.03},
             "force": [0, 0, -1], "ramp": 0.005}],)", "");
  return edit(s, "\"materials\"", "\"elasticity\": {\"damping\": " + std::to_string(damping) + "}, \"materials\"");
}

BuiltScene build(const std::string& text) {
  auto scene = parse_scene(text, "beam.json");
  EXPECT_TRUE(scene) << scene.error().what();
  auto built = build_scene(*scene);
  EXPECT_TRUE(built) << built.error().what();
  return std::move(*built);
}

// The tip probe's z displacement over `ticks` ticks from `s`.
std::vector<double> tip_history(const BuiltScene& b, State& s, int ticks, ThreadPool& pool) {
  const Model& m = b.model;
  Scratch w = make_scratch(m);
  const std::int32_t tip = b.config.probes.at(0).particle;
  std::vector<double> z;
  for (int k = 0; k < ticks; ++k) {
    step_tick(m, scripted_controls(m, state_time(m, s)), s, w, pool, nullptr);
    EXPECT_FALSE(w.failure.failed) << w.failure.message;
    z.push_back(s.position[static_cast<std::size_t>(tip)].z() - m.rest_position[static_cast<std::size_t>(tip)].z());
  }
  return z;
}

}  // namespace

// Settled for 1 s at critical damping, the beam starts at its static sag: the tip's displacement at
// tick 0 is that of a beam left to come to rest for 4 s (damped critically, e^-(omega t) (1 + omega t)
// = 4e-5 of the first drop is left at 1 s: 1 % allows for the slower higher modes), and over the
// next 0.2 s undamped it moves by under 2 % of its sag. Without settling it starts in its built
// (straight) shape and falls through more than half the sag in the same 0.2 s, a quarter period.
TEST(Settle, TheRunStartsAtRestUnderGravity) {
  ThreadPool pool(2);
  const BuiltScene rest = build(beam("", 25.0));
  State at_rest = initial_state(rest.model);
  const double sag = tip_history(rest, at_rest, 4000, pool).back();
  ASSERT_LT(sag, -1e-3) << "the beam sags under gravity";

  const BuiltScene settled = build(beam(R"(, "settle": {"duration": 1.0, "damping": 25})", 0.0));
  EXPECT_EQ(settled.model.settle_ticks, 1000);
  State s = initial_state(settled.model);
  TickFailure failure;
  ASSERT_TRUE(settle(settled.model, s, pool, failure)) << failure.message;
  EXPECT_EQ(s.tick, 0) << "the clock restarts after settling";
  for (const Vec3& v : s.velocity) ASSERT_EQ(v, Vec3::Zero()) << "the run starts at rest";
  const std::int32_t tip = settled.config.probes.at(0).particle;
  const double start = s.position[static_cast<std::size_t>(tip)].z() - settled.model.rest_position[static_cast<std::size_t>(tip)].z();
  EXPECT_NEAR(start, sag, 0.01 * std::abs(sag));
  const std::vector<double> after = tip_history(settled, s, 200, pool);
  double moved = 0.0;
  for (double z : after) moved = std::max(moved, std::abs(z - start));
  EXPECT_LT(moved, 0.02 * std::abs(sag));

  const BuiltScene unsettled = build(beam("", 0.0));
  State u = initial_state(unsettled.model);
  const std::vector<double> falling = tip_history(unsettled, u, 200, pool);
  EXPECT_LT(*std::min_element(falling.begin(), falling.end()), 0.5 * sag) << "without settling the beam drops from its built shape";
}

// The same scene, build and thread count settle to the same bits (a replay settles again), and the
// settling is what the run's first tick starts from whatever the thread count.
TEST(Settle, SettlingIsDeterministicAcrossThreadCounts) {
  const BuiltScene b = build(beam(R"(, "settle": {"duration": 0.05})", 0.0));
  EXPECT_EQ(b.model.settle_damping, 50.0) << "the default damping";
  std::uint64_t hash[3] = {};
  for (int t = 1; t <= 3; ++t) {
    ThreadPool pool(t);
    State s = initial_state(b.model);
    TickFailure failure;
    ASSERT_TRUE(settle(b.model, s, pool, failure)) << failure.message;
    hash[t - 1] = state_hash(s);
  }
  EXPECT_EQ(hash[0], hash[1]);
  EXPECT_EQ(hash[0], hash[2]);
  State fresh = initial_state(b.model);
  EXPECT_NE(hash[0], state_hash(fresh)) << "settling moved the beam";
}

// An instrument that already presses the tissue at time 0 holds it down while it settles, and the
// run then starts with the pad pressed, but with none of what the instrument felt while settling:
// no force, no ramp-in under way, full gain. The first tick then feels the press afresh.
TEST(Settle, InstrumentsStartTheRunWithoutTheSettlingsHapticState) {
  const std::string text = edit(edit(kPressScene, "{\"time\": 0, \"insertion\": 0.093}", "{\"time\": 0, \"insertion\": 0.097}"),
                                "\"gravity\": [0, 0, -9.81]}", "\"gravity\": [0, 0, -9.81], \"settle\": {\"duration\": 0.05}}");
  auto scene = parse_scene(text, "press.json");
  ASSERT_TRUE(scene) << scene.error().what();
  auto b = build_scene(*scene);
  ASSERT_TRUE(b) << b.error().what();
  const Model& m = b->model;
  ThreadPool pool(1);
  State s = initial_state(m);
  TickFailure failure;
  ASSERT_TRUE(settle(m, s, pool, failure)) << failure.message;
  ASSERT_EQ(s.tools.size(), 1u);
  const ToolState& t = s.tools[0];
  EXPECT_EQ(t.contact_force, Vec3::Zero());
  EXPECT_EQ(t.haptic_force, Vec3::Zero());
  EXPECT_EQ(t.engaged, -1.0);
  EXPECT_EQ(t.gain, 1.0);
  EXPECT_EQ(t.contacts, 0);
  double pressed = 0.0;  // the pad is still pressed in under the probe
  for (std::int32_t i = 0; i < m.particle_count(); ++i) pressed = std::min(pressed, s.position[i].z() - m.rest_position[i].z());
  EXPECT_LT(pressed, -5e-4);
  Scratch w = make_scratch(m);
  std::shared_ptr<RigidWorld> rigid = RigidWorld::create(m);
  step_tick(m, scripted_controls(m, 0.0), s, w, pool, rigid.get());
  ASSERT_FALSE(w.failure.failed) << w.failure.message;
  EXPECT_GT(s.tools[0].contacts, 0) << "the first tick touches the pad";
  EXPECT_GT(s.tools[0].contact_force.norm(), 0.0);
}

// A settling that blows up is reported as the settling's, by field: gravity of 2000 g crushes the
// soft beam against its clamp, and with the inversion clamp off an inverted particle stops the run.
// The beam is St.Venant-Kirchhoff (hookean), which collapses when squeezed that hard: the message
// says so and names the law that would not, rather than asking for a shorter step.
TEST(Settle, ABlowUpWhileSettlingNamesTheField) {
  std::string text = edit(beam(R"(, "settle": {"duration": 0.5})", 0.0), "\"gravity\": [0, 0, -9.81]", "\"gravity\": [0, 0, -20000]");
  text = edit(text, "\"elasticity\": {", "\"elasticity\": {\"inversion_clamp\": 0, ");
  const BuiltScene b = build(text);
  ThreadPool pool(1);
  State s = initial_state(b.model);
  TickFailure failure;
  ASSERT_FALSE(settle(b.model, s, pool, failure));
  EXPECT_EQ(failure.message.rfind("simulation.settle: at settling tick ", 0), 0u) << failure.message;
  EXPECT_NE(failure.message.find("the material gave way: St.Venant-Kirchhoff collapsed"), std::string::npos) << failure.message;
  EXPECT_NE(failure.message.find("\"neo_hookean\""), std::string::npos) << failure.message;
  EXPECT_EQ(failure.message.find("reduce simulation.cfl"), std::string::npos) << "a shorter step is not the cure: " << failure.message;
}
