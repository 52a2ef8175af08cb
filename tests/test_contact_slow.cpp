// The long contact runs, labelled slow and left out of the sanitizer run:
// - Hertz indentation (README Physics notes 5): a rigid sphere pressed into an elastic block
//   through the instrument contact, force against depth beside F = 4/3 E* sqrt(R) d^1.5
//   (32,000 particles);
// - the pressure mask's effect on the shipped drag scene (paper Fig. 6, right);
// - a 60 s scripted instrument motion: the haptic force stays finite and within the clamp.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>

#include "contact_fixture.h"
#include "lapsph/app/haptics.h"
#include "lapsph/engine/rigid.h"
#include "lapsph/render/image.h"

#include <cstdlib>
#include <filesystem>

namespace lapsph::test {
namespace {

// Hertz: a rigid sphere (R = 10 mm) pressed into a block (E = 10 kPa, nu = 0.45), the sphere's
// bottom from 0.2 mm above the surface to 1.2 mm into it at 10 mm/s (quasi-static: 0.5 % of the
// shear wave speed). The block's base rests on a frictionless support (held along z only): a
// bonded base would stiffen a layer this thin by 10-25 % (Dimitriadis et al. 2002), a sliding
// one by about 2 %.
std::string hertz_scene(double dx, double width, double height, double speed, bool mask) {
  char buf[4096];
  const double R = 0.01, trocar = 0.1;
  const double d0 = -0.2e-3, d1 = 1.2e-3, t1 = (d1 - d0) / speed;
  std::snprintf(buf, sizeof buf, R"({"format": "lapsph-scene", "version": 1,
    "simulation": {"duration": %g, "haptic_rate": 1000, "gravity": [0, 0, 0]},
    "elasticity": {"damping": 20, "correction": "linear"},
    "materials": {"gel": {"model": "hookean", "youngs_modulus": 10000, "poisson_ratio": 0.45, "density": 1000}},
    "bodies": [{"name": "block", "material": "gel", "spacing": %.17g,
                "shape": {"type": "box", "center": [0, 0, %.17g], "size": [%.17g, %.17g, %.17g]}}],
    "fixed": [{"body": "block", "axes": "z", "region": {"type": "box", "center": [0, 0, %.17g], "size": [1, 1, %.17g]}}],
    "contact": {"pressure_mask": %s},
    "instruments": [{"name": "indenter", "parts": [{"sphere": {"radius": %.17g}}], "spacing": %.17g, "friction": 0,
                     "trocar": [0, 0, %.17g], "direction": [0, 0, -1],
                     "keyframes": [{"time": 0, "insertion": %.17g}, {"time": %.17g, "insertion": %.17g}]}]
  })",
                t1, dx, -0.5 * height, width, width, height, -height + 0.5 * dx, 0.9 * dx, mask ? "true" : "false", R,
                0.5 * dx, trocar, trocar - R + d0, t1, trocar - R + d1);
  return buf;
}

// dx = 0.8 mm: the contact radius a = sqrt(R d) is 1.8 dx at d = 0.2 mm and 4 dx at 1 mm; the
// block is 32 mm wide (10 a at d = 1 mm) and 16 mm deep. The force is the tick's mean reaction,
// averaged over the ticks within 0.05 mm of each depth.
void indent(bool mask) {
  const double dx = 0.8e-3, speed = 0.01;
  Sim s = make_sim(hertz_scene(dx, 0.032, 0.016, speed, mask));
  ThreadPool pool(2);
  const double E = 1e4, nu = 0.45, R = 0.01, Estar = E / (1 - nu * nu);
  std::vector<double> depth, force;
  const auto ticks = s.config.ticks_total;
  for (std::int64_t k = 0; k < ticks; ++k) {
    if (!tick(s, pool)) return;
    const double t = state_time(s.model, s.state);
    depth.push_back(-0.2e-3 + speed * t);
    force.push_back(s.state.tools[0].contact_force.z());
  }
  for (double d : {0.2e-3, 0.4e-3, 0.6e-3, 0.8e-3, 1.0e-3}) {
    double sum = 0; int n = 0;
    for (std::size_t k = 0; k < depth.size(); ++k)
      if (std::abs(depth[k] - d) <= 0.05e-3) sum += force[k], ++n;
    const double f = sum / n, ref = 4.0 / 3.0 * Estar * std::sqrt(R) * std::pow(d, 1.5);
    std::printf("d %.2f mm  F %.5f N  Hertz %.5f N  ratio %.3f\n", d * 1e3, f, ref, f / ref);
    // the issue's bar; README Physics notes expect 5-10 % from a particle surface at a / dx = 1.8 to 4
    EXPECT_NEAR(f / ref, 1.0, 0.10) << "at d = " << d * 1e3 << " mm";
  }
}

