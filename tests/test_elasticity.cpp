// SPH elasticity patch tests (README Physics notes 5): affine fields, rigid rotation, objectivity, the
// rank-deficient guard, and the zero-energy mode that hourglass control suppresses.
#include <gtest/gtest.h>

#include <random>

#include <Eigen/Geometry>

#include "elastic_fixture.h"
#include "uniaxial.h"

using namespace lapsph;
using namespace lapsph::test;

namespace {

const Mat3 kA = (Mat3() << 0.03, 0.01, -0.02, 0.015, -0.025, 0.01, -0.01, 0.02, 0.04).finished();

double max_force(const Scratch& w, const std::vector<int>& which) {
  double f = 0;
  for (int i : which) f = std::max(f, w.force[i].norm());
  return f;
}

// A force scale for "zero": E |A| V / dx, the force one particle's stress would exert.
double force_scale(const Model& m) { return 10000 * kA.norm() * m.volume[0] / m.bodies[0].spacing; }

}  // namespace

// With the correction every particle with a full-rank neighbourhood reproduces grad u = A exactly
// (to rounding), surface particles included; particles two supports deep feel no net force.
TEST(PatchTest, AffineFieldIsReproducedExactlyWithCorrection) {
  Block b = make_block(12, 12, 12, 0.01, kSoft);
  Scratch w = forces_at(b.model, affine(b.model, Mat3::Identity() + kA));
  double worst = 0;
  for (int i = 0; i < b.model.particle_count(); ++i)
    worst = std::max(worst, (w.deformation[i] - (Mat3::Identity() + kA)).norm());
  const auto deep = interior(b.model, 0.06, 0.06, 0.06, 0.04);
  ASSERT_GE(deep.size(), 27u);
  std::printf("  corrected: max |F - (I + A)| = %.2e over all %d particles; max interior force / scale = %.2e\n", worst,
              b.model.particle_count(), max_force(w, deep) / force_scale(b.model));
  EXPECT_LT(worst, 1e-12);
  EXPECT_LT(max_force(w, deep), 1e-10 * force_scale(b.model));
}

// The quadratic correction reads the gradient of quadratic fields exactly, at surface particles as
// well (the linear correction misses it by O(h) there), and keeps affine fields exact. A field
// u = A X + (X^T H_k X)/2 per component k has grad u = A + [H_k X]_k; with the linear correction the
// worst particle is off by about H h.
TEST(PatchTest, QuadraticCorrectionReadsQuadraticFieldsAtTheSurface) {
  auto worst_error = [](const std::string& elasticity, bool quadratic_field) {
    Block b = make_block(8, 8, 8, 0.01, kSoft, elasticity);
    // mixed terms only (bending's u_x = -k x z is one): a face's neighbours lie on two layers, on
    // which z^2 is a linear field, so a face cannot read d2u/dz2 and the correction leaves it out
    const Mat3 H[3] = {(Mat3() << 0, 1, 0, 1, 0, 3, 0, 3, 0).finished(), (Mat3() << 0, 0, 2, 0, 0, 1, 2, 1, 0).finished(),
                       (Mat3() << 0, 1, 1, 1, 0, -2, 1, -2, 0).finished()};
    std::vector<Vec3> x;
    for (const Vec3& X : b.model.rest_position) {
      Vec3 u = kA * X;
      if (quadratic_field)
        for (int k = 0; k < 3; ++k) u[k] += 0.5 * X.dot(H[k] * X);
      x.push_back(X + u);
    }
    Scratch w = forces_at(b.model, x);
    double worst = 0;
    for (int i = 0; i < b.model.particle_count(); ++i) {
      if (b.model.elastic.rank[i] < 3) continue;
      const Vec3& X = b.model.rest_position[i];
      Mat3 grad = kA;
      if (quadratic_field)
        for (int k = 0; k < 3; ++k) grad.row(k) += (H[k] * X).transpose();
      worst = std::max(worst, (w.deformation[i] - Mat3::Identity() - grad).norm());
    }
    return worst;
  };
  const double linear_affine = worst_error(R"({"correction": "linear"})", false);
  const double quad_affine = worst_error(R"({"correction": "quadratic"})", false);
  const double linear_quadratic = worst_error(R"({"correction": "linear"})", true);
  const double quad_quadratic = worst_error(R"({"correction": "quadratic"})", true);
  std::printf("  affine field: worst |F - I - grad u| %.1e linear, %.1e quadratic; quadratic field: %.1e linear, %.1e quadratic\n",
              linear_affine, quad_affine, linear_quadratic, quad_quadratic);
  EXPECT_LT(quad_affine, 1e-12);
  EXPECT_GT(linear_quadratic, 1e-3) << "the linear correction misses the quadratic part at the surface (H h is about 0.03)";
  EXPECT_LT(quad_quadratic, 1e-10);
}

