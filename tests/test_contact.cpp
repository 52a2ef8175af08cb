// Contact, grasping and haptics (paper Sec. 4) against analytic references: Hertz indentation, no
// tunnelling, momentum in organ-organ contact, a grasped liver edge lifted, the haptic clamp over a
// long scripted motion, and the pressure mask's smoothing.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "lapsph/app/haptics.h"
#include "lapsph/app/loop.h"
#include "lapsph/engine/elastic.h"
#include "lapsph/engine/instrument.h"
#include "lapsph/engine/step.h"
#include "contact_fixture.h"

namespace lapsph::test {
namespace {

// A slab 1 cm thick, 4 x 4 cm, free, of 20 kPa tissue (a stiff organ: at 5 kPa the impact inverts
// the particles under the tool, a limit of the elasticity, not of contact), and a sphere-tipped tool (R = 5 mm) driven down through its
// plane at 0.5 m/s for 3 cm. After every tick no particle (its centre, with its contact radius
// r) may be inside the tool or have passed it (above its centre, within its shadow). `elastic` false makes the slab loose particles, where
// only the instrument's travel bound stops tunnelling: at 100 Hz the tool moves 5 mm a tick,
// 2.5 particle diameters.
std::string slab_scene(bool elastic, double rate) {
  char buf[4096];
  std::snprintf(buf, sizeof buf, R"({"format": "lapsph-scene", "version": 1,
    "simulation": {"duration": 0.06, "haptic_rate": %g, "gravity": [0, 0, 0]},
    "elasticity": {"enabled": %s, "damping": 5, "correction": "linear"},
    "materials": {"tissue": {"model": "hookean", "youngs_modulus": 20000, "poisson_ratio": 0.4, "density": 1000}},
    "bodies": [{"name": "slab", "material": "tissue", "spacing": 0.002,
                "shape": {"type": "box", "center": [0, 0, -0.005], "size": [0.04, 0.04, 0.01]}}],
    "instruments": [{"name": "probe", "parts": [{"sphere": {"radius": 0.005}}], "spacing": 0.001,
                     "trocar": [0, 0, 0.1], "direction": [0, 0, -1],
                     "keyframes": [{"time": 0, "insertion": 0.094}, {"time": 0.06, "insertion": 0.124}]}]
  })", rate, elastic ? "true" : "false");
  return buf;
}

// An organ particle of radius r is pushed onto the tool's tangent plane plus r, and that plane lies
// outside the sphere: no particle centre comes closer than R + r, to rounding. The closest one
// rests on the tool (within 5 % of r): the contact really held the slab.
void push_through(bool elastic, double rate) {
  Sim s = make_sim(slab_scene(elastic, rate));
  ThreadPool pool(2);
  const double R = 0.005, r = s.model.contact.radius[0];
  ASSERT_EQ(r, 0.001) << "half the slab's spacing";
  double closest_gap = 1.0;  // m, the least |x - c| - (R + r) over the run
  for (std::int64_t k = 0; k < s.config.ticks_total; ++k) {
    if (!tick(s, pool)) return;
    const Vec3 c = tool_pose(s.model.instruments[0], s.state.tools[0].controls).origin;
    for (std::int32_t i = 0; i < s.model.particle_count(); ++i) {
      const Vec3 d = s.state.position[i] - c;
      closest_gap = std::min(closest_gap, d.norm() - (R + r));
      ASSERT_GE(d.norm(), R + r - 1e-12) << "tick " << s.state.tick << ": particle " << i << " is inside the tool";
      ASSERT_FALSE(d.z() > 0.0 && d.head<2>().norm() < 0.5 * R) << "tick " << s.state.tick << ": particle " << i << " passed the tool";
    }
  }
  EXPECT_LT(closest_gap, 0.05 * r) << "particles rested on the tool";
  // the tool did push the slab: its front reached the far face and the slab moved along
  double z_mean = 0.0;
  for (const Vec3& x : s.state.position) z_mean += x.z();
  z_mean /= s.model.particle_count();
  EXPECT_LT(z_mean, -0.006) << "the slab should have been pushed down";
  EXPECT_GT(s.scratch.max_substeps, elastic ? 1 : 9);
}

TEST(Contact, NoTunnellingThroughAnElasticSlabAt1kHz) { push_through(true, 1000); }
TEST(Contact, NoTunnellingThroughLooseParticlesAt100Hz) { push_through(false, 100); }

// A pad of tissue, 4 x 2 x 1 cm at 2 mm, held at its base, and the LapGym grasper above it.
const std::string kGrasperScene = R"({"format": "lapsph-scene", "version": 1,
  "simulation": {"duration": 0.05, "haptic_rate": 1000, "gravity": [0, 0, 0]},
  "materials": {"tissue": {"model": "hookean", "youngs_modulus": 5000, "poisson_ratio": 0.4, "density": 1000}},
  "bodies": [{"name": "pad", "material": "tissue", "spacing": 0.002,
              "shape": {"type": "box", "center": [0, 0, -0.005], "size": [0.04, 0.02, 0.01]}}],
  "fixed": [{"body": "pad", "region": {"type": "box", "center": [0, 0, -0.0095], "size": [1, 1, 0.0015]}}],
  "instruments": [{"name": "grasper", "spacing": 0.0015,
    "parts": [{"mesh": "../assets/data/lapgym/instrument_shaft.stl"},
              {"mesh": "../assets/data/lapgym/forceps_jaw_left.stl", "jaw": "left"},
              {"mesh": "../assets/data/lapgym/forceps_jaw_right.stl", "jaw": "right"}],
    "trocar": [0, 0, 0.12], "direction": [0, 0, -1], "up": [0, 1, 0],
    "keyframes": [{"time": 0, "insertion": 0.09, "jaw_deg": 30}, {"time": 0.05, "insertion": 0.0955, "jaw_deg": 30}]}],
  "haptics": {"max_force": 3.3}
})";

std::string build_error(const std::string& text) {
  auto scene = parse_scene(text, LAPSPH_SOURCE_DIR "/tests/contact.json");
  if (!scene) return scene.error().what();
  auto model = build_model(*scene);
  return model ? "" : model.error().what();
}

TEST(ContactInput, TheGrasperSceneBuildsWithParticlesOnEveryPart) {
  Sim s = make_sim(kGrasperScene);
  const InstrumentModel& g = s.model.instruments.at(0);
  ASSERT_EQ(g.parts.size(), 3u);
  EXPECT_TRUE(g.can_grasp);
  for (const InstrumentPartModel& p : g.parts) EXPECT_GT(p.count, 20) << "every part is sampled";
  // surface particles lie on their mesh at about the spacing, normals outward (away from the shaft axis on the shaft)
  int outward = 0, shaft = 0;
  for (std::int32_t k = g.parts[0].first; k < g.parts[0].first + g.parts[0].count; ++k) {
    const Vec3& x = g.points[k];
    if (x.z() > -0.3 && x.z() < -0.01) ++shaft, outward += x.head<2>().dot(g.normals[k].head<2>()) > 0 ? 1 : 0;
  }
  EXPECT_GT(shaft, 100);
  EXPECT_EQ(outward, shaft);
  EXPECT_TRUE(s.config.stage_built("contact"));
  EXPECT_EQ(s.model.contact.depenetration_speed, 1.0) << "the scene's default reaches the model";
  for (const Stage& st : s.config.stages) {
    if (st.name == "contact") {
      EXPECT_NE(st.reason.find("push-out of instruments at most 1 m/s"), std::string::npos) << st.reason;
    }
  }
}

