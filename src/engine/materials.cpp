// Constitutive laws (see include/lapsph/engine/materials.h).
#include "lapsph/engine/materials.h"

#include "lapsph/engine/error.h"

#include <Eigen/LU>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>

namespace lapsph {
namespace {

std::string pa(double v) {
  std::ostringstream s;
  s.precision(5);
  s << v << " Pa";
  return s.str();
}

// The organ laws' exponential, followed up to the law's exponent cap and continued linearly past
// it (C1): exp(x) for x <= x_cap, exp(x_cap) (1 + x - x_cap) beyond; `slope` is its derivative,
// exp(min(x, x_cap)), the factor by which the tissue has stiffened.
struct CappedExp {
  double value, slope;
};
CappedExp capped_exp(double x, double cap) {
  if (x <= cap) {
    const double e = std::exp(x);
    return {e, e};
  }
  const double e = std::exp(cap);
  return {e * (1.0 + x - cap), e};
}

// eta of eq. 10 and its derivative with respect to tr(eps). Past the cap, eta's exponential
// factor is held at its capped value: eta stops growing and its slope is zero.
struct OrganEta {
  double eta, slope;
};
OrganEta organ_eta_and_slope(const MaterialLaw& law, double tr) {
  const double x = 2.0 * law.l3 * tr;
  const double grow = 4.0 * law.l1 * law.l3 * law.l3 * std::exp(std::min(x, law.exponent_cap));
  return {grow + 4.0 * law.l2, x <= law.exponent_cap ? 2.0 * law.l3 * grow : 0.0};
}
double organ_eta(const MaterialLaw& law, double tr) { return organ_eta_and_slope(law, tr).eta; }

constexpr double kMinJ = 0.05;  // the hyperelastic laws are evaluated at J >= kMinJ (inversion guard)

// An upper bound of a symmetric matrix's largest eigenvalue (Gershgorin: the largest row sum of
// absolute values); exact for a diagonal matrix, so 1 at rest for C and C^-1.
double largest_eigenvalue_bound(const Mat3& M) { return M.cwiseAbs().rowwise().sum().maxCoeff(); }

// The stable step of a total-Lagrangian scheme is set by the reference tangent dP/dF, which for
// S = C(eps) eps grows like the square of the largest stretch, plus the initial-stress term |S|:
// a cheap estimate from the diagonal of C = F^T F, exact at rest and down to 0.64 of the tangent
// at strains of 0.2-0.3 (St.Venant-Kirchhoff, the paper's tensor; README Physics notes 4).
[[gnu::always_inline]] inline double reference_wave_modulus_of_c(double material_tangent, const Mat3& C, const Mat3& S) {
  return material_tangent * std::max(1.0, C.diagonal().maxCoeff()) + S.norm();
}

// The Mooney-Rivlin family's volumetric energy U(J) = K/4 (J^2 - 1 - 2 ln J), its pressure dU/dJ and
// tangent d2U/dJ2 (both grow without bound as J -> 0: the law resists inversion).
double mooney_volume_energy(double K, double J) { return 0.25 * K * (J * J - 1.0 - 2.0 * std::log(J)); }
double mooney_pressure(double K, double J) { return 0.5 * K * (J - 1.0 / J); }
double mooney_pressure_tangent(double K, double J) { return 0.5 * K * (1.0 + 1.0 / (J * J)); }

// The organ_hyperelastic law's stiffening under strain, which the shear term of its wave modulus
// misses: W = l1 (e(x) - 1) + ..., x = l3 (I1bar - 3), has the tangent term W'' a (x) a, where
// W'' = l1 l3^2 e''(x) and a = dI1bar/dF = 2 J^-2/3 F (I - I1/3 C^-1). Along a wave direction n it
// adds W'' |a n|^2 <= W'' |a^T a| (Frobenius), and a^T a = 4 J^-4/3 (C - 2/3 I1 I + I1^2/9 C^-1),
// which is zero at rest: the estimate there is unchanged. At a deviatoric strain of 0.2 the term is
// about as large as the shear term for the kidney (l3 = 5.6); without it the estimate fell to 0.02
// of the tangent, a step up to 7x too long (README Physics notes 4;
// Materials.WaveModulusBoundsTheTangentUnderStrain).
double isochoric_curvature_modulus(const MaterialLaw& law, double x, const CappedExp& e, const Mat3& C, const Mat3& Cinv, double I1,
                                   double j43) {
  const double curvature = x <= law.exponent_cap ? e.slope : 0.0;  // e''(x): past the cap e is linear
  const Mat3 aa = (4.0 * j43) * (C - (2.0 / 3.0 * I1) * Mat3::Identity() + (I1 * I1 / 9.0) * Cinv);
  return law.l1 * law.l3 * law.l3 * curvature * aa.norm();
}

}  // namespace

MaterialLaw material_law(const MaterialDesc& d) {
  MaterialLaw law;
  law.model = d.model;
  law.density = d.density;
  law.lambda = d.youngs_modulus * d.poisson_ratio / ((1.0 + d.poisson_ratio) * (1.0 - 2.0 * d.poisson_ratio));
  law.mu = d.youngs_modulus / (2.0 * (1.0 + d.poisson_ratio));
  law.l1 = d.lambda1, law.l2 = d.lambda2, law.l3 = d.lambda3;
  law.bulk = d.bulk_modulus;
  law.c10 = d.c10, law.c01 = d.c01;
  if (law.model == MaterialModel::kOrganPaper) {
    law.mu = -2.0 * law.l2;  // eq. 9
    law.lambda = organ_eta(law, 0.0);  // eq. 10 at rest
  }
  return law;
}

MaterialLaw material_law(const MaterialDesc& d, double stiffening_cap) {
  MaterialLaw law = material_law(d);
  if (stiffening_cap > 0.0) law.exponent_cap = std::log(std::max(stiffening_cap, 1.0));
  return law;
}

double MaterialLaw::rest_shear_modulus() const {
  if (model == MaterialModel::kNeoHookean || model == MaterialModel::kMooneyRivlin) return 2.0 * (c10 + c01);
  return model == MaterialModel::kOrganHyperelastic ? 2.0 * (l1 * l3 + l2) : mu;
}
double MaterialLaw::rest_bulk_modulus() const {
  if (model == MaterialModel::kNeoHookean || model == MaterialModel::kMooneyRivlin) return bulk;
  return model == MaterialModel::kOrganHyperelastic ? bulk : lambda + 2.0 / 3.0 * mu;
}
double MaterialLaw::rest_wave_modulus() const { return rest_bulk_modulus() + 4.0 / 3.0 * rest_shear_modulus(); }

std::optional<MaterialProblem> check_material(const MaterialLaw& law) {
  const double G = law.rest_shear_modulus(), K = law.rest_bulk_modulus();
  switch (law.model) {
    case MaterialModel::kHookean:
      return std::nullopt;  // E > 0 and -1 < nu < 0.5 are checked by the parser
    case MaterialModel::kOrganPaper:
      if (!(G > 0.0))
        return MaterialProblem{"lambda2", "gives the shear modulus mu = -2 lambda2 = " + pa(G) +
                                              ", which is not positive: the tangent of eqs. 8-10 is not positive definite at rest, "
                                              "so the material is unstable in shear (the kidney of the paper's Table 1 as printed "
                                              "is such a case); use \"organ_hyperelastic\", whose small-strain shear modulus is "
                                              "2 (lambda1 lambda3 + lambda2) = " + pa(2.0 * (law.l1 * law.l3 + law.l2)) + ", or a negative lambda2"};
      if (!(K > 0.0)) return MaterialProblem{"lambda1", "gives the bulk modulus eta + 2/3 mu = " + pa(K) + " at rest, which is not positive"};
      return std::nullopt;
    case MaterialModel::kOrganHyperelastic:
      if (!(G > 0.0))
        return MaterialProblem{"lambda2", "gives the small-strain shear modulus 2 (lambda1 lambda3 + lambda2) = " + pa(G) +
                                              ", which is not positive: the material is unstable in shear"};
      if (!(K > 0.0)) return MaterialProblem{"bulk_modulus", "gives the bulk modulus " + pa(K) + ", which is not positive"};
      return std::nullopt;
    case MaterialModel::kNeoHookean:
    case MaterialModel::kMooneyRivlin:
      if (!(G > 0.0))
        return MaterialProblem{law.model == MaterialModel::kNeoHookean ? "youngs_modulus" : "c10",
                               "gives the small-strain shear modulus 2 (c10 + c01) = " + pa(G) + ", which is not positive: the material is unstable in shear"};
      if (!(K > 0.0)) return MaterialProblem{"bulk_modulus", "gives the bulk modulus " + pa(K) + ", which is not positive"};
      return std::nullopt;
  }
  return std::nullopt;
}

Mat3 strain(const Mat3& F, StrainMeasure measure) {
  const Mat3 I = Mat3::Identity();
  if (measure == StrainMeasure::kGreen) return 0.5 * (F.transpose() * F - I);
  // eq. 5 as printed: eps = grad u + grad u^T + grad u grad u^T
  const Mat3 G = F - I;
  return G + G.transpose() + G * G.transpose();
}

Mat3 second_piola_stress(const MaterialLaw& law, const Mat3& F, StrainMeasure measure, double* wave_modulus) {
  return second_piola_stress(law, F, F.transpose() * F, measure, wave_modulus);
}

Mat3 second_piola_stress(const MaterialLaw& law, const Mat3& F, const Mat3& C, StrainMeasure measure, double* wave_modulus) {
  const Mat3 I = Mat3::Identity();
  // the strain from C where it is Green's (the force pass forms C once per particle)
  const auto strain_of = [&] { return measure == StrainMeasure::kGreen ? Mat3(0.5 * (C - I)) : strain(F, measure); };
  switch (law.model) {
    case MaterialModel::kHookean: {  // eq. 3 with the isotropic C of E and nu
      const Mat3 e = strain_of();
      const Mat3 S = law.lambda * e.trace() * I + 2.0 * law.mu * e;
      if (wave_modulus) *wave_modulus = reference_wave_modulus_of_c(law.lambda + 2.0 * law.mu, C, S);
      return S;
    }
    case MaterialModel::kOrganPaper: {  // eqs. 3, 8-10
      const Mat3 e = strain_of();
      const double tr = e.trace();
      const OrganEta eta = organ_eta_and_slope(law, tr);
      const Mat3 S = eta.eta * tr * I + 2.0 * law.mu * e;
      if (wave_modulus) *wave_modulus = reference_wave_modulus_of_c(std::max(eta.eta, eta.eta + tr * eta.slope) + 2.0 * law.mu, C, S);
      return S;
    }
    case MaterialModel::kOrganHyperelastic: {
      const double J = std::max(F.determinant(), kMinJ);
      const Mat3 Cinv = C.determinant() > 1e-12 ? Mat3(C.inverse()) : Mat3(I);
      const double I1 = C.trace(), I2 = 0.5 * (I1 * I1 - (C * C).trace());
      const double j23 = std::pow(J, -2.0 / 3.0), j43 = j23 * j23;
      const double x = law.l3 * (j23 * I1 - 3.0);
      const CappedExp e = capped_exp(x, law.exponent_cap);
      const double W1 = law.l1 * law.l3 * e.slope, W2 = law.l2;
      const Mat3 S = 2.0 * W1 * j23 * (I - I1 / 3.0 * Cinv) + 2.0 * W2 * j43 * (I1 * I - C - 2.0 / 3.0 * I2 * Cinv) +
                     law.bulk * J * (J - 1.0) * Cinv;
      if (wave_modulus) {
        const double tangent = law.bulk * std::max(1.0, 2.0 * J - 1.0) + 4.0 / 3.0 * std::max(2.0 * (W1 + W2), 2.0 * W1);
        const double stretch = std::max({1.0, largest_eigenvalue_bound(C), largest_eigenvalue_bound(Cinv)});
        *wave_modulus = tangent * stretch + isochoric_curvature_modulus(law, x, e, C, Cinv, I1, j43) + S.norm();
      }
      return S;
    }
    case MaterialModel::kNeoHookean:
    case MaterialModel::kMooneyRivlin: {  // S = 2 dW/dC with Ibar1 = J^-2/3 I1, Ibar2 = J^-4/3 I2
      const double J = std::max(F.determinant(), kMinJ);
      const Mat3 Cinv = C.determinant() > 1e-12 ? Mat3(C.inverse()) : Mat3(I);
      const double I1 = C.trace(), I2 = 0.5 * (I1 * I1 - (C * C).trace());
      const double j23 = std::pow(J, -2.0 / 3.0), j43 = j23 * j23;
      const Mat3 S = 2.0 * law.c10 * j23 * (I - I1 / 3.0 * Cinv) + 2.0 * law.c01 * j43 * (I1 * I - C - 2.0 / 3.0 * I2 * Cinv) +
                     J * mooney_pressure(law.bulk, J) * Cinv;
      if (wave_modulus) {
        // the c01 term's stiffness grows with C^2 (I2 is quadratic in C): one stretch factor more
        const double stretch = std::max({1.0, largest_eigenvalue_bound(C), largest_eigenvalue_bound(Cinv)});
        const double tangent = std::max(law.bulk, mooney_pressure_tangent(law.bulk, J)) + 8.0 / 3.0 * (std::abs(law.c10) + std::abs(law.c01) * stretch);
        *wave_modulus = tangent * stretch + S.norm();
      }
      return S;
    }
  }
  return Mat3::Zero();
}

double strain_energy_density(const MaterialLaw& law, const Mat3& F, StrainMeasure measure) {
  switch (law.model) {
    case MaterialModel::kHookean: {
      if (measure != StrainMeasure::kGreen) return std::numeric_limits<double>::quiet_NaN();
      const Mat3 e = strain(F, measure);
      return 0.5 * law.lambda * e.trace() * e.trace() + law.mu * (e.array() * e.array()).sum();
    }
    case MaterialModel::kOrganPaper:
      return std::numeric_limits<double>::quiet_NaN();
    case MaterialModel::kOrganHyperelastic: {
      const Mat3 C = F.transpose() * F;
      const double J = std::max(F.determinant(), kMinJ);
      const double I1 = C.trace(), I2 = 0.5 * (I1 * I1 - (C * C).trace());
      const double j23 = std::pow(J, -2.0 / 3.0);
      return law.l1 * (capped_exp(law.l3 * (j23 * I1 - 3.0), law.exponent_cap).value - 1.0) + law.l2 * (j23 * j23 * I2 - 3.0) +
             0.5 * law.bulk * (J - 1.0) * (J - 1.0);
    }
    case MaterialModel::kNeoHookean:
    case MaterialModel::kMooneyRivlin: {
      const Mat3 C = F.transpose() * F;
      const double J = std::max(F.determinant(), kMinJ);
      const double I1 = C.trace(), I2 = 0.5 * (I1 * I1 - (C * C).trace());
      const double j23 = std::pow(J, -2.0 / 3.0);
      return law.c10 * (j23 * I1 - 3.0) + law.c01 * (j23 * j23 * I2 - 3.0) + mooney_volume_energy(law.bulk, J);
    }
  }
  return 0.0;
}

ClampedDeformation clamp_deformation(const Mat3& F, double clamp, double rest_wave_modulus) {
  ClampedDeformation out;
  if (!(clamp > 0.0) || !F.allFinite()) return out;
  // cheap exit: s3 >= det F / (s1 s2) >= 2 det F / |F|^2, since s1 s2 <= (s1^2 + s2^2) / 2 <= |F|^2 / 2
  const double det = F.determinant();
  if (det > 0.0 && 2.0 * det >= clamp * F.squaredNorm()) return out;
  Eigen::JacobiSVD<Mat3> svd(F, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Mat3 U = svd.matrixU(), V = svd.matrixV();
  Vec3 s = svd.singularValues();  // descending, non-negative
  // rotations only: a reflection goes into the smallest stretch's sign (Irving et al. 2004, sec. 5)
  if (U.determinant() < 0.0) U.col(2) = -U.col(2), s[2] = -s[2];
  if (V.determinant() < 0.0) V.col(2) = -V.col(2), s[2] = -s[2];
  if (s.minCoeff() >= clamp) return out;
  out.clamped = true;
  Vec3 sc = s;
  for (int k = 0; k < 3; ++k) {
    if (s[k] >= clamp) continue;
    sc[k] = clamp;
    out.extra_piola += rest_wave_modulus * (s[k] - clamp) * U.col(k) * V.col(k).transpose();
  }
  out.F = U * sc.asDiagonal() * V.transpose();
  return out;
}

Mat3 first_piola_stress(const MaterialLaw& law, const Mat3& F, StrainMeasure measure, double inversion_clamp, double* wave_modulus) {
  return first_piola_stress(law, F, F.transpose() * F, measure, inversion_clamp, wave_modulus);
}

Mat3 first_piola_stress(const MaterialLaw& law, const Mat3& F, const Mat3& C, StrainMeasure measure, double inversion_clamp,
                        double* wave_modulus) {
  const ClampedDeformation c = clamp_deformation(F, inversion_clamp, law.rest_wave_modulus());
  if (!c.clamped) return F * second_piola_stress(law, F, C, measure, wave_modulus);
  const Mat3 P = c.F * second_piola_stress(law, c.F, measure, wave_modulus) + c.extra_piola;
  if (wave_modulus) *wave_modulus = std::max(*wave_modulus, law.rest_wave_modulus());
  return P;
}

std::string material_collapse(const MaterialLaw& law, const Mat3& F, StrainMeasure measure) {
  if (!F.allFinite()) return "";
  if (law.model == MaterialModel::kHookean) {
    const Vec3 s = Eigen::JacobiSVD<Mat3>(F).singularValues();
    if (F.determinant() > 0.0 && s.minCoeff() >= 1.0 / std::sqrt(3.0)) return "";
    return "St.Venant-Kirchhoff collapsed: its stress against compression peaks at a stretch of 0.58 and falls back to "
           "zero at 0 (smallest stretch here " + format_number(F.determinant() > 0.0 ? s.minCoeff() : -s.minCoeff(), 3) +
           "), so a shorter step does not help; use \"neo_hookean\", whose volume term resists inversion, or keep "
           "elasticity.inversion_clamp above 0";
  }
  if (law.model == MaterialModel::kOrganPaper) {
    const double tr = strain(F, measure).trace();
    if (!(organ_eta(law, tr) < 0.0)) return "";
    return "the paper's tensor collapsed: its bulk stiffness eta(tr eps) is negative at tr eps = " + format_number(tr, 3) +
           ", so a shorter step does not help; use \"organ_hyperelastic\" (the energy-consistent form), or keep "
           "elasticity.inversion_clamp above 0";
  }
  return "";
}

VolumeMeasure volume_measure(const MaterialLaw& law) {
  const bool jacobian = law.model == MaterialModel::kOrganHyperelastic || law.model == MaterialModel::kNeoHookean ||
                        law.model == MaterialModel::kMooneyRivlin;
  return jacobian ? VolumeMeasure::kJacobian : VolumeMeasure::kGreenTrace;
}

double volume_measure_value(VolumeMeasure kind, const Mat3& F) {
  return kind == VolumeMeasure::kJacobian ? F.determinant() : 0.5 * (F.squaredNorm() - 3.0);
}

Mat3 volume_measure_gradient(VolumeMeasure kind, const Mat3& F) {
  if (kind == VolumeMeasure::kGreenTrace) return F;
  Mat3 cof;  // cofactor matrix: d det F / dF, defined for any F
  cof.col(0) = F.col(1).cross(F.col(2));
  cof.col(1) = F.col(2).cross(F.col(0));
  cof.col(2) = F.col(0).cross(F.col(1));
  return cof;
}

Lanes8 exp_lanes(Lanes8 x) {
  const Lanes8 lo = Lanes8{} - 708.0, hi = Lanes8{} + 708.0;
  x = x < lo ? lo : x;  // (a NaN lane stays NaN: both comparisons are false)
  x = x > hi ? hi : x;
  // x = k ln 2 + r, |r| <= ln 2 / 2: k rounded to nearest by the 1.5 * 2^52 shift
  constexpr double kShift = 6755399441055744.0, kLog2e = 1.4426950408889634, kLn2Hi = 0.6931471803691238, kLn2Lo = 1.9082149292705877e-10;
  const Lanes8 k = (x * kLog2e + kShift) - kShift;
  const Lanes8 r = (x - k * kLn2Hi) - k * kLn2Lo;
  // e^r = sum_{n <= 13} r^n / n!, by Horner (the terms left out add at most |r|^14 / 14! < 5e-18)
  Lanes8 p = Lanes8{} + 1.0 / 6227020800.0;
  constexpr double kInverseFactorial[13] = {1.0 / 479001600.0, 1.0 / 39916800.0, 1.0 / 3628800.0, 1.0 / 362880.0, 1.0 / 40320.0,
                                            1.0 / 5040.0, 1.0 / 720.0, 1.0 / 120.0, 1.0 / 24.0, 1.0 / 6.0, 0.5, 1.0, 1.0};
  for (double c : kInverseFactorial) p = p * r + c;
  // times 2^k, built in the exponent bits (k within [-1022, 1022] after the clamp)
  using Int8 = std::int64_t __attribute__((vector_size(64)));
  const Int8 bits = (__builtin_convertvector(k, Int8) + 1023) << 52;
  Lanes8 scale;
  std::memcpy(&scale, &bits, sizeof scale);
  return p * scale;
}

void PaperSplitLanes::set(int k, const MaterialLaw& law, const Mat3& Fk) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) F[3 * r + c][k] = Fk(r, c);
  l1[k] = law.l1, l2[k] = law.l2, l3[k] = law.l3, mu[k] = law.mu, cap[k] = law.exponent_cap;
  floor[k] = 1e-3 * law.rest_bulk_modulus();
}

