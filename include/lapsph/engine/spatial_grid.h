// The one uniform spatial grid (paper Sec. 4, Fig. 4): cubic cells of edge `cell` over the box
// around a set of points, filled by a counting sort (count per cell, prefix sum, scatter in point
// order). Cell c holds the points point[start[c] .. start[c + 1]), in increasing index, so a query
// visits its neighbours in a fixed order and every sum over them is reproducible.
//
// Its users: the contact grid, rebuilt every substep over the organ particles; the rest neighbours
// of the SPH precompute; the skin weights from surface vertices to particles. The arrays only grow,
// so a grid rebuilt every substep allocates nothing once it has reached its largest size.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "lapsph/engine/types.h"

namespace lapsph {

// Calls f(x, y, z) for each cell of the 3 x 3 x 3 block around (cx, cy, cz) that lies inside a grid
// of `dims` cells, z slowest and x fastest.
template <class F>
void for_each_cell_around(std::int64_t cx, std::int64_t cy, std::int64_t cz, const std::array<std::int64_t, 3>& dims,
                          F&& f) {
  for (std::int64_t z = std::max<std::int64_t>(0, cz - 1); z <= std::min(dims[2] - 1, cz + 1); ++z)
    for (std::int64_t y = std::max<std::int64_t>(0, cy - 1); y <= std::min(dims[1] - 1, cy + 1); ++y)
      for (std::int64_t x = std::max<std::int64_t>(0, cx - 1); x <= std::min(dims[0] - 1, cx + 1); ++x) f(x, y, z);
}

struct SpatialGrid {
  Vec3 lo = Vec3::Zero();  // m, the corner of cell (0, 0, 0)
  double cell = 0.0;       // m, cell edge
  double inverse_cell = 0.0;  // 1 / cell: a cell coordinate is a multiply (a division is the sort's cost)
  std::array<int, 3> dims{0, 0, 0};
  std::vector<std::int32_t> start;     // (cells + 1)
  std::vector<std::int32_t> particle;  // (n) point indices sorted by cell
  std::vector<std::int32_t> cell_of;   // (n) each point's cell

  std::int64_t cells() const { return static_cast<std::int64_t>(dims[0]) * dims[1] * dims[2]; }

  // Sorts `points` into cells of edge `min_cell` over their box, with one empty cell of margin on
  // every side. A grid that would have more than 8 cells per point (+ 4096) doubles its edge until
  // it has not, which keeps memory O(n) when points are far apart. The sizing is done in doubles, so
  // a point flung far away (a blow-up the next force pass reports) cannot overflow the cell count;
  // non-finite points are left out of the box and land in cell 0.
  void build(std::span<const Vec3> points, double min_cell);

  // The cell coordinate of x along `axis`, clamped into the grid (a non-finite x gives cell 0).
  int coord(const Vec3& x, int axis) const {
    const double q = (x[axis] - lo[axis]) * inverse_cell;
    if (!(q >= 0.0)) return 0;
    return q >= dims[axis] ? dims[axis] - 1 : static_cast<int>(q);
  }
  bool inside(const Vec3& x, double margin) const {
    for (int a = 0; a < 3; ++a)
      if (x[a] < lo[a] - margin || x[a] > lo[a] + dims[a] * cell + margin) return false;
    return true;
  }
  // Calls f(j) for every point j in the 27 cells around x (x clamped into the grid). With a cell
  // edge of at least r this finds every point within r of x.
  template <class F>
  void for_each_near(const Vec3& x, F&& f) const {
    const int cx = coord(x, 0), cy = coord(x, 1), cz = coord(x, 2);
    for (int z = std::max(0, cz - 1); z <= std::min(dims[2] - 1, cz + 1); ++z)
      for (int y = std::max(0, cy - 1); y <= std::min(dims[1] - 1, cy + 1); ++y) {
        // the three cells of a row are contiguous in `particle`
        const std::int64_t row = (static_cast<std::int64_t>(z) * dims[1] + y) * dims[0];
        const std::int64_t c0 = row + std::max(0, cx - 1), c1 = row + std::min(dims[0] - 1, cx + 1);
        for (std::int32_t k = start[c0]; k < start[c1 + 1]; ++k) f(particle[k]);
      }
  }
};

}  // namespace lapsph
