// Constitutive laws: second Piola-Kirchhoff stress S from the deformation gradient F.
//
// hookean              S = lambda tr(eps) I + 2 mu eps (St.Venant-Kirchhoff), lambda, mu from E, nu
// organ_paper          the paper's eqs. 8-10 as printed: S = eta(tr eps) tr(eps) I + 2 mu eps with
//                      mu = -2 l2, eta = 4 l1 l3^2 exp(2 l3 tr eps) + 4 l2. Not the derivative of an
//                      energy (README.md, "Physics notes"): loses volume at large strain.
// organ_hyperelastic   W = l1 (exp(l3 (I1bar - 3)) - 1) + l2 (I2bar - 3) + K/2 (J - 1)^2 with the
//                      isochoric invariants of C = F^T F: stress-free at rest, small-strain shear
//                      modulus 2 (l1 l3 + l2), bulk modulus K.
// `eps` is the strain measure the scene selects (Green, or the paper's as printed).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <limits>
#include <optional>
#include <string>

#include "lapsph/engine/types.h"

namespace lapsph {

// Constitutive models (see below and README "Materials").
enum class MaterialModel {
  kHookean,           // St.Venant-Kirchhoff from E and nu: S = lambda tr(E) I + 2 mu E
  kOrganPaper,        // the paper's organ tensor, eqs. 8-10, as printed: S = C(eps) eps
  kOrganHyperelastic, // energy-consistent form of the same law, stress-free at rest
  kNeoHookean,        // compressible neo-Hookean: W = c10 (I1bar - 3) + U(J)
  kMooneyRivlin,      // W = c10 (I1bar - 3) + c01 (I2bar - 3) + U(J)
};
// U(J) = K/4 (J^2 - 1 - 2 ln J) for the two: K at small strain, and it grows without bound as J -> 0,
// so these laws resist inversion (St.Venant-Kirchhoff's energy does not: it collapses in compression).

struct MaterialDesc {
  std::string name;
  MaterialModel model = MaterialModel::kHookean;
  double youngs_modulus = 0.0;   // hookean: E, Pa
  double poisson_ratio = 0.0;    // hookean: nu, in (-1, 0.5)
  double lambda1 = 0.0, lambda2 = 0.0, lambda3 = 0.0;  // organ: Table 1 coefficients (Pa, Pa, -)
  double bulk_modulus = 0.0;     // organ_hyperelastic, neo_hookean, mooney_rivlin: K, Pa
  double c10 = 0.0, c01 = 0.0;   // neo_hookean (c01 = 0), mooney_rivlin: Pa; small-strain shear modulus 2 (c10 + c01)
  double density = 0.0;          // rho, kg/m^3
};

// The strain measure eps that the stress is computed from (paper eq. 5).
enum class StrainMeasure {
  kGreen,  // E = 1/2 (F^T F - I): the Green-St.Venant strain
  kPaper,  // eps = grad u + grad u^T + grad u grad u^T, as printed: about 2 E, so about twice as stiff
};

// Table 1 of the paper (Pa, Pa, dimensionless) and literature densities (kg/m^3).
struct OrganPreset {
  const char* name;
  double lambda1, lambda2, lambda3, density;
};
inline constexpr OrganPreset kLiverPreset{"liver", 1788.32, -1981.95, 6.712, 1060.0};
inline constexpr OrganPreset kKidneyPreset{"kidney", 1646.02, 3503.93, 5.569, 1050.0};

struct MaterialLaw {
  MaterialModel model = MaterialModel::kHookean;
  double lambda = 0.0, mu = 0.0;              // hookean Lame constants, Pa
  double l1 = 0.0, l2 = 0.0, l3 = 0.0, bulk = 0.0;
  double c10 = 0.0, c01 = 0.0;                // neo-Hookean, Mooney-Rivlin, Pa
  double density = 0.0;
  // the organ laws' exponent x in exp(x) is followed up to this value, and continued linearly past
  // it: exp(x_cap) (1 + x - x_cap), so the stiffness stops growing (ElasticityDesc::stiffening_cap)
  double exponent_cap = std::numeric_limits<double>::infinity();