// split_stress's kOrganPaper case with kGreen (c = 1), lane by lane
void organ_paper_split_lanes(PaperSplitLanes& x) {
  const Lanes8* F = x.F;
  Lanes8 C[9];  // C = F^T F
  for (int a = 0; a < 3; ++a)
    for (int b = a; b < 3; ++b) C[3 * a + b] = C[3 * b + a] = F[a] * F[b] + F[3 + a] * F[3 + b] + F[6 + a] * F[6 + b];
  const Lanes8 t = 0.5 * ((C[0] + C[4] + C[8]) - 3.0);  // tr E
  // eta and its slope (organ_eta_and_slope)
  const Lanes8 e2 = 2.0 * x.l3 * t;
  const Lanes8 grow = 4.0 * x.l1 * x.l3 * x.l3 * exp_lanes(e2 < x.cap ? e2 : x.cap);
  const Lanes8 eta = grow + 4.0 * x.l2;
  const Lanes8 slope = e2 <= x.cap ? 2.0 * x.l3 * grow : Lanes8{};
  x.pressure = eta * t;
  const Lanes8 tangent = eta + t * slope;
  x.tangent = tangent > x.floor ? tangent : x.floor;
  // S_rest = 2 mu E; the wave modulus 2 mu max(1, max C_kk) + |S_rest + pressure I|
  Lanes8 S[9], strain_squared = {}, stress_squared = {};
  for (int k = 0; k < 9; ++k) {
    const Lanes8 E = 0.5 * (k % 4 == 0 ? C[k] - 1.0 : C[k]);
    S[k] = 2.0 * x.mu * E;
    strain_squared += E * E;
    const Lanes8 total = k % 4 == 0 ? S[k] + x.pressure : S[k];
    stress_squared += total * total;
  }
  Lanes8 stretch = C[0] > C[4] ? C[0] : C[4];
  stretch = stretch > C[8] ? stretch : C[8];
  stretch = stretch > 1.0 ? stretch : Lanes8{} + 1.0;
  Lanes8 norm;
  for (int k = 0; k < PaperSplitLanes::kWidth; ++k) norm[k] = std::sqrt(stress_squared[k]);
  x.rest_wave_modulus = 2.0 * x.mu * stretch + norm;
  x.strain_squared = strain_squared;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) x.P[3 * r + c] = F[3 * r] * S[c] + F[3 * r + 1] * S[3 + c] + F[3 * r + 2] * S[6 + c];
  x.det = F[0] * (F[4] * F[8] - F[5] * F[7]) - F[1] * (F[3] * F[8] - F[5] * F[6]) + F[2] * (F[3] * F[7] - F[4] * F[6]);
  Lanes8 F_squared = {};
  for (int k = 0; k < 9; ++k) F_squared += F[k] * F[k];
  x.F_squared = F_squared;
}

