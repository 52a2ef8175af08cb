// Constitutive laws against analytic results: small-strain moduli, the paper's rest moduli and the
// uniaxial table of README Physics notes 5, energy consistency, and the checks at load.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <functional>
#include <random>
#include <vector>

#include "lapsph/engine/materials.h"
#include "uniaxial.h"

using namespace lapsph;
using lapsph::test::uniaxial;
using lapsph::test::Uniaxial;

namespace {

MaterialLaw hookean(double E, double nu) {
  MaterialDesc d;
  d.youngs_modulus = E, d.poisson_ratio = nu, d.density = 1000;
  return material_law(d);
}

MaterialLaw organ(MaterialModel model, const OrganPreset& p) {
  MaterialDesc d;
  d.model = model;
  d.lambda1 = p.lambda1, d.lambda2 = p.lambda2, d.lambda3 = p.lambda3, d.density = p.density;
  d.bulk_modulus = 4 * p.lambda1 * p.lambda3 * p.lambda3 + 8.0 / 3.0 * p.lambda2;
  return material_law(d);
}

// dW/dF by central differences, entry by entry.
Mat3 numerical_piola(const MaterialLaw& law, const Mat3& F) {
  Mat3 P;
  const double e = 1e-6;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      Mat3 Fp = F, Fm = F;
      Fp(r, c) += e, Fm(r, c) -= e;
      P(r, c) = (strain_energy_density(law, Fp, StrainMeasure::kGreen) - strain_energy_density(law, Fm, StrainMeasure::kGreen)) / (2 * e);
    }
  return P;
}

const Mat3 kGeneralF = (Mat3() << 1.08, 0.05, -0.02, -0.03, 0.93, 0.06, 0.01, 0.04, 1.11).finished();

}  // namespace

// Small-strain tension: P11 / strain -> E. At 0.1 % strain the geometric nonlinearity of
// St.Venant-Kirchhoff is O(strain), so 0.5 % is a safe bound.
TEST(Materials, HookeanSmallStrainTensionGivesYoungsModulus) {
  const MaterialLaw law = hookean(12000, 0.3);
  const Uniaxial u = uniaxial(law, 1.001);
  std::printf("  hookean: P11/strain = %.1f Pa (E = 12000), lateral strain / axial = %.4f (nu = 0.3)\n", u.P11 / 0.001,
              (u.lateral - 1) / 0.001);
  EXPECT_NEAR(u.P11 / 0.001, 12000, 0.005 * 12000);
  EXPECT_NEAR((u.lateral - 1) / 0.001, -0.3, 0.003);
}

// The paper's strain as printed is about twice the Green strain, so it doubles the stiffness.
TEST(Materials, PaperStrainAsPrintedDoublesTheStiffness) {
  const Uniaxial u = uniaxial(hookean(12000, 0.3), 1.001, StrainMeasure::kPaper);
  std::printf("  hookean with the paper's strain: P11/strain = %.1f Pa\n", u.P11 / 0.001);
  EXPECT_NEAR(u.P11 / 0.001, 24000, 0.005 * 24000);
}

// README Physics notes 2 (derived): liver lambda = 314,334, mu = 3,964, E = 11.8 kPa, nu = 0.494.
TEST(Materials, PaperLiverRestModuli) {
  const MaterialLaw law = organ(MaterialModel::kOrganPaper, kLiverPreset);
  const double lambda = law.lambda, mu = law.rest_shear_modulus();
  const double E = mu * (3 * lambda + 2 * mu) / (lambda + mu), nu = lambda / (2 * (lambda + mu));
  std::printf("  liver (paper): lambda %.0f, mu %.1f, E %.0f, nu %.4f\n", lambda, mu, E, nu);
  EXPECT_NEAR(lambda, 314334, 5);
  EXPECT_NEAR(mu, 3963.9, 0.1);
  EXPECT_NEAR(E, 11800, 50);
  EXPECT_NEAR(nu, 0.494, 0.0005);
  const Uniaxial u = uniaxial(law, 1.0001);
  EXPECT_NEAR(u.P11 / 1e-4, E, 0.01 * E) << "the law's small-strain tension modulus";
}

// README Physics notes 5: uniaxial stress of the liver law with Green strain. The table gives 4
// significant figures, so 1 Pa or 0.1 % is the comparison; J about 0.94 at both +-20 % shows the
// volume loss of the non-hyperelastic law.
TEST(Materials, PaperLiverUniaxialTable) {
  const MaterialLaw law = organ(MaterialModel::kOrganPaper, kLiverPreset);
  const auto& strain = lapsph::test::kLiverStrain;
  const auto& table = lapsph::test::kLiverP11;
  for (int k = 0; k < 6; ++k) {
    const Uniaxial u = uniaxial(law, 1 + strain[k]);
    std::printf("  liver uniaxial %+.0f %%: P11 = %.1f Pa (table %.0f), J = %.4f\n", 100 * strain[k], u.P11, table[k], u.J);
    EXPECT_NEAR(u.P11, table[k], std::max(1.0, 1e-3 * std::abs(table[k])));
  }
  EXPECT_NEAR(uniaxial(law, 1.2).J, 0.94, 0.01);
  EXPECT_NEAR(uniaxial(law, 0.8).J, 0.94, 0.01);
}

