// SPH kernel functions (see include/lapsph/engine/kernels.h).
#include "lapsph/engine/kernels.h"

#include <numbers>

namespace lapsph {

const char* kernel_name(KernelKind k) {
  switch (k) {
    case KernelKind::kSpiky: return "spiky";
    case KernelKind::kCubicSpline: return "cubic_spline";
    case KernelKind::kWendlandC2: return "wendland_c2";
  }
  return "?";
}

double Kernel::value(double r) const {
  if (r >= h) return 0.0;
  const double q = r / h, h3 = h * h * h;
  switch (kind) {
    case KernelKind::kSpiky: {  // 15 / (pi h^6) (h - r)^3
      const double d = h - r;
      return 15.0 / (std::numbers::pi * h3 * h3) * d * d * d;
    }
    case KernelKind::kCubicSpline: {  // Monaghan's M4 with support h, sigma = 8 / (pi h^3)
      const double s = 8.0 / (std::numbers::pi * h3);
      if (q <= 0.5) return s * (6.0 * q * q * q - 6.0 * q * q + 1.0);
      const double d = 1.0 - q;
      return s * 2.0 * d * d * d;
    }
    case KernelKind::kWendlandC2: {  // 21 / (2 pi h^3) (1 - q)^4 (1 + 4 q)
      const double d = 1.0 - q;
      return 21.0 / (2.0 * std::numbers::pi * h3) * d * d * d * d * (1.0 + 4.0 * q);
    }
  }
  return 0.0;
}

double Kernel::derivative(double r) const {
  if (r >= h) return 0.0;
  const double q = r / h, h3 = h * h * h;
  switch (kind) {
    case KernelKind::kSpiky: {
      const double d = h - r;
      return -45.0 / (std::numbers::pi * h3 * h3) * d * d;
    }
    case KernelKind::kCubicSpline: {
      const double s = 8.0 / (std::numbers::pi * h3);
      if (q <= 0.5) return s / h * (18.0 * q * q - 12.0 * q);
      const double d = 1.0 - q;
      return -s / h * 6.0 * d * d;
    }
    case KernelKind::kWendlandC2: {
      const double d = 1.0 - q;
      return 21.0 / (2.0 * std::numbers::pi * h3) / h * (-20.0 * q * d * d * d);
    }
  }
  return 0.0;
}

}  // namespace lapsph
