// The uniform grid's counting sort (see include/lapsph/engine/spatial_grid.h).
#include "lapsph/engine/spatial_grid.h"

#include <cmath>
#include <limits>

namespace lapsph {

void SpatialGrid::build(std::span<const Vec3> points, double min_cell) {
  const auto n = static_cast<std::int32_t>(points.size());
  Vec3 box_lo = Vec3::Constant(std::numeric_limits<double>::infinity()), box_hi = -box_lo;
  for (const Vec3& x : points)
    if (x.allFinite()) box_lo = box_lo.cwiseMin(x), box_hi = box_hi.cwiseMax(x);
  if (!(box_lo.allFinite() && box_hi.allFinite())) box_lo = box_hi = Vec3::Zero();  // nothing finite: one cell
  cell = min_cell;
  const std::int64_t budget = 8 * static_cast<std::int64_t>(n) + 4096;
  auto cells_at = [&](double edge) {
    double c = 1.0;
    for (int a = 0; a < 3; ++a) c *= std::floor((box_hi[a] - box_lo[a]) / edge) + 3.0;
    return c;
  };
  while (cells_at(cell) > static_cast<double>(budget)) cell *= 2.0;
  inverse_cell = 1.0 / cell;
  lo = box_lo - Vec3::Constant(cell);
  for (int a = 0; a < 3; ++a) dims[a] = static_cast<int>(std::floor((box_hi[a] - box_lo[a]) / cell)) + 3;
  const std::int64_t count = cells();
  if (static_cast<std::int64_t>(start.size()) < count + 1) start.resize(static_cast<std::size_t>(count + 1));
  particle.resize(static_cast<std::size_t>(n));
  cell_of.resize(static_cast<std::size_t>(n));
  std::fill(start.begin(), start.begin() + count + 1, 0);
  for (std::int32_t i = 0; i < n; ++i) {
    const Vec3& x = points[static_cast<std::size_t>(i)];
    const auto c = static_cast<std::int32_t>(
        (static_cast<std::int64_t>(coord(x, 2)) * dims[1] + coord(x, 1)) * dims[0] + coord(x, 0));
    cell_of[i] = c;
    ++start[c];
  }
  for (std::int64_t c = 0; c < count; ++c) start[c + 1] += start[c];  // start[c]: the end of cell c
  // scatter from the last point back, each into the last free slot of its cell: each cell lists
  // its points in increasing index (deterministic), and start[c] ends at the cell's beginning
  for (std::int32_t i = n - 1; i >= 0; --i) particle[--start[cell_of[i]]] = i;
}

}  // namespace lapsph