TEST(Materials, HyperelasticIsStressFreeAtRestWithTheDerivedModuli) {
  for (const OrganPreset& p : {kLiverPreset, kKidneyPreset}) {
    const MaterialLaw law = organ(MaterialModel::kOrganHyperelastic, p);
    EXPECT_LT(second_piola_stress(law, Mat3::Identity(), StrainMeasure::kGreen).norm(), 1e-9 * law.bulk) << p.name;
    // simple shear gamma: S12 = G gamma; uniform dilation J = 1 + d: p = K d (small strain)
    const double g = 1e-5;
    Mat3 F = Mat3::Identity();
    F(0, 1) = g;
    const double G = second_piola_stress(law, F, StrainMeasure::kGreen)(0, 1) / g;
    const double d = 1e-6;
    const double K = second_piola_stress(law, Mat3::Identity() * std::cbrt(1 + d), StrainMeasure::kGreen).trace() / 3 / d;
    std::printf("  %s hyperelastic: G = %.1f Pa (2 (l1 l3 + l2) = %.1f), K = %.0f Pa (%.0f)\n", p.name, G,
                2 * (p.lambda1 * p.lambda3 + p.lambda2), K, law.bulk);
    EXPECT_NEAR(G, 2 * (p.lambda1 * p.lambda3 + p.lambda2), 1e-3 * G);
    EXPECT_NEAR(K, law.bulk, 1e-3 * law.bulk);
  }
}

// Energy consistency: P = F S equals dW/dF. Central differences at step 1e-6 are accurate to about
// 1e-9 relative here, so 1e-6 relative separates a right stress from a wrong one by orders.
TEST(Materials, StressIsTheDerivativeOfTheEnergy) {
  for (const MaterialLaw& law : {hookean(10000, 0.4), organ(MaterialModel::kOrganHyperelastic, kLiverPreset),
                                 organ(MaterialModel::kOrganHyperelastic, kKidneyPreset)}) {
    const Mat3 P = kGeneralF * second_piola_stress(law, kGeneralF, StrainMeasure::kGreen);
    const Mat3 Pn = numerical_piola(law, kGeneralF);
    std::printf("  model %d: |P - dW/dF| / |P| = %.2e\n", static_cast<int>(law.model), (P - Pn).norm() / P.norm());
    EXPECT_LT((P - Pn).norm(), 1e-6 * P.norm());
  }
}

TEST(Materials, PaperLawHasNoEnergy) {
  EXPECT_TRUE(std::isnan(strain_energy_density(organ(MaterialModel::kOrganPaper, kLiverPreset), kGeneralF, StrainMeasure::kGreen)));
}

// README Physics notes 4: for the paper's tensor, S = eta(t) t I + 2 mu E with t = tr E, the
// p-wave modulus of the tangent dS/dE is M(t) = eta(t) + eta'(t) t + 2 mu
// = 4 l1 l3^2 exp(2 l3 t) (1 + 2 l3 t): 17.4 m/s at rest for the liver, stiffening with dilation
// and softening with compression (to zero at t = -1 / (2 l3) = -0.0745). The wave modulus that
// second_piola_stress reports sets the stable step, so it must cover M(t): exact at rest, above it
// everywhere, and close above it in dilation (measured 8.5 % over at t = 0.05, 14 % at 0.1).
TEST(Materials, PaperLawStiffensWithDilationAndTheStepEstimateCoversItsTangent) {
  const MaterialLaw law = organ(MaterialModel::kOrganPaper, kLiverPreset);
  const double l1 = kLiverPreset.lambda1, l3 = kLiverPreset.lambda3, rho = 1060;
  auto estimate = [&](double t) {  // at a uniform dilation with tr E = t
    double M = 0;
    second_piola_stress(law, Mat3::Identity() * std::sqrt(1 + 2 * t / 3), StrainMeasure::kGreen, &M);
    return M;
  };
  auto tangent = [&](double t) { return 4 * l1 * l3 * l3 * std::exp(2 * l3 * t) * (1 + 2 * l3 * t); };
  EXPECT_NEAR(std::sqrt(estimate(0) / rho), 17.4, 0.05);
  EXPECT_NEAR(estimate(0), tangent(0), 1e-9 * tangent(0)) << "exact at rest";
  for (double t : {-0.05, -0.02, 0.05, 0.1}) {
    std::printf("  liver p-wave speed at tr E = %+.2f: %.2f m/s, the step's estimate %.2f m/s\n", t, std::sqrt(tangent(t) / rho),
                std::sqrt(estimate(t) / rho));
    EXPECT_GE(estimate(t), tangent(t)) << "tr E = " << t << ": the step estimate covers the tangent";
    if (t > 0) {
      EXPECT_LT(estimate(t), 1.2 * tangent(t)) << "tr E = " << t << ": and is not far above it";
    }
  }
  EXPECT_GT(tangent(0.1), 8 * tangent(0)) << "dilation stiffens";
  EXPECT_LT(tangent(-0.05), 0.2 * tangent(0)) << "compression softens";
}

