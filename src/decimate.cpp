// Surface decimation to a target triangle count (paper Sec. 2: the display mesh has its own level
// of detail). Quadric error metrics (Garland and Heckbert 1997): each vertex carries the sum of the
// squared distances to its faces' planes, and the edge whose collapse adds the least error goes
// first. A collapse is made only when it keeps the mesh a closed 2-manifold (the link condition:
// the two end points share exactly the two vertices opposite the edge) and flips no face, so a
// watertight, outward-oriented mesh stays watertight and outward-oriented.
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <queue>
#include <unordered_map>

#include "lapsph/surface.h"

namespace lapsph {
namespace {

using Quadric = Eigen::Matrix4d;
constexpr std::size_t kMaxValence = 12;

struct Candidate {
  double cost;
  std::int32_t keep, drop;      // collapse drop into keep
  std::uint32_t stamp_keep, stamp_drop;
  Vec3 position;
  bool operator>(const Candidate& o) const {
    if (cost != o.cost) return cost > o.cost;
    if (keep != o.keep) return keep > o.keep;
    return drop > o.drop;
  }
};

double error_at(const Quadric& q, const Vec3& p) {
  const Eigen::Vector4d h(p.x(), p.y(), p.z(), 1.0);
  return std::max(0.0, h.dot(q * h));
}

}  // namespace

TriangleMesh decimate(const TriangleMesh& in, std::int64_t target_triangles) {
  const auto nv = static_cast<std::int32_t>(in.vertices.size());
  std::vector<Vec3> position = in.vertices;
  std::vector<std::array<std::int32_t, 3>> tri = in.triangles;
  std::vector<std::uint8_t> alive(tri.size(), 1);
  std::vector<std::vector<std::int32_t>> faces_of(static_cast<std::size_t>(nv));
  for (std::size_t t = 0; t < tri.size(); ++t)
    for (std::int32_t v : tri[t]) faces_of[static_cast<std::size_t>(v)].push_back(static_cast<std::int32_t>(t));
  std::vector<Quadric> quadric(static_cast<std::size_t>(nv), Quadric::Zero());
  for (const auto& t : tri) {
    const Vec3 n = (position[t[1]] - position[t[0]]).cross(position[t[2]] - position[t[0]]);
    const double area2 = n.norm();
    if (!(area2 > 0.0)) continue;
    const Vec3 u = n / area2;
    const Eigen::Vector4d plane(u.x(), u.y(), u.z(), -u.dot(position[t[0]]));
    const Quadric q = 0.5 * area2 * plane * plane.transpose();  // area-weighted
    for (std::int32_t v : t) quadric[static_cast<std::size_t>(v)] += q;
  }
  std::vector<std::uint32_t> stamp(static_cast<std::size_t>(nv), 0);
  std::vector<std::uint8_t> removed(static_cast<std::size_t>(nv), 0);

  auto ring = [&](std::int32_t v, std::vector<std::int32_t>& out) {
    out.clear();
    for (std::int32_t f : faces_of[static_cast<std::size_t>(v)])
      for (std::int32_t w : tri[static_cast<std::size_t>(f)])
        if (w != v) out.push_back(w);
    std::sort(out.begin(), out.end());
    out.erase(std::unique(out.begin(), out.end()), out.end());
  };
  std::priority_queue<Candidate, std::vector<Candidate>, std::greater<>> heap;
  auto push_edge = [&](std::int32_t a, std::int32_t b) {
    const std::int32_t keep = std::min(a, b), drop = std::max(a, b);
    const Quadric q = quadric[static_cast<std::size_t>(keep)] + quadric[static_cast<std::size_t>(drop)];
    Eigen::Matrix3d A = q.topLeftCorner<3, 3>();
    Vec3 best = 0.5 * (position[keep] + position[drop]);
    double cost = error_at(q, best);
    for (const Vec3& p : {position[keep], position[drop]})
      if (const double c = error_at(q, p); c < cost) cost = c, best = p;
    Eigen::FullPivLU<Eigen::Matrix3d> lu(A);
    if (lu.rank() == 3) {
      const Vec3 p = lu.solve(-q.topRightCorner<3, 1>());
      // the optimum only when it stays near the edge (a poorly conditioned solve can fly off)
      const double len = (position[keep] - position[drop]).norm();
      if (p.allFinite() && (p - 0.5 * (position[keep] + position[drop])).norm() <= len)
        if (const double c = error_at(q, p); c <= cost) cost = c, best = p;
    }
    heap.push({cost, keep, drop, stamp[static_cast<std::size_t>(keep)], stamp[static_cast<std::size_t>(drop)], best});
  };
  {
    std::vector<std::int32_t> r;
    for (std::int32_t v = 0; v < nv; ++v) {
      ring(v, r);
      for (std::int32_t w : r)
        if (w > v) push_edge(v, w);
    }
  }

  auto live = static_cast<std::int64_t>(tri.size());
  std::vector<std::int32_t> ring_keep, ring_drop, shared;
  while (live > std::max<std::int64_t>(target_triangles, 8) && !heap.empty()) {
    const Candidate c = heap.top();
    heap.pop();
    const auto k = static_cast<std::size_t>(c.keep), d = static_cast<std::size_t>(c.drop);
    if (removed[k] || removed[d] || stamp[k] != c.stamp_keep || stamp[d] != c.stamp_drop) continue;  // stale
    // faces on the edge
    std::int32_t on_edge = 0;
    for (std::int32_t f : faces_of[d]) {
      const auto& t = tri[static_cast<std::size_t>(f)];
      on_edge += (t[0] == c.keep || t[1] == c.keep || t[2] == c.keep);
    }
    if (on_edge != 2) continue;  // a boundary or non-manifold edge: never on a closed mesh
    // link condition
    ring(c.keep, ring_keep);
    ring(c.drop, ring_drop);
    shared.clear();
    std::set_intersection(ring_keep.begin(), ring_keep.end(), ring_drop.begin(), ring_drop.end(), std::back_inserter(shared));
    if (shared.size() != 2) continue;
    // bounded valence: flat regions cost nothing to collapse, and would otherwise fan out around
    // one vertex into slivers (and make every later ring walk long)
    if (ring_keep.size() + ring_drop.size() - 4 > kMaxValence) continue;
    // no face may flip or collapse to a sliver
    bool flips = false;
    for (std::size_t end : {k, d}) {
      for (std::int32_t f : faces_of[end]) {
        const auto& t = tri[static_cast<std::size_t>(f)];
        const bool has_k = t[0] == c.keep || t[1] == c.keep || t[2] == c.keep, has_d = t[0] == c.drop || t[1] == c.drop || t[2] == c.drop;
        if (has_k && has_d) continue;  // removed by the collapse
        Vec3 p[3], q[3];
        for (int a = 0; a < 3; ++a) {
          p[a] = position[t[a]];
          q[a] = (t[a] == c.keep || t[a] == c.drop) ? c.position : p[a];
        }
        const Vec3 before = (p[1] - p[0]).cross(p[2] - p[0]), after = (q[1] - q[0]).cross(q[2] - q[0]);
        const double nb = before.norm(), na = after.norm();
        if (!(na > 1e-3 * nb) || before.dot(after) < 0.2 * nb * na) { flips = true; break; }
      }
      if (flips) break;
    }
    if (flips) continue;
    // collapse: the two edge faces die, drop's other faces move to keep
    for (std::int32_t f : faces_of[d]) {
      auto& t = tri[static_cast<std::size_t>(f)];
      const bool has_k = t[0] == c.keep || t[1] == c.keep || t[2] == c.keep;
      if (has_k) {
        alive[static_cast<std::size_t>(f)] = 0, --live;
        for (std::int32_t w : t) {
          auto& list = faces_of[static_cast<std::size_t>(w)];
          if (w != c.drop) list.erase(std::remove(list.begin(), list.end(), f), list.end());
        }
      } else {
        for (auto& w : t)
          if (w == c.drop) w = c.keep;
        faces_of[k].push_back(f);
      }
    }
    faces_of[d].clear();
    removed[d] = 1;
    position[k] = c.position;
    quadric[k] += quadric[d];
    ++stamp[k];  // keep's queued edges are stale; the others' costs are unchanged
    ring(c.keep, ring_keep);
    for (std::int32_t w : ring_keep) push_edge(c.keep, w);
  }
  // compact
  TriangleMesh out;
  std::vector<std::int32_t> new_index(static_cast<std::size_t>(nv), -1);
  for (std::size_t t = 0; t < tri.size(); ++t) {
    if (!alive[t]) continue;
    std::array<std::int32_t, 3> f{};
    for (int a = 0; a < 3; ++a) {
      auto& ni = new_index[static_cast<std::size_t>(tri[t][a])];
      if (ni < 0) ni = static_cast<std::int32_t>(out.vertices.size()), out.vertices.push_back(position[tri[t][a]]);
      f[a] = ni;
    }
    out.triangles.push_back(f);
  }
  return out;
}

}  // namespace lapsph
