// Particle sampling of an organ mask (paper Sec. 2: particles at several levels of detail).
//
// Uniform: a cubic lattice of spacing H over the organ's bounds. Each cell's coverage f (the
// fraction inside the mask) is estimated at sub-voxel resolution; a cell with f >= 1/2 becomes a
// particle of volume f H^3, and a cell with 0 < f < 1/2 gives its volume to the best-covered
// particle among its 26 neighbours, so the volumes sum to the mask's.
//
// Near-surface refinement: the same lattice, but every cell that is not deep inside (fully covered,
// with 26 fully covered neighbours) is split into 2 x 2 x 2 children of spacing H/2, which are
// sampled by the same rule at the fine level. A deep cell is one particle standing for its eight
// children, so the volumes still sum to the mask's, and the surface layer, where contact and
// display need detail, has eight times the particle density.
#include <Eigen/LU>
#include <algorithm>
#include <cmath>

#include "lapsph/engine/spatial_grid.h"
#include "lapsph/organ/volume.h"

namespace lapsph {

MaskSample sample_mask(const OrganMask& mask, double spacing, bool refine_near_surface, const std::optional<Vec3>& anchor) {
  const Volume& v = *mask.volume;
  const Mat3 to_index = v.linear.inverse();
  auto inside = [&](const Vec3& p) {
    const Vec3 f = to_index * (p - v.origin);
    const std::int64_t i = std::llround(f.x()), j = std::llround(f.y()), k = std::llround(f.z());
    if (i < 0 || j < 0 || k < 0 || i >= v.dims[0] || j >= v.dims[1] || k >= v.dims[2]) return false;
    return mask.inside[static_cast<std::size_t>(v.index(i, j, k))] != 0;
  };
  // the coarse lattice over the organ's bounds
  long long m[3];
  Vec3 first;
  const double margin = v.spacing().maxCoeff();  // the inside voxels reach past their centres
  for (int a = 0; a < 3; ++a) {
    if (anchor) {  // cell faces on the anchor's planes: centres at anchor + (k + 1/2) spacing
      first[a] = (*anchor)[a] + (std::floor((mask.lo[a] - margin - (*anchor)[a]) / spacing) + 0.5) * spacing;
      m[a] = static_cast<long long>(std::ceil((mask.hi[a] + margin - first[a]) / spacing)) + 1;
    } else {
      m[a] = std::max(1LL, std::llround((mask.hi[a] - mask.lo[a]) / spacing) + 1);
      first[a] = 0.5 * (mask.lo[a] + mask.hi[a]) - 0.5 * static_cast<double>(m[a] - 1) * spacing;
    }
  }
  // the level coverage is computed on: the coarse lattice, or its children
  const int split = refine_near_surface ? 2 : 1;
  const double h = spacing / split;
  const std::int64_t nx = m[0] * split, ny = m[1] * split, nz = m[2] * split;
  const Vec3 first_fine = first - Vec3::Constant(0.5 * (spacing - h));
  auto cell = [&](std::int64_t i, std::int64_t j, std::int64_t k) { return (k * ny + j) * nx + i; };
  auto centre = [&](std::int64_t i, std::int64_t j, std::int64_t k) {
    return Vec3(first_fine + h * Vec3(static_cast<double>(i), static_cast<double>(j), static_cast<double>(k)));
  };
  // sub-samples per cell edge: at least two per voxel, so the half-cell rule sees the voxel surface
  const double finest = v.spacing().minCoeff();
  const int s = std::clamp(static_cast<int>(std::ceil(2.0 * h / finest)), 2, 8);
  std::vector<float> coverage(static_cast<std::size_t>(nx * ny * nz), 0.0f);
  const double per_cell = 1.0 / (s * s * s);
  for (std::int64_t k = 0; k < nz; ++k)
    for (std::int64_t j = 0; j < ny; ++j)
      for (std::int64_t i = 0; i < nx; ++i) {
        const Vec3 c = centre(i, j, k);
        int hits = 0;
        for (int c3 = 0; c3 < s; ++c3)
          for (int c2 = 0; c2 < s; ++c2)
            for (int c1 = 0; c1 < s; ++c1) hits += inside(c + h * (Vec3(c1 + 0.5, c2 + 0.5, c3 + 0.5) / s - Vec3::Constant(0.5)));
        coverage[static_cast<std::size_t>(cell(i, j, k))] = static_cast<float>(hits * per_cell);
      }

  std::vector<std::int64_t> particle_of(coverage.size(), -1);  // the particle a fine cell belongs to
  MaskSample out;
  // deep coarse cells (refinement only): one particle for all eight children
  if (refine_near_surface) {
    auto coarse_full = [&](std::int64_t I, std::int64_t J, std::int64_t K) {
      if (I < 0 || J < 0 || K < 0 || I >= m[0] || J >= m[1] || K >= m[2]) return false;
      for (int c = 0; c < 8; ++c)
        if (coverage[static_cast<std::size_t>(cell(2 * I + (c & 1), 2 * J + ((c >> 1) & 1), 2 * K + (c >> 2)))] < 1.0f) return false;
      return true;
    };
    for (std::int64_t K = 0; K < m[2]; ++K)
      for (std::int64_t J = 0; J < m[1]; ++J)
        for (std::int64_t I = 0; I < m[0]; ++I) {
          bool deep = true;
          for (int d = 0; d < 27 && deep; ++d) deep = coarse_full(I + d % 3 - 1, J + (d / 3) % 3 - 1, K + d / 9 - 1);
          if (!deep) continue;
          const auto id = static_cast<std::int64_t>(out.points.size());
          out.points.push_back(first + spacing * Vec3(static_cast<double>(I), static_cast<double>(J), static_cast<double>(K)));
          out.volumes.push_back(spacing * spacing * spacing);
          for (int c = 0; c < 8; ++c) particle_of[static_cast<std::size_t>(cell(2 * I + (c & 1), 2 * J + ((c >> 1) & 1), 2 * K + (c >> 2)))] = id;
        }
  }
  // cells of the sampling level: half-covered ones are particles
  const double cell_volume = h * h * h;
  for (std::int64_t c = 0; c < static_cast<std::int64_t>(coverage.size()); ++c) {
    if (particle_of[static_cast<std::size_t>(c)] >= 0 || coverage[static_cast<std::size_t>(c)] < 0.5f) continue;
    particle_of[static_cast<std::size_t>(c)] = static_cast<std::int64_t>(out.points.size());
    out.points.push_back(centre(c % nx, (c / nx) % ny, c / (nx * ny)));
    out.volumes.push_back(coverage[static_cast<std::size_t>(c)] * cell_volume);
  }
  // thinly covered cells hand their volume to the best-covered neighbouring particle
  for (std::int64_t k = 0; k < nz; ++k)
    for (std::int64_t j = 0; j < ny; ++j)
      for (std::int64_t i = 0; i < nx; ++i) {
        const float f = coverage[static_cast<std::size_t>(cell(i, j, k))];
        if (f <= 0.0f || f >= 0.5f) continue;
        std::int64_t best = -1;
        float best_f = 0.0f;
        for_each_cell_around(i, j, k, {nx, ny, nz}, [&](std::int64_t a, std::int64_t b, std::int64_t c) {
          const std::int64_t n = cell(a, b, c);
          if (particle_of[static_cast<std::size_t>(n)] >= 0 && coverage[static_cast<std::size_t>(n)] > best_f)
            best = particle_of[static_cast<std::size_t>(n)], best_f = coverage[static_cast<std::size_t>(n)];
        });
        if (best >= 0) out.volumes[static_cast<std::size_t>(best)] += f * cell_volume;
      }
  return out;
}

}  // namespace lapsph