// README (organ_paper): under uniform compression, F = s I with tr E = t = 3 (s^2 - 1) / 2, the
// paper's tensor gives the mean stress S_m(t) = eta(t) t + 2/3 mu t. Its slope eta + eta' t + 2/3 mu
// turns negative at the root found here by bisection on the closed form (t = -0.071 for the liver),
// where |S_m| peaks at 8.4 kPa; squeezed further, the law pushes back less. The peak's place and
// size are read off second_piola_stress on a grid of 1e-4 in t, so both agree with the closed form
// to the grid's resolution (1e-4 in t; the peak is flat, so 1e-6 relative in stress).
TEST(Materials, PaperLawUnderUniformCompressionPushesBackLessPastItsPeak) {
  const MaterialLaw law = organ(MaterialModel::kOrganPaper, kLiverPreset);
  const double l1 = kLiverPreset.lambda1, l2 = kLiverPreset.lambda2, l3 = kLiverPreset.lambda3, mu = -2 * l2;
  auto eta = [&](double t) { return 4 * l1 * l3 * l3 * std::exp(2 * l3 * t) + 4 * l2; };
  auto slope = [&](double t) { return 4 * l1 * l3 * l3 * std::exp(2 * l3 * t) * (1 + 2 * l3 * t) + 4 * l2 + 2.0 / 3.0 * mu; };
  double lo = -0.3, hi = 0.0;  // slope(lo) < 0 < slope(hi)
  for (int k = 0; k < 100; ++k) (slope(0.5 * (lo + hi)) > 0 ? hi : lo) = 0.5 * (lo + hi);
  const double t_peak = 0.5 * (lo + hi), s_peak = eta(t_peak) * t_peak + 2.0 / 3.0 * mu * t_peak;
  auto mean_stress = [&](double t) {
    return second_piola_stress(law, Mat3::Identity() * std::sqrt(1 + 2 * t / 3), StrainMeasure::kGreen).trace() / 3;
  };
  double t_most = 0, s_most = 0;
  for (int k = 0; k <= 2000; ++k) {
    const double t = -1e-4 * k;
    if (const double sm = mean_stress(t); sm < s_most) s_most = sm, t_most = t;
  }
  std::printf("  liver, uniform compression: mean stress peaks at %.1f Pa at tr E = %.4f (closed form %.1f Pa at %.4f)\n", s_most,
              t_most, s_peak, t_peak);
  EXPECT_NEAR(t_most, t_peak, 1e-4);
  EXPECT_NEAR(s_most, s_peak, 1e-6 * std::abs(s_peak));
  EXPECT_NEAR(s_peak, -8.4e3, 0.05e3) << "the README's figure";
  // at about twice the peak's compression it pushes back with two thirds of the peak (0.67 measured)
  EXPECT_GT(mean_stress(-0.15), 0.75 * s_peak) << "squeezed past the peak, the law pushes back less";
}

TEST(MaterialChecks, KidneyAsPrintedIsRejected) {
  auto problem = check_material(organ(MaterialModel::kOrganPaper, kKidneyPreset));
  ASSERT_TRUE(problem.has_value());
  EXPECT_EQ(problem->parameter, "lambda2");
  EXPECT_NE(problem->message.find("-7007.9 Pa"), std::string::npos) << problem->message;
  EXPECT_NE(problem->message.find("organ_hyperelastic"), std::string::npos);
  EXPECT_FALSE(check_material(organ(MaterialModel::kOrganHyperelastic, kKidneyPreset)).has_value());
  EXPECT_FALSE(check_material(organ(MaterialModel::kOrganPaper, kLiverPreset)).has_value());
}


namespace {

// F = R1 diag(s) R2^T with two fixed rotations, so the principal directions are not the axes.
Mat3 rotated_stretch(const Vec3& s) {
  const Mat3 R1 = Eigen::AngleAxisd(0.7, Vec3(1, 2, 3).normalized()).toRotationMatrix();
  const Mat3 R2 = Eigen::AngleAxisd(-0.4, Vec3(-2, 1, 0.5).normalized()).toRotationMatrix();
  return R1 * s.asDiagonal() * R2.transpose();
}

}  // namespace

// Irving et al. 2004: above the clamp nothing changes; below it the law is
// evaluated at the clamped stretches in the same principal frame, and the extra stress is the rest
// p-wave modulus times the stretch past the clamp, along u_k v_k^T.
TEST(InversionClamp, LeavesModerateStrainAloneAndClampsTheSmallestStretchInItsFrame) {
  const MaterialLaw law = organ(MaterialModel::kOrganHyperelastic, kLiverPreset);
  const Mat3 mild = rotated_stretch(Vec3(1.5, 1.2, 0.65));
  EXPECT_FALSE(clamp_deformation(mild, 0.6, law.rest_wave_modulus()).clamped);
  const Mat3 as_written = mild * second_piola_stress(law, mild, StrainMeasure::kGreen);
  // the same arithmetic; 1e-14 leaves room for the compiler fusing multiply-adds differently here
  EXPECT_LT((first_piola_stress(law, mild, StrainMeasure::kGreen, 0.6) - as_written).norm(), 1e-14 * as_written.norm());
  const double M = law.rest_wave_modulus();
  const Mat3 u3v3 = rotated_stretch(Vec3(0, 0, 1));  // u_3 v_3^T
  for (double s3 : {0.55, 0.0, -0.4}) {
    const Mat3 F = rotated_stretch(Vec3(1.1, 0.9, s3));
    const ClampedDeformation c = clamp_deformation(F, 0.6, M);
    ASSERT_TRUE(c.clamped) << s3;
    // to rounding of the 3x3 SVD: 1e-12 of entries of order 1
    EXPECT_LT((c.F - rotated_stretch(Vec3(1.1, 0.9, 0.6))).norm(), 1e-12) << s3;
    EXPECT_LT((c.extra_piola - M * (s3 - 0.6) * u3v3).norm(), 1e-12 * M) << s3;
  }
}