// Without it, the spiky kernel at h = 2 dx misses grad u (README Physics notes 3: about 0.77 A in the interior
// with the paper's kernel-sum volumes, much worse at surfaces): why the correction is on by default.
// The lattice sum of the spiky kernel is 1.236 (test_kernels), so kernel-sum volumes are dx^3 / 1.236
// and the interior ratio is that of lattice volumes (0.956) over 1.236: 0.773.
TEST(PatchTest, UncorrectedSpikyKernelIsInconsistent) {
  for (const char* volumes : {"kernel_sum", "lattice"}) {
    Block b = make_block(12, 12, 12, 0.01, kSoft, std::string(R"({"correction": false, "volumes": ")") + volumes + "\"}");
    Scratch w = forces_at(b.model, affine(b.model, Mat3::Identity() + kA));
    const auto deep = interior(b.model, 0.06, 0.06, 0.06, 0.04);
    const double ratio = (w.deformation[deep[0]] - Mat3::Identity()).norm() / kA.norm();
    double surface = 1e9;
    for (int k = 0; k < b.model.particle_count(); ++k)
      surface = std::min(surface, (w.deformation[k] - Mat3::Identity()).norm() / kA.norm());
    std::printf("  uncorrected, %s volumes: interior |grad u| / |A| = %.3f, worst surface particle %.3f\n", volumes, ratio, surface);
    EXPECT_NEAR(ratio, std::string(volumes) == "lattice" ? 0.956 : 0.773, 0.005);
    EXPECT_LT(surface, 0.5);
  }
}

// The precomputed pair gradients d_ij = V_j grad W(X_i - X_j) (eq. 7): every pair is stored both
// ways, with d_ij / V_j = -d_ji / V_i (the kernel's gradient is odd), to rounding, with the
// linear correction on or off (it is applied per particle, L_i, not folded into d_ij), whatever the
// volumes. (The quadratic correction, the default, folds its fit into d_ij: Physics notes 9.)
TEST(PatchTest, PrecomputedPairGradientsAreStoredBothWaysAndAntisymmetric) {
  for (const char* settings : {R"({"correction": false, "volumes": "kernel_sum"})", R"({"correction": "linear"})"}) {
    Block b = make_block(6, 5, 4, 0.01, kSoft, settings);
    const ElasticModel& e = b.model.elastic;
    double worst = 0, scale = 0;
    std::size_t pairs = 0;
    for (int i = 0; i < b.model.particle_count(); ++i)
      for (std::int32_t a = e.neighbor_begin[i]; a < e.neighbor_begin[i + 1]; ++a) {
        const std::int32_t j = e.neighbor[a];
        std::int32_t back = -1;
        for (std::int32_t c = e.neighbor_begin[j]; c < e.neighbor_begin[j + 1]; ++c)
          if (e.neighbor[c] == i) back = c;
        ASSERT_GE(back, 0) << "pair " << i << "-" << j << " is stored one way only";
        worst = std::max(worst, (e.vgrad[a] / e.volume[j] + e.vgrad[back] / e.volume[i]).norm());
        scale = std::max(scale, e.vgrad[a].norm() / e.volume[j]);
        ++pairs;
      }
    ASSERT_GT(pairs, 1000u);
    EXPECT_LT(worst, 1e-12 * scale) << settings;
  }
}

TEST(PatchTest, RigidRotationGivesZeroStrainAndZeroForce) {
  Block b = make_block(8, 6, 5, 0.01, kSoft);
  const Mat3 R = Eigen::AngleAxisd(std::numbers::pi / 2, Vec3(0, 0, 1)).toRotationMatrix();
  for (const char* measure : {"green", "paper"}) {
    Block bm = make_block(8, 6, 5, 0.01, kSoft, std::string(R"({"strain": ")") + measure + "\"}");
    Scratch w = forces_at(bm.model, affine(bm.model, R, Vec3(0.3, -0.1, 0.2)));
    double strain_max = 0, force_max = 0;
    for (int i = 0; i < bm.model.particle_count(); ++i) {
      strain_max = std::max(strain_max, strain(w.deformation[i], bm.scene.elasticity.strain).norm());
      force_max = std::max(force_max, w.force[i].norm());
    }
    std::printf("  90 degree rotation, %s strain: max |eps| = %.2e, max |f| = %.2e N\n", measure, strain_max, force_max);
    EXPECT_LT(strain_max, 1e-13);
    EXPECT_LT(force_max, 1e-12 * force_scale(bm.model));
  }
}