TEST(ContactInput, BadInstrumentsAreRefusedByField) {
  const std::string missing = build_error(edit(kGrasperScene, "instrument_shaft.stl", "no_such_shaft.stl"));
  EXPECT_NE(missing.find("instruments[0].parts[0].mesh"), std::string::npos) << missing;
  EXPECT_NE(missing.find("no_such_shaft.stl"), std::string::npos) << missing;

  const std::string open_obj = (std::filesystem::temp_directory_path() / "lapsph_open_part.obj").string();
  std::ofstream(open_obj) << "v 0 0 0\nv 10 0 0\nv 0 10 0\nv 0 0 10\nf 1 3 2\nf 1 2 4\nf 1 4 3\n";  // a tetrahedron missing a face
  const std::string open = build_error(edit(kGrasperScene, "../assets/data/lapgym/instrument_shaft.stl", open_obj));
  EXPECT_NE(open.find("instruments[0].parts[0].mesh"), std::string::npos) << open;
  EXPECT_NE(open.find("not closed"), std::string::npos) << open;

  const std::string inside = build_error(edit(kGrasperScene, "\"trocar\": [0, 0, 0.12]", "\"trocar\": [0, 0, -0.005]"));
  EXPECT_NE(inside.find("instruments[0].trocar"), std::string::npos) << inside;
  EXPECT_NE(inside.find("inside body \"pad\""), std::string::npos) << inside;

  const std::string clearance = build_error(edit(kGrasperScene, "\"up\": [0, 1, 0],", "\"up\": [0, 1, 0], \"held_tissue_clearance\": 1.5,"));
  EXPECT_NE(clearance.find("instruments[0].held_tissue_clearance"), std::string::npos) << clearance;
  EXPECT_NE(clearance.find("at most 1 lattice spacing, found 1.5"), std::string::npos) << clearance;
  EXPECT_EQ(build_error(edit(kGrasperScene, "\"up\": [0, 1, 0],", "\"up\": [0, 1, 0], \"held_tissue_clearance\": 0.75,")), "");
  const std::string held = build_error(edit(kGrasperScene, "\"up\": [0, 1, 0],", "\"up\": [0, 1, 0], \"held_tissue\": \"glued\","));
  EXPECT_NE(held.find("instruments[0].held_tissue"), std::string::npos) << held;
  EXPECT_NE(held.find("\"elastic\""), std::string::npos) << held;
  EXPECT_NE(held.find("\"rigid\""), std::string::npos) << held;
  EXPECT_EQ(build_error(edit(kGrasperScene, "\"up\": [0, 1, 0],", "\"up\": [0, 1, 0], \"held_tissue\": \"rigid\",")), "");

  const std::string order = build_error(edit(kGrasperScene, "{\"time\": 0.05, \"insertion\"", "{\"time\": 0, \"insertion\""));
  EXPECT_NE(order.find("instruments[0].keyframes[1].time"), std::string::npos) << order;
  EXPECT_NE(order.find("increasing time order"), std::string::npos) << order;

  const std::string jaw = build_error(edit(kGrasperScene, "\"jaw_deg\": 30", "\"jaw_deg\": 75"));
  EXPECT_NE(jaw.find("instruments[0].keyframes[0].jaw_deg"), std::string::npos) << jaw;
  EXPECT_NE(jaw.find("[0, 60]"), std::string::npos) << jaw;

  const std::string force = build_error(edit(kGrasperScene, "\"max_force\": 3.3", "\"max_force\": 0"));
  EXPECT_NE(force.find("haptics.max_force"), std::string::npos) << force;
  EXPECT_NE(force.find("expected a positive"), std::string::npos) << force;
  const std::string negative = build_error(edit(kGrasperScene, "\"max_force\": 3.3", "\"max_force\": -1"));
  EXPECT_NE(negative.find("haptics.max_force"), std::string::npos) << negative;

  const std::string holding = build_error(edit(kGrasperScene, "\"spacing\": 0.0015,", "\"spacing\": 0.0015, \"holding_force\": 0,"));
  EXPECT_NE(holding.find("instruments[0].holding_force"), std::string::npos) << holding;
  EXPECT_NE(holding.find("expected a positive"), std::string::npos) << holding;
}

TEST(Trocar, TheShaftAlwaysPassesThroughThePort) {
  Sim s = make_sim(kGrasperScene);
  const InstrumentModel& g = s.model.instruments[0];
  for (double pitch : {-1.0, -0.3, 0.0, 0.4, 1.2})
    for (double yaw : {-0.8, 0.0, 0.5})
      for (double roll : {0.0, 2.0}) {
        const ToolPose p = tool_pose(g, {0.07, pitch, yaw, roll, 0.2});
        // the trocar lies on the shaft's axis, 7 cm behind the origin
        const Vec3 back = p.origin - 0.07 * p.rotation.col(2);
        EXPECT_LT((back - g.trocar).norm(), 1e-12);
        EXPECT_NEAR(p.rotation.determinant(), 1.0, 1e-12);
        EXPECT_LT((p.rotation.transpose() * p.rotation - Mat3::Identity()).norm(), 1e-12);
      }
  // the jaws open symmetrically about the shaft by the jaw angle
  const Mat3 left = part_rotation(g, 1, 0.6), right = part_rotation(g, 2, 0.6);
  EXPECT_NEAR(std::acos((left * Vec3::UnitZ()).dot(right * Vec3::UnitZ())), 0.6, 1e-12);
}

TEST(Contact, SameBitsForAnyThreadCount) {
  std::uint64_t hash[2];
  for (int k = 0; k < 2; ++k) {
    Sim s = make_sim(kGrasperScene);
    ThreadPool pool(k + 1);
    while (s.state.tick < s.config.ticks_total && tick(s, pool)) {}
    hash[k] = state_hash(s.state);
    EXPECT_GT(s.state.tools[0].contacts + static_cast<int>(s.state.grasped.size()), 0) << "the jaws reached the pad";
  }
  EXPECT_EQ(hash[0], hash[1]);
}

// Two free elastic spheres (R = 1 cm) meeting head-on at 0.4 m/s, no gravity or damping: the
// organ-organ impulses are equal and opposite, so the total momentum stays what it was (to
// rounding, relative 1e-9 of the momentum either sphere carries), and they part without
// interpenetrating.
TEST(Contact, OrganOrganContactConservesMomentum) {
  Sim s = make_sim(R"({"format": "lapsph-scene", "version": 1,
    "simulation": {"duration": 0.12, "haptic_rate": 1000, "gravity": [0, 0, 0]},
    "materials": {"tissue": {"model": "hookean", "youngs_modulus": 20000, "poisson_ratio": 0.4, "density": 1000}},
    "bodies": [{"name": "a", "material": "tissue", "spacing": 0.0025, "velocity": [0.2, 0, 0],
                "shape": {"type": "sphere", "center": [-0.0115, 0.002, 0], "radius": 0.01}},
               {"name": "b", "material": "tissue", "spacing": 0.0025, "velocity": [-0.2, 0, 0],
                "shape": {"type": "sphere", "center": [0.0115, -0.002, 0], "radius": 0.01}}]
  })");
  ASSERT_TRUE(s.model.contact.organ_organ);
  ThreadPool pool(2);
  auto momentum = [&](int body) {
    Vec3 p = Vec3::Zero();
    for (std::int32_t i = 0; i < s.model.particle_count(); ++i)
      if (body < 0 || s.model.body_of[i] == body) p += s.model.mass[i] * s.state.velocity[i];
    return p;
  };
  const Vec3 p0 = momentum(-1);
  const double scale = momentum(0).norm();
  double closest = 1.0;
  std::int64_t touching_ticks = 0;
  while (s.state.tick < s.config.ticks_total && tick(s, pool)) {
    EXPECT_LT((momentum(-1) - p0).norm(), 1e-9 * scale) << "tick " << s.state.tick;
    touching_ticks += s.scratch.contact.organ_pairs > 0 ? 1 : 0;
    for (std::int32_t i = 0; i < s.model.particle_count(); ++i) {
      if (s.model.body_of[i] != 0) continue;
      for (std::int32_t j = s.model.bodies[1].first; j < s.model.particle_count(); ++j)
        closest = std::min(closest, (s.state.position[i] - s.state.position[j]).norm());
    }
  }
  EXPECT_GT(touching_ticks, 5) << "they met";
  EXPECT_GT(closest, 0.5 * 0.0025) << "no particle of one passed into the other";
  EXPECT_LT(momentum(0).x(), 0.2 * scale) << "sphere a was stopped or sent back";
}