// What makes a law inversion-robust: squeezed along one principal direction, the stress there
// pushes back (compressive) however far, through det F = 0 and past it, and below the clamp harder
// the further it goes, for every law. The laws themselves need not be monotonic above the clamp
// (the paper's uniaxial stress t exp(2 l3 t) turns back below a stretch of 0.92). The stress is
// continuous at the clamp. Squeezed equally in all directions to 0.5, the paper's tensor as
// written pulls inwards (eta < 0 for tr E < -0.276); clamped, it pushes back.
TEST(InversionClamp, TheCompressedDirectionPushesBackThroughInversionForEveryLaw) {
  struct Case { const char* name; MaterialLaw law; };
  const Case cases[] = {{"hookean", hookean(5000, 0.45)},
                        {"organ_paper", organ(MaterialModel::kOrganPaper, kLiverPreset)},
                        {"organ_hyperelastic", organ(MaterialModel::kOrganHyperelastic, kLiverPreset)}};
  const Mat3 u3v3 = rotated_stretch(Vec3(0, 0, 1));
  auto normal_stress = [&](const MaterialLaw& law, const Vec3& s, double clamp) {
    return (u3v3.transpose() * first_piola_stress(law, rotated_stretch(s), StrainMeasure::kGreen, clamp)).trace();
  };
  for (const Case& c : cases) {
    double previous = 0.0;
    for (int percent = 99; percent >= -50; --percent) {
      const double s3 = 0.01 * percent;
      const double p = normal_stress(c.law, Vec3(1, 1, s3), 0.6);
      ASSERT_LT(p, 0.0) << c.name << " at stretch " << s3 << ": compression pushes back";
      if (percent < 60) {
        ASSERT_LT(p, previous) << c.name << " at stretch " << s3 << ": below the clamp, harder the further";
      }
      previous = p;
    }
    const double below = normal_stress(c.law, Vec3(1, 1, 0.6 - 1e-9), 0.6), above = normal_stress(c.law, Vec3(1, 1, 0.6 + 1e-9), 0.6);
    EXPECT_NEAR(below, above, 1e-6 * std::abs(above)) << c.name << ": continuous at the clamp";
  }
  EXPECT_GT(normal_stress(cases[1].law, Vec3(0.5, 0.5, 0.5), 0.0), 0.0) << "the paper law as written pulls in";
  EXPECT_LT(normal_stress(cases[1].law, Vec3(0.5, 0.5, 0.5), 0.6), 0.0) << "clamped, it pushes back";
}

// The named laws a biomechanics user expects. Neo-Hookean from E and nu, Mooney-Rivlin from its
// constants, both with U(J) = K/4 (J^2 - 1 - 2 ln J).
namespace {
MaterialLaw neo_hookean(double E, double nu) {
  MaterialDesc d;
  d.model = MaterialModel::kNeoHookean;
  d.c10 = E / (4.0 * (1.0 + nu)), d.bulk_modulus = E / (3.0 * (1.0 - 2.0 * nu)), d.density = 1000;
  return material_law(d);
}
MaterialLaw mooney_rivlin(double c10, double c01, double K) {
  MaterialDesc d;
  d.model = MaterialModel::kMooneyRivlin;
  d.c10 = c10, d.c01 = c01, d.bulk_modulus = K, d.density = 1000;
  return material_law(d);
}
}  // namespace

// Uniaxial stress, tension and compression, against the incompressible closed forms
//   neo-Hookean    P11 = 2 c10 (a - a^-2)
//   Mooney-Rivlin  P11 = 2 (a - a^-2) (c10 + c01 / a)
// The laws here are compressible with K = 500 mu (nu = 0.499) and K = 1000 mu: the lateral stretch
// then leaves J within 0.1 % of 1, and the stress within 1 % of the incompressible value (the bar).
TEST(Materials, NamedLawsMatchTheirUniaxialClosedForms) {
  const MaterialLaw nh = neo_hookean(10000, 0.499), mr = mooney_rivlin(2000, 500, 1000 * 2 * 2500);
  EXPECT_NEAR(nh.rest_shear_modulus(), 10000 / (2 * 1.499), 1e-9);
  EXPECT_NEAR(mr.rest_shear_modulus(), 5000, 1e-9);
  for (double a : {0.8, 0.9, 0.97, 1.03, 1.1, 1.25}) {
    const Uniaxial u = uniaxial(nh, a), v = uniaxial(mr, a);
    const double nh_closed = 2 * nh.c10 * (a - 1 / (a * a));
    const double mr_closed = 2 * (a - 1 / (a * a)) * (mr.c10 + mr.c01 / a);
    EXPECT_NEAR(u.P11, nh_closed, 0.01 * std::abs(nh_closed)) << "neo-Hookean at a = " << a;
    EXPECT_NEAR(v.P11, mr_closed, 0.01 * std::abs(mr_closed)) << "Mooney-Rivlin at a = " << a;
    EXPECT_NEAR(u.J, 1.0, 1e-3);
    EXPECT_NEAR(v.J, 1.0, 1e-3);
  }
}