// Objectivity: forces at R F equal R times forces at F. Green strain passes; the paper's strain as
// printed (grad u grad u^T instead of grad u^T grad u) rotates with the body and fails.
TEST(PatchTest, RotationPlusStretchIsObjectiveWithGreenStrainOnly) {
  const Mat3 U = (Mat3() << 1.1, 0.02, 0, 0.02, 0.95, 0.01, 0, 0.01, 1.05).finished();
  const Mat3 R = Eigen::AngleAxisd(0.7, Vec3(1, 2, 3).normalized()).toRotationMatrix();
  for (const char* measure : {"green", "paper"}) {
    Block b = make_block(8, 6, 5, 0.01, kSoft, std::string(R"({"strain": ")") + measure + "\"}");
    Scratch a = forces_at(b.model, affine(b.model, U));
    Scratch r = forces_at(b.model, affine(b.model, R * U));
    double diff = 0, norm = 0;
    for (int i = 0; i < b.model.particle_count(); ++i)
      diff = std::max(diff, (r.force[i] - R * a.force[i]).norm()), norm = std::max(norm, a.force[i].norm());
    std::printf("  %s strain: max |f(RU) - R f(U)| / max |f| = %.2e\n", measure, diff / norm);
    if (std::string(measure) == "green") EXPECT_LT(diff, 1e-10 * norm);
    else EXPECT_GT(diff, 1e-2 * norm) << "the printed eq. 5 is not objective";
  }
}

// A one-particle-thick plate has rank-2 neighbourhoods: the guard keeps F = I across the thickness
// while in-plane stretch is still seen.
TEST(PatchTest, ThinPartsAreGuardedNotInvented) {
  Block b = make_block(10, 10, 1, 0.01, kSoft);
  for (auto r : b.model.elastic.rank) EXPECT_EQ(r, 2);
  Mat3 stretch = Mat3::Identity();
  stretch(0, 0) = 1.02;
  Scratch w = forces_at(b.model, affine(b.model, stretch));
  for (int i = 0; i < b.model.particle_count(); ++i) {
    EXPECT_NEAR(w.deformation[i](0, 0), 1.02, 1e-12);
    EXPECT_NEAR(w.deformation[i](2, 2), 1.0, 1e-12) << "no phantom strain through the thickness";
    EXPECT_TRUE(w.force[i].allFinite());
  }
}

TEST(PatchTest, LoneAndPairedParticlesStayFinite) {
  Block one = make_block(1, 1, 1, 0.01, kSoft);
  EXPECT_EQ(one.model.particle_count(), 1);
  Scratch w1 = forces_at(one.model, {Vec3(0.001, 0, 0)});
  EXPECT_EQ(w1.deformation[0], Mat3::Identity());
  EXPECT_EQ(w1.force[0], Vec3::Zero());
  Block two = make_block(2, 1, 1, 0.01, kSoft);
  ASSERT_EQ(two.model.particle_count(), 2);
  std::vector<Vec3> x = two.model.rest_position;
  x[1].x() += 0.001;  // stretch the pair by 10 %
  Scratch w2 = forces_at(two.model, x);
  EXPECT_GT(w2.force[1].x() * -1, 0.0) << "pulls back";
  EXPECT_NEAR(w2.force[0].x(), -w2.force[1].x(), 1e-15) << "equal and opposite";
  EXPECT_NEAR(w2.deformation[0](1, 1), 1.0, 1e-15);
}

