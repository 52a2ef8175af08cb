// Building the Model: region selection, probes, the memory estimate, time stepping and the stage plan.
#include <gtest/gtest.h>

#include "lapsph/engine/scratch.h"
#include "test_scenes.h"

using namespace lapsph;
using lapsph::test::edit;
using lapsph::test::kBeamScene;

namespace {

Expected<BuiltScene> build(const std::string& text, BuildLimits limits = {}) {
  auto scene = parse_scene(text, "scenes/t.json");
  if (!scene) return scene.error();
  return build_scene(*scene, limits);
}

const Stage& stage(const BuiltScene& m, const std::string& name) {
  for (const Stage& s : m.config.stages)
    if (s.name == name) return s;
  static Stage missing{"missing", false, ""};
  ADD_FAILURE() << "no stage " << name;
  return missing;
}

const std::string kSecondBody =
    "\"bodies\": [{\"name\": \"ball\", \"material\": \"soft\", \"spacing\": 0.01, "
    "\"shape\": {\"type\": \"sphere\", \"center\": [0, 0, 0.2], \"radius\": 0.03}},";

}  // namespace

// Settling and tissue-stiff organ contact both take something from the elastic law: without
// elasticity the build refuses them by field rather than ignoring them.
TEST(BuildModel, SettleAndTissueContactNeedElasticity) {
  const std::string off = edit(kBeamScene, "\"materials\"", "\"elasticity\": {\"enabled\": false}, \"materials\"");
  auto settle = build(edit(off, "\"gravity\": [0, 0, -9.81]", "\"gravity\": [0, 0, -9.81], \"settle\": {\"duration\": 0.1}"));
  ASSERT_FALSE(settle.ok());
  EXPECT_EQ(settle.error().path, "simulation.settle");
  EXPECT_NE(settle.error().message.find("no rest shape to settle to"), std::string::npos) << settle.error().message;
  auto tissue = build(edit(off, "\"materials\"", "\"contact\": {\"organ_stiffness\": \"tissue\"}, \"materials\""));
  ASSERT_FALSE(tissue.ok());
  EXPECT_EQ(tissue.error().path, "contact.organ_stiffness");
  EXPECT_NE(tissue.error().message.find("give a stiffness in N/m"), std::string::npos) << tissue.error().message;
  // with elasticity both build, and the model carries the settling in ticks
  auto on = build(edit(kBeamScene, "\"gravity\": [0, 0, -9.81]", "\"gravity\": [0, 0, -9.81], \"settle\": {\"duration\": 0.1, \"damping\": 20}"));
  ASSERT_TRUE(on.ok()) << on.error().what();
  EXPECT_EQ(on->model.settle_ticks, 100);
  EXPECT_EQ(on->model.settle_damping, 20.0);
}

TEST(BuildModel, BeamParticlesRegionsAndProbe) {
  auto m = build(kBeamScene);
  ASSERT_TRUE(m.ok()) << m.error().what();
  EXPECT_EQ(m->model.particle_count(), 10 * 4 * 4);
  int clamped = 0;
  for (auto c : m->model.clamped) clamped += c;
  EXPECT_EQ(clamped, 16) << "the fixed box selects one end layer";
  for (std::int32_t i = 0; i < m->model.particle_count(); ++i)
    EXPECT_EQ(m->model.inverse_mass[i] == 0.0, m->model.clamped[i] == 1);
  ASSERT_EQ(m->model.loads.size(), 1u);
  double w = 0;
  for (double x : m->model.loads[0].weight) w += x;
  EXPECT_NEAR(w, 1.0, 1e-14) << "load weights distribute the whole force";
  ASSERT_EQ(m->config.probes.size(), 1u);
  EXPECT_NEAR(m->config.probes[0].distance, 0.0, 1e-12);
  EXPECT_NEAR(m->model.rest_position[m->config.probes[0].particle].x(), 0.045, 1e-12);
  EXPECT_NEAR(m->config.bodies[0].mass, 1000 * 0.1 * 0.04 * 0.04, 1e-12);
}

