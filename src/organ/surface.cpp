// Marching tetrahedra and Taubin smoothing (see include/lapsph/organ/surface.h).
#include "lapsph/organ/surface.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <unordered_map>

namespace lapsph {
namespace {

// The six Kuhn tetrahedra of a unit cube: corner 0 -> e_a -> e_a + e_b -> corner 7 for every
// permutation (a, b, c) of the axes. Corners are numbered by bits x = 1, y = 2, z = 4.
constexpr int kTets[6][4] = {{0, 1, 3, 7}, {0, 1, 5, 7}, {0, 2, 3, 7}, {0, 2, 6, 7}, {0, 4, 5, 7}, {0, 4, 6, 7}};

}  // namespace

namespace {

// Separable Gaussian blur (sigma in nodes, truncated at 3 sigma, weights summing to 1) of a field on
// an nx x ny x nz grid, zero beyond it.
void gaussian_blur(std::vector<double>& field, std::int64_t nx, std::int64_t ny, std::int64_t nz, double sigma) {
  const auto radius = static_cast<std::int64_t>(std::ceil(3.0 * sigma));
  std::vector<double> w(static_cast<std::size_t>(2 * radius + 1));
  double total = 0.0;
  for (std::int64_t k = -radius; k <= radius; ++k) total += w[static_cast<std::size_t>(k + radius)] = std::exp(-0.5 * static_cast<double>(k * k) / (sigma * sigma));
  for (double& x : w) x /= total;
  std::vector<double> out(field.size());
  const std::int64_t n[3] = {nx, ny, nz}, stride[3] = {1, nx, nx * ny};
  for (int axis = 0; axis < 3; ++axis) {
    for (std::int64_t c = 0; c < nz; ++c)
      for (std::int64_t b = 0; b < ny; ++b)
        for (std::int64_t a = 0; a < nx; ++a) {
          const std::int64_t at[3] = {a, b, c}, index = (c * ny + b) * nx + a;
          double sum = 0.0;
          for (std::int64_t k = -radius; k <= radius; ++k) {
            const std::int64_t m = at[axis] + k;
            if (m < 0 || m >= n[axis]) continue;
            sum += w[static_cast<std::size_t>(k + radius)] * field[static_cast<std::size_t>(index + k * stride[axis])];
          }
          out[static_cast<std::size_t>(index)] = sum;
        }
    field.swap(out);
  }
}

}  // namespace

TriangleMesh extract_surface(const OrganMask& mask, double blur_voxels) {
  const Volume& v = *mask.volume;
  const bool blurred = blur_voxels > 0.0;
  // nodes of a grid around the mask's voxels, padded so that the (blurred) field is 0 on its faces:
  // node (a, b, c) is voxel lo + (a, b, c) - pad; outside the volume is outside
  const std::int64_t pad = 1 + (blurred ? static_cast<std::int64_t>(std::ceil(3.0 * blur_voxels)) : 0);
  std::int64_t lo[3] = {v.dims[0], v.dims[1], v.dims[2]}, hi[3] = {-1, -1, -1};
  for (std::int64_t k = 0; k < v.dims[2]; ++k)
    for (std::int64_t j = 0; j < v.dims[1]; ++j)
      for (std::int64_t i = 0; i < v.dims[0]; ++i)
        if (mask.inside[static_cast<std::size_t>(v.index(i, j, k))]) {
          const std::int64_t at[3] = {i, j, k};
          for (int d = 0; d < 3; ++d) lo[d] = std::min(lo[d], at[d]), hi[d] = std::max(hi[d], at[d]);
        }
  if (hi[0] < 0) return {};
  const std::int64_t nx = hi[0] - lo[0] + 1 + 2 * pad, ny = hi[1] - lo[1] + 1 + 2 * pad, nz = hi[2] - lo[2] + 1 + 2 * pad;
  auto node = [&](std::int64_t a, std::int64_t b, std::int64_t c) { return (c * ny + b) * nx + a; };
  // the indicator (1 inside, 0 outside) on the node grid, blurred when asked, so a cube's corners
  // are plain lookups
  std::vector<double> field(static_cast<std::size_t>(nx * ny * nz), 0.0);
  for (std::int64_t k = lo[2]; k <= hi[2]; ++k)
    for (std::int64_t j = lo[1]; j <= hi[1]; ++j)
      for (std::int64_t i = lo[0]; i <= hi[0]; ++i)
        field[static_cast<std::size_t>(node(i - lo[0] + pad, j - lo[1] + pad, k - lo[2] + pad))] = mask.inside[static_cast<std::size_t>(v.index(i, j, k))] != 0;
  // the iso-level: 1/2 for the binary mask; for the blurred field, the level that keeps as many
  // nodes inside as the mask has voxels, so the blur's shrinking of convex parts (about
  // sigma^2 / R) does not take volume away
  double iso = 0.5;
  if (blurred) {
    gaussian_blur(field, nx, ny, nz, blur_voxels);
    std::vector<double> sorted(field);
    const auto rank = static_cast<std::ptrdiff_t>(std::min<std::int64_t>(mask.voxels, static_cast<std::int64_t>(sorted.size())) - 1);
    std::nth_element(sorted.begin(), sorted.begin() + rank, sorted.end(), std::greater<>());
    iso = std::clamp(sorted[static_cast<std::size_t>(rank)], 0.2, 0.8);
  }
  auto node_position = [&](std::int64_t n) {
    return v.position(static_cast<double>(n % nx - pad + lo[0]), static_cast<double>((n / nx) % ny - pad + lo[1]), static_cast<double>(n / (nx * ny) - pad + lo[2]));
  };

  TriangleMesh mesh;
  std::unordered_map<std::uint64_t, std::int32_t> edge_vertex;
  edge_vertex.reserve(static_cast<std::size_t>(4 * mask.voxels / std::max<std::int64_t>(1, std::llround(std::cbrt(static_cast<double>(mask.voxels))))) + 1024);
  auto vertex_on = [&](std::int64_t p, std::int64_t q) {
    const std::uint64_t key = static_cast<std::uint64_t>(std::min(p, q)) * static_cast<std::uint64_t>(nx * ny * nz) + static_cast<std::uint64_t>(std::max(p, q));
    auto it = edge_vertex.find(key);
    if (it != edge_vertex.end()) return it->second;
    const auto id = static_cast<std::int32_t>(mesh.vertices.size());
    if (!blurred) {
      mesh.vertices.push_back(0.5 * (node_position(p) + node_position(q)));  // iso 1/2 between 0 and 1
    } else {
      // the iso-level interpolated linearly along the edge, kept off its ends (no zero-area triangles)
      const double fp = field[static_cast<std::size_t>(p)], fq = field[static_cast<std::size_t>(q)];
      const double t = std::clamp((iso - fp) / (fq - fp), 0.01, 0.99);
      mesh.vertices.push_back(node_position(p) + t * (node_position(q) - node_position(p)));
    }
    edge_vertex.emplace(key, id);
    return id;
  };
  // a triangle oriented so that its normal points from the inside corners to the outside ones
  auto emit = [&](std::int32_t a, std::int32_t b, std::int32_t c, const Vec3& towards_outside) {
    const Vec3 n = (mesh.vertices[b] - mesh.vertices[a]).cross(mesh.vertices[c] - mesh.vertices[a]);
    if (n.dot(towards_outside) >= 0) mesh.triangles.push_back({a, b, c});
    else mesh.triangles.push_back({a, c, b});
  };

  const std::int64_t step[8] = {0, 1, nx, nx + 1, nx * ny, nx * ny + 1, nx * ny + nx, nx * ny + nx + 1};
  for (std::int64_t c = 0; c + 1 < nz; ++c)
    for (std::int64_t b = 0; b + 1 < ny; ++b)
      for (std::int64_t a = 0; a + 1 < nx; ++a) {
        const std::int64_t base = node(a, b, c);
        std::int64_t corner[8];
        bool in[8];
        int count = 0;
        for (int k = 0; k < 8; ++k) corner[k] = base + step[k], in[k] = field[static_cast<std::size_t>(corner[k])] >= iso, count += in[k];
        if (count == 0 || count == 8) continue;
        for (const auto& tet : kTets) {
          std::int64_t ins[4], outs[4];
          int ni = 0, no = 0;
          for (int t : tet) (in[t] ? ins[ni++] : outs[no++]) = corner[t];
          if (ni == 0 || no == 0) continue;
          Vec3 ci = Vec3::Zero(), co = Vec3::Zero();
          for (int t = 0; t < ni; ++t) ci += node_position(ins[t]) / ni;
          for (int t = 0; t < no; ++t) co += node_position(outs[t]) / no;
          const Vec3 out_dir = co - ci;
          if (ni == 1) {
            emit(vertex_on(ins[0], outs[0]), vertex_on(ins[0], outs[1]), vertex_on(ins[0], outs[2]), out_dir);
          } else if (ni == 3) {
            emit(vertex_on(outs[0], ins[0]), vertex_on(outs[0], ins[1]), vertex_on(outs[0], ins[2]), out_dir);
          } else {  // a quad through the four edges that cross, in cyclic order
            const std::int32_t p = vertex_on(ins[0], outs[0]), q = vertex_on(ins[0], outs[1]);
            const std::int32_t r = vertex_on(ins[1], outs[1]), s = vertex_on(ins[1], outs[0]);
            emit(p, q, r, out_dir);
            emit(p, r, s, out_dir);
          }
        }
      }
  return mesh;
}

void taubin_smooth(TriangleMesh& mesh, int iterations, double lambda, double mu) {
  // the vertex neighbours as CSR: each triangle edge in both directions, then sorted and deduplicated
  const std::size_t nv = mesh.vertices.size();
  std::vector<std::int32_t> begin(nv + 1, 0), neighbour(6 * mesh.triangles.size());
  for (const auto& t : mesh.triangles)
    for (int e = 0; e < 3; ++e) ++begin[static_cast<std::size_t>(t[e]) + 1], ++begin[static_cast<std::size_t>(t[(e + 1) % 3]) + 1];
  for (std::size_t i = 0; i < nv; ++i) begin[i + 1] += begin[i];
  std::vector<std::int32_t> fill(begin.begin(), begin.end() - 1);
  for (const auto& t : mesh.triangles)
    for (int e = 0; e < 3; ++e) {
      const std::int32_t a = t[e], b = t[(e + 1) % 3];
      neighbour[static_cast<std::size_t>(fill[static_cast<std::size_t>(a)]++)] = b;
      neighbour[static_cast<std::size_t>(fill[static_cast<std::size_t>(b)]++)] = a;
    }
  std::vector<std::int32_t> count(nv, 0);
  for (std::size_t i = 0; i < nv; ++i) {
    auto lo = neighbour.begin() + begin[i], hi = neighbour.begin() + begin[i + 1];
    std::sort(lo, hi);
    count[i] = static_cast<std::int32_t>(std::unique(lo, hi) - lo);
  }
  std::vector<Vec3> next(nv);
  auto step = [&](double factor) {
    for (std::size_t i = 0; i < nv; ++i) {
      if (count[i] == 0) { next[i] = mesh.vertices[i]; continue; }
      Vec3 mean = Vec3::Zero();
      for (std::int32_t k = begin[i]; k < begin[i] + count[i]; ++k) mean += mesh.vertices[static_cast<std::size_t>(neighbour[static_cast<std::size_t>(k)])];
      mean /= static_cast<double>(count[i]);
      next[i] = mesh.vertices[i] + factor * (mean - mesh.vertices[i]);
    }
    mesh.vertices.swap(next);
  };
  for (int k = 0; k < iterations; ++k) step(lambda), step(mu);
}

}  // namespace lapsph
