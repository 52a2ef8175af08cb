// Organ surfaces: closed and consistently oriented outwards, enclosing the organ's voxel volume,
// and smoothed without shrinking.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <set>

#include "lapsph/organ/surface.h"

using namespace lapsph;

namespace {

const std::string kLabels = std::string(LAPSPH_SOURCE_DIR) + "/assets/data/totalseg/example_seg_fast_force_split.nii.gz";

// A voxelised ball of radius r voxels (1 mm voxels), with a general affine to exercise orientation.
Volume ball(double r, bool mirrored) {
  Volume v;
  const int n = static_cast<int>(2 * r + 6);
  v.dims = {n, n, n};
  v.linear = Mat3(Vec3(0.001, 0.001, mirrored ? -0.001 : 0.001).asDiagonal());
  v.origin = Vec3(0.01, -0.02, 0.03);
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i)
        v.values.push_back((Vec3(i, j, k) - Vec3::Constant(n / 2.0)).norm() <= r ? 1.0f : 0.0f);
  return v;
}

}  // namespace

TEST(Surface, ClosedOutwardAndEnclosingTheVoxels) {
  for (bool mirrored : {false, true}) {  // a left-handed voxel frame must not flip the normals
    Volume v = ball(8, mirrored);
    auto m = select_label(v, 1, "t.json", "x");
    ASSERT_TRUE(m.ok());
    TriangleMesh mesh = extract_surface(*m);
    const double enclosed = mesh.enclosed_volume();
    std::printf("  ball, %s frame: %zu triangles, open or flipped edges %lld, enclosed %.4g m^3 vs voxels %.4g m^3\n",
                mirrored ? "mirrored" : "right-handed", mesh.triangles.size(), static_cast<long long>(mesh.open_or_inconsistent_edges()),
                enclosed, m->volume_m3);
    EXPECT_EQ(mesh.open_or_inconsistent_edges(), 0);
    EXPECT_GT(enclosed, 0.0) << "normals point outwards";
    // the iso-1/2 surface cuts voxel corners and fills notches about equally: measured -0.5 % here
    EXPECT_NEAR(enclosed, m->volume_m3, 0.02 * m->volume_m3);
  }
}

// The blurred indicator (extract_surface's blur_voxels) removes the voxel staircase: on a voxelised
// ball of radius 12 voxels, the spread of the vertices' distances from the centre (the terraces'
// height) falls at least 2.5x below the binary surface's, while the mean radius stays within 0.1
// voxel of the ball's (the volume-keeping iso-level undoes the blur's sigma^2 / R = 0.08 voxel
// shrinkage) and the volume within 2 % of the ball's (measured +0.8 %; the voxel count itself is
// -1.2 % off it). The mesh stays closed and outward.
TEST(Surface, BlurredIndicatorRemovesTheVoxelStaircase) {
  Volume v = ball(12, false);
  auto m = select_label(v, 1, "t.json", "x");
  ASSERT_TRUE(m.ok());
  const int n = v.dims[0];
  const Vec3 centre = v.position(n / 2.0, n / 2.0, n / 2.0);
  auto radii = [&](const TriangleMesh& mesh, double& mean, double& spread) {
    mean = 0, spread = 0;
    for (const Vec3& x : mesh.vertices) mean += (x - centre).norm() / 0.001;
    mean /= static_cast<double>(mesh.vertices.size());
    for (const Vec3& x : mesh.vertices) spread += std::pow((x - centre).norm() / 0.001 - mean, 2);
    spread = std::sqrt(spread / static_cast<double>(mesh.vertices.size()));
  };
  const TriangleMesh binary = extract_surface(*m), blurred = extract_surface(*m, 1.0);
  double binary_mean, binary_spread, blurred_mean, blurred_spread;
  radii(binary, binary_mean, binary_spread);
  radii(blurred, blurred_mean, blurred_spread);
  std::printf("  radius (voxels): binary %.3f +- %.3f, blurred %.3f +- %.3f; volume %.4g vs voxels %.4g m^3\n", binary_mean, binary_spread,
              blurred_mean, blurred_spread, blurred.enclosed_volume(), m->volume_m3);
  EXPECT_EQ(blurred.open_or_inconsistent_edges(), 0);
  EXPECT_GT(blurred.enclosed_volume(), 0.0);
  EXPECT_LT(blurred_spread, binary_spread / 2.5);
  EXPECT_NEAR(blurred_mean, 12.0, 0.1);
  const double sphere = 4.0 / 3.0 * std::numbers::pi * std::pow(0.012, 3);
  EXPECT_NEAR(blurred.enclosed_volume(), sphere, 0.02 * sphere);
  EXPECT_EQ(extract_surface(*m, 0.0).vertices, binary.vertices) << "sigma 0 is the binary surface";
}