TEST(Hertz, SphereIndentationWithThePressureMask) { indent(true); }
TEST(Hertz, SphereIndentationWithoutThePressureMask) { indent(false); }

// assets/scenes/mask_drag.json: a ball-tipped probe swept 2.9 cm along a tissue pad. The pressure
// mask must lower the contact force's roughness (total variation per second) at least 3x while
// leaving its mean within 5 %; `lapsph mask-study` writes the plot of both curves.
TEST(MaskStudy, ThePressureMaskSmoothsTheDragForceAtLeastThreefold) {
  auto scene = load_scene(LAPSPH_SOURCE_DIR "/assets/scenes/mask_drag.json");
  ASSERT_TRUE(scene) << scene.error().what();
  auto study = run_mask_study(*scene, 2, 0.45);
  ASSERT_TRUE(study) << study.error().what();
  std::printf("roughness %.4f N/s with the mask, %.4f N/s without: %.2fx; mean |F| %.4f / %.4f N\n", study->roughness_with,
              study->roughness_without, study->roughness_without / study->roughness_with, study->mean_with, study->mean_without);
  EXPECT_GE(study->roughness_without / study->roughness_with, 3.0);
  EXPECT_NEAR(study->mean_with / study->mean_without, 1.0, 0.05) << "the mask smooths the force, it does not change it";
  EXPECT_GT(study->mean_with, 0.01) << "the probe pressed the pad";
}

TEST(MaskStudy, TheCommandWritesTheCurvesAndTheirPlot) {
  const std::filesystem::path out = std::filesystem::temp_directory_path() / "lapsph_mask_study";
  const std::string cmd = std::string(LAPSPH_EXE) + " mask-study " LAPSPH_SOURCE_DIR "/assets/scenes/mask_drag.json --duration 0.3 --from 0.2 --threads 2 --out " +
                          out.string() + " > " + (out.string() + ".txt");
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  auto png = read_png((out / "mask_study.png").string());
  ASSERT_TRUE(png) << png.error().what();
  EXPECT_EQ(png->width, 960);
  std::ifstream csv(out / "mask_study.csv");
  std::string header, line;
  std::getline(csv, header);
  EXPECT_EQ(header, "time,with_fx,with_fy,with_fz,without_fx,without_fy,without_fz");
  int rows = 0;
  while (std::getline(csv, line)) ++rows;
  EXPECT_EQ(rows, 300) << "one row per tick";
}