// Both are hyperelastic: S = 2 dW/dC, so P is the derivative of W (central differences), also at a
// strongly compressed F; and they are stress-free at rest.
TEST(Materials, NamedLawsStressIsTheDerivativeOfTheEnergy) {
  for (const MaterialLaw& law : {neo_hookean(10000, 0.45), mooney_rivlin(2000, 500, 50000)}) {
    EXPECT_LT(second_piola_stress(law, Mat3::Identity(), StrainMeasure::kGreen).norm(), 1e-9);
    Mat3 squeezed = kGeneralF;
    squeezed.col(0) *= 0.4;
    for (const Mat3& F : {kGeneralF, squeezed}) {
      const Mat3 P = F * second_piola_stress(law, F, StrainMeasure::kGreen);
      const Mat3 Pn = numerical_piola(law, F);
      EXPECT_LT((P - Pn).norm(), 1e-6 * P.norm()) << "law " << static_cast<int>(law.model);
    }
  }
}

// The stability guard (README Physics notes 4) takes each particle's step from the wave modulus
// that its law reports. That must bound the largest acoustic eigenvalue of the law's tangent,
// max over unit n of the largest eigenvalue of Q(n)_ik = A_iJkL n_J n_L (A = dP/dF), under
// strain as well as at rest: an explicit step set from less is too long. For the split integrator
// the modulus is that of the explicit part alone: P_rest = F S_rest plus the pressure's
// geometric term p dt/dF at the pressure p of F (the implicit solve takes only the pressure's
// change). Checked on random deformation gradients (rotation, stretch and shear of amplitude up
// to 0.3, volume within 10 % of the rest volume, as the split integrator's pressure keeps it), A by
// central differences and Q's maximum over 2,000 directions (which can only fall short of the true
// maximum). The bound: at least the maximum less 1e-4 of it (the differences' rounding). Before
// the organ_hyperelastic law's estimate had its stiffening term W'' |a^T a| and the stress term,
// it was down to 0.02 of the maximum (both presets: a step 7x too long); the Gershgorin bound on
// C's eigenvalues (instead of C's largest diagonal entry) and the stress term took neo-Hookean and
// Mooney-Rivlin from 0.3-0.6 to 1 or above. St.Venant-Kirchhoff and the paper's tensor keep their
// estimate (the diagonal of C): measured down to 0.80 and 0.64 of the maximum in the whole law (a
// step up to 1.25x too long, which the explicit integrators' CFL 0.3 covers) and 0.88 and 0.92 in
// the split one; asserted above 0.7 and 0.55. The Gershgorin bound takes them to 1 too, but it
// moves every paper-law run, and the fine grasp test's thin margin before the grasp (README
// Physics notes 8) then closes. The estimate is also not far above, or the guard would take more
// substeps than it needs: measured at most 1.56x (the whole laws) and 1.82x (the split ones, to an
// amplitude of 0.2), asserted below 2.3x and 2.7x, about 1.5x that.
namespace {
double acoustic_maximum(const std::function<Mat3(const Mat3&)>& P, const Mat3& F) {
  double A[3][3][3][3];
  const double h = 1e-6;
  for (int k = 0; k < 3; ++k)
    for (int L = 0; L < 3; ++L) {
      Mat3 Fp = F, Fm = F;
      Fp(k, L) += h, Fm(k, L) -= h;
      const Mat3 d = (P(Fp) - P(Fm)) / (2 * h);
      for (int i = 0; i < 3; ++i)
        for (int J = 0; J < 3; ++J) A[i][J][k][L] = d(i, J);
    }
  std::mt19937 rng(11);
  std::normal_distribution<double> g;
  double best = 0.0;
  for (int s = 0; s < 2000; ++s) {
    const Vec3 n = Vec3(g(rng), g(rng), g(rng)).normalized();
    Mat3 Q = Mat3::Zero();
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < 3; ++k)
        for (int J = 0; J < 3; ++J)
          for (int L = 0; L < 3; ++L) Q(i, k) += A[i][J][k][L] * n[J] * n[L];
    best = std::max(best, Eigen::SelfAdjointEigenSolver<Mat3>(0.5 * (Q + Q.transpose())).eigenvalues().maxCoeff());
  }
  return best;
}
}  // namespace