// XSPH (paper Sec. 3.1, ref. [4]): the drift moves each particle with v^_i = v_i + eps sum_j V_j
// W(|X_i - X_j|) (v_j - v_i). Checked against that sum over every pair within the support, from the
// kernel and the volumes (not the stored V_j W_ij): a random velocity field moves by dt v^ to
// rounding, a uniform one is left alone, and the smoothing lowers the field's spread about its mean.
TEST(Xsph, TheDriftMovesWithTheKernelSmoothedVelocity) {
  Block b = make_block(5, 4, 3, 0.01, kSoft, R"({"xsph": 0.5})");
  const Model& m = b.model;
  const double eps = 0.5, dt = 1e-3;
  const std::int32_t n = m.particle_count();
  ASSERT_EQ(m.elastic.settings.xsph, eps);
  const Kernel& k = m.elastic.kernel[0];
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-0.1, 0.1);
  State s = still_at(m.rest_position);
  for (Vec3& v : s.velocity) v = Vec3(u(rng), u(rng), u(rng));
  Scratch w = make_scratch(m);
  ThreadPool pool(2);
  const State before = s;
  drift(m, dt, s, w, pool);
  double spread = 0.0, spread_smoothed = 0.0;
  Vec3 mean = Vec3::Zero();
  for (const Vec3& v : before.velocity) mean += v / n;
  for (std::int32_t i = 0; i < n; ++i) {
    Vec3 smoothed = before.velocity[i];
    for (std::int32_t j = 0; j < n; ++j) {
      const double r = (m.rest_position[i] - m.rest_position[j]).norm();
      if (j != i && r < k.h) smoothed += eps * m.elastic.volume[j] * k.value(r) * (before.velocity[j] - before.velocity[i]);
    }
    ASSERT_LT((s.position[i] - (before.position[i] + dt * smoothed)).norm(), 1e-15) << "particle " << i;
    spread += (before.velocity[i] - mean).squaredNorm();
    spread_smoothed += (smoothed - mean).squaredNorm();
  }
  std::printf("  XSPH eps = 0.5: velocity spread about the mean x%.3f\n", std::sqrt(spread_smoothed / spread));
  EXPECT_LT(spread_smoothed, 0.8 * spread) << "the smoothing smooths";

  State uniform = still_at(m.rest_position);
  for (Vec3& v : uniform.velocity) v = Vec3(0.01, -0.02, 0.03);
  drift(m, dt, uniform, w, pool);
  for (std::int32_t i = 0; i < n; ++i)
    ASSERT_LT((uniform.position[i] - (m.rest_position[i] + dt * Vec3(0.01, -0.02, 0.03))).norm(), 1e-18) << "particle " << i;
}

// The checkerboard u_i = d (-1)^(i+j+k) e_z has grad u = 0 wherever the neighbourhood is symmetric,
// so the linear-corrected elastic force cannot see it; hourglass control resists it at every
// interior particle. The accurate mode (the default: quadratic correction, second-order quadrature)
// sees it without the penalty: the quadratic fit reads its curvature, whose energy the quadrature counts.
TEST(Hourglass, CheckerboardIsAZeroEnergyModeThatThePenaltyResists) {
  const double dx = 0.01, d = 1e-4;
  auto checkerboard = [&](const Model& m) {
    std::vector<Vec3> x = m.rest_position;
    for (int i = 0; i < m.particle_count(); ++i) {
      const Vec3 c = (m.rest_position[i] / dx - Vec3::Constant(0.5)).array().round();
      const int parity = static_cast<int>(std::abs(c.x() + c.y() + c.z())) % 2;
      x[i].z() += parity ? d : -d;
    }
    return x;
  };
  Block plain = make_block(10, 10, 10, dx, kSoft, R"({"correction": "linear"})");
  Block guarded = make_block(10, 10, 10, dx, kSoft, R"({"correction": "linear", "hourglass": 0.5})");
  Block accurate = make_block(10, 10, 10, dx, kSoft);
  ASSERT_TRUE(accurate.model.elastic.settings.second_order_quadrature);
  const auto deep = interior(plain.model, 0.05, 0.05, 0.05, 0.03);
  ASSERT_FALSE(deep.empty());
  Scratch w0 = forces_at(plain.model, checkerboard(plain.model));
  Scratch w1 = forces_at(guarded.model, checkerboard(guarded.model));
  Scratch w2 = forces_at(accurate.model, checkerboard(accurate.model));
  const std::vector<Vec3> x = checkerboard(plain.model);
  double elastic = 0, penalty = 1e300, seen = 1e300, weakest = 1e300;
  for (int i : deep) {
    elastic = std::max(elastic, w0.force[i].norm());
    const Vec3 u = x[i] - plain.model.rest_position[i];
    penalty = std::min(penalty, -w1.force[i].dot(u) / (u.norm() * w1.force[i].norm()));
    seen = std::min(seen, -w2.force[i].dot(u) / (u.norm() * w2.force[i].norm()));
    weakest = std::min(weakest, w2.force[i].norm());
  }
  const double scale = 10000 * (d / dx) * plain.model.volume[0] / dx;
  std::printf("  checkerboard: interior elastic force %.2e of scale; with hourglass control every interior force opposes u (min cos %.3f); "
              "in the accurate mode, without it, the weakest interior force %.2e of scale (min cos %.3f)\n",
              elastic / scale, penalty, weakest / scale, seen);
  EXPECT_LT(elastic, 1e-10 * scale) << "invisible to the SPH elastic force";
  EXPECT_GT(penalty, 0.99) << "the penalty restores it";
  EXPECT_GT(weakest, 1e-2 * scale) << "the accurate mode sees it";
  EXPECT_GT(seen, 0.99) << "and restores it";
}