// A 6 mm flap of liver-like tissue (E = 5 kPa, the small-strain modulus; the paper's organ laws
// invert under the jaws at this 2.5 mm spacing), 12 x 1.5 cm (a lobe's tip), held at its far end; long enough that lifting
// its edge 2 cm bends it 15 degrees. (A flap much wider than the 5 mm jaws tents around them, and
// the shear beside the jaws inverts particles at this 2.5 mm spacing.) the grasper comes in from the side with
// its jaws open 60 degrees, closes to 35 over the edge (grasping at 45), lifts it 2 cm by
// pitching about the trocar, and holds.
const std::string kFlapScene = R"({"format": "lapsph-scene", "version": 1,
    "simulation": {"duration": 0.30, "haptic_rate": 1000, "gravity": [0, 0, 0]},
    "elasticity": {"damping": 50, "hourglass": 0.05, "correction": "linear"},  // the training scenes' mode
    "materials": {"liver": {"model": "hookean", "youngs_modulus": 5000, "poisson_ratio": 0.45, "density": 1060}},
    "bodies": [{"name": "liver", "material": "liver", "spacing": 0.0025,
                "shape": {"type": "box", "center": [-0.03, 0, 0], "size": [0.12, 0.015, 0.006]}}],
    "fixed": [{"body": "liver", "region": {"type": "box", "center": [-0.088, 0, 0], "size": [0.006, 1, 1]}}],
    "instruments": [{"name": "grasper", "spacing": 0.0015,
      "parts": [{"mesh": "../assets/data/lapgym/instrument_shaft.stl"},
                {"mesh": "../assets/data/lapgym/forceps_jaw_left.stl", "jaw": "left"},
                {"mesh": "../assets/data/lapgym/forceps_jaw_right.stl", "jaw": "right"}],
      "trocar": [0.15, 0, 0], "direction": [-1, 0, 0], "up": [0, 0, 1], "grasp_below_deg": 45,
      "keyframes": [{"time": 0.0, "insertion": 0.08, "jaw_deg": 60},
                    {"time": 0.06, "insertion": 0.112, "jaw_deg": 60},
                    {"time": 0.12, "insertion": 0.112, "jaw_deg": 35},
                    {"time": 0.24, "insertion": 0.112, "jaw_deg": 35, "pitch": 0.165},
                    {"time": 0.30, "insertion": 0.112, "jaw_deg": 35, "pitch": 0.165}]}]
  })";

// A liver edge (the flap above) taken between the
// grasper's jaws and lifted 2 cm: the grasped particles follow the jaws exactly, none is let go
// while the jaws stay closed, and the tissue around them comes up too.
TEST(Grasp, ALiverEdgeLiftedTwoCentimetresFollowsTheJaws) {
  Sim s = make_sim(kFlapScene);
  ThreadPool pool(2);
  std::vector<GraspedParticle> held;
  std::vector<Vec3> x_grasp;  // where the grasped particles were, and the jaws' pose, when the jaws took hold
  ToolPose pose_grasp;
  double z_grasp = 0.0, edge_z0 = 0.0;
  std::vector<std::int32_t> edge;  // free particles of the edge beside the jaws (4 mm and more off the axis)
  for (std::int32_t i = 0; i < s.model.particle_count(); ++i) {
    const Vec3& X = s.model.rest_position[i];
    if (X.x() > 0.02 && std::abs(X.y()) > 0.004) edge.push_back(i), edge_z0 += X.z();
  }
  edge_z0 /= static_cast<double>(edge.size());
  while (s.state.tick < s.config.ticks_total) {
    if (!tick(s, pool)) return;
    const double t = state_time(s.model, s.state);
    if (held.empty() && !s.state.grasped.empty()) {
      held = s.state.grasped;
      pose_grasp = tool_pose(s.model.instruments[0], s.state.tools[0].controls);
      for (const GraspedParticle& g : held) {
        x_grasp.push_back(s.state.position[g.particle]);
        z_grasp += s.state.position[g.particle].z() / static_cast<double>(held.size());
      }
    }
    if (t > 0.125 && t <= 0.30) {
      ASSERT_FALSE(held.empty()) << "the closed jaws hold tissue";
      ASSERT_EQ(s.state.grasped.size(), held.size()) << "tick " << s.state.tick << ": a particle escaped the grasp";
      // the held tissue moves rigidly with the jaws from where it was taken: x = T(t) T(grasp)^-1 x(grasp),
      // from the positions then, not from the grasp's own record (to rounding: 1e-12 m at 0.1 m)
      const ToolPose pose = tool_pose(s.model.instruments[0], s.state.tools[0].controls);
      const Mat3 turn = pose.rotation * pose_grasp.rotation.transpose();
      for (std::size_t k = 0; k < held.size(); ++k) {
        ASSERT_EQ(s.state.grasped[k].particle, held[k].particle);
        const Vec3 expected = pose.origin + turn * (x_grasp[k] - pose_grasp.origin);
        ASSERT_LT((s.state.position[held[k].particle] - expected).norm(), 1e-12) << "tick " << s.state.tick;
      }
      ASSERT_LE(s.state.tools[0].haptic_force.norm(), s.config.haptics.max_force + 1e-12);
    }
    if (std::abs(t - 0.30) < 5e-4) {
      double z = 0.0, edge_z = 0.0;
      for (const GraspedParticle& g : s.state.grasped) z += s.state.position[g.particle].z() / static_cast<double>(held.size());
      for (std::int32_t i : edge) edge_z += s.state.position[i].z() / static_cast<double>(edge.size());
      std::printf("grasped %zu particles; lifted %.2f mm; the edge beside the jaws rose %.2f mm\n", held.size(), 1e3 * (z - z_grasp),
                  1e3 * (edge_z - edge_z0));
      EXPECT_NEAR(z - z_grasp, 0.02, 0.002) << "the jaws lift the grasp 2 cm";
      // the flap is narrow (1.5 cm): beside the jaws it comes up nearly as far as they do (measured 0.98)
      EXPECT_GT((edge_z - edge_z0) / (z - z_grasp), 0.9) << "the tissue beside the jaws comes up with them";
    }
  }
  EXPECT_GE(held.size(), 8u);
}

// "held_tissue": "rigid": a held particle's F is the one it had when the jaws took it, turned with
// them (F = R(t) R(grasp)^T F(grasp), to rounding: 1e-12 of |F|), and its stress is out of the force
// pass (measured: equal bit for bit). With the default ("elastic") the same held particles' F, read
// from their neighbours, moves away from that as the flap bends (measured 0.25 of |F|; asserted
// above 0.05).
TEST(Grasp, RigidHeldTissueKeepsItsDeformationTurnedWithTheJaws) {
  // rigid, elastic, and rigid with the quadratic correction
  for (const int mode : {0, 1, 2}) {
    const bool rigid = mode != 1;
    std::string text = rigid ? edit(kFlapScene, "\"grasp_below_deg\": 45,", "\"grasp_below_deg\": 45, \"held_tissue\": \"rigid\",") : kFlapScene;
    if (mode == 2) text = edit(text, "\"correction\": \"linear\"", "\"correction\": \"quadratic\"");
    Sim s = make_sim(text);
    if (mode == 2) {
      ASSERT_FALSE(s.model.elastic.hessian.empty()) << "the cell terms are on";
    }
    ThreadPool pool(2);
    std::vector<Mat3> F_grasp;
    Mat3 R_grasp = Mat3::Identity();
    double most_apart = 0.0;
    while (s.state.tick < s.config.ticks_total) {
      ASSERT_TRUE(tick(s, pool)) << s.scratch.failure.message;
      if (s.state.grasped.empty()) continue;
      const Mat3 R = tool_pose(s.model.instruments[0], s.state.tools[0].controls).rotation;
      if (F_grasp.empty()) {
        R_grasp = R;
        for (const GraspedParticle& g : s.state.grasped) F_grasp.push_back(s.scratch.deformation[g.particle]);
        continue;
      }
      ASSERT_EQ(s.state.grasped.size(), F_grasp.size());
      for (std::size_t k = 0; k < F_grasp.size(); ++k) {
        const std::int32_t i = s.state.grasped[k].particle;
        const Mat3 expected = R * R_grasp.transpose() * F_grasp[k];
        most_apart = std::max(most_apart, (s.scratch.deformation[i] - expected).norm() / expected.norm());
        if (rigid) {
          ASSERT_TRUE(s.scratch.piola_b[i].isZero(0.0)) << "tick " << s.state.tick << ": a rigid held particle's stress acts";
        }
        if (mode == 2) {
          for (int d = 0; d < 3; ++d)
            ASSERT_TRUE(s.scratch.quadrature_q[3 * static_cast<std::size_t>(i) + d].isZero(0.0)) << "tick " << s.state.tick << ": its cell terms act";
        }
      }
    }
    ASSERT_FALSE(F_grasp.empty()) << "the jaws took hold";
    std::printf("held tissue %s: %zu held, F apart from its turned grasp value by %.3g at most\n", rigid ? "rigid" : "elastic",
                F_grasp.size(), most_apart);
    if (rigid) {
      EXPECT_LT(most_apart, 1e-12);
    } else {
      EXPECT_GT(most_apart, 0.05);
    }
  }
}

