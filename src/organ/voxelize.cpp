// Closed mesh -> voxel mask, by ray parity: a ray up each column of voxel centres crosses the
// surface an even number of times, and a voxel is inside when an odd number of crossings lie below
// it. The rays are offset by an irrational fraction of a voxel so that none passes exactly through
// a mesh vertex or edge.
#include <algorithm>
#include <cmath>

#include "lapsph/organ/mesh.h"

namespace lapsph {

Volume voxelize(const TriangleMesh& mesh, double voxel) {
  Vec3 lo = Vec3::Constant(1e300), hi = Vec3::Constant(-1e300);
  for (const Vec3& p : mesh.vertices) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  Volume v;
  v.file = "(voxelised mesh)";
  for (int a = 0; a < 3; ++a) v.dims[a] = static_cast<std::int64_t>(std::ceil((hi[a] - lo[a]) / voxel)) + 2;
  v.linear = Mat3(Vec3::Constant(voxel).asDiagonal());
  const Vec3 centre = 0.5 * (lo + hi);
  v.origin = centre - 0.5 * voxel * Vec3(static_cast<double>(v.dims[0] - 1), static_cast<double>(v.dims[1] - 1), static_cast<double>(v.dims[2] - 1));
  v.values.assign(static_cast<std::size_t>(v.count()), 0.0f);
  const double jitter_x = voxel * 1.4142135623730951e-6, jitter_y = voxel * 1.7320508075688772e-6;
  struct Hit {
    std::int64_t column;
    double z;
    bool operator<(const Hit& o) const { return column != o.column ? column < o.column : z < o.z; }
  };
  std::vector<Hit> hits;
  for (const auto& t : mesh.triangles) {
    const Vec3 &a = mesh.vertices[t[0]], &b = mesh.vertices[t[1]], &c = mesh.vertices[t[2]];
    const double x0 = std::min({a.x(), b.x(), c.x()}), x1 = std::max({a.x(), b.x(), c.x()});
    const double y0 = std::min({a.y(), b.y(), c.y()}), y1 = std::max({a.y(), b.y(), c.y()});
    const auto i0 = std::max<std::int64_t>(0, static_cast<std::int64_t>(std::ceil((x0 - v.origin.x() - jitter_x) / voxel)));
    const auto i1 = std::min<std::int64_t>(v.dims[0] - 1, static_cast<std::int64_t>(std::floor((x1 - v.origin.x() - jitter_x) / voxel)));
    const auto j0 = std::max<std::int64_t>(0, static_cast<std::int64_t>(std::ceil((y0 - v.origin.y() - jitter_y) / voxel)));
    const auto j1 = std::min<std::int64_t>(v.dims[1] - 1, static_cast<std::int64_t>(std::floor((y1 - v.origin.y() - jitter_y) / voxel)));
    const double det = (b.x() - a.x()) * (c.y() - a.y()) - (c.x() - a.x()) * (b.y() - a.y());
    if (det == 0.0) continue;  // seen edge-on from below: no crossing
    for (std::int64_t j = j0; j <= j1; ++j)
      for (std::int64_t i = i0; i <= i1; ++i) {
        const double px = v.origin.x() + voxel * static_cast<double>(i) + jitter_x, py = v.origin.y() + voxel * static_cast<double>(j) + jitter_y;
        const double u = ((b.x() - px) * (c.y() - py) - (c.x() - px) * (b.y() - py)) / det;
        const double w = ((c.x() - px) * (a.y() - py) - (a.x() - px) * (c.y() - py)) / det;
        const double s = 1.0 - u - w;
        if (u < 0 || w < 0 || s < 0) continue;
        hits.push_back({j * v.dims[0] + i, u * a.z() + w * b.z() + s * c.z()});
      }
  }
  std::sort(hits.begin(), hits.end());
  for (std::size_t h = 0; h + 1 < hits.size();) {
    if (hits[h].column != hits[h + 1].column) { ++h; continue; }  // an unpaired crossing: ignored
    const std::int64_t col = hits[h].column, i = col % v.dims[0], j = col / v.dims[0];
    // voxels whose centres lie between this crossing and the next are inside
    const double z_in = hits[h].z, z_out = hits[h + 1].z;
    const auto k0 = std::max<std::int64_t>(0, static_cast<std::int64_t>(std::ceil((z_in - v.origin.z()) / voxel)));
    const auto k1 = std::min<std::int64_t>(v.dims[2] - 1, static_cast<std::int64_t>(std::floor((z_out - v.origin.z()) / voxel)));
    for (std::int64_t k = k0; k <= k1; ++k) v.values[static_cast<std::size_t>(v.index(i, j, k))] = 1.0f;
    h += 2;
  }
  return v;
}

}  // namespace lapsph