  // Small-strain moduli at rest, Pa: shear, bulk, and the p-wave modulus lambda + 2 mu.
  double rest_shear_modulus() const;
  double rest_bulk_modulus() const;
  double rest_wave_modulus() const;
};

MaterialLaw material_law(const MaterialDesc& d);
// The same with the organ laws' stiffening capped at `stiffening_cap` times the rest value (0: none).
MaterialLaw material_law(const MaterialDesc& d, double stiffening_cap);

// Why a law is unstable at rest (its tangent is not positive definite), or nothing when it is fine.
// `parameter` names the scene key to blame ("lambda2", "bulk_modulus", ...).
struct MaterialProblem {
  std::string parameter;
  std::string message;
};
std::optional<MaterialProblem> check_material(const MaterialLaw& law);

// The strain measure from F.
Mat3 strain(const Mat3& F, StrainMeasure measure);

// Second Piola-Kirchhoff stress at F. `wave_modulus` (optional) receives the current p-wave
// modulus (lambda_t + 2 mu_t of the tangent), which sets the stable time step.
Mat3 second_piola_stress(const MaterialLaw& law, const Mat3& F, StrainMeasure measure, double* wave_modulus = nullptr);
// ... with C = F^T F already formed (the force pass forms it once per particle)
Mat3 second_piola_stress(const MaterialLaw& law, const Mat3& F, const Mat3& C, StrainMeasure measure, double* wave_modulus);

// Strain energy density W(F), J/m^3, for the models that have one (hookean, organ_hyperelastic);
// NaN for organ_paper, which is not hyperelastic.
double strain_energy_density(const MaterialLaw& law, const Mat3& F, StrainMeasure measure);

// Inversion-robust evaluation (Irving, Teran and Fedkiw 2004, "Invertible finite elements"). Write
// F = U diag(s) V^T with U, V rotations, so that s3 < 0 when F is inverted. Where every s_k is at
// least `clamp`, nothing changes. Otherwise the law is evaluated at Fc = U diag(max(s_k, clamp)) V^T,
// a deformation it is well defined at, and each clamped direction gets the extra first Piola stress
// M (s_k - clamp) u_k v_k^T, the linear continuation with the rest p-wave modulus M: it pushes the
// particle back out of compression, through det F = 0 and past it, for any law, whatever its
// tangent does in deep compression (the paper's eta turns negative there).
struct ClampedDeformation {
  bool clamped = false;  // false: F is used as it is, and the rest is unset
  Mat3 F = Mat3::Identity();       // Fc
  Mat3 extra_piola = Mat3::Zero();  // sum over clamped k of M (s_k - clamp) u_k v_k^T, Pa
};
ClampedDeformation clamp_deformation(const Mat3& F, double clamp, double rest_wave_modulus);

// First Piola stress P = F S at F, through the clamp above when `inversion_clamp` > 0. The wave
// modulus of a clamped F is at least the rest p-wave modulus (the continuation's slope).
Mat3 first_piola_stress(const MaterialLaw& law, const Mat3& F, StrainMeasure measure, double inversion_clamp,
                        double* wave_modulus = nullptr);
// ... with C = F^T F already formed
Mat3 first_piola_stress(const MaterialLaw& law, const Mat3& F, const Mat3& C, StrainMeasure measure, double inversion_clamp,
                        double* wave_modulus);

// Why a particle at F broke, when the law itself gave way rather than the time step: what to tell a
// user whose run blew up there. St.Venant-Kirchhoff past its compression peak (smallest stretch
// below 1/sqrt(3), or inverted), the paper's tensor where eta(tr eps) < 0. "" when the law still
// resists at F (or F is not finite): then the step is to blame.
std::string material_collapse(const MaterialLaw& law, const Mat3& F, StrainMeasure measure);

// The split integrator's view of a law (README Physics notes 7): the stiff volumetric part is a
// scalar function of one volume measure t of F, P_vol = pressure * dt/dF, integrated implicitly;
// the rest of the stress is integrated explicitly and sets the step.
//   hookean, organ_paper:  t = tr E (Green), dt/dF = F            (S_vol = pressure I)
//   organ_hyperelastic, neo_hookean, mooney_rivlin:
//                          t = J = det F,    dt/dF = cof F = J F^-T (S_vol = pressure J C^-1)
enum class VolumeMeasure { kGreenTrace, kJacobian };
VolumeMeasure volume_measure(const MaterialLaw& law);

struct SplitStress {
  Mat3 rest = Mat3::Zero();  // S - S_vol: the explicit part of the second Piola stress, Pa
  double pressure = 0.0;     // d U_vol / dt, Pa: P_vol = pressure * dt/dF
  double tangent = 0.0;      // d pressure / dt, Pa (positive for a stable law; floored)
  double rest_wave_modulus = 0.0;  // the explicit part's p-wave modulus, Pa (sets the split step)
};
SplitStress split_stress(const MaterialLaw& law, const Mat3& F, StrainMeasure measure);
// ... with C = F^T F already formed (the force pass forms it once per particle)
SplitStress split_stress(const MaterialLaw& law, const Mat3& F, const Mat3& C, StrainMeasure measure);

// split_stress of the organ_paper law with Green's strain for eight particles at once, one per lane
// of a vector (the real-time force pass: README "Benchmarks", stop 41). Lane k reads F[3r + c] = F(r, c) and
// its law's constants, and gets the first Piola stress of the explicit part P = F S_rest, the
// pressure, tangent and rest_wave_modulus of split_stress, and what the force pass checks: det F,
// |F|^2 and |E|^2. Lanes are independent, so a particle's result does not depend on its neighbours
// in the block; it equals split_stress to rounding (Materials.PaperLanesMatchSplitStress).
using Lanes8 = double __attribute__((vector_size(64)));
struct PaperSplitLanes {
  static constexpr int kWidth = 8;
  Lanes8 F[9] = {};
  Lanes8 l1 = {}, l2 = {}, l3 = {}, mu = {}, cap = {}, floor = {};  // the law's constants; floor of the tangent
  Lanes8 P[9] = {}, pressure = {}, tangent = {}, rest_wave_modulus = {}, det = {}, F_squared = {}, strain_squared = {};
  // lane k's inputs from a law and F
  void set(int k, const MaterialLaw& law, const Mat3& F);
};
void organ_paper_split_lanes(PaperSplitLanes& lanes);
// e^x in lanes: Cody-Waite reduction and a degree-13 Taylor polynomial, within 2 ulp of std::exp
// for |x| < 708 (Materials.ExpLanesMatchesStdExp); beyond, the clamped argument's value
Lanes8 exp_lanes(Lanes8 x);

// The volume measure t of F and dt/dF.
double volume_measure_value(VolumeMeasure kind, const Mat3& F);
Mat3 volume_measure_gradient(VolumeMeasure kind, const Mat3& F);

}  // namespace lapsph