TEST(BuildModel, TimeStepping) {
  auto m = build(kBeamScene);
  ASSERT_TRUE(m.ok());
  EXPECT_DOUBLE_EQ(m->model.tick_dt, 1e-3);
  EXPECT_EQ(m->model.min_substeps_per_tick, 4) << "max_substep 0.25 ms in a 1 ms tick";
  EXPECT_DOUBLE_EQ(m->model.max_substep_dt, 2.5e-4);
  EXPECT_EQ(m->config.ticks_total, 10);
  EXPECT_EQ(m->config.ticks_per_frame, 5);
  auto odd = build(edit(kBeamScene, "\"max_substep\": 0.00025", "\"max_substep\": 0.0003"));
  ASSERT_TRUE(odd.ok());
  EXPECT_EQ(odd->model.min_substeps_per_tick, 4) << "ceil(1 / 0.3)";
  EXPECT_LE(odd->model.max_substep_dt, 3e-4);
}

TEST(BuildModel, RegionOutsideEveryBody) {
  auto m = build(edit(kBeamScene, "\"center\": [-0.045, 0, 0]", "\"center\": [1, 1, 1]"));
  ASSERT_FALSE(m.ok());
  EXPECT_EQ(m.error().file, "scenes/t.json");
  EXPECT_EQ(m.error().path, "fixed[0].region");
  EXPECT_NE(m.error().message.find("selects no particles"), std::string::npos) << m.error().message;
  EXPECT_NE(m.error().message.find("outside body \"beam\""), std::string::npos) << m.error().message;
}

TEST(BuildModel, RegionWithoutBodyLooksAtEveryBody) {
  auto m = build(edit(edit(kBeamScene, "\"fixed\": [{\"body\": \"beam\", ", "\"fixed\": [{"), "\"center\": [-0.045, 0, 0]",
                      "\"center\": [1, 1, 1]"));
  ASSERT_FALSE(m.ok());
  EXPECT_NE(m.error().message.find("outside every body"), std::string::npos) << m.error().message;
}

TEST(BuildModel, ProbeOutsideItsBody) {
  auto m = build(edit(kBeamScene, "\"point\": [0.045, 0.005, 0.005]", "\"point\": [0.2, 0, 0]"));
  ASSERT_FALSE(m.ok());
  EXPECT_EQ(m.error().path, "probes[0].point");
  EXPECT_NE(m.error().message.find("expected a point in or on body \"beam\""), std::string::npos) << m.error().message;
  EXPECT_NE(m.error().message.find("the probe reads the particles within 0.02 m"), std::string::npos) << m.error().message;
}

// A probe is interpolated from the particles within the skinning kernel's support (weights summing
// to 1, as the display surface's eq. 12), not read off its nearest particle: a point between
// particles reads a linear displacement field exactly where its neighbourhood is symmetric, any
// point reads a translation exactly, and a point on the surface, away from every particle, is a probe.
TEST(BuildModel, ProbeIsInterpolatedFromTheParticlesAroundIt) {
  // (0.01, 0, 0) lies halfway between the particle layers x = 0.005 and 0.015, at the centre of four
  // particles across; (0.05, 0.02, 0.02) is the beam's far corner, 8.7 mm from its nearest particle
  const std::string between = edit(kBeamScene, "\"point\": [0.045, 0.005, 0.005]", "\"point\": [0.01, 0, 0]");
  const std::string corner = edit(kBeamScene, "\"point\": [0.045, 0.005, 0.005]", "\"point\": [0.05, 0.02, 0.02]");
  for (const std::string& text : {between, corner}) {
    auto m = build(text);
    ASSERT_TRUE(m.ok()) << m.error().what();
    const ProbeModel& p = m->config.probes.at(0);
    ASSERT_GE(p.particles.size(), 4u);
    double total = 0.0;
    for (double w : p.weights) {
      EXPECT_GT(w, 0.0);
      total += w;
    }
    EXPECT_NEAR(total, 1.0, 1e-14);
    const std::vector<Vec3>& rest = m->model.rest_position;
    const Vec3 t(0.003, -0.002, 0.001);
    std::vector<Vec3> moved = rest;
    for (Vec3& x : moved) x += t;
    EXPECT_LT((probe_displacement(p, rest, moved) - t).norm(), 1e-15);
  }
  auto m = build(between);
  ASSERT_TRUE(m.ok());
  const ProbeModel& p = m->config.probes.at(0);
  EXPECT_NEAR(p.distance, std::sqrt(0.005 * 0.005 * 3), 1e-12) << "no particle at the point";
  Mat3 G;
  G << 0.01, 0.02, -0.01, 0.03, -0.02, 0.01, 0.0, 0.01, 0.02;
  const std::vector<Vec3>& rest = m->model.rest_position;
  std::vector<Vec3> moved = rest;
  for (std::size_t i = 0; i < moved.size(); ++i) moved[i] += G * rest[i];
  const Vec3 u = probe_displacement(p, rest, moved);
  EXPECT_LT((u - G * p.point).norm(), 1e-12 * (G * p.point).norm()) << u.transpose();
  // the nearest particle alone would read the field 7 % of the point's displacement away
  const Vec3 nearest = G * rest[static_cast<std::size_t>(p.particle)];
  EXPECT_GT((nearest - G * p.point).norm(), 0.05 * (G * p.point).norm());
}