// A rigid held particle's strain energy is constant, so the force pass takes its stress out, and
// with the quadratic correction its second-order cell terms as well: the pad of kGrasperScene (the
// default quadratic correction and second-order quadrature), deformed smoothly, with the particles
// within 4 mm of its centre held. After a force pass with nothing held (which leaves every
// particle's cell terms non-zero), a pass with them held leaves their stress, cell terms and wave
// modulus (they take no step of their own and push nothing) zero, and the forces on every particle are the same bits whatever deformation the held ones were taken
// with.
class RigidHeldTissue : public ::testing::TestWithParam<bool> {};  // split integrator?
TEST_P(RigidHeldTissue, ExertsNoElasticForce) {
  std::string text = edit(kGrasperScene, "\"up\": [0, 1, 0],", "\"up\": [0, 1, 0], \"held_tissue\": \"rigid\",");
  if (GetParam()) text = edit(text, "\"haptic_rate\": 1000,", "\"haptic_rate\": 1000, \"integrator\": \"split\",");
  Sim s = make_sim(text);
  const Model& m = s.model;
  ASSERT_EQ(m.integrator == IntegratorKind::kSplit, GetParam());
  ASSERT_FALSE(m.elastic.hessian.empty());
  ThreadPool pool(2);
  for (std::int32_t i = 0; i < m.particle_count(); ++i) {
    const Vec3& X = m.rest_position[i];
    s.state.position[i] = X + Vec3(0.1 * X.x() * X.z() + 3.0 * X.y() * X.y(), 0.05 * X.x() * X.x(), -2.0 * X.x() * X.x());
  }
  std::vector<std::int32_t> held;
  for (std::int32_t i = 0; i < m.particle_count(); ++i)
    if ((m.rest_position[i] - Vec3(0, 0, -0.005)).norm() < 0.004) held.push_back(i);
  ASSERT_GE(held.size(), 8u);
  auto force_pass = [&](const Mat3& F_held) {
    std::fill(s.scratch.force.begin(), s.scratch.force.end(), Vec3::Zero());
    s.state.grasped.clear();
    for (std::int32_t i : held) s.state.grasped.push_back({0, i, Vec3::Zero(), F_held});
    set_grasp_rotations(m, s.state, s.scratch.contact);
    if (GetParam()) prepare_volumetric(m, s.state, s.scratch);
    accumulate_elastic_forces(m, s.state, s.scratch, pool);
    std::vector<Vec3> f = s.scratch.force;  // with the split integrator, its pressure's force of sigma0 too
    if (GetParam())
      for (std::size_t i = 0; i < f.size(); ++i) f[i] += s.scratch.volume.start_force[i].head<3>();
    return f;
  };
  std::fill(s.scratch.force.begin(), s.scratch.force.end(), Vec3::Zero());
  if (GetParam()) prepare_volumetric(m, s.state, s.scratch);
  accumulate_elastic_forces(m, s.state, s.scratch, pool);  // nothing held
  double q_free = 0.0;
  for (std::int32_t i : held) q_free = std::max(q_free, s.scratch.quadrature_q[3 * static_cast<std::size_t>(i)].norm());
  ASSERT_GT(q_free, 0.0) << "the deformation gives the held particles cell terms while free";
  const std::vector<Vec3> f_identity = force_pass(Mat3::Identity());
  for (std::int32_t i : held) {
    EXPECT_TRUE(s.scratch.piola_b[i].isZero(0.0)) << "particle " << i;
    EXPECT_EQ(s.scratch.wave_modulus[i], 0.0) << "particle " << i << ": it sets no stable step";
    if (GetParam()) {
      EXPECT_TRUE(s.scratch.volume.gradient[i].isZero(0.0)) << "particle " << i << ": its pressure acts";
    }
    for (int d = 0; d < 3; ++d) EXPECT_TRUE(s.scratch.quadrature_q[3 * static_cast<std::size_t>(i) + d].isZero(0.0)) << "particle " << i;
  }
  const std::vector<Vec3> f_squeezed = force_pass(Vec3(1.0, 1.0, 0.7).asDiagonal());
  double most = 0.0;
  for (std::int32_t i = 0; i < m.particle_count(); ++i) {
    ASSERT_EQ(f_identity[i], f_squeezed[i]) << "particle " << i;
    most = std::max(most, f_identity[i].norm());
  }
  EXPECT_GT(most, 0.0);
}
INSTANTIATE_TEST_SUITE_P(Grasp, RigidHeldTissue, ::testing::Bool(),
                         [](const auto& info) { return info.param ? std::string("Split") : std::string("VelocityVerlet"); });

// Closing the jaws past grasp_below (45 degrees) grasps; opening them past 50 lets go (the flap
// lifted 5 mm).
TEST(Grasp, ClosingGraspsAndOpeningReleases) {
  std::string text = edit(kFlapScene, R"({"time": 0.24, "insertion": 0.112, "jaw_deg": 35, "pitch": 0.165},
                    {"time": 0.30, "insertion": 0.112, "jaw_deg": 35, "pitch": 0.165})",
              R"({"time": 0.18, "insertion": 0.112, "jaw_deg": 35, "pitch": 0.04},
                    {"time": 0.22, "insertion": 0.112, "jaw_deg": 35, "pitch": 0.04},
                    {"time": 0.30, "insertion": 0.112, "jaw_deg": 60, "pitch": 0.04})");
  Sim s = make_sim(text);
  ThreadPool pool(2);
  std::size_t most = 0;
  double closed_at = -1, released_at = -1;
  while (s.state.tick < s.config.ticks_total && tick(s, pool)) {
    const double t = state_time(s.model, s.state);
    if (closed_at < 0 && !s.state.grasped.empty()) closed_at = t;
    if (closed_at > 0 && released_at < 0 && s.state.grasped.empty()) released_at = t;
    most = std::max(most, s.state.grasped.size());
  }
  EXPECT_GT(most, 8u);
  // the jaws pass 45 degrees closing at t = 0.06 + 0.06 (60 - 45) / 25 = 0.096 s, and 50 opening
  // at 0.22 + 0.08 (50 - 35) / 25 = 0.268 s
  EXPECT_NEAR(closed_at, 0.096, 0.0015);
  EXPECT_NEAR(released_at, 0.268, 0.0015);
}