TEST(Surface, TaubinSmoothingChangesTheVolumeByUnderOnePercent) {
  auto v = read_nifti(kLabels);
  ASSERT_TRUE(v.ok());
  for (int label : {5, 2}) {
    auto m = select_label(*v, label, "t.json", "x");
    ASSERT_TRUE(m.ok());
    TriangleMesh mesh = extract_surface(*m);
    const double before = mesh.enclosed_volume();
    taubin_smooth(mesh, 10);
    const double after = mesh.enclosed_volume();
    std::printf("  label %d: %zu triangles, volume %.1f mL -> %.1f mL after Taubin (%+.2f %%), voxels %.1f mL\n", label, mesh.triangles.size(),
                before * 1e6, after * 1e6, 100 * (after / before - 1), m->volume_m3 * 1e6);
    EXPECT_EQ(mesh.open_or_inconsistent_edges(), 0) << "smoothing moves vertices, never the connectivity";
    EXPECT_LT(std::abs(after / before - 1), 0.01);
    EXPECT_NEAR(after, m->volume_m3, 0.02 * m->volume_m3);
  }
}

TEST(Surface, PlainLaplacianWouldShrink) {
  // the reason for Taubin: mu = 0 is Laplacian smoothing, which loses volume step after step
  Volume v = ball(8, false);
  auto m = select_label(v, 1, "t.json", "x");
  TriangleMesh laplace = extract_surface(*m), taubin = laplace;
  const double before = laplace.enclosed_volume();
  taubin_smooth(laplace, 10, 0.5, 0.0);
  taubin_smooth(taubin, 10);
  std::printf("  10 iterations: Laplacian %+.2f %%, Taubin %+.2f %%\n", 100 * (laplace.enclosed_volume() / before - 1),
              100 * (taubin.enclosed_volume() / before - 1));
  EXPECT_LT(laplace.enclosed_volume(), 0.97 * before);
  EXPECT_LT(std::abs(taubin.enclosed_volume() / before - 1), 0.01);
}

// Skinning (eq. 12) on the CT kidney: its smoothed surface bound to its particles.
#include "lapsph/engine/skinning.h"

namespace {

struct SkinnedKidney {
  TriangleMesh mesh;
  std::vector<Vec3> particles;
  SkinWeights weights;
};

SkinnedKidney skinned_kidney() {
  static auto v = read_nifti(kLabels);
  auto m = select_label(*v, 2, "t.json", "x");
  SkinnedKidney k;
  k.mesh = extract_surface(*m);
  taubin_smooth(k.mesh, 10);
  const double dx = 0.006;
  k.particles = sample_mask(*m, dx).points;
  k.weights = compute_skin_weights(k.mesh.vertices, k.particles, Kernel{KernelKind::kSpiky, 2 * dx});
  return k;
}

}  // namespace

TEST(Skinning, WeightsAreNormalisedAndNeverDivideByZero) {
  SkinnedKidney k = skinned_kidney();
  for (std::size_t v = 0; v + 1 < k.weights.begin.size(); ++v) {
    double sum = 0;
    for (std::int32_t a = k.weights.begin[v]; a < k.weights.begin[v + 1]; ++a) sum += k.weights.weight[a];
    ASSERT_NEAR(sum, 1.0, 1e-12);
  }
  // a vertex far from every particle falls back to the nearest ones
  SkinWeights far = compute_skin_weights({Vec3(1, 1, 1), k.particles[0]}, k.particles, Kernel{KernelKind::kSpiky, 0.012});
  EXPECT_EQ(far.fallback_vertices, 1);
  EXPECT_EQ(far.begin[1], 4);
  for (double x : far.weight) EXPECT_TRUE(std::isfinite(x));
  std::printf("  kidney: %zu vertices bound, %d by fallback\n", k.mesh.vertices.size(), k.weights.fallback_vertices);
}

// A rigid motion of the particles must move the surface rigidly; an affine one affinely. Order 1
// (with each particle's F) is exact to rounding, so 1e-12 m. Eq. 12 moves every vertex by the
// weighted mean particle displacement: exact for the translation, and for the rotation wrong by the
// rotation of the vertex's offset from its particles' weighted centre (up to about one spacing,
// 6 mm, here: so the error is bounded by angle * 6 mm).
TEST(Skinning, RigidAndAffineMotionMoveTheSurfaceAlike) {
  SkinnedKidney k = skinned_kidney();
  const Mat3 R = Eigen::AngleAxisd(0.3, Vec3(1, 2, 2).normalized()).toRotationMatrix();
  const Mat3 A = (Mat3() << 1.1, 0.05, 0, -0.02, 0.9, 0.03, 0.01, 0, 1.05).finished();
  const Vec3 t(0.01, -0.02, 0.005);
  for (const Mat3& M : {Mat3(Mat3::Identity()), R, A}) {
    std::vector<Vec3> moved;
    for (const Vec3& X : k.particles) moved.push_back(M * X + t);
    std::vector<Vec3> order0, order1;
    skin_vertices(k.weights, k.mesh.vertices, k.particles, moved, {}, order0);
    skin_vertices(k.weights, k.mesh.vertices, k.particles, moved, std::vector<Mat3>(k.particles.size(), M), order1);
    double e0 = 0, e1 = 0;
    for (std::size_t v = 0; v < k.mesh.vertices.size(); ++v) {
      const Vec3 exact = M * k.mesh.vertices[v] + t;
      e0 = std::max(e0, (order0[v] - exact).norm());
      e1 = std::max(e1, (order1[v] - exact).norm());
    }
    std::printf("  |M - I| = %.2f: max vertex error, eq. 12 %.2e m, order 1 %.2e m\n", (M - Mat3::Identity()).norm(), e0, e1);
    EXPECT_LT(e1, 1e-12);
    EXPECT_LT(e0, (M - Mat3::Identity()).norm() * 0.006 * 1.5 + 1e-12);
  }
}

