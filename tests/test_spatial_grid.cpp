// The one uniform grid (include/lapsph/engine/spatial_grid.h): its 27-cell query finds exactly the
// points a brute-force search finds, in a fixed order, and its memory stays O(n).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "lapsph/engine/spatial_grid.h"

namespace lapsph {
namespace {

// Deterministic points in a box of edge `size` (a linear congruential generator, no <random>
// distribution whose output may differ between standard libraries).
std::vector<Vec3> points(int n, double size, std::uint64_t seed = 12345) {
  std::vector<Vec3> out;
  auto next = [&] {
    seed = seed * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<double>(seed >> 11) / static_cast<double>(1ULL << 53);
  };
  for (int i = 0; i < n; ++i) {
    const double x = next(), y = next(), z = next();
    out.emplace_back(size * x, size * y, size * z);
  }
  return out;
}

std::vector<std::int32_t> brute_force(const std::vector<Vec3>& p, const Vec3& x, double r) {
  std::vector<std::int32_t> out;
  for (std::size_t j = 0; j < p.size(); ++j)
    if ((p[j] - x).norm() < r) out.push_back(static_cast<std::int32_t>(j));
  return out;
}

TEST(SpatialGrid, FindsExactlyThePointsWithinTheCellEdge) {
  const std::vector<Vec3> p = points(2000, 0.1);
  const double r = 0.007;
  SpatialGrid g;
  g.build(p, r);
  ASSERT_GE(g.cell, r);
  // queries at the points, between them and outside the box (a surface vertex beyond the particles)
  std::vector<Vec3> queries = points(300, 0.12, 99);
  for (Vec3& q : queries) q -= Vec3::Constant(0.01);
  queries.insert(queries.end(), p.begin(), p.begin() + 300);
  for (const Vec3& q : queries) {
    std::vector<std::int32_t> found;
    g.for_each_near(q, [&](std::int32_t j) {
      if ((p[j] - q).norm() < r) found.push_back(j);
    });
    std::sort(found.begin(), found.end());
    ASSERT_EQ(found, brute_force(p, q, r)) << "query at " << q.transpose();
  }
}

TEST(SpatialGrid, CellsListTheirPointsInIncreasingIndex) {
  const std::vector<Vec3> p = points(500, 0.05);
  SpatialGrid g;
  g.build(p, 0.004);
  ASSERT_EQ(g.start[0], 0);
  ASSERT_EQ(g.start[static_cast<std::size_t>(g.cells())], 500);
  for (std::int64_t c = 0; c < g.cells(); ++c)
    for (std::int32_t k = g.start[c]; k + 1 < g.start[c + 1]; ++k) {
      ASSERT_LT(g.particle[k], g.particle[k + 1]) << "cell " << c;
      ASSERT_EQ(g.cell_of[g.particle[k]], c);
    }
}

TEST(SpatialGrid, FarApartPointsCoarsenTheCellsAndStayCorrect) {
  std::vector<Vec3> p = points(100, 0.01);
  p.emplace_back(1000.0, -1000.0, 1000.0);  // one point a kilometre away
  SpatialGrid g;
  g.build(p, 0.001);
  EXPECT_LE(g.cells(), 8 * 101 + 4096) << "memory stays O(n)";
  EXPECT_GT(g.cell, 0.001);
  for (std::size_t i = 0; i < p.size(); i += 7) {
    std::vector<std::int32_t> found;
    g.for_each_near(p[i], [&](std::int32_t j) {
      if ((p[j] - p[i]).norm() < 0.001) found.push_back(j);
    });
    std::sort(found.begin(), found.end());
    EXPECT_EQ(found, brute_force(p, p[i], 0.001));
  }
}

TEST(SpatialGrid, ANonFinitePointLandsInCellZero) {
  std::vector<Vec3> p = points(50, 0.01);
  p.push_back(Vec3::Constant(std::numeric_limits<double>::quiet_NaN()));
  SpatialGrid g;
  g.build(p, 0.002);
  EXPECT_EQ(g.cell_of.back(), 0);
  EXPECT_LT(g.cells(), 1000) << "the NaN does not stretch the box";
}

TEST(SpatialGrid, CellsAroundACornerAndTheInterior) {
  std::vector<std::array<std::int64_t, 3>> seen;
  for_each_cell_around(0, 0, 0, {4, 4, 4}, [&](std::int64_t x, std::int64_t y, std::int64_t z) {
    seen.push_back({x, y, z});
  });
  EXPECT_EQ(seen.size(), 8u);
  seen.clear();
  for_each_cell_around(2, 2, 2, {4, 4, 4}, [&](std::int64_t x, std::int64_t y, std::int64_t z) {
    seen.push_back({x, y, z});
  });
  ASSERT_EQ(seen.size(), 27u);
  EXPECT_EQ(seen.front(), (std::array<std::int64_t, 3>{1, 1, 1}));
  EXPECT_EQ(seen[1], (std::array<std::int64_t, 3>{2, 1, 1})) << "x fastest";
  EXPECT_EQ(seen.back(), (std::array<std::int64_t, 3>{3, 3, 3}));
}

}  // namespace
}  // namespace lapsph