// The organ-organ rest rule: organs that overlap at rest (their surface layers closer than r_i +
// r_j, as segmented neighbours do) keep their rest distances, and only closer than that is contact.
// Two blocks whose facing layers are 3 mm apart (r_i + r_j = 4 mm): at rest nothing moves and no
// pair is in contact; pushed together at 5 cm/s, no pair across them ends a tick closer than its
// rest distance (measured: never, to 4 digits; asserted within 0.1 %).
TEST(Contact, OrgansThatOverlapAtRestKeepTheirRestDistance) {
  auto scene = [](double speed) {
    return R"({"format": "lapsph-scene", "version": 1,
      "simulation": {"duration": 0.1, "haptic_rate": 1000, "gravity": [0, 0, 0]},
      "elasticity": {"damping": 5, "correction": "linear"},
      "materials": {"m": {"youngs_modulus": 5000, "poisson_ratio": 0.4, "density": 1000}},
      "bodies": [{"name": "a", "material": "m", "spacing": 0.004, "shape": {"type": "box", "center": [-0.01, 0, 0], "size": [0.02, 0.012, 0.012]}},
                 {"name": "b", "material": "m", "spacing": 0.004, "velocity": [)" + std::to_string(-speed) + R"(, 0, 0],
                  "shape": {"type": "box", "center": [0.009, 0, 0], "size": [0.02, 0.012, 0.012]}}],
      "fixed": [{"body": "a", "region": {"type": "box", "center": [-0.018, 0, 0], "size": [0.003, 1, 1]}}]})";
  };
  ThreadPool pool(1);
  Sim rest = make_sim(scene(0.0));
  const std::int32_t first_b = rest.model.bodies[1].first;
  std::vector<std::pair<std::int32_t, std::int32_t>> facing;  // surface pairs across the bodies closer than r_i + r_j at rest
  for (std::int32_t i = 0; i < first_b; ++i)
    for (std::int32_t j = first_b; j < rest.model.particle_count(); ++j)
      if ((rest.model.rest_position[i] - rest.model.rest_position[j]).norm() < 0.004 - 1e-12) facing.emplace_back(i, j);
  ASSERT_GE(facing.size(), 9u) << "the facing layers overlap at rest";
  for (int k = 0; k < 20; ++k) {
    ASSERT_TRUE(tick(rest, pool));
    ASSERT_EQ(rest.scratch.contact.organ_pairs, 0) << "tick " << k << ": no contact at rest";
  }
  for (std::int32_t i = 0; i < rest.model.particle_count(); ++i)
    ASSERT_EQ(rest.state.position[i], rest.model.rest_position[i]) << "particle " << i << " moved";

  Sim pushed = make_sim(scene(0.05));
  double closest = 1.0;  // the least distance / rest distance over the facing pairs
  std::int64_t touching = 0;
  while (pushed.state.tick < pushed.config.ticks_total && tick(pushed, pool)) {
    touching += pushed.scratch.contact.organ_pairs > 0 ? 1 : 0;
    for (const auto& [i, j] : facing)
      closest = std::min(closest, (pushed.state.position[i] - pushed.state.position[j]).norm() /
                                      (pushed.model.rest_position[i] - pushed.model.rest_position[j]).norm());
  }
  std::printf("  pushed together: %lld ticks in contact, closest facing pair at %.4f of its rest distance\n",
              static_cast<long long>(touching), closest);
  EXPECT_GT(touching, 10) << "they met";
  EXPECT_GT(closest, 0.999);
}

// Compliant organ-organ contact (contact.organ_stiffness, XPBD): a pair of stiffness K is a spring
// that is stepped implicitly, so a block resting on another settles where its pairs carry its weight,
// sum_pairs K (d_rest - d) = m g, whatever the substep. Block b (12 x 12 x 8 mm, 18 particles, 1.15 g)
// rests on block a, clamped below; their facing layers are 3 mm apart at rest (r_i + r_j = 4 mm),
// so only pairs straight across can touch (of those, the ones between surface particles: the
// centre of a's top face has nearly an interior particle's neighbours). At K = 2 and 4 N/m the
// pairs carry 0.9992-0.9996 of the weight (measured) at 1 ms and at 0.25 ms substeps; asserted
// within 1.5 %, and the two substeps within 0.5 % of each other. Rigid (the default), the same
// pairs end within 0.02 mm of their rest distances in all.
TEST(Contact, CompliantOrganPairsCarryTheWeightAtAnySubstep) {
  auto settled = [](const std::string& stiffness, double max_substep) {
    Sim s = make_sim(R"({"format": "lapsph-scene", "version": 1,
      "simulation": {"duration": 0.6, "haptic_rate": 1000, "gravity": [0, 0, -9.81], "max_substep": )" + std::to_string(max_substep) + R"(},
      "elasticity": {"damping": 30, "correction": "linear"},
      "contact": {"organ_stiffness": )" + stiffness + R"(},
      "materials": {"m": {"youngs_modulus": 5000, "poisson_ratio": 0.3, "density": 1000}},
      "bodies": [{"name": "a", "material": "m", "spacing": 0.004, "shape": {"type": "box", "center": [0, 0, -0.0075], "size": [0.012, 0.012, 0.012]}},
                 {"name": "b", "material": "m", "spacing": 0.004, "shape": {"type": "box", "center": [0, 0, 0.0015], "size": [0.012, 0.012, 0.008]}}],
      "fixed": [{"body": "a", "region": {"type": "box", "center": [0, 0, -0.0115], "size": [1, 1, 0.003]}}]})");
    ThreadPool pool(1);
    while (s.state.tick < s.config.ticks_total)
      if (!tick(s, pool)) return std::pair<double, double>{NAN, NAN};
    const Model& m = s.model;
    double squeeze = 0.0, weight = 0.0;  // sum over pairs closer than at rest of (d_rest - d); m_b g
    for (std::int32_t j = m.bodies[1].first; j < m.particle_count(); ++j) weight += m.mass[j] * 9.81;
    for (std::int32_t i = 0; i < m.bodies[1].first; ++i)
      for (std::int32_t j = m.bodies[1].first; j < m.particle_count(); ++j) {
        const double rest = (m.rest_position[i] - m.rest_position[j]).norm();
        if (rest >= 0.004 || !m.contact.surface[i] || !m.contact.surface[j]) continue;  // pairs that can touch
        squeeze += std::max(0.0, rest - (s.state.position[i] - s.state.position[j]).norm());
      }
    return std::pair<double, double>{squeeze, weight};
  };
  for (double k : {2.0, 4.0}) {
    const auto [coarse, weight] = settled(std::to_string(k), 1e-3);
    const auto [fine, weight_fine] = settled(std::to_string(k), 2.5e-4);
    std::printf("  K = %.0f N/m: the pairs carry %.4f (1 ms) and %.4f (0.25 ms) of the weight\n", k, k * coarse / weight,
                k * fine / weight_fine);
    EXPECT_NEAR(k * coarse / weight, 1.0, 0.015) << "K " << k;
    EXPECT_NEAR(k * fine / weight_fine, 1.0, 0.015) << "K " << k;
    EXPECT_NEAR(coarse / fine, 1.0, 0.005) << "the same settled gap at any substep, K " << k;
  }
  const auto [rigid, weight] = settled("\"rigid\"", 1e-3);
  EXPECT_LT(rigid, 2e-5) << "rigid pairs are projected back to their rest distance (weight " << weight << " N)";
}

// Friction (the paper's ref. [9]): a loose particle (r = 5 mm) lands on a flat paddle moving at
// v = (0.1, 0, -0.2) m/s. The inelastic impulse takes the normal velocity and, with Coulomb friction
// mu, at most mu |v_n| of the tangential: it slides on at 0.1 - 0.2 mu (0.04 m/s at mu = 0.3), at
// 0.1 without friction, and stops when mu |v_n| exceeds 0.1 (mu = 0.6). The paddle's top face is
// flat, so its surface particles' normals are exactly +z.
TEST(Contact, FrictionTakesAtMostMuTimesTheNormalImpulse) {
  const std::string paddle = (std::filesystem::temp_directory_path() / "lapsph_paddle.obj").string();
  std::ofstream(paddle) << box_obj_text({-50, -50, 0}, {50, 50, 10});  // instrument frame, mm: z along the shaft
  auto slide = [&](double mu) {
    Sim s = make_sim(R"({"format": "lapsph-scene", "version": 1,
      "simulation": {"duration": 0.03, "haptic_rate": 1000, "gravity": [0, 0, 0]},
      "elasticity": {"enabled": false},
      "materials": {"m": {"youngs_modulus": 5000, "poisson_ratio": 0.3, "density": 1000}},
      "bodies": [{"name": "bead", "material": "m", "spacing": 0.01, "velocity": [0.1, 0, -0.2],
                  "shape": {"type": "box", "center": [0, 0, 0.007], "size": [0.01, 0.01, 0.01]}}],
      "contact": {"pressure_mask": false},
      "instruments": [{"name": "paddle", "parts": [{"mesh": ")" + paddle + R"("}], "spacing": 0.002, "friction": )" +
                     std::to_string(mu) + R"(, "trocar": [0, 0, 0.1], "direction": [0, 0, -1],
                       "keyframes": [{"time": 0, "insertion": 0.1}]}]})");
    EXPECT_EQ(s.model.particle_count(), 1);
    ThreadPool pool(1);
    double landed = -1.0;
    while (s.state.tick < s.config.ticks_total && tick(s, pool))
      if (landed < 0.0 && s.state.tools[0].contacts > 0) landed = state_time(s.model, s.state);
    EXPECT_NEAR(landed, 0.01, 1e-3) << "it falls 2 mm at 0.2 m/s onto the face (r = 5 mm above it)";
    EXPECT_NEAR(s.state.position[0].z(), 0.005, 1e-12) << "resting on the face";
    return s.state.velocity[0];
  };
  for (double mu : {0.0, 0.3, 0.6}) {
    const Vec3 v = slide(mu);
    std::printf("  mu = %.1f: slides on at (%.6f, %.6f, %.6f) m/s\n", mu, v.x(), v.y(), v.z());
    EXPECT_NEAR(v.x(), std::max(0.0, 0.1 - 0.2 * mu), 1e-12) << "mu = " << mu;
    EXPECT_NEAR(v.y(), 0.0, 1e-12);
    EXPECT_NEAR(v.z(), 0.0, 1e-12) << "the normal velocity is taken whole (inelastic)";
  }
}