TEST(Hourglass, AffineFieldIsNotPenalised) {
  Block b = make_block(10, 10, 10, 0.01, kSoft, R"({"hourglass": 0.5})");
  Block plain = make_block(10, 10, 10, 0.01, kSoft);
  Scratch a = forces_at(b.model, affine(b.model, Mat3::Identity() + kA));
  Scratch p = forces_at(plain.model, affine(plain.model, Mat3::Identity() + kA));
  for (int i = 0; i < b.model.particle_count(); ++i) EXPECT_LT((a.force[i] - p.force[i]).norm(), 1e-10 * force_scale(b.model));
}

// Uniaxial stress of an SPH cube with the paper's liver law (README Physics notes 5): the cube is given
// the affine uniaxial state (axial stretch a, lateral stretch t with S22 = S33 = 0 from the law);
// the pair forces between its two halves are the traction across the mid-plane, so their sum over
// the +x half is -P11 A and over the +y half is 0. With the correction this flux is exact for an
// affine state (measured: to 1e-13), so the bound is the table's own rounding: 4 significant figures.
TEST(UniaxialCube, LiverTractionMatchesTheTable) {
  const double dx = 0.005, n = 12, side = n * dx;
  Block b = make_block(12, 12, 12, dx, R"({"model": "organ_paper", "preset": "liver"})");
  const MaterialLaw& law = b.model.elastic.laws[0];
  const auto& strain_of = kLiverStrain;
  const auto& table = kLiverP11;
  for (int k = 0; k < 6; ++k) {
    Scratch w = forces_at(b.model, affine(b.model, uniaxial(law, 1 + strain_of[k]).F));
    Vec3 right = Vec3::Zero(), top = Vec3::Zero();
    for (int i = 0; i < b.model.particle_count(); ++i) {
      if (b.model.rest_position[i].x() > 0) right += w.force[i];
      if (b.model.rest_position[i].y() > 0) top += w.force[i];
    }
    const double P11 = -right.x() / (side * side);  // nominal stress: force per reference area
    std::printf("  SPH cube, liver, %+.0f %%: P11 = %.1f Pa (table %.0f), lateral traction %.2e of axial\n", 100 * strain_of[k], P11,
                table[k], std::abs(top.y() / right.x()));
    EXPECT_NEAR(P11, table[k], std::max(1.0, 1e-3 * std::abs(table[k])));
    EXPECT_LT(std::abs(top.y()), 1e-9 * std::abs(right.x()));
  }
}

// The named laws on the same SPH cube, in tension and compression: the traction across the mid-plane
// of the affine uniaxial state is the law's P11 to 1e-6 (the flux is exact for an affine state, as
// above), and the law's P11 is its closed form (test_materials), so the SPH cube carries it too.
TEST(UniaxialCube, NamedLawsCarryTheirUniaxialStress) {
  const double dx = 0.005, side = 12 * dx;
  for (const std::string& law_text : {std::string(R"({"model": "neo_hookean", "youngs_modulus": 10000, "poisson_ratio": 0.49, "density": 1000})"),
                                     std::string(R"({"model": "mooney_rivlin", "c10": 2000, "c01": 500, "bulk_modulus": 250000, "density": 1000})"),
                                     std::string(R"({"model": "st_venant_kirchhoff", "youngs_modulus": 10000, "poisson_ratio": 0.3, "density": 1000})")}) {
    Block b = make_block(12, 12, 12, dx, law_text);
    const MaterialLaw& law = b.model.elastic.laws[0];
    for (double a : {0.85, 1.15}) {
      const Uniaxial u = uniaxial(law, a);
      Scratch w = forces_at(b.model, affine(b.model, u.F));
      Vec3 right = Vec3::Zero();
      for (int i = 0; i < b.model.particle_count(); ++i)
        if (b.model.rest_position[i].x() > 0) right += w.force[i];
      const double P11 = -right.x() / (side * side);
      EXPECT_NEAR(P11, u.P11, 1e-6 * std::abs(u.P11)) << law_text << " at a = " << a;
    }
  }
}