TEST(BuildModel, SpacingTooFineForMemoryIsRefusedWithTheEstimate) {
  // 0.1 mm over the 0.1 x 0.04 x 0.04 m beam is 1.6e8 particles: more than a 1 GiB budget, refused before allocating
  BuildLimits small;
  small.memory_budget_bytes = std::uint64_t{1} << 30;
  auto m = build(edit(kBeamScene, "\"spacing\": 0.01", "\"spacing\": 0.0001"), small);
  ASSERT_FALSE(m.ok());
  EXPECT_EQ(m.error().path, "bodies[0].spacing");
  EXPECT_NE(m.error().message.find("would make about 1.6e+08 particles"), std::string::npos) << m.error().message;
  EXPECT_NE(m.error().message.find("GiB"), std::string::npos) << m.error().message;
  EXPECT_NE(m.error().message.find("choose a larger spacing"), std::string::npos);
}

TEST(BuildModel, AbsurdSpacingIsRefusedOnAnyMachine) {
  auto m = build(edit(kBeamScene, "\"spacing\": 0.01", "\"spacing\": 1e-7"));
  ASSERT_FALSE(m.ok());
  EXPECT_EQ(m.error().path, "bodies[0].spacing");
  EXPECT_NE(m.error().message.find("too fine"), std::string::npos) << m.error().message;
}

TEST(BuildModel, VolumeMismatchIsAWarning) {
  auto m = build(edit(kBeamScene, "\"size\": [0.1, 0.04, 0.04]", "\"size\": [0.1, 0.04, 0.045]"));
  ASSERT_TRUE(m.ok()) << m.error().what();
  ASSERT_FALSE(m->config.warnings.empty());
  EXPECT_NE(m->config.warnings[0].find("sampled volume"), std::string::npos) << m->config.warnings[0];
}

TEST(StagePlan, OneBodyNoInstrumentBuildsNoContactGridAndNoRenderer) {
  auto m = build(kBeamScene);
  ASSERT_TRUE(m.ok());
  EXPECT_FALSE(stage(*m, "contact").built);
  EXPECT_EQ(stage(*m, "contact").reason, "one body and no instrument");
  EXPECT_FALSE(stage(*m, "renderer").built);
  EXPECT_EQ(stage(*m, "renderer").reason, "no \"render\" section");
  EXPECT_TRUE(stage(*m, "external_forces").built);
  EXPECT_TRUE(stage(*m, "constraints").built);
  EXPECT_TRUE(stage(*m, "probe_output").built);
}

TEST(StagePlan, StagesFollowTheScene) {
  std::string text = edit(kBeamScene, "\"gravity\": [0, 0, -9.81]", "\"gravity\": [0, 0, 0]");
  text = edit(text, "\"probes_csv\": true, \"particles_vtk\": true", "\"probes_csv\": false, \"particles_vtk\": false");
  auto m = build(text);
  ASSERT_TRUE(m.ok());
  EXPECT_TRUE(stage(*m, "external_forces").built) << "the load remains";
  EXPECT_FALSE(stage(*m, "probe_output").built);
  EXPECT_FALSE(stage(*m, "particle_output").built);
}

TEST(StagePlan, TwoMovableBodiesBuildTheContactGrid) {
  auto m = build(edit(kBeamScene, "\"bodies\": [", kSecondBody));
  ASSERT_TRUE(m.ok()) << m.error().what();
  EXPECT_TRUE(stage(*m, "contact").built);
  EXPECT_NE(stage(*m, "contact").reason.find("organ-organ"), std::string::npos);
  EXPECT_TRUE(m->model.contact.organ_organ);
}