// A loose bead (one particle, r = 2 mm, centre at x = bead_x) and a blade 2 mm thick (the mesh
// `blade`, its faces at x = +-1 mm) on a shaft along -z from (0, 0, 0.1), for the rim and push-out
// tests; `contact` is the contact section's extra keys, `keyframes` the blade's.
std::string bead_and_blade_scene(const std::string& blade, double duration, double bead_x, const std::string& contact,
                                 const std::string& keyframes) {
  return R"({"format": "lapsph-scene", "version": 1,
    "simulation": {"duration": )" + std::to_string(duration) + R"(, "haptic_rate": 1000, "gravity": [0, 0, 0]},
    "elasticity": {"enabled": false},
    "materials": {"m": {"youngs_modulus": 5000, "poisson_ratio": 0.3, "density": 1000}},
    "bodies": [{"name": "bead", "material": "m", "spacing": 0.004,
                "shape": {"type": "box", "center": [)" + std::to_string(bead_x) + R"(, 0, 0], "size": [0.004, 0.004, 0.004]}}],
    "contact": {"pressure_mask": false)" + contact + R"(},
    "instruments": [{"name": "blade", "parts": [{"mesh": ")" + blade + R"("}], "spacing": 0.001, "friction": 0,
                     "trocar": [0, 0, 0.1], "direction": [0, 0, -1], "keyframes": )" + keyframes + R"(}]})";
}

// The rim of a thin part (a jaw's tip or side): a blade 2 mm thick descends 10 mm at 0.5 m/s past a
// loose bead (r = 2 mm) whose centre is 1.5 mm beside the blade's face, so that the bead overlaps
// the blade's footprint by 0.5 mm. The nearest instrument particle's plane (the bottom face's,
// the pressure mask off) would treat the bead as under the face: it is pushed straight down and
// carried ahead of the blade (measured before the rim rule: 12 mm down, not 1 um aside). Beyond
// the rim of the nearest particle's facet the surface is the rim itself, so the bead is pushed
// off it, sideways and down: it ends clear of the face (x > 1 mm + r; measured 7.9 mm) and moves
// down by less than half the blade's travel (measured 3.6 mm).
TEST(Contact, AThinPartsRimPushesABeadAsideNotThroughIt) {
  const std::string blade = (std::filesystem::temp_directory_path() / "lapsph_blade.obj").string();
  std::ofstream(blade) << box_obj_text({-1, -10, 0}, {1, 10, 10});  // instrument frame, mm: z along the shaft
  // the blade spans world z from origin - 10 mm to origin, origin = 0.1 - insertion: from 5..15 mm
  // above the bead's centre to -5..5 mm
  Sim s = make_sim(bead_and_blade_scene(blade, 0.03, 0.0025, "",
                                       R"([{"time": 0, "insertion": 0.085}, {"time": 0.02, "insertion": 0.095}])"));
  ASSERT_EQ(s.model.particle_count(), 1);
  const double r = s.model.contact.radius[0];
  ThreadPool pool(1);
  int touched = 0;
  double lowest = 0.0;
  while (s.state.tick < s.config.ticks_total) {
    ASSERT_TRUE(tick(s, pool));
    touched += s.state.tools[0].contacts > 0;
    lowest = std::min(lowest, s.state.position[0].z());
  }
  std::printf("  bead: x %.3f mm, z %.3f mm at the end, lowest z %.3f mm; %d ticks in contact\n", 1e3 * s.state.position[0].x(),
              1e3 * s.state.position[0].z(), 1e3 * lowest, touched);
  EXPECT_GT(touched, 0) << "the blade touched the bead";
  EXPECT_GT(s.state.position[0].x(), 0.001 + r) << "pushed clear of the blade's face";
  EXPECT_GT(lowest, -0.005) << "the rim pushed the bead aside, not down ahead of the blade";
}

// A particle found inside an instrument is pushed out at most contact.depenetration_speed faster
// than the instrument's surface comes towards it. A loose bead (r = 2 mm) starts with its centre
// 1 mm from a still blade's face, 1 mm inside its contact distance. At 0.25 m/s it moves out
// 0.25 mm in each 1 ms tick and is out after the fourth, then stays at r from the face; at the
// default 1 m/s, and "unlimited" (all the way in one substep), it is out after the first tick.
// The surface's own motion is always followed: the blade descending onto a bead at 0.5 m/s, with
// a depenetration speed of 0.01 m/s, pushes it ahead at r from its face from the first tick it
// touches (the bead never more than 1 um closer; it would stay 0.24 mm inside if the push were
// held to 0.01 m/s).
TEST(Contact, AParticleInsideAnInstrumentIsPushedOutAtTheDepenetrationSpeed) {
  const std::string blade = (std::filesystem::temp_directory_path() / "lapsph_still_blade.obj").string();
  std::ofstream(blade) << box_obj_text({-1, -10, 0}, {1, 10, 10});  // instrument frame, mm: face at x = 1 mm
  auto run = [&](const std::string& speed) {
    Sim s = make_sim(bead_and_blade_scene(blade, 0.005, 0.002, speed.empty() ? "" : ", \"depenetration_speed\": " + speed,
                                         R"([{"time": 0, "insertion": 0.095}])"));
    EXPECT_EQ(s.model.particle_count(), 1);
    EXPECT_NEAR(s.state.position[0].x(), 0.002, 1e-12);
    ThreadPool pool(1);
    std::vector<double> x;
    while (s.state.tick < s.config.ticks_total) {
      EXPECT_TRUE(tick(s, pool));
      x.push_back(s.state.position[0].x());
    }
    return x;
  };
  const double out = 0.003;  // the face (1 mm) plus r
  const std::vector<double> slow = run("0.25");
  ASSERT_EQ(slow.size(), 5u);
  for (std::size_t k = 0; k < slow.size(); ++k)
    EXPECT_NEAR(slow[k], std::min(0.002 + 0.00025 * static_cast<double>(k + 1), out), 1e-9) << "0.25 m/s, tick " << k;
  for (const std::string speed : {"", "\"unlimited\""})
    for (double x : run(speed)) EXPECT_NEAR(x, out, 1e-9) << "out in the first tick at " << (speed.empty() ? "the default" : speed);

  // the blade's bottom face (world z = 0.1 - insertion - 0.01) descends from 2.25 mm above the
  // bead's centre, so that the first tick ends with the face 0.25 mm inside the contact distance
  Sim s = make_sim(bead_and_blade_scene(blade, 0.02, 0.0, ", \"depenetration_speed\": 0.01",
                                       R"([{"time": 0, "insertion": 0.08775}, {"time": 0.02, "insertion": 0.09775}])"));
  ThreadPool pool(1);
  const double r = s.model.contact.radius[0];
  int touching = 0;
  while (s.state.tick < s.config.ticks_total) {
    ASSERT_TRUE(tick(s, pool));
    const double face = 0.1 - s.state.tools[0].controls.insertion - 0.01;
    EXPECT_LT(s.state.position[0].z(), face - r + 1e-6) << "tick " << s.state.tick << ": the bead is inside the blade";
    touching += s.state.position[0].z() < -1e-9;
  }
  EXPECT_GT(touching, 10) << "the blade pushed the bead down";
}

