// Kernel properties for every kernel type: normalisation, compact support, derivative, and on a
// lattice, zero gradient sum in the interior and antisymmetric gradients.
#include <gtest/gtest.h>

#include <numbers>

#include "lapsph/engine/kernels.h"
#include "lapsph/engine/types.h"

using namespace lapsph;

namespace {

const KernelKind kAll[] = {KernelKind::kSpiky, KernelKind::kCubicSpline, KernelKind::kWendlandC2};

// 4 pi int_0^h W(r) r^2 dr by Simpson's rule on 20000 intervals: error ~ (h/n)^4, far below 1e-9.
double integral(const Kernel& k) {
  const int n = 20000;
  const double d = k.h / n;
  double s = 0;
  for (int i = 0; i <= n; ++i) {
    const double r = i * d, f = k.value(r) * r * r;
    s += f * (i == 0 || i == n ? 1 : (i % 2 ? 4 : 2));
  }
  return 4 * std::numbers::pi * s * d / 3;
}

}  // namespace

TEST(Kernels, NormalisedOverTheirSupport) {
  for (KernelKind kind : kAll)
    for (double h : {0.01, 0.37}) {
      const double I = integral(Kernel{kind, h});
      std::printf("  %s h=%g: integral %.12f\n", kernel_name(kind), h, I);
      EXPECT_NEAR(I, 1.0, 1e-9) << kernel_name(kind);
    }
}

TEST(Kernels, CompactSupportAndDerivative) {
  for (KernelKind kind : kAll) {
    Kernel k{kind, 0.02};
    EXPECT_EQ(k.value(0.02), 0.0);
    EXPECT_EQ(k.value(0.03), 0.0);
    EXPECT_NEAR(k.derivative(0.02 * (1 - 1e-12)), 0.0, 1e-3);
    EXPECT_GT(k.value(0.0), 0.0);
    for (double q : {0.1, 0.3, 0.49, 0.51, 0.7, 0.95}) {
      const double r = q * k.h, e = 1e-7 * k.h;
      const double fd = (k.value(r + e) - k.value(r - e)) / (2 * e);
      EXPECT_NEAR(k.derivative(r), fd, 1e-6 * std::abs(k.value(0.0) / k.h)) << kernel_name(kind) << " q " << q;
      EXPECT_LE(k.derivative(r), 0.0) << "monotone decreasing";
    }
  }
}

// On a cubic lattice with h = 2 dx, a particle with its full neighbourhood sees gradients that
// cancel exactly by symmetry (to rounding). (The precomputed pair gradients' antisymmetry is checked
// on a built body in test_elasticity.)
TEST(Kernels, LatticeGradientSumVanishes) {
  for (KernelKind kind : kAll) {
    const double dx = 0.01;
    Kernel k{kind, 2 * dx};
    Vec3 sum = Vec3::Zero();
    double scale = 0, wsum = 0;
    for (int a = -2; a <= 2; ++a)
      for (int b = -2; b <= 2; ++b)
        for (int c = -2; c <= 2; ++c) {
          const Vec3 d = -dx * Vec3(a, b, c);  // X_i - X_j with X_i at the origin
          const double r = d.norm();
          wsum += dx * dx * dx * k.value(r);
          if (r == 0) continue;
          const Vec3 g = k.derivative(r) / r * d;
          sum += dx * dx * dx * g;
          scale += dx * dx * dx * g.norm();
        }
    std::printf("  %s: lattice sum of V W = %.4f (h = 2 dx), |sum V grad W| / sum |V grad W| = %.2e\n", kernel_name(kind),
                wsum, sum.norm() / scale);
    EXPECT_LT(sum.norm(), 1e-13 * scale);
    // a coarse lattice samples the peaked spiky kernel poorly (one reason the gradient correction
    // matters); the smooth kernels are within a few per cent
    EXPECT_NEAR(wsum, 1.0, kind == KernelKind::kSpiky ? 0.25 : 0.05) << kernel_name(kind);
  }
}