// 60 s of a scripted palpation: the probe presses the pad past what the device may render (a 3 mm
// indentation of a 20 kPa pad, about 0.4 N, against a device limit set to 0.2 N) and releases,
// again and again, while sweeping sideways. Every tick's device force is finite and within the
// clamp and the rate limit.
TEST(Haptics, SixtySecondsOfScriptedMotionStayFiniteAndClamped) {
  std::string keys;
  for (int k = 0; k < 30; ++k) {
    const double t = 2.0 * k;
    char buf[256];
    std::snprintf(buf, sizeof buf, R"(%s{"time": %g, "insertion": 0.09, "yaw": %g}, {"time": %g, "insertion": 0.098, "yaw": %g})",
                  k ? ", " : "", t, 0.1 * ((k % 5) - 2) / 2.0, t + 1.0, 0.1 * ((k % 3) - 1) / 2.0);
    keys += buf;
  }
  Sim s = make_sim(R"({"format": "lapsph-scene", "version": 1,
    "simulation": {"duration": 60, "haptic_rate": 1000, "gravity": [0, 0, 0]},
    "elasticity": {"damping": 20, "correction": "linear"},
    "materials": {"tissue": {"model": "hookean", "youngs_modulus": 20000, "poisson_ratio": 0.4, "density": 1000}},
    "bodies": [{"name": "pad", "material": "tissue", "spacing": 0.005,
                "shape": {"type": "box", "center": [0, 0, -0.01], "size": [0.06, 0.06, 0.02]}}],
    "fixed": [{"body": "pad", "region": {"type": "box", "center": [0, 0, -0.019], "size": [1, 1, 0.005]}}],
    "instruments": [{"name": "probe", "parts": [{"sphere": {"radius": 0.005}}], "spacing": 0.002,
                     "trocar": [0, 0, 0.1], "direction": [0, 0, -1], "keyframes": [)" + keys + R"(]}],
    "haptics": {"max_force": 0.2}
  })");
  ThreadPool pool(2);
  const double limit = s.config.haptics.max_force, rate = s.config.haptics.max_rate * s.model.tick_dt;
  double peak_raw = 0.0, peak_out = 0.0;
  Vec3 last = Vec3::Zero();
  while (s.state.tick < s.config.ticks_total) {
    if (!tick(s, pool)) return;
    const ToolState& t = s.state.tools[0];
    ASSERT_TRUE(t.haptic_force.allFinite() && t.contact_force.allFinite()) << "tick " << s.state.tick;
    ASSERT_LE(t.haptic_force.norm(), limit + 1e-12) << "tick " << s.state.tick;
    ASSERT_LE((t.haptic_force - last).norm(), rate + 1e-12) << "tick " << s.state.tick;
    last = t.haptic_force;
    peak_raw = std::max(peak_raw, t.contact_force.norm());
    peak_out = std::max(peak_out, t.haptic_force.norm());
  }
  std::printf("peak contact force %.2f N, peak device force %.2f N\n", peak_raw, peak_out);
  EXPECT_GT(peak_raw, limit) << "the motion pushes harder than the device may render";
  EXPECT_NEAR(peak_out, limit, 1e-9) << "so the clamp engaged";
}

// The shipped default scene run whole (0.3 s): past 0.1 s the grasper presses the CT liver and the
// strained tissue needs more substeps than at rest. As shipped (the split integrator at CFL 0.9) and
// with the explicit reference (velocity Verlet at CFL 0.3) it completes, every state stays finite,
// the instrument really pushes, and the step guard adapted (measured: split 1 substep at the first
// tick and 2 at most; velocity Verlet 9 and 11; peak force 0.22 and 0.21 N).
class DefaultScene : public ::testing::TestWithParam<bool> {};
TEST_P(DefaultScene, RunsWholeWhileTheGrasperPressesTheLiver) {
  auto scene = load_scene(LAPSPH_SOURCE_DIR "/assets/scenes/default.json");
  ASSERT_TRUE(scene) << scene.error().what();
  ASSERT_EQ(scene->simulation.integrator, IntegratorKind::kSplit) << "the shipped scene runs in real time";
  if (GetParam()) scene->simulation.integrator = IntegratorKind::kVelocityVerlet, scene->simulation.cfl = 0.3;
  auto built = build_scene(*scene);
  ASSERT_TRUE(built) << built.error().what();
  State s = initial_state(built->model);
  Scratch w = make_scratch(built->model);
  ThreadPool pool(2);
  auto rigid = RigidWorld::create(built->model);
  int first_substeps = 0, most_substeps = 0;
  double peak_force = 0.0;
  while (s.tick < built->config.ticks_total) {
    const Controls c = scripted_controls(built->model, state_time(built->model, s));
    step_tick(built->model, c, s, w, pool, rigid.get());
    ASSERT_FALSE(w.failure.failed) << w.failure.message;
    if (s.tick == 1) first_substeps = w.substeps_last_tick;
    most_substeps = std::max(most_substeps, w.substeps_last_tick);
    for (const ToolState& t : s.tools) peak_force = std::max(peak_force, t.contact_force.norm());
    for (std::size_t i = 0; i < s.position.size(); ++i)
      ASSERT_TRUE(s.position[i].allFinite() && s.velocity[i].allFinite()) << "tick " << s.tick << ", particle " << i;
  }
  std::printf("default scene (%s): %d substeps at the first tick, %d at most; peak instrument force %.3f N\n",
              GetParam() ? "velocity Verlet" : "split", first_substeps, most_substeps, peak_force);
  EXPECT_EQ(s.tick, 300);
  EXPECT_GT(peak_force, 0.05) << "the grasper pressed the liver";
  EXPECT_GT(most_substeps, first_substeps) << "the strained liver needs a shorter step, and got it";
}
INSTANTIATE_TEST_SUITE_P(AsShippedAndExplicit, DefaultScene, ::testing::Bool(),
                         [](const auto& info) { return info.param ? std::string("VelocityVerlet") : std::string("Split"); });