// Slip: a 4 cm strip of the flap's tissue, held at its far end, is grasped at its near edge and
// pulled along its length by retracting the grasper 1 cm (0.05 m/s: a tenth of a percent of the
// shear wave speed, so quasi-static). The grasp holds while the pull is below the instrument's
// holding_force and the tissue slips out once it passes it. The pull is measured independently of
// the grasp, from the strip's momentum balance: what the jaws apply is what the clamped end takes
// (the internal forces on the clamped particles), plus the mass-proportional damping's drag
// (c sum m v), plus the rate of change of the strip's momentum. At the last tick held it is within
// 3 % of the holding force. After the slip the closed jaws do not take hold again.
// Also with a held-tissue clearance of one spacing (contact.cpp, step 4), where the held tissue
// pushes the free tissue as the jaws retract: the pushes count towards the holding force, so the
// slip still comes at it (measured 0.0800 N; 0.0749 N, 6 % low, when they were not counted).
class GraspSlip : public ::testing::TestWithParam<double> {};
TEST_P(GraspSlip, APullPastTheHoldingForceSlipsOutOfTheJaws) {
  const double holding = 0.08;  // N
  // the flap scene's grasper and tissue, on a strip 4 cm long, pulled back along the shaft
  std::string text = edit(kFlapScene, "\"duration\": 0.30", "\"duration\": 0.36");
  text = edit(text, R"("name": "liver", "material": "liver", "spacing": 0.0025,
                "shape": {"type": "box", "center": [-0.03, 0, 0], "size": [0.12, 0.015, 0.006]}}],
    "fixed": [{"body": "liver", "region": {"type": "box", "center": [-0.088, 0, 0], "size": [0.006, 1, 1]}}],)",
              R"("name": "liver", "material": "liver", "spacing": 0.0025,
                "shape": {"type": "box", "center": [0.01, 0, 0], "size": [0.04, 0.015, 0.006]}}],
    "fixed": [{"body": "liver", "region": {"type": "box", "center": [-0.007, 0, 0], "size": [0.006, 1, 1]}}],)");
  text = edit(text, "\"spacing\": 0.0015,", "\"spacing\": 0.0015, \"holding_force\": " + std::to_string(holding) +
                                               ", \"held_tissue_clearance\": " + std::to_string(GetParam()) + ",");
  text = edit(text, R"({"time": 0.24, "insertion": 0.112, "jaw_deg": 35, "pitch": 0.165},
                    {"time": 0.30, "insertion": 0.112, "jaw_deg": 35, "pitch": 0.165})",
              R"({"time": 0.14, "insertion": 0.112, "jaw_deg": 35},
                    {"time": 0.34, "insertion": 0.102, "jaw_deg": 35})");
  Sim s = make_sim(text);
  ThreadPool pool(2);
  std::vector<std::int32_t> clamped;
  for (std::int32_t i = 0; i < s.model.particle_count(); ++i)
    if (s.model.inverse_mass[i] == 0.0) clamped.push_back(i);
  ASSERT_FALSE(clamped.empty());
  const double damping = 50.0;  // 1/s, the scene's
  auto momentum = [&] {
    Vec3 p = Vec3::Zero();
    for (std::int32_t i = 0; i < s.model.particle_count(); ++i) p += s.model.mass[i] * s.state.velocity[i];
    return p;
  };
  Vec3 p_before = momentum();
  auto pull = [&] {  // N, the force on the strip from outside it other than the clamp's
    Vec3 f = (momentum() - p_before) / s.model.tick_dt + damping * momentum();
    for (std::int32_t i : clamped) f += s.scratch.force[i];
    return f.norm();
  };
  double pull_held = -1.0, slipped_at = -1.0;
  std::size_t most = 0;
  while (s.state.tick < s.config.ticks_total) {
    if (!tick(s, pool)) return;
    const double t = state_time(s.model, s.state);
    most = std::max(most, s.state.grasped.size());
    if (!s.state.grasped.empty()) pull_held = pull();
    p_before = momentum();
    if (slipped_at < 0.0 && most > 0 && s.state.grasped.empty()) slipped_at = t;
    if (slipped_at < 0.0) {
      EXPECT_EQ(s.state.tools[0].grasp_losses, 0) << "t = " << t;
    }
  }
  std::printf("grasped %zu; slipped at t = %.3f s; the pull at the last tick held %.4f N (holding force %.3f N)\n",
              most, slipped_at, pull_held, holding);
  ASSERT_GT(most, 8u) << "the jaws took hold";
  ASSERT_GT(slipped_at, 0.15) << "the grasp held while the pull was small";
  EXPECT_LT(slipped_at, 0.34) << "and slipped before the retraction ended";
  // the issue's bar is 10 %; measured 1.1 % low, which is about one tick's rise of the pull (the
  // tick held is the last below the holding force)
  EXPECT_NEAR(pull_held / holding, 1.0, 0.03) << "the slip force";
  EXPECT_EQ(s.state.tools[0].grasp_losses, 1);
  EXPECT_TRUE(s.state.grasped.empty()) << "closed jaws do not take hold again by themselves";
}
INSTANTIATE_TEST_SUITE_P(HeldTissueClearance, GraspSlip, ::testing::Values(0.0, 1.0),
                         [](const auto& info) { return info.param == 0.0 ? std::string("Off") : std::string("OneSpacing"); });

// The safety filter, tick by tick (README Physics notes 6): clamp, rate limit, ramp-in, fade.
TEST(Haptics, TheFilterClampsRateLimitsRampsAndFades) {
  HapticsDesc limits;  // 3.3 N, 1000 N/s, 50 ms ramp, 10 ms fade
  const double dt = 1e-3;
  ToolState tool;
  std::vector<double> out;
  for (int k = 0; k < 200; ++k) {
    const Vec3 before = tool.haptic_force;
    haptic_filter(limits, Vec3(0, 0, 10.0), true, true, dt, tool);  // a 10 N push
    out.push_back(tool.haptic_force.z());
    ASSERT_LE(tool.haptic_force.norm(), limits.max_force + 1e-12) << "tick " << k;
    ASSERT_LE((tool.haptic_force - before).norm(), limits.max_rate * dt + 1e-12) << "tick " << k;
    // ramp-in: no more than raw * (time in contact) / ramp
    ASSERT_LE(tool.haptic_force.z(), 10.0 * (k + 1) * dt / limits.ramp + 1e-12);
  }
  EXPECT_NEAR(out.back(), limits.max_force, 1e-12) << "it settles at the clamp";
  EXPECT_LT(out[4], 1.01) << "the ramp holds the first ticks down";
  // a failed tick (or a NaN force): the output falls linearly to zero over the fade time
  const double f0 = tool.haptic_force.norm();
  int ticks_to_zero = 0;
  for (int k = 0; k < 30 && tool.haptic_force.norm() > 0.0; ++k, ++ticks_to_zero) {
    const double before = tool.haptic_force.norm();
    haptic_filter(limits, Vec3(0, 0, std::nan("")), true, true, dt, tool);
    ASSERT_TRUE(tool.haptic_force.allFinite());
    ASSERT_NEAR(before - tool.haptic_force.norm(), f0 * dt / limits.fade, 1e-9) << "a linear fade";
  }
  EXPECT_EQ(ticks_to_zero, 10);
  // out of contact the force returns to zero, rate-limited
  ToolState fresh;
  haptic_filter(limits, Vec3(0, 0, 2.0), true, true, dt, fresh);
  haptic_filter(limits, Vec3(0, 0, 2.0), false, true, dt, fresh);
  EXPECT_EQ(fresh.haptic_force.norm(), 0.0);
  EXPECT_EQ(fresh.engaged, -1.0);
}

