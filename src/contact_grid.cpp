// Stage: uniform grid (paper Sec. 4). (state.position) => (scratch.contact.grid)
// N = L / h cells per axis over the box around the particles, h the contact search radius; each
// substep is one counting sort: count per cell, prefix sum, scatter. No allocation once the arrays
// have reached their largest size. A grid that would hold more than 8 cells per particle (bodies
// far apart) doubles its cell edge until it does not, which keeps memory O(n).
#include <algorithm>
#include <cmath>

#include "lapsph/step.h"

namespace lapsph {

void build_grid(const Model& m, const State& s, UniformGrid& g) {
  const std::int32_t n = m.particle_count();
  Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (std::int32_t i = 0; i < n; ++i)
    if (s.position[i].allFinite()) lo = lo.cwiseMin(s.position[i]), hi = hi.cwiseMax(s.position[i]);
  if (!(lo.allFinite() && hi.allFinite())) lo = hi = Vec3::Zero();  // nothing finite: one cell (the step reports the NaN)
  g.cell = m.contact.cell;
  const std::int64_t budget = 8 * static_cast<std::int64_t>(n) + 4096;
  // sized in doubles first: a particle flung far away (a blow-up the next force pass reports)
  // must not overflow the cell count
  auto cells_at = [&](double cell) {
    double c = 1.0;
    for (int a = 0; a < 3; ++a) c *= std::floor((hi[a] - lo[a]) / cell) + 3.0;
    return c;
  };
  while (cells_at(g.cell) > static_cast<double>(budget)) g.cell *= 2.0;
  g.lo = lo - Vec3::Constant(g.cell);
  for (int a = 0; a < 3; ++a) g.dims[a] = static_cast<int>(std::floor((hi[a] - lo[a]) / g.cell)) + 3;
  const std::int64_t cells = g.cells();
  if (static_cast<std::int64_t>(g.start.size()) < cells + 1) g.start.resize(static_cast<std::size_t>(cells + 1));
  g.particle.resize(static_cast<std::size_t>(n));
  g.cell_of.resize(static_cast<std::size_t>(n));
  std::fill(g.start.begin(), g.start.begin() + cells + 1, 0);
  for (std::int32_t i = 0; i < n; ++i) {
    const Vec3& x = s.position[i];
    const std::int32_t c = static_cast<std::int32_t>((static_cast<std::int64_t>(g.coord(x, 2)) * g.dims[1] + g.coord(x, 1)) * g.dims[0] + g.coord(x, 0));
    g.cell_of[i] = c;
    ++g.start[c + 1];
  }
  for (std::int64_t c = 0; c < cells; ++c) g.start[c + 1] += g.start[c];
  // scatter in particle order, so each cell lists its particles in increasing index (deterministic)
  for (std::int32_t i = 0; i < n; ++i) g.particle[g.start[g.cell_of[i]]++] = i;
  for (std::int64_t c = cells; c > 0; --c) g.start[c] = g.start[c - 1];
  g.start[0] = 0;
}

}  // namespace lapsph