// The default scene's liver sampled finer (5,500 particles, 5.9 mm) resting on the kidney, with no
// instrument, at the shipped CFL 0.9: organ-organ contact alone. Its corrections move the pairs
// apart; they must also change the pairs' velocities by that move over the substep (XPBD's velocity,
// contact.cpp). Without that the next drift took the kidney's surface particles back in, and their
// strain rang with a period of two ticks and grew (stretch 1.03 to 1.11 in 30 ticks): 782
// mid-tick resplits and 4.6 substeps a tick over 2 s, the stable step down to 0.11 ms, and with the
// grasper pressing as well the same scene blew up (tick 786). With it, checked over 0.5 s after the
// settle: no resplit, and the stable step stays within 10 % of the tick (measured 0.99884 ms at
// least). At rest this liver's step is just over the tick, so rounding decides whether a tick
// takes one substep or two (3 ticks of 500 took two in stop 41, none before): the bounds are at
// most two, and 1.05 a tick on average.
TEST(OrganContact, AFinerLiverRestingOnTheKidneyStaysAtOneSubstepATick) {
  auto scene = load_scene(LAPSPH_SOURCE_DIR "/assets/scenes/default.json");
  ASSERT_TRUE(scene) << scene.error().what();
  for (BodyDesc& b : scene->bodies)
    if (b.name == "liver") b.particles = b.organ->particles = 5500;
  scene->instruments.clear();
  auto built = build_scene(*scene);
  ASSERT_TRUE(built) << built.error().what();
  const Model& m = built->model;
  ASSERT_TRUE(m.contact.organ_organ);
  State s = initial_state(m);
  ThreadPool pool(2);
  TickFailure settled;
  ASSERT_TRUE(settle(m, s, pool, settled)) << settled.message;
  Scratch w = make_scratch(m);
  int most = 0, ticks = 0;
  long long substeps = 0;
  while (s.tick < 500) {
    step_tick(m, scripted_controls(m, state_time(m, s)), s, w, pool, nullptr);
    ASSERT_FALSE(w.failure.failed) << w.failure.message;
    most = std::max(most, w.substeps_last_tick);
    substeps += w.substeps_last_tick, ++ticks;
  }
  const double mean = static_cast<double>(substeps) / ticks;
  std::printf("finer liver on the kidney, 0.5 s: %.3f substeps a tick (%d at most), %lld mid-tick resplits, stable step %.5g ms at least, %lld organ pairs in contact\n",
              mean, most, static_cast<long long>(w.mid_tick_resplits), 1e3 * w.min_stable_dt, static_cast<long long>(w.contact.organ_pairs));
  EXPECT_GT(w.contact.organ_pairs, 0) << "the liver rests on the kidney";
  EXPECT_LE(most, 2);
  EXPECT_LT(mean, 1.05);
  EXPECT_GT(w.min_stable_dt, 0.9 * m.tick_dt) << "the contact's surface rings: its strain sets a short step";
  EXPECT_EQ(w.mid_tick_resplits, 0);
}