// A run whose instrument pushes the pad and then jumps (an impossible keyframe: the tick is
// refused) hands the device a fade to zero, never a step.
TEST(Haptics, TheDeviceGetsAFadeWhenATickFails) {
  std::string text = edit(kGrasperScene, "\"duration\": 0.05", "\"duration\": 0.08");
  text = edit(text, R"({"time": 0.05, "insertion": 0.0955, "jaw_deg": 30})",
              R"({"time": 0.05, "insertion": 0.0955, "jaw_deg": 30}, {"time": 0.06, "insertion": 0.0955, "jaw_deg": 30},
                 {"time": 0.061, "insertion": 40.0, "jaw_deg": 30})");
  Sim s = make_sim(text);
  ThreadPool pool(2);
  ScriptedDevice device;
  struct NoClock final : Clock {
    double now() override { return 0.0; }
    void sleep_until(double) override {}
  } clock;
  LoopOptions options;
  options.ticks = s.config.ticks_total;
  options.device = &device;
  const RunReport r = run_loop({s.model, s.config}, s.state, s.scratch, pool, options, clock, {});
  ASSERT_FALSE(r.completed);
  EXPECT_NE(r.failure.find("slow its keyframes down"), std::string::npos) << r.failure;
  ASSERT_GT(device.sent.size(), 20u);
  const std::size_t fail_tick = static_cast<std::size_t>(r.ticks);
  const double at_failure = device.sent[fail_tick - 1][0].norm();
  EXPECT_GT(at_failure, 0.0) << "the tool was pressing when the tick failed";
  for (std::size_t k = fail_tick; k < device.sent.size(); ++k)
    EXPECT_LE(device.sent[k][0].norm(), device.sent[k - 1][0].norm() + 1e-15) << "the fade only falls";
  EXPECT_EQ(device.sent.back()[0].norm(), 0.0);
  EXPECT_LE(device.sent.size() - fail_tick, 12u) << "within the 10 ms fade";
}

// A closed 4 cm cube of static geometry, its top face at z = 0 (mm: scaled by the scene).
std::string wall_cube_obj() {
  const std::string cube = (std::filesystem::temp_directory_path() / "lapsph_wall_cube.obj").string();
  std::ofstream(cube) << box_obj_text({-20, -20, -40}, {20, 20, 0});
  return cube;
}

// A soft pad away from everything, the cube as a wall, and `instruments`.
std::string wall_scene(const std::string& instruments, double duration = 0.02) {
  return R"({"format": "lapsph-scene", "version": 1,
    "simulation": {"duration": )" + std::to_string(duration) + R"(, "haptic_rate": 1000, "gravity": [0, 0, 0]},
    "materials": {"tissue": {"model": "hookean", "youngs_modulus": 5000, "poisson_ratio": 0.4, "density": 1000}},
    "bodies": [{"name": "pad", "material": "tissue", "spacing": 0.004,
                "shape": {"type": "box", "center": [0.2, 0, 0], "size": [0.02, 0.02, 0.02]}}],
    "environment": [{"name": "wall", "mesh": ")" + wall_cube_obj() + R"("}],
    "haptics": {"environment_stiffness": 400, "ramp": 0},
    "instruments": [)" + instruments + "]}";
}

constexpr double kDepthTolerance = 1e-8;  // m, see RigidContact.InstrumentsTouchTheEnvironmentAndEachOther

// How deep a ball part (its centre and radius in the instrument frame) is below the cube's top face.
double ball_depth(const Sim& s, std::size_t tool) {
  const InstrumentModel& m = s.model.instruments[tool];
  const ToolPose pose = tool_pose(m, s.state.tools[tool].controls);
  const Vec3 centre = pose.origin + pose.rotation * m.parts[0].center;
  return m.parts[0].radius - centre.z();
}

// Bullet: an instrument pushed 2 mm into static environment geometry (the cube) feels a wall of
// haptics.environment_stiffness along the face normal; two instruments that cross touch each other,
// equally and oppositely; contacts at an instrument's own trocar (where it passes the wall) do not
// count. Bullet's margins (0.2 mm on the mesh) do not enter a sphere's depth. Bullet computes in
// single precision: the depth is measured within 1.1e-9 m (2e-7 relative), asserted to 1e-8 m.
TEST(RigidContact, InstrumentsTouchTheEnvironmentAndEachOther) {
  // the probe's ball (R = 5 mm) ends 2 mm below the cube's top face (z = 0) at insertion 0.097
  Sim s = make_sim(wall_scene(R"(
      {"name": "probe", "parts": [{"sphere": {"radius": 0.005}}], "trocar": [0, 0, 0.1], "direction": [0, 0, -1],
       "keyframes": [{"time": 0, "insertion": 0.097}]},
      {"name": "a", "parts": [{"sphere": {"radius": 0.004}}], "trocar": [-0.1, 0.1, 0.05], "direction": [1, 0, 0],
       "keyframes": [{"time": 0, "insertion": 0.1}]},
      {"name": "b", "parts": [{"sphere": {"radius": 0.004}}], "trocar": [0, 0.1, 0.07], "direction": [0, 0, -1],
       "keyframes": [{"time": 0, "insertion": 0.0165}]})"));
  ThreadPool pool(1);
  for (int k = 0; k < 20; ++k) ASSERT_TRUE(tick(s, pool));
  const ToolState& probe = s.state.tools[0];
  EXPECT_GT(probe.rigid_contacts, 0);
  EXPECT_NEAR(probe.contact_force.z(), 400 * 0.002, 400 * kDepthTolerance) << "k * depth, up out of the wall";
  EXPECT_LT(std::abs(probe.contact_force.x()) + std::abs(probe.contact_force.y()), 1e-3 * probe.contact_force.z());
  // balls a (centre (0, 0.1, 0.05)) and b (centre (0, 0.1, 0.0535)), 4 mm radii, overlap 4.5 mm:
  // equal and opposite wall forces, a pushed down and b up
  const ToolState &a = s.state.tools[1], &b = s.state.tools[2];
  EXPECT_GT(a.rigid_contacts, 0);
  EXPECT_GT(b.rigid_contacts, 0);
  EXPECT_LT(a.contact_force.z(), 0.0);
  EXPECT_NEAR(b.contact_force.z(), 400 * 0.0045, 400 * kDepthTolerance);
  EXPECT_EQ((a.contact_force + b.contact_force).norm(), 0.0) << "one force, applied to both";
}

// The wall force is the stiffness times the penetration now, never a sum over contact points that
// Bullet cached in earlier ticks, and nothing about it lives outside the State: a probe that
// presses in and slides along the wall gets k * depth at every tick, and a run resumed from a
// State saved mid-contact (with a fresh Bullet world) repeats the uninterrupted one bit for bit.
TEST(RigidContact, TheWallForceIsThePenetrationNowAndAResumedRunRepeatsItBitForBit) {
  const std::string scene = wall_scene(R"(
      {"name": "probe", "parts": [{"sphere": {"radius": 0.005}}], "trocar": [0, 0, 0.1], "direction": [0, 0, -1],
       "keyframes": [{"time": 0, "insertion": 0.094}, {"time": 0.03, "insertion": 0.1, "pitch": 0.1}]})", 0.03);
  Sim whole = make_sim(scene);
  ThreadPool pool(1);
  std::vector<Vec3> forces;
  std::vector<std::int32_t> points;
  State saved;
  int touching = 0;
  for (int k = 0; k < 30; ++k) {
    ASSERT_TRUE(tick(whole, pool));
    const double depth = ball_depth(whole, 0);
    const Vec3 f = whole.state.tools[0].contact_force;
    forces.push_back(f), points.push_back(whole.state.tools[0].rigid_contacts);
    if (depth > 0.0) {
      ++touching;
      EXPECT_NEAR(f.z(), 400 * depth, 400 * kDepthTolerance) << "tick " << k << ": k * the depth now";
      EXPECT_LT(f.head<2>().norm(), 1e-3 * f.z()) << "tick " << k << ": along the face normal";
    } else {
      EXPECT_EQ(f.norm(), 0.0) << "tick " << k << ": not touching";
    }
    if (k == 14) saved = whole.state;
  }
  EXPECT_GE(touching, 20) << "the probe touches from its 6th tick on";

  Sim resumed = make_sim(scene);
  resumed.state = saved;
  for (int k = 15; k < 30; ++k) {
    ASSERT_TRUE(tick(resumed, pool));
    const Vec3 f = resumed.state.tools[0].contact_force;
    EXPECT_TRUE(f.x() == forces[k].x() && f.y() == forces[k].y() && f.z() == forces[k].z()) << "tick " << k;
    EXPECT_EQ(resumed.state.tools[0].rigid_contacts, points[k]) << "tick " << k;
  }
  EXPECT_EQ(state_hash(resumed.state), state_hash(whole.state));
}

}  // namespace
}  // namespace lapsph::test
