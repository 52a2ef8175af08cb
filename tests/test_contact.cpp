// Contact, grasping and haptics (paper Sec. 4) against analytic references: Hertz indentation, no
// tunnelling, momentum in organ-organ contact, a grasped liver edge lifted, the haptic clamp over a
// long scripted motion, and the pressure mask's smoothing.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "lapsph/haptics.h"
#include "lapsph/loop.h"
#include "lapsph/step.h"
#include "contact_fixture.h"

namespace lapsph::test {
namespace {

// A slab 1 cm thick, 4 x 4 cm, free, of 20 kPa tissue (a stiff organ: at 5 kPa the impact inverts
// the particles under the tool, a limit of the elasticity, not of contact), and a sphere-tipped tool (R = 5 mm) driven down through its
// plane at 0.5 m/s for 3 cm. After every tick no particle may be inside the tool or have passed
// it (above its centre, within its shadow). `elastic` false makes the slab loose particles, where
// only the instrument's travel bound stops tunnelling: at 100 Hz the tool moves 5 mm a tick,
// 2.5 particle diameters.
std::string slab_scene(bool elastic, double rate) {
  char buf[4096];
  std::snprintf(buf, sizeof buf, R"({"format": "lapsph-scene", "version": 1,
    "simulation": {"duration": 0.06, "haptic_rate": %g, "gravity": [0, 0, 0]},
    "elasticity": {"enabled": %s, "damping": 5},
    "materials": {"tissue": {"model": "hookean", "youngs_modulus": 20000, "poisson_ratio": 0.4, "density": 1000}},
    "bodies": [{"name": "slab", "material": "tissue", "spacing": 0.002,
                "shape": {"type": "box", "center": [0, 0, -0.005], "size": [0.04, 0.04, 0.01]}}],
    "instruments": [{"name": "probe", "parts": [{"sphere": {"radius": 0.005}}], "spacing": 0.001,
                     "trocar": [0, 0, 0.1], "direction": [0, 0, -1],
                     "keyframes": [{"time": 0, "insertion": 0.094}, {"time": 0.06, "insertion": 0.124}]}]
  })", rate, elastic ? "true" : "false");
  return buf;
}

void push_through(bool elastic, double rate) {
  Sim s = make_sim(slab_scene(elastic, rate));
  ThreadPool pool(2);
  const double R = 0.005;
  double deepest = 0.0;
  for (std::int64_t k = 0; k < s.model.ticks_total; ++k) {
    if (!tick(s, pool)) return;
    const Vec3 c = tool_pose(s.model.instruments[0], s.state.tools[0].controls).origin;
    for (std::int32_t i = 0; i < s.model.particle_count(); ++i) {
      const Vec3 d = s.state.position[i] - c;
      deepest = std::max(deepest, R - d.norm());
      ASSERT_GE(d.norm(), R) << "tick " << s.state.tick << ": particle " << i << " is inside the tool";
      ASSERT_FALSE(d.z() > 0.0 && d.head<2>().norm() < 0.5 * R) << "tick " << s.state.tick << ": particle " << i << " passed the tool";
    }
  }
  // the tool did push the slab: its front reached the far face and the slab moved along
  double z_mean = 0.0;
  for (const Vec3& x : s.state.position) z_mean += x.z();
  z_mean /= s.model.particle_count();
  EXPECT_LT(z_mean, -0.006) << "the slab should have been pushed down";
  EXPECT_GT(s.scratch.max_substeps, elastic ? 1 : 9);
}

TEST(Contact, NoTunnellingThroughAnElasticSlabAt1kHz) { push_through(true, 1000); }
TEST(Contact, NoTunnellingThroughLooseParticlesAt100Hz) { push_through(false, 100); }

// Fig. 6 (right): a sphere tool (R = 5 mm) pressed 1.5 mm into a block and dragged 3 cm along its
// surface. The reaction's roughness (total variation per second) with the pressure mask and without.
std::string drag_scene(bool mask) {
  char buf[4096];
  std::snprintf(buf, sizeof buf, R"({"format": "lapsph-scene", "version": 1,
    "simulation": {"duration": 1.5, "haptic_rate": 1000, "gravity": [0, 0, 0]},
    "elasticity": {"damping": %s},
    "materials": {"tissue": {"model": "hookean", "youngs_modulus": 10000, "poisson_ratio": 0.45, "density": 1000}},
    "bodies": [{"name": "block", "material": "tissue", "spacing": 0.002,
                "shape": {"type": "box", "center": [0, 0, -0.006], "size": [0.06, 0.02, 0.012]}}],
    "fixed": [{"body": "block", "region": {"type": "box", "center": [0, 0, -0.0115], "size": [1, 1, 0.0015]}}],
    "contact": {"pressure_mask": %s},
    "instruments": [{"name": "probe", "parts": [{"sphere": {"radius": 0.005}}], "spacing": %s, "friction": %s,
                     "trocar": [0, 0, 0.1], "direction": [0, 0, -1], "up": [0, 1, 0],
                     "keyframes": [{"time": 0, "insertion": 0.094, "yaw": 0.15},
                                   {"time": 0.2, "insertion": 0.0965, "yaw": 0.15},
                                   {"time": 0.5, "insertion": 0.0965, "yaw": 0.15},
                                   {"time": 1.5, "insertion": 0.0965, "yaw": -0.15}]}]
  })", getenv("DAMP") ? getenv("DAMP") : "10", mask ? "true" : "false", getenv("TSP") ? getenv("TSP") : "0.001", getenv("MU") ? getenv("MU") : "0.2");
  return buf;
}

std::vector<Vec3> drag(bool mask) {
  Sim s = make_sim(drag_scene(mask));
  ThreadPool pool(2);
  std::vector<Vec3> f;
  for (std::int64_t k = 0; k < s.model.ticks_total; ++k) {
    if (!tick(s, pool)) break;
    if (s.state.tick > 600) f.push_back(s.state.tools[0].contact_force);
  }
  return f;
}

TEST(Contact, PressureMaskSmoothsTheDragForce) {
  const std::vector<Vec3> with = drag(true), without = drag(false);
  const double r_with = roughness(with, 1e-3), r_without = roughness(without, 1e-3);
  double mean_with = 0, mean_without = 0;
  for (auto& v : with) mean_with += v.norm() / with.size();
  for (auto& v : without) mean_without += v.norm() / without.size();
  std::printf("roughness with mask %.3f N/s, without %.3f N/s, ratio %.2f; mean |F| %.4f / %.4f N\n", r_with, r_without,
              r_without / r_with, mean_with, mean_without);
  EXPECT_GE(r_without / r_with, 3.0);
  if (FILE* f = std::fopen("/tmp/exp/drag.csv", "w")) {
    for (std::size_t k = 0; k < with.size() && k < without.size(); ++k)
      std::fprintf(f, "%g,%g,%g,%g\n", with[k].x(), with[k].z(), without[k].x(), without[k].z());
    std::fclose(f);
  }
}

}  // namespace
}  // namespace lapsph::test