// The CT liver (TotalSegmentator label 5, the default scene's 3,000 particles, its cut face held)
// grasped at the inferior tip of the right lobe and lifted 2 cm, with each of the paper's organ
// laws and the default inversion clamp (README Physics notes 8). The grasper
// comes in from the front with its jaws open 60 degrees, closes them to 35 on the tip (grasping at
// 45), pitches about the trocar and holds. The jaws squeeze and shear the tip far enough that the
// laws as written fail: with "inversion_clamp": 0 the paper law inverts a particle (tick 42) and
// the hyperelastic one collapses a particle to det F = 2e-6 (tick 61); the test checks the first.
// With the clamp, the run completes, after every tick no particle is inverted, the grasp holds to
// the end, the held tissue rises 2 cm (within 3 mm) with the jaws, and the liver away from the
// jaws moves less than a set fraction of the lift. Lifting the stiff tip takes up to 22 N at the
// default spacing (45 N at 2.5 mm), so the holding force is raised to 50 N: the tissue is tested
// here, not the slip (at the default 5 N the hyperelastic tip slips out, as it should).
constexpr const char* kDefaultSpacingLiver = R"("bodies": [{"name": "liver", "material": "liver", "particles": 3000,
                "volume": {"file": "../assets/data/totalseg/example_seg_fast_force_split.nii.gz", "label": 5}}],
    "fixed": [{"body": "liver", "region": {"type": "box", "center": [0.034, 0.178, 0.4288], "size": [0.3, 0.3, 0.02]}}])";
// At 2.5 mm the whole liver is 72,000 particles, so the test crops the right lobe's inferior tip
// (65 x 100 x 70 mm, 9,898 particles) and holds the crop's three cut faces (the medial, posterior
// and upper ones, where the rest of the organ goes on) 6 mm deep.
constexpr const char* kFineTipOfTheLiver = R"("bodies": [{"name": "liver", "material": "liver", "spacing": 0.0025,
                "volume": {"file": "../assets/data/totalseg/example_seg_fast_force_split.nii.gz", "label": 5,
                           "crop": {"center": [0.1075, 0.2, 0.335], "size": [0.065, 0.1, 0.07]}}}],
    "fixed": [{"body": "liver", "region": {"type": "box", "center": [0.075, 0.2, 0.335], "size": [0.012, 1, 1]}},
              {"body": "liver", "region": {"type": "box", "center": [0.1, 0.15, 0.335], "size": [1, 0.012, 1]}},
              {"body": "liver", "region": {"type": "box", "center": [0.1, 0.2, 0.37], "size": [1, 1, 0.012]}}])";

std::string ct_liver_grasp_scene(const char* law, const char* elasticity, const char* liver = kDefaultSpacingLiver,
                                 double held_tissue_clearance = 0.0, bool rigid_held_tissue = false) {
  std::string text = R"({"format": "lapsph-scene", "version": 1,
    "simulation": {"duration": 0.30, "haptic_rate": 1000, "gravity": [0, 0, 0]},
    "elasticity": ELASTICITY,
    "materials": {"liver": {"model": "LAW", "preset": "liver"}},
    LIVER,
    "instruments": [{"name": "grasper", "spacing": 0.0015,
      "parts": [{"mesh": "../assets/data/lapgym/instrument_shaft.stl"},
                {"mesh": "../assets/data/lapgym/forceps_jaw_left.stl", "jaw": "left"},
                {"mesh": "../assets/data/lapgym/forceps_jaw_right.stl", "jaw": "right"}],
      "trocar": [0.125, 0.35, 0.313], "direction": [0, -1, 0], "up": [0, 0, 1], "grasp_below_deg": 45, "holding_force": 50,
      "keyframes": [{"time": 0.0, "insertion": 0.10, "jaw_deg": 60},
                    {"time": 0.06, "insertion": 0.134, "jaw_deg": 60},
                    {"time": 0.12, "insertion": 0.134, "jaw_deg": 35},
                    {"time": 0.24, "insertion": 0.134, "jaw_deg": 35, "pitch": 0.138},
                    {"time": 0.30, "insertion": 0.134, "jaw_deg": 35, "pitch": 0.138}]}]
  })";
  // in the real-time mode of the training scenes (linear correction, midpoint rule)
  text.replace(text.find("ELASTICITY"), 10, std::string(R"({"correction": "linear", )") + (elasticity + 1));
  text.replace(text.find("LAW"), 3, law);
  text.replace(text.find("LIVER"), 5, liver);
  if (held_tissue_clearance > 0.0)
    text.replace(text.find("\"holding_force\": 50"), 19, "\"holding_force\": 50, \"held_tissue_clearance\": " + std::to_string(held_tissue_clearance));
  if (rigid_held_tissue) text.replace(text.find("\"holding_force\": 50"), 19, "\"holding_force\": 50, \"held_tissue\": \"rigid\"");
  return text;
}

