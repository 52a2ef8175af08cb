// Particle sampling of an organ mask (paper Sec. 2).
#include <Eigen/LU>
#include <algorithm>
#include <cmath>

#include "lapsph/volume.h"

namespace lapsph {

MaskSample sample_mask(const OrganMask& mask, double spacing) {
  const Volume& v = *mask.volume;
  const Mat3 to_index = v.linear.inverse();
  auto inside = [&](const Vec3& p) {
    const Vec3 f = to_index * (p - v.origin);
    const std::int64_t i = std::llround(f.x()), j = std::llround(f.y()), k = std::llround(f.z());
    if (i < 0 || j < 0 || k < 0 || i >= v.dims[0] || j >= v.dims[1] || k >= v.dims[2]) return false;
    return mask.inside[static_cast<std::size_t>(v.index(i, j, k))] != 0;
  };
  // sub-samples per cell edge: at least two per voxel, so the half-cell rule sees the voxel surface
  const double finest = v.spacing().minCoeff();
  const int s = std::clamp(static_cast<int>(std::ceil(2.0 * spacing / finest)), 2, 8);
  long long m[3];
  Vec3 first;
  for (int a = 0; a < 3; ++a) {
    m[a] = std::max(1LL, std::llround((mask.hi[a] - mask.lo[a]) / spacing) + 1);
    first[a] = 0.5 * (mask.lo[a] + mask.hi[a]) - 0.5 * static_cast<double>(m[a] - 1) * spacing;
  }
  // coverage of every cell of the lattice box
  const std::int64_t nx = m[0], ny = m[1], nz = m[2];
  auto cell = [&](std::int64_t i, std::int64_t j, std::int64_t k) { return (k * ny + j) * nx + i; };
  auto centre = [&](std::int64_t i, std::int64_t j, std::int64_t k) {
    return Vec3(first + spacing * Vec3(static_cast<double>(i), static_cast<double>(j), static_cast<double>(k)));
  };
  std::vector<float> coverage(static_cast<std::size_t>(nx * ny * nz), 0.0f);
  const double per_cell = 1.0 / (s * s * s);
  for (std::int64_t k = 0; k < nz; ++k)
    for (std::int64_t j = 0; j < ny; ++j)
      for (std::int64_t i = 0; i < nx; ++i) {
        const Vec3 c = centre(i, j, k);
        int hits = 0;
        for (int c3 = 0; c3 < s; ++c3)
          for (int c2 = 0; c2 < s; ++c2)
            for (int c1 = 0; c1 < s; ++c1)
              hits += inside(c + spacing * (Vec3(c1 + 0.5, c2 + 0.5, c3 + 0.5) / s - Vec3::Constant(0.5)));
        coverage[static_cast<std::size_t>(cell(i, j, k))] = static_cast<float>(hits * per_cell);
      }
  // particles: half-covered cells; thinly covered cells hand their volume to a neighbouring particle
  std::vector<std::int64_t> particle_of(coverage.size(), -1);
  MaskSample out;
  const double cell_volume = spacing * spacing * spacing;
  for (std::int64_t c = 0; c < static_cast<std::int64_t>(coverage.size()); ++c) {
    if (coverage[static_cast<std::size_t>(c)] < 0.5f) continue;
    particle_of[static_cast<std::size_t>(c)] = static_cast<std::int64_t>(out.points.size());
    out.points.push_back(centre(c % nx, (c / nx) % ny, c / (nx * ny)));
    out.volumes.push_back(coverage[static_cast<std::size_t>(c)] * cell_volume);
  }
  for (std::int64_t k = 0; k < nz; ++k)
    for (std::int64_t j = 0; j < ny; ++j)
      for (std::int64_t i = 0; i < nx; ++i) {
        const float f = coverage[static_cast<std::size_t>(cell(i, j, k))];
        if (f <= 0.0f || f >= 0.5f) continue;
        std::int64_t best = -1;
        float best_f = 0.0f;
        for (int dz = -1; dz <= 1; ++dz)
          for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx) {
              const std::int64_t a = i + dx, b = j + dy, c = k + dz;
              if (a < 0 || b < 0 || c < 0 || a >= nx || b >= ny || c >= nz) continue;
              const std::int64_t n = cell(a, b, c);
              if (particle_of[static_cast<std::size_t>(n)] >= 0 && coverage[static_cast<std::size_t>(n)] > best_f)
                best = particle_of[static_cast<std::size_t>(n)], best_f = coverage[static_cast<std::size_t>(n)];
            }
        if (best >= 0) out.volumes[static_cast<std::size_t>(best)] += f * cell_volume;
      }
  return out;
}

}  // namespace lapsph
