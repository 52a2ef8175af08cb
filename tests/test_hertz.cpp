// Hertz indentation (../shared/PHYSICS.md Sec. 5): a rigid sphere pressed into an elastic block
// through the instrument contact, force against depth beside F = 4/3 E* sqrt(R) d^1.5. A long
// dynamic run (32,000 particles): labelled slow, left out of the sanitizer run.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "contact_fixture.h"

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
    "elasticity": {"damping": 20},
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
  const auto ticks = s.model.ticks_total;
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
    // the issue's bar; PHYSICS.md expects 5-10 % from a particle surface at a / dx = 1.8 to 4
    EXPECT_NEAR(f / ref, 1.0, 0.10) << "at d = " << d * 1e3 << " mm";
  }
}

TEST(Hertz, SphereIndentationWithThePressureMask) { indent(true); }
TEST(Hertz, SphereIndentationWithoutThePressureMask) { indent(false); }

}  // namespace
}  // namespace lapsph::test