// `far`: tissue whose rest position is farther than this from the grasp must move less than
// `far_fraction` of the lift.
// Which particles must never invert: all, the free ones (at 2.5 mm a held particle's own F does,
// see below), or none (reported only).
enum class NoInversion { kAll, kFree, kReportOnly };
void grasp_and_lift_the_ct_liver(const char* law, const char* liver, const char* elasticity, double far, double far_fraction,
                                 NoInversion check, double held_tissue_clearance = 0.0, bool rigid_held_tissue = false) {
  Sim s = make_sim(ct_liver_grasp_scene(law, elasticity, liver, held_tissue_clearance, rigid_held_tissue));
  ThreadPool pool(2);
  std::vector<GraspedParticle> held;
  Vec3 grasp_centre = Vec3::Zero();
  double min_det = 1.0, min_det_held = 1.0;
  std::int64_t inverted_free = 0;  // particle-ticks
  std::vector<char> is_held;
  while (s.state.tick < s.config.ticks_total) {
    ASSERT_TRUE(tick(s, pool)) << law << ": " << s.scratch.failure.message;
    is_held.assign(s.scratch.deformation.size(), 0);
    for (const GraspedParticle& g : s.state.grasped) is_held[static_cast<std::size_t>(g.particle)] = 1;
    for (std::size_t i = 0; i < s.scratch.deformation.size(); ++i) {
      const double det = s.scratch.deformation[i].determinant();
      if (is_held[i]) min_det_held = std::min(min_det_held, det);
      if (!is_held[i] || check == NoInversion::kAll) min_det = std::min(min_det, det);
      if (!is_held[i] && !(det > 0.0)) ++inverted_free;
    }
    if (check != NoInversion::kReportOnly) {
      ASSERT_GT(min_det, 0.0) << law << ", tick " << s.state.tick << ": a particle inverted";
    }
    if (held.empty() && !s.state.grasped.empty()) {
      held = s.state.grasped;
      for (const GraspedParticle& g : held) grasp_centre += s.state.position[g.particle] / static_cast<double>(held.size());
    }
    if (state_time(s.model, s.state) > 0.125) {
      ASSERT_EQ(s.state.grasped.size(), held.size()) << law << ": the grasp holds";
    }
  }
  ASSERT_FALSE(held.empty()) << law << ": the closed jaws took hold of the tip";
  double z = 0.0, far_moved = 0.0;
  for (const GraspedParticle& g : s.state.grasped) z += s.state.position[g.particle].z() / static_cast<double>(held.size());
  for (std::int32_t i = 0; i < s.model.particle_count(); ++i)
    if ((s.model.rest_position[i] - grasp_centre).norm() > far)
      far_moved = std::max(far_moved, (s.state.position[i] - s.model.rest_position[i]).norm());
  const double lift = z - grasp_centre.z();
  std::printf("%s: %d particles, %zu grasped, lifted %.2f mm; smallest det F %.3f (%.3f among the held, %lld free particle-ticks "
              "inverted); %lld mid-tick resplits; tissue over %.0f mm away moved %.3f mm\n",
              law, s.model.particle_count(), held.size(), 1e3 * lift, min_det, min_det_held, static_cast<long long>(inverted_free),
              static_cast<long long>(s.scratch.mid_tick_resplits), 1e3 * far, 1e3 * far_moved);
  EXPECT_NEAR(lift, 0.02, 0.003) << law << ": the jaws lift the tip 2 cm";
  EXPECT_LT(far_moved, far_fraction * lift) << law << ": the liver away from the jaws stays nearly where it was";
}