SplitStress split_stress(const MaterialLaw& law, const Mat3& F, StrainMeasure measure) {
  return split_stress(law, F, F.transpose() * F, measure);
}

SplitStress split_stress(const MaterialLaw& law, const Mat3& F, const Mat3& C, StrainMeasure measure) {
  // the paper's strain has tr eps = 2 tr E exactly (tr G G^T = tr G^T G), so its volumetric part is
  // a function of tr E too, with the chain factor c
  const double c = measure == StrainMeasure::kPaper ? 2.0 : 1.0;
  const double floor = 1e-3 * law.rest_bulk_modulus();
  SplitStress out;
  switch (law.model) {
    case MaterialModel::kHookean: {  // S = lambda tr(eps) I + 2 mu eps
      const double t = c * 0.5 * (C.trace() - 3.0);  // c tr E
      out.pressure = c * law.lambda * t;
      out.tangent = std::max(c * c * law.lambda, floor);
      out.rest = 2.0 * law.mu * (measure == StrainMeasure::kGreen ? Mat3(0.5 * (C - Mat3::Identity())) : strain(F, measure));
      out.rest_wave_modulus = reference_wave_modulus_of_c(2.0 * c * law.mu, C, out.rest + out.pressure * Mat3::Identity());
      return out;
    }
    case MaterialModel::kOrganPaper: {  // S = eta(tr eps) tr(eps) I + 2 mu eps, eqs. 8-10
      const double t = c * 0.5 * (C.trace() - 3.0);
      const OrganEta eta = organ_eta_and_slope(law, t);
      out.pressure = c * eta.eta * t;
      out.tangent = std::max(c * c * (eta.eta + t * eta.slope), floor);
      out.rest = 2.0 * law.mu * (measure == StrainMeasure::kGreen ? Mat3(0.5 * (C - Mat3::Identity())) : strain(F, measure));
      out.rest_wave_modulus = reference_wave_modulus_of_c(2.0 * c * law.mu, C, out.rest + out.pressure * Mat3::Identity());
      return out;
    }
    case MaterialModel::kOrganHyperelastic: {  // the isochoric terms explicit, K/2 (J - 1)^2 implicit
      const Mat3 I = Mat3::Identity();
      const double detF = F.determinant();
      const double J = std::max(detF, kMinJ);
      const Mat3 Cinv = C.determinant() > 1e-12 ? Mat3(C.inverse()) : Mat3(I);
      const double I1 = C.trace(), I2 = 0.5 * (I1 * I1 - (C * C).trace());
      const double j23 = std::pow(J, -2.0 / 3.0), j43 = j23 * j23;
      const double x = law.l3 * (j23 * I1 - 3.0);
      const CappedExp e = capped_exp(x, law.exponent_cap);
      const double W1 = law.l1 * law.l3 * e.slope, W2 = law.l2;
      out.rest = 2.0 * W1 * j23 * (I - I1 / 3.0 * Cinv) + 2.0 * W2 * j43 * (I1 * I - C - 2.0 / 3.0 * I2 * Cinv);
      out.pressure = law.bulk * (J - 1.0);
      out.tangent = std::max(law.bulk, floor);
      const double shear = 4.0 / 3.0 * std::max(2.0 * (W1 + W2), 2.0 * W1);
      const double stretch = std::max({1.0, largest_eigenvalue_bound(C), largest_eigenvalue_bound(Cinv)});
      out.rest_wave_modulus = shear * stretch + std::abs(out.pressure) * std::max(1.0, largest_eigenvalue_bound(Cinv)) +
                              isochoric_curvature_modulus(law, x, e, C, Cinv, I1, j43) + out.rest.norm();
      return out;
    }
    case MaterialModel::kNeoHookean:
    case MaterialModel::kMooneyRivlin: {  // the isochoric terms explicit, U(J) implicit
      const Mat3 I = Mat3::Identity();
      const double J = std::max(F.determinant(), kMinJ);
      const Mat3 Cinv = C.determinant() > 1e-12 ? Mat3(C.inverse()) : Mat3(I);
      const double I1 = C.trace(), I2 = 0.5 * (I1 * I1 - (C * C).trace());
      const double j23 = std::pow(J, -2.0 / 3.0), j43 = j23 * j23;
      out.rest = 2.0 * law.c10 * j23 * (I - I1 / 3.0 * Cinv) + 2.0 * law.c01 * j43 * (I1 * I - C - 2.0 / 3.0 * I2 * Cinv);
      out.pressure = mooney_pressure(law.bulk, J);
      out.tangent = std::max(mooney_pressure_tangent(law.bulk, J), floor);
      const double stretch = std::max({1.0, largest_eigenvalue_bound(C), largest_eigenvalue_bound(Cinv)});
      const double shear = 8.0 / 3.0 * (std::abs(law.c10) + std::abs(law.c01) * stretch);  // c01: see second_piola_stress
      out.rest_wave_modulus = shear * stretch +
                              std::abs(out.pressure) * std::max(1.0, largest_eigenvalue_bound(Cinv)) + out.rest.norm();
      return out;
    }
  }
  return out;
}

}  // namespace lapsph