TEST(Materials, WaveModulusBoundsTheTangentUnderStrain) {
  struct Case {
    const char* name;
    MaterialLaw law;
    double bound;  // the modulus is at least this fraction of the tangent's maximum
  };
  const std::vector<Case> laws = {{"hookean", hookean(10000, 0.45), 0.7},
                                  {"organ_paper liver", organ(MaterialModel::kOrganPaper, kLiverPreset), 0.55},
                                  {"organ_hyperelastic liver", organ(MaterialModel::kOrganHyperelastic, kLiverPreset), 1 - 1e-4},
                                  {"organ_hyperelastic kidney", organ(MaterialModel::kOrganHyperelastic, kKidneyPreset), 1 - 1e-4},
                                  {"neo_hookean", neo_hookean(10000, 0.45), 1 - 1e-4},
                                  {"mooney_rivlin", mooney_rivlin(2000, 500, 50000), 1 - 1e-4}};
  const StrainMeasure green = StrainMeasure::kGreen;
  for (const Case& c : laws) {
    const char* name = c.name;
    const MaterialLaw& law = c.law;  // a reference, not a binding: the lambdas below capture it
    const double bound = c.bound;
    std::mt19937 rng(7);
    std::normal_distribution<double> g;
    double lowest = 1e300, highest = 0.0, lowest_split = 1e300, highest_split = 0.0;
    for (double amplitude : {0.0, 0.02, 0.05, 0.1, 0.2, 0.3}) {
      for (int sample = 0; sample < 12; ++sample) {
        Mat3 F = Mat3::Identity();
        for (int e = 0; e < 9; ++e) F(e / 3, e % 3) += amplitude * g(rng);
        const double J = F.determinant();
        if (!(J > 0.3)) continue;
        F *= std::pow(J, -0.9 / 3.0);  // J^0.1: within 10 % of 1
        double M = 0.0;
        second_piola_stress(law, F, F.transpose() * F, green, &M);
        const double whole = acoustic_maximum([&](const Mat3& X) { return Mat3(X * second_piola_stress(law, X, green)); }, F);
        const SplitStress sp = split_stress(law, F, green);
        const VolumeMeasure measure = volume_measure(law);
        const double expl = acoustic_maximum(
            [&](const Mat3& X) { return Mat3(X * split_stress(law, X, green).rest + sp.pressure * volume_measure_gradient(measure, X)); }, F);
        EXPECT_GE(M, bound * whole) << name << ", amplitude " << amplitude << ", sample " << sample;
        EXPECT_GE(sp.rest_wave_modulus, bound * expl) << name << " (split), amplitude " << amplitude << ", sample " << sample;
        lowest = std::min(lowest, M / whole), highest = std::max(highest, M / whole);
        lowest_split = std::min(lowest_split, sp.rest_wave_modulus / expl);
        if (amplitude <= 0.2) highest_split = std::max(highest_split, sp.rest_wave_modulus / expl);
      }
    }
    std::printf("  %-26s the guard's modulus over the tangent's: %.3f-%.3f, split %.3f-%.3f\n", name, lowest, highest, lowest_split,
                highest_split);
    EXPECT_LT(highest, 2.3) << name;
    EXPECT_LT(highest_split, 2.7) << name;
  }
}

// Laterally confined compression F = diag(a, 1, 1): a law that resists inversion pushes back harder
// the further it is squeezed, all the way; St.Venant-Kirchhoff's nominal stress turns back towards zero
// (it reaches zero at a = 0: the collapse its name is known for), so that is a material collapse, not
// a step too long.
TEST(Materials, NeoHookeanResistsInversionWhereStVenantKirchhoffCollapses) {
  const MaterialLaw nh = neo_hookean(10000, 0.3), mr = mooney_rivlin(2000, 500, 20000), svk = hookean(10000, 0.3);
  auto P11 = [](const MaterialLaw& law, double a) {
    const Mat3 F = Vec3(a, 1, 1).asDiagonal();
    return (F * second_piola_stress(law, F, StrainMeasure::kGreen))(0, 0);
  };
  for (double a = 0.95; a > 0.1; a -= 0.05) {
    EXPECT_LT(P11(nh, a), P11(nh, a + 0.05)) << "a = " << a;
    EXPECT_LT(P11(mr, a), P11(mr, a + 0.05)) << "a = " << a;
  }
  EXPECT_GT(P11(svk, 0.2), P11(svk, 0.6)) << "St.Venant-Kirchhoff softens past a = 1/sqrt(3)";
  // the energy to squeeze from a = 0.5 to 0.1: neo-Hookean's grows 8x (without bound as a -> 0),
  // St.Venant-Kirchhoff's 1.7x (it tends to a finite value at a = 0)
  auto W = [](const MaterialLaw& law, double a) { return strain_energy_density(law, Mat3(Vec3(a, 1, 1).asDiagonal()), StrainMeasure::kGreen); };
  EXPECT_GT(W(nh, 0.1), 5 * W(nh, 0.5));
  EXPECT_LT(W(svk, 0.1), 2 * W(svk, 0.5));
}

