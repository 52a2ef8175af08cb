// Uniaxial stress at a material point, and the liver reference of README Physics notes 5, shared by the
// material test and the SPH cube test.
#pragma once

#include "lapsph/engine/materials.h"

namespace lapsph::test {

// README Physics notes 5: the liver law with Green strain, engineering strain -> nominal stress P11 (Pa).
inline constexpr double kLiverStrain[6] = {-0.20, -0.10, -0.05, 0.05, 0.10, 0.20};
inline constexpr double kLiverP11[6] = {-1705, -1012, -548, 637, 1368, 3127};

// Stretch a along x; find the lateral stretch t with S22 = S33 = 0 by bisection. The bracket stays
// within 15 % of t = 1: the paper's law has a second, collapsed stress-free state (J near 0.26)
// that a wider bracket can land on.
struct Uniaxial {
  double P11, J, lateral;
  Mat3 F;
};
inline Uniaxial uniaxial(const MaterialLaw& law, double a, StrainMeasure measure = StrainMeasure::kGreen) {
  double lo = 0.85, hi = 1.15;
  auto F = [&](double t) { return Mat3(Vec3(a, t, t).asDiagonal()); };
  for (int i = 0; i < 200; ++i) {
    const double t = 0.5 * (lo + hi);
    (second_piola_stress(law, F(t), measure)(1, 1) > 0 ? hi : lo) = t;
  }
  const double t = 0.5 * (lo + hi);
  const Mat3 P = F(t) * second_piola_stress(law, F(t), measure);
  return {P(0, 0), a * t * t, t, F(t)};
}

}  // namespace lapsph::test