TEST(StagePlan, OneBodyWithoutInstrumentsBuildsNoGrid) {
  auto m = build(kBeamScene);
  ASSERT_TRUE(m.ok()) << m.error().what();
  EXPECT_FALSE(stage(*m, "contact").built);
  EXPECT_FALSE(m->model.contact.enabled);
}

// One vocabulary: the plan names the engine's stages as the step's timers do (stage_name).
TEST(BuildModel, ThePlanNamesTheEnginesStagesAsTheStepDoes) {
  auto m = build(kBeamScene);
  ASSERT_TRUE(m.ok()) << m.error().what();
  for (StageId id : {StageId::kExternalForces, StageId::kElasticity, StageId::kHourglass, StageId::kIntegrate,
                     StageId::kVolumeSolve, StageId::kConstraints, StageId::kContact})
    EXPECT_EQ(stage(*m, stage_name(id)).name, stage_name(id));
}

// An absurd instrument spacing (1e-7 m: a fuzzing run's finding, which grew until memory ran out) is
// refused before sampling, naming the instrument's spacing, for a sphere part and a mesh part alike;
// the spacing scenes use builds.
TEST(BuildModel, AnInstrumentSpacingTooFineForMemoryIsRefusedByName) {
  const std::string shaft = std::string(LAPSPH_SOURCE_DIR) + "/assets/data/lapgym/instrument_shaft.stl";
  for (const std::string& part : {std::string(R"({"sphere": {"radius": 0.005}})"), R"({"mesh": ")" + shaft + "\"}"}) {
    const std::string scene = edit(kBeamScene, R"("probes":)", R"("instruments": [{"name": "t", "parts": [)" + part + R"(], "spacing": SPACING,
        "trocar": [0, 0, 0.2], "direction": [0, 0, -1], "keyframes": [{"time": 0, "insertion": 0.05}]}],
      "probes":)");
    auto fine = build(edit(scene, "SPACING", "1e-7"));
    ASSERT_FALSE(fine.ok()) << part;
    EXPECT_EQ(fine.error().kind, ErrorKind::kBadInput);
    EXPECT_EQ(fine.error().path, "instruments[0].spacing") << fine.error().what();
    EXPECT_NE(fine.error().message.find("more than the limit"), std::string::npos) << fine.error().what();
    auto usual = build(edit(scene, "SPACING", "0.0015"));
    EXPECT_TRUE(usual.ok()) << usual.error().what();
  }
}

// Jaws that grasp tissue in the accurate mode (the elasticity default) are warned of, naming the
// instrument and the key that interactive scenes set; the linear correction, or an instrument without
// jaws, gets no such warning.
TEST(BuildModel, JawsInTheAccurateModeAreAWarning) {
  auto scene_with = [](const std::string& jaw) {
    return edit(kBeamScene, R"("probes":)", R"("instruments": [{"name": "t", "parts": [{"sphere": {"radius": 0.004}},
        {"sphere": {"radius": 0.003, "center": [0, 0.004, 0.01]})" + jaw + R"(}],
        "trocar": [0, 0, 0.2], "direction": [0, 0, -1], "keyframes": [{"time": 0, "insertion": 0.05}]}],
      "probes":)");
  };
  auto warned = [](const Expected<BuiltScene>& m) {
    for (const std::string& w : m->config.warnings)
      if (w.find("its jaws grasp tissue in the accurate mode") != std::string::npos) return w;
    return std::string();
  };
  auto accurate = build(scene_with(R"(, "jaw": "left")"));
  ASSERT_TRUE(accurate.ok()) << accurate.error().what();
  const std::string w = warned(accurate);
  EXPECT_EQ(w.rfind("instruments[0]: ", 0), 0u) << w;
  EXPECT_NE(w.find(R"("elasticity": {"correction": "linear"})"), std::string::npos) << w;
  auto linear = build(edit(scene_with(R"(, "jaw": "left")"), R"("materials":)", R"("elasticity": {"correction": "linear"}, "materials":)"));
  ASSERT_TRUE(linear.ok()) << linear.error().what();
  EXPECT_EQ(warned(linear), "");
  auto no_jaws = build(scene_with(""));
  ASSERT_TRUE(no_jaws.ok()) << no_jaws.error().what();
  EXPECT_EQ(warned(no_jaws), "");
}