TEST(Grasp, TheCtLiverTipWithThePaperLawAsWrittenInverts) {
  Sim s = make_sim(ct_liver_grasp_scene("organ_paper", R"({"damping": 5, "inversion_clamp": 0})"));
  ThreadPool pool(2);
  while (s.state.tick < s.config.ticks_total && !s.scratch.failure.failed)
    step_tick(s.model, scripted_controls(s.model, state_time(s.model, s.state)), s.state, s.scratch, pool, s.rigid.get());
  ASSERT_TRUE(s.scratch.failure.failed) << "the grasp inverts a particle of the paper law as written";
  EXPECT_NE(s.scratch.failure.message.find("an inverted deformation gradient"), std::string::npos) << s.scratch.failure.message;
  EXPECT_FALSE(s.scratch.failure.bad_input);
}

// At the default spacing the liver away from the jaws (over 6 cm from the grasp) moves less than 0.4
// of the lift, about 1.5x the most measured (3.2 mm with the paper law, 5.5 mm with the stiffer
// hyperelastic one), and no particle inverts, held or free.
TEST(Grasp, TheCtLiverTipLiftedTwoCentimetresWithThePaperLawClamped) {
  grasp_and_lift_the_ct_liver("organ_paper", kDefaultSpacingLiver, R"({"damping": 5})", 0.06, 0.4, NoInversion::kAll);
}
TEST(Grasp, TheCtLiverTipLiftedTwoCentimetresWithTheHyperelasticLawClamped) {
  grasp_and_lift_the_ct_liver("organ_hyperelastic", kDefaultSpacingLiver, R"({"damping": 5})", 0.06, 0.4, NoInversion::kAll);
}
// At 2.5 mm (the fine tip above) with "stiffening_cap": 10 (README Physics notes 8), the grasper's
// "held_tissue_clearance": 0.75 and "held_tissue": "rigid" (the held tissue keeps its F at the
// grasp, turned with the jaws, and exerts no elastic force: elasticity.cpp), and the default limit
// on an instrument's push-out speed (contact.depenetration_speed, 1 m/s). As written, the
// hyperelastic law stops at tick 220 (a particle stiffened to a stable step of 7.6e-10 s). Capped,
// both laws complete, the grasp holds and the tip rises 2 cm, and no particle inverts, held or
// free: det F >= 0.189 (paper law) and 0.270 (hyperelastic) measured built by gcc, 0.159 and 0.239
// built by clang; held particles >= 0.458 and 0.86. With the push-out unlimited, the paper law's
// open jaws pushed a particle 1.1 mm out in one substep as they pressed into the tip, its neighbour
// was kicked to 9 m/s, and built by clang a particle inverted at tick 71 (det F -0.011; built by
// gcc it reached 0.126, with held tissue "elastic", then its test's mode). With held tissue
// "elastic" the hyperelastic law's held particles at the grasp's rim invert (det F down to -1.24),
// their F read from free neighbours drawn past the jaws. The clearance keeps the free tissue beside
// the grasp out of the held tissue (contact.cpp, step 4). Without it the free tissue flowed in
// between held particles: the paper law inverted free particles (det F -0.29) and held ones
// (-0.04), the hyperelastic law held ones to -1.67. With 0.85, 0.9 or 1 the hyperelastic law's free
// tissue inverted in pockets between held particles. Tissue over 5 cm from the grasp moves at most
// 2.7-3.2 mm (paper law) and 3.2 mm (hyperelastic), asserted 0.25 of the lift, about 1.6x the
// most measured.
constexpr double kClearance = 0.75;
constexpr const char* kCapped = R"({"damping": 5, "stiffening_cap": 10})";
TEST(Grasp, TheFineCtLiverTipLiftedTwoCentimetresWithThePaperLaw) {
  grasp_and_lift_the_ct_liver("organ_paper", kFineTipOfTheLiver, kCapped, 0.05, 0.25, NoInversion::kAll, kClearance, true);
}
TEST(Grasp, TheFineCtLiverTipLiftedTwoCentimetresWithTheHyperelasticLaw) {
  grasp_and_lift_the_ct_liver("organ_hyperelastic", kFineTipOfTheLiver, kCapped, 0.05, 0.25, NoInversion::kAll, kClearance, true);
}

}  // namespace
}  // namespace lapsph::test