// Decimation keeps the liver closed and outward, reaches the target, and keeps its shape: the
// enclosed volume and every vertex stay close to the smoothed full-resolution surface.
TEST(Surface, DecimationReachesTheTargetAndStaysWatertight) {
  auto v = read_nifti(kLabels);
  ASSERT_TRUE(v.ok());
  auto m = select_label(*v, 5, "t.json", "x");
  ASSERT_TRUE(m.ok());
  TriangleMesh full = extract_surface(*m);
  taubin_smooth(full, 10);
  const double full_volume = full.enclosed_volume();
  for (std::int64_t target : {20000LL, 5000LL, 1000LL}) {
    const TriangleMesh low = decimate(full, target);
    const double change = low.enclosed_volume() / full_volume - 1;
    // distance of each kept vertex to the nearest full-resolution vertex (a one-sided Hausdorff bound
    // up to the full mesh's own vertex spacing, about 1.5 mm here)
    double worst = 0.0;
    for (const Vec3& p : target <= 5000 ? low.vertices : std::vector<Vec3>{}) {  // (the costly check where it matters)
      double best = 1e9;
      for (const Vec3& q : full.vertices) best = std::min(best, (p - q).squaredNorm());
      worst = std::max(worst, std::sqrt(best));
    }
    std::printf("  liver %zu -> %zu triangles (target %lld): volume %+.3f %%, farthest vertex %.2f mm\n", full.triangles.size(),
                low.triangles.size(), static_cast<long long>(target), 100 * change, worst * 1e3);
    EXPECT_LE(static_cast<std::int64_t>(low.triangles.size()), target);
    EXPECT_GE(static_cast<std::int64_t>(low.triangles.size()), target - 2) << "each collapse removes two triangles";
    EXPECT_EQ(low.open_or_inconsistent_edges(), 0) << "watertight after decimation";
    EXPECT_GT(low.enclosed_volume(), 0.0) << "normals still point outwards";
    // tolerance: a 3 mm voxel liver of ~1.1 L, 1 % of it is a 0.3 mm layer over its surface
    EXPECT_LT(std::abs(change), 0.01);
    EXPECT_LT(worst, 3e-3) << "within one CT voxel (3 mm) of the full surface";
  }
  EXPECT_EQ(decimate(full, 5000).vertices, decimate(full, 5000).vertices) << "deterministic";
}

// A tetrahedron passes the link condition, but collapsing one of its edges would leave two
// coincident triangles of opposite orientation: closed by edge count, with no volume and no normal.
// Decimation keeps it whole, and the kidney decimated hard, from the binary or the blurred mask, has
// no such pair anywhere (the binary kidney had one at 5,000 and 300 triangles before this rule).
TEST(Surface, DecimationNeverCollapsesATetrahedron) {
  TriangleMesh tet;
  tet.vertices = {Vec3(0, 0, 0), Vec3(0.01, 0, 0), Vec3(0, 0.01, 0), Vec3(0, 0, 0.01)};
  tet.triangles = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  ASSERT_GT(tet.enclosed_volume(), 0.0);
  const TriangleMesh kept = decimate(tet, 2);
  EXPECT_EQ(kept.triangles.size(), 4u);
  EXPECT_NEAR(kept.enclosed_volume(), tet.enclosed_volume(), 1e-15);
  auto v = read_nifti(kLabels);
  ASSERT_TRUE(v.ok());
  auto m = select_label(*v, 2, "t.json", "x");
  ASSERT_TRUE(m.ok());
  for (double blur : {0.0, 1.0}) {
  TriangleMesh kidney = extract_surface(*m, blur);
  taubin_smooth(kidney, 40);
  for (std::int64_t target : {5000LL, 300LL}) {
    const TriangleMesh low = decimate(kidney, target);
    std::set<std::array<std::int32_t, 3>> seen;
    std::int64_t coincident = 0;
    for (auto t : low.triangles) {
      std::sort(t.begin(), t.end());
      coincident += !seen.insert(t).second;
    }
    EXPECT_EQ(coincident, 0) << "kidney at " << target << " triangles, blur " << blur;
    EXPECT_EQ(low.open_or_inconsistent_edges(), 0);
  }
  }
}
