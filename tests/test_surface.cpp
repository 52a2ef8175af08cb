// Organ surfaces: closed and consistently oriented outwards, enclosing the organ's voxel volume,
// and smoothed without shrinking.
#include <gtest/gtest.h>

#include <numbers>

#include "lapsph/surface.h"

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