// A blow-up's advice: the law gave way (St.Venant-Kirchhoff past its compression peak at a stretch of
// 1/sqrt(3) = 0.577, or inverted; the paper's tensor where eta < 0, tr eps < -0.276 for the liver) or
// the step did (every other case, the laws that resist inversion included).
TEST(Materials, ACollapseIsToldFromAStepTooLong) {
  const MaterialLaw svk = hookean(10000, 0.3), nh = neo_hookean(10000, 0.3);
  const MaterialLaw paper = organ(MaterialModel::kOrganPaper, kLiverPreset);
  auto squeezed = [](double a) { return Mat3(Vec3(a, 1, 1).asDiagonal()); };
  EXPECT_EQ(material_collapse(svk, squeezed(0.6), StrainMeasure::kGreen), "");
  EXPECT_NE(material_collapse(svk, squeezed(0.55), StrainMeasure::kGreen).find("St.Venant-Kirchhoff collapsed"), std::string::npos);
  EXPECT_NE(material_collapse(svk, squeezed(-0.2), StrainMeasure::kGreen).find("smallest stretch here -0.2"), std::string::npos)
      << "an inverted F: the stretch is given with its sign";
  EXPECT_EQ(material_collapse(nh, squeezed(0.05), StrainMeasure::kGreen), "") << "neo-Hookean resists all the way";
  EXPECT_EQ(material_collapse(paper, squeezed(0.9), StrainMeasure::kGreen), "");  // tr E = -0.095
  EXPECT_NE(material_collapse(paper, squeezed(0.5), StrainMeasure::kGreen).find("eta(tr eps) is negative"), std::string::npos);  // tr E = -0.375
  EXPECT_EQ(material_collapse(svk, Mat3::Constant(std::nan("")), StrainMeasure::kGreen), "");
}

// README Physics notes 8, the stiffening cap: the organ laws' exponential is followed up to `cap`
// times its rest value and continued linearly past it.
TEST(StiffeningCap, LeavesTheLawsAloneBelowTheCapAndStopsTheStiffeningAboveIt) {
  MaterialDesc d;
  d.model = MaterialModel::kOrganHyperelastic;
  d.lambda1 = kLiverPreset.lambda1, d.lambda2 = kLiverPreset.lambda2, d.lambda3 = kLiverPreset.lambda3, d.density = 1060;
  d.bulk_modulus = 3e5;
  const double cap = 10.0, l3 = kLiverPreset.lambda3;
  const MaterialLaw as_written = material_law(d), capped = material_law(d, cap);
  EXPECT_EQ(material_law(d, 0.0).exponent_cap, as_written.exponent_cap) << "0: the law as written";
  // an isochoric uniaxial stretch s: I1bar - 3 = s^2 + 2/s - 3, and x = l3 (I1bar - 3)
  auto stretched = [](double s) { return Mat3(Vec3(s, 1 / std::sqrt(s), 1 / std::sqrt(s)).asDiagonal()); };
  auto x_of = [&](double s) { return l3 * (s * s + 2 / s - 3); };
  // below the cap (x = 1.46 at a stretch of 1.25), the same bits, energy and stress
  const Mat3 F_low = stretched(1.25);
  ASSERT_LT(x_of(1.25), std::log(cap));
  EXPECT_EQ(strain_energy_density(capped, F_low, StrainMeasure::kGreen), strain_energy_density(as_written, F_low, StrainMeasure::kGreen));
  EXPECT_EQ(second_piola_stress(capped, F_low, StrainMeasure::kGreen), second_piola_stress(as_written, F_low, StrainMeasure::kGreen));
  // above it (x = 13.4 at a stretch of 2): the law as written is exp(13.4 - ln 10) = 6.6e4 times
  // stiffer than the capped one's linear continuation, whose stress is still dW/dF
  const Mat3 F_high = stretched(2.0);
  ASSERT_GT(x_of(2.0), std::log(cap));
  double M_written = 0, M_capped = 0;
  second_piola_stress(as_written, F_high, StrainMeasure::kGreen, &M_written);
  second_piola_stress(capped, F_high, StrainMeasure::kGreen, &M_capped);
  EXPECT_GT(M_written, 1e4 * M_capped);
  // the capped energy's derivative in x is exp(x_cap) = cap past the cap: W = l1 (cap (1 + x - x_cap) - 1)
  // plus the terms without the exponential, so dW/dx = l1 cap
  const double W_high = strain_energy_density(capped, F_high, StrainMeasure::kGreen);
  const double W_higher = strain_energy_density(capped, stretched(2.01), StrainMeasure::kGreen);
  const double W_written = strain_energy_density(as_written, F_high, StrainMeasure::kGreen);
  const double rest_of_w = W_written - d.lambda1 * (std::exp(x_of(2.0)) - 1);  // the l2 and volume terms
  EXPECT_NEAR(W_high - rest_of_w, d.lambda1 * (cap * (1 + x_of(2.0) - std::log(cap)) - 1), 1e-9 * W_high);
  const double rest_of_w_higher = strain_energy_density(as_written, stretched(2.01), StrainMeasure::kGreen) -
                                  d.lambda1 * (std::exp(x_of(2.01)) - 1);
  EXPECT_NEAR((W_higher - rest_of_w_higher - (W_high - rest_of_w)) / (x_of(2.01) - x_of(2.0)), d.lambda1 * cap, 1e-6 * d.lambda1 * cap);
  const Mat3 P = F_high * second_piola_stress(capped, F_high, StrainMeasure::kGreen);
  const Mat3 Pn = numerical_piola(capped, F_high);
  EXPECT_LT((P - Pn).norm(), 1e-6 * P.norm()) << "the capped stress is the capped energy's derivative";
  // C1 at the cap: the stress just below and just above it agree
  double lo = 1.0, hi = 2.0;  // the stretch where x = ln cap, by bisection
  while (hi - lo > 1e-14) {
    const double mid = 0.5 * (lo + hi);
    (x_of(mid) < std::log(cap) ? lo : hi) = mid;
  }
  const double s_cap = 0.5 * (lo + hi);
  const Mat3 S_below = second_piola_stress(capped, stretched(s_cap - 1e-7), StrainMeasure::kGreen);
  const Mat3 S_above = second_piola_stress(capped, stretched(s_cap + 1e-7), StrainMeasure::kGreen);
  EXPECT_LT((S_above - S_below).norm(), 1e-5 * S_below.norm());

  // the paper's eta: its exponential factor stops growing at the cap, tr E = ln(cap) / (2 l3) = 0.17
  MaterialDesc p = d;
  p.model = MaterialModel::kOrganPaper;
  const MaterialLaw paper = material_law(p), paper_capped = material_law(p, cap);
  auto dilated = [](double t) { return Mat3(Mat3::Identity() * std::sqrt(1 + 2 * t / 3)); };  // tr E = t
  EXPECT_EQ(second_piola_stress(paper_capped, dilated(0.1), StrainMeasure::kGreen), second_piola_stress(paper, dilated(0.1), StrainMeasure::kGreen));
  const double t_cap = std::log(cap) / (2 * l3);
  const double eta_cap = 4 * d.lambda1 * l3 * l3 * cap + 4 * d.lambda2;
  for (double t : {t_cap + 0.05, 0.5}) {  // S = eta t I + 2 mu E with eta held at eta_cap
    const Mat3 S = second_piola_stress(paper_capped, dilated(t), StrainMeasure::kGreen);
    const double expected = eta_cap * t + 2 * paper.mu * t / 3;
    EXPECT_NEAR(S(0, 0), expected, 1e-9 * expected) << "tr E = " << t;
  }
}

