// Lattice sampling: particle count and total volume against the analytic volume of each primitive.
#include <gtest/gtest.h>

#include <numbers>

#include "lapsph/build/sampling.h"

using namespace lapsph;

namespace {

Shape box(Vec3 size) {
  Shape s;
  s.type = Shape::Type::kBox;
  s.size = size;
  return s;
}
Shape sphere(double r) {
  Shape s;
  s.type = Shape::Type::kSphere;
  s.radius = r;
  s.center = Vec3(0.01, -0.02, 0.3);
  return s;
}
Shape cylinder(double r, double len, Vec3 axis) {
  Shape s;
  s.type = Shape::Type::kCylinder;
  s.radius = r;
  s.length = len;
  s.axis = axis.normalized();
  return s;
}

// Relative error of the sampled volume N dx^3; also each particle must lie inside the shape.
double volume_error(const Shape& s, double dx) {
  std::vector<Vec3> p = sample_lattice(s, dx);
  for (const Vec3& x : p) EXPECT_TRUE(s.contains(x));
  const double sampled = static_cast<double>(p.size()) * dx * dx * dx;
  const double err = (sampled - s.volume()) / s.volume();
  std::printf("  %s dx=%g: %zu particles (expected %.1f), volume error %+.3f %%\n", s.describe().c_str(), dx, p.size(),
              s.volume() / (dx * dx * dx), 100 * err);
  return err;
}

}  // namespace

TEST(Sampling, BoxWithWholeCellsIsExact) {
  for (double dx : {0.01, 0.005}) {
    Shape b = box(Vec3(0.1, 0.04, 0.06));
    EXPECT_EQ(sample_lattice(b, dx).size(), static_cast<std::size_t>(std::llround(b.volume() / (dx * dx * dx))));
    EXPECT_NEAR(volume_error(b, dx), 0.0, 1e-12);
  }
}

// A lattice point set inside a curved surface has a boundary error that falls like dx/R; with the
// lattice centred on the shape, R/dx >= 12 keeps it well under the 1 % the issue asks for.
TEST(Sampling, SphereVolumeWithinOnePercentAtTwoSpacings) {
  for (double dx : {0.1 / 12, 0.1 / 24}) EXPECT_LT(std::abs(volume_error(sphere(0.1), dx)), 0.01);
}

TEST(Sampling, CylinderVolumeWithinOnePercentAtTwoSpacings) {
  for (double dx : {0.004, 0.002}) {
    EXPECT_LT(std::abs(volume_error(cylinder(0.05, 0.1, Vec3::UnitZ()), dx)), 0.01);
  }
}

TEST(Sampling, TiltedCylinderVolumeConvergesWithSpacing) {
  Shape c = cylinder(0.03, 0.12, Vec3(1, 1, 0.5));
  const double coarse = std::abs(volume_error(c, 0.006));
  const double fine = std::abs(volume_error(c, 0.0015));
  EXPECT_LT(fine, 0.01);
  // measured: 0.331 % at 6 mm, 0.087 % at 1.5 mm (0.26x). The lattice's boundary error is not
  // monotone in dx (it depends on where the lattice cuts the surface), so the bound is 2x the
  // measured ratio: a sampling that stopped converging would fail it.
  EXPECT_LT(fine, 0.5 * coarse);
}

TEST(Sampling, LatticeIsSymmetricAboutTheCentre) {
  Shape s = sphere(0.05);
  std::vector<Vec3> p = sample_lattice(s, 0.007);
  Vec3 mean = Vec3::Zero();
  for (const Vec3& x : p) mean += x;
  mean /= static_cast<double>(p.size());
  EXPECT_LT((mean - s.center).norm(), 1e-12);
}

TEST(Sampling, ShapeSmallerThanSpacingStillGetsItsCentre) {
  std::vector<Vec3> p = sample_lattice(sphere(0.001), 0.01);
  ASSERT_EQ(p.size(), 1u);
  EXPECT_LT((p[0] - sphere(0.001).center).norm(), 1e-15);
}

TEST(Sampling, CountBoundIsAnUpperBound) {
  for (const Shape& s : {box(Vec3(0.1, 0.2, 0.3)), sphere(0.1), cylinder(0.02, 0.2, Vec3(0, 1, 1))})
    EXPECT_GE(lattice_count_bound(s, 0.01), static_cast<double>(sample_lattice(s, 0.01).size()));
}

TEST(Shapes, ContainsAndVolume) {
  Shape c = cylinder(0.01, 0.1, Vec3::UnitX());
  EXPECT_TRUE(c.contains(Vec3(0.049, 0.0, 0.0099)));
  EXPECT_FALSE(c.contains(Vec3(0.051, 0.0, 0.0)));
  EXPECT_FALSE(c.contains(Vec3(0.0, 0.0, 0.0101)));
  EXPECT_NEAR(c.volume(), std::numbers::pi * 1e-4 * 0.1, 1e-18);
  Vec3 lo, hi;
  c.bounds(lo, hi);
  EXPECT_NEAR(hi.x(), 0.05, 1e-15);
  EXPECT_NEAR(hi.y(), 0.01, 1e-15);
}
