// SPH kernels with compact support radius h (the paper's "influence radius", Sec. 3.1): W(r) = 0 for
// r >= h, and every kernel integrates to 1 over its support. The paper uses the spiky kernel
// (Desbrun and Gascuel 1996; Mueller et al. 2003); cubic spline and Wendland C2 are options.
#pragma once

#include <string>

namespace lapsph {

enum class KernelKind { kSpiky, kCubicSpline, kWendlandC2 };

const char* kernel_name(KernelKind k);

struct Kernel {
  KernelKind kind = KernelKind::kSpiky;
  double h = 0.0;  // support radius, m

  double value(double r) const;       // W(r), 1/m^3
  double derivative(double r) const;  // dW/dr, 1/m^4 (<= 0 on the support)
};

}  // namespace lapsph
