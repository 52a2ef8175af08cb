// The engine alone: a Model made by hand, without a scene file, an organ or a renderer, stepped by
// step_tick. It links lapsph_engine only (see tests/CMakeLists.txt).
#include <gtest/gtest.h>

#include "lapsph/engine/step.h"

namespace lapsph {
namespace {

// Free particles (no elasticity) under gravity, one of them clamped.
Model free_particles(IntegratorKind integrator, int substeps) {
  Model m;
  m.tick_dt = 1e-3;
  m.min_substeps_per_tick = substeps;
  m.max_substep_dt = m.tick_dt / substeps;
  m.integrator = integrator;
  m.gravity = Vec3(0, 0, -9.81);
  m.elastic.enabled = false;
  BodyModel body;
  body.name = "dust";
  body.first = 0;
  body.count = 3;
  body.spacing = 0.01;
  body.initial_velocity = Vec3(0.2, 0, 0.5);
  m.bodies.push_back(body);
  for (int i = 0; i < 3; ++i) {
    m.rest_position.emplace_back(0.01 * i, 0, 0);
    m.volume.push_back(1e-6);
    m.mass.push_back(1e-3);
    m.inverse_mass.push_back(i == 2 ? 0.0 : 1e3);
    m.body_of.push_back(0);
    m.clamped.push_back(i == 2 ? 1 : 0);
    m.fixed_axes.push_back(i == 2 ? 7 : 0);
  }
  return m;
}

TEST(EngineStep, FreeFallIsExactForVerletAndRK2) {
  ThreadPool pool(2);
  for (IntegratorKind kind : {IntegratorKind::kVelocityVerlet, IntegratorKind::kRK2}) {
    const Model m = free_particles(kind, 4);
    State s = initial_state(m);
    Scratch w = make_scratch(m);
    for (int k = 0; k < 50; ++k) {
      step_tick(m, scripted_controls(m, state_time(m, s)), s, w, pool, nullptr);
      ASSERT_FALSE(w.failure.failed) << w.failure.message;
    }
    // constant acceleration: Verlet and the midpoint RK2 are exact up to round-off (1e-12 m over 50 ms);
    // symplectic Euler is not (its error is g dt t / 2), so it is left out
    const double t = state_time(m, s);
    const Vec3 v0 = m.bodies[0].initial_velocity;
    for (int i = 0; i < 2; ++i) {
      const Vec3 expected = m.rest_position[i] + v0 * t + 0.5 * m.gravity * t * t;
      EXPECT_LT((s.position[i] - expected).norm(), 1e-12) << "particle " << i;
      EXPECT_LT((s.velocity[i] - (v0 + m.gravity * t)).norm(), 1e-12);
    }
    EXPECT_EQ(s.position[2], m.rest_position[2]) << "the clamped particle stays";
    EXPECT_EQ(s.velocity[2], Vec3::Zero());
    EXPECT_EQ(w.substeps_last_tick, 4) << "min_substeps_per_tick substeps when nothing asks for more";
  }
}

// simulation.gravity_ramp: gravity grows linearly from zero, held for each tick at its value at the
// tick's start (as a load's ramp is). Verlet integrates a tick's constant acceleration exactly, so the
// velocity is v0 + g dt sum_k min(1, k dt / ramp) to round-off; that left Riemann sum trails the
// continuous ramp's g (t - ramp / 2) by g dt / 2, and reaches it as dt -> 0.
TEST(EngineStep, GravityRampsInLinearly) {
  ThreadPool pool(2);
  Model m = free_particles(IntegratorKind::kVelocityVerlet, 4);
  m.gravity_ramp = 0.02;
  State s = initial_state(m);
  Scratch w = make_scratch(m);
  double sum = 0.0;  // sum of the ticks' gravity factors
  for (int k = 0; k < 50; ++k) {
    const Controls c = scripted_controls(m, state_time(m, s));
    EXPECT_EQ(c.gravity_factor, std::min(1.0, k * m.tick_dt / m.gravity_ramp));
    sum += c.gravity_factor;
    step_tick(m, c, s, w, pool, nullptr);
    ASSERT_FALSE(w.failure.failed) << w.failure.message;
  }
  const double t = state_time(m, s);
  const Vec3 v0 = m.bodies[0].initial_velocity;
  EXPECT_LT((s.velocity[0] - (v0 + m.gravity * m.tick_dt * sum)).norm(), 1e-12);
  const Vec3 continuous = v0 + m.gravity * (t - 0.5 * m.gravity_ramp);
  EXPECT_NEAR((s.velocity[0] - continuous).norm(), 0.5 * m.gravity.norm() * m.tick_dt, 1e-12) << "the left sum's lag, g dt / 2";
  // without a ramp, gravity is whole from the first tick
  const Model whole = free_particles(IntegratorKind::kVelocityVerlet, 4);
  EXPECT_EQ(scripted_controls(whole, 0.0).gravity_factor, 1.0);
}

TEST(EngineStep, SameStateSameHash) {
  ThreadPool one(1), two(2);
  const Model m = free_particles(IntegratorKind::kVelocityVerlet, 2);
  State a = initial_state(m), b = initial_state(m);
  Scratch wa = make_scratch(m), wb = make_scratch(m);
  for (int k = 0; k < 20; ++k) {
    step_tick(m, scripted_controls(m, state_time(m, a)), a, wa, one, nullptr);
    step_tick(m, scripted_controls(m, state_time(m, b)), b, wb, two, nullptr);
  }
  EXPECT_EQ(state_hash(a), state_hash(b));
  EXPECT_NE(state_hash(a), state_hash(initial_state(m)));
}

TEST(EngineStep, AnInstrumentWithoutItsBulletWorldIsRefusedByName) {
  ThreadPool pool(1);
  Model m = free_particles(IntegratorKind::kVelocityVerlet, 1);
  m.instruments.emplace_back();
  m.instruments.back().name = "probe";
  m.instruments.back().keyframes.push_back({});
  State s = initial_state(m);
  Scratch w = make_scratch(m);
  step_tick(m, scripted_controls(m, 0.0), s, w, pool, nullptr);
  ASSERT_TRUE(w.failure.failed);
  EXPECT_NE(w.failure.message.find("RigidWorld"), std::string::npos) << w.failure.message;
  EXPECT_EQ(s.tick, 0) << "nothing stepped";
}

}  // namespace
}  // namespace lapsph