// The force pass evaluates the organ_paper law's split stress eight particles at a time
// (organ_paper_split_lanes). Lane by lane it is split_stress with Green's strain, summed in another
// order: 1e-13 relative bounds the rounding of its ~50 operations (measured below 1e-15) and its
// exp's 2 ulp; a wrong term (the rest stress's 2 mu, the tangent's slope) is off by 1e-3 or more.
TEST(Materials, PaperLanesMatchSplitStress) {
  const MaterialLaw law = organ(MaterialModel::kOrganPaper, kLiverPreset);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-0.3, 0.3);
  PaperSplitLanes x;
  Mat3 F[PaperSplitLanes::kWidth];
  for (int k = 0; k < PaperSplitLanes::kWidth; ++k) {
    F[k] = Mat3::Identity();
    for (int a = 0; a < 9; ++a) F[k](a / 3, a % 3) += (k == 0 ? 0.0 : u(rng));  // lane 0 at rest
    x.set(k, law, F[k]);
  }
  organ_paper_split_lanes(x);
  auto close = [](double lane, double scalar, double scale) { return std::abs(lane - scalar) <= 1e-13 * scale; };
  for (int k = 0; k < PaperSplitLanes::kWidth; ++k) {
    const SplitStress s = split_stress(law, F[k], StrainMeasure::kGreen);
    const Mat3 P = F[k] * s.rest;
    const double scale = std::max(1.0, P.norm() + std::abs(s.pressure));
    EXPECT_TRUE(close(x.pressure[k], s.pressure, scale)) << k << ": " << x.pressure[k] << " vs " << s.pressure;
    EXPECT_TRUE(close(x.tangent[k], s.tangent, s.tangent)) << k << ": " << x.tangent[k] << " vs " << s.tangent;
    EXPECT_TRUE(close(x.rest_wave_modulus[k], s.rest_wave_modulus, s.rest_wave_modulus)) << k;
    for (int a = 0; a < 9; ++a) EXPECT_TRUE(close(x.P[a][k], P(a / 3, a % 3), scale)) << k << " P" << a;
    EXPECT_TRUE(close(x.det[k], F[k].determinant(), 1.0)) << k;
    EXPECT_TRUE(close(x.F_squared[k], F[k].squaredNorm(), F[k].squaredNorm())) << k;
    const Mat3 E = 0.5 * (F[k].transpose() * F[k] - Mat3::Identity());
    EXPECT_TRUE(close(x.strain_squared[k], E.squaredNorm(), std::max(1e-3, E.squaredNorm()))) << k;
  }
}

// The lanes' exp against std::exp over the law's range and past it: within 2 ulp (about 4.4e-16
// relative); a coefficient of the polynomial off by one factorial misses by 1e-6 or more.
TEST(Materials, ExpLanesMatchesStdExp) {
  double worst = 0.0;
  for (double x = -700.0; x <= 700.0; x += 0.37) {
    Lanes8 v;
    for (int k = 0; k < 8; ++k) v[k] = x + 0.04 * k;
    const Lanes8 e = exp_lanes(v);
    for (int k = 0; k < 8; ++k) worst = std::max(worst, std::abs(e[k] / std::exp(v[k]) - 1.0));
  }
  std::printf("  largest relative difference from std::exp: %.2e\n", worst);
  EXPECT_LT(worst, 4.5e-16);
}
