// Surface decimation to a target triangle count (paper Sec. 2: the display mesh has its own level
// of detail). Quadric error metrics (Garland and Heckbert 1997): each vertex carries the sum of the
// squared distances to its faces' planes, and the edges whose collapse adds the least error go
// first. A collapse is made only when it keeps the mesh a closed 2-manifold (the link condition:
// the two end points share exactly the two vertices opposite the edge) and flips no face, so a
// watertight, outward-oriented mesh stays watertight and outward-oriented.
//
// The order is kept in rounds rather than in a priority queue: each round sorts every edge by cost
// and collapses the cheapest ones whose neighbourhoods do not overlap (an independent set, so every
// cost used in the round is exact). A queue of millions of entries spends its time in cache misses;
// a sort per round streams through memory (measured on a 1.2M-triangle surface: 12.6 s -> see
// bench_prepare).
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <unordered_map>

#include "lapsph/organ/surface.h"

namespace lapsph {
namespace {

using Quadric = Eigen::Matrix4d;
constexpr std::size_t kMaxValence = 12;

// An edge collapse and its cost.
struct Candidate {
  double cost;
  std::int32_t keep, drop;  // collapse drop into keep
  bool operator<(const Candidate& o) const {
    if (cost != o.cost) return cost < o.cost;
    if (keep != o.keep) return keep < o.keep;
    return drop < o.drop;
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
  std::vector<std::uint8_t> removed(static_cast<std::size_t>(nv), 0);

  auto ring = [&](std::int32_t v, std::vector<std::int32_t>& out) {
    out.clear();
    for (std::int32_t f : faces_of[static_cast<std::size_t>(v)])
      for (std::int32_t w : tri[static_cast<std::size_t>(f)])
        if (w != v) out.push_back(w);
    std::sort(out.begin(), out.end());
    out.erase(std::unique(out.begin(), out.end()), out.end());
  };
  // the collapse of edge (keep, drop): its error and the position that minimises it
  auto evaluate = [&](std::int32_t keep, std::int32_t drop, Vec3& best) {
    const Quadric q = quadric[static_cast<std::size_t>(keep)] + quadric[static_cast<std::size_t>(drop)];
    const Vec3 mid = 0.5 * (position[keep] + position[drop]);
    best = mid;
    double cost = error_at(q, best);
    for (const Vec3& p : {position[keep], position[drop]})
      if (const double c = error_at(q, p); c < cost) cost = c, best = p;
    const Eigen::Matrix3d A = q.topLeftCorner<3, 3>();
    const double det = A.determinant(), scale = A.cwiseAbs().maxCoeff();
    if (std::abs(det) > 1e-9 * scale * scale * scale) {
      const Vec3 p = -(A.inverse() * q.topRightCorner<3, 1>());
      // the optimum only when it stays near the edge (a poorly conditioned solve can fly off)
      if (p.allFinite() && (p - mid).norm() <= (position[keep] - position[drop]).norm())
        if (const double c = error_at(q, p); c <= cost) cost = c, best = p;
    }
    return cost;
  };
  auto live = static_cast<std::int64_t>(tri.size());
  std::vector<std::int32_t> ring_keep, ring_drop, shared;
  std::vector<std::uint8_t> touched(static_cast<std::size_t>(nv), 0);  // changed this round
  auto try_collapse = [&](const Candidate& c) {
    const auto k = static_cast<std::size_t>(c.keep), d = static_cast<std::size_t>(c.drop);
    if (removed[k] || removed[d] || touched[k] || touched[d]) return false;
    Vec3 target;
    evaluate(c.keep, c.drop, target);
    // faces on the edge
    std::int32_t on_edge = 0;
    for (std::int32_t f : faces_of[d]) {
      const auto& t = tri[static_cast<std::size_t>(f)];
      on_edge += (t[0] == c.keep || t[1] == c.keep || t[2] == c.keep);
    }
    if (on_edge != 2) return false;  // a boundary or non-manifold edge: never on a closed mesh
    // link condition
    ring(c.keep, ring_keep);
    ring(c.drop, ring_drop);
    shared.clear();
    std::set_intersection(ring_keep.begin(), ring_keep.end(), ring_drop.begin(), ring_drop.end(), std::back_inserter(shared));
    if (shared.size() != 2) return false;
    // a tetrahedron passes the link condition but collapses to two coincident triangles: the
    // smallest closed component is kept whole
    if (ring_keep.size() == 3 && ring_drop.size() == 3) return false;
    // bounded valence: flat regions cost nothing to collapse, and would otherwise fan out around
    // one vertex into slivers (and make every later ring walk long)
    if (ring_keep.size() + ring_drop.size() - 4 > kMaxValence) return false;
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
          q[a] = (t[a] == c.keep || t[a] == c.drop) ? target : p[a];
        }
        const Vec3 before = (p[1] - p[0]).cross(p[2] - p[0]), after = (q[1] - q[0]).cross(q[2] - q[0]);
        const double nb = before.norm(), na = after.norm();
        if (!(na > 1e-3 * nb) || before.dot(after) < 0.2 * nb * na) { flips = true; break; }
      }
      if (flips) break;
    }
    if (flips) return false;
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
    position[k] = target;
    quadric[k] += quadric[d];
    // keep's quadric and position changed, so its edges' costs are stale until the next round; no
    // other edge's cost depends on them (a cost is a function of its two ends' quadrics alone)
    touched[k] = 1;
    return true;
  };
  const std::int64_t floor_triangles = std::max<std::int64_t>(target_triangles, 8);
  std::vector<Candidate> candidates;
  while (live > floor_triangles) {
    // every edge once: on a closed, consistently oriented mesh it runs a -> b in one face and
    // b -> a in the other, so take it from the face where a < b
    candidates.clear();
    Vec3 unused;
    for (std::size_t t = 0; t < tri.size(); ++t) {
      if (!alive[t]) continue;
      for (int e = 0; e < 3; ++e) {
        const std::int32_t a = tri[t][e], b = tri[t][(e + 1) % 3];
        if (a < b) candidates.push_back({evaluate(a, b, unused), a, b});
      }
    }
    std::sort(candidates.begin(), candidates.end());
    std::fill(touched.begin(), touched.end(), 0);
    std::int64_t collapsed = 0;
    for (const Candidate& c : candidates) {
      if (live <= floor_triangles) break;
      if (try_collapse(c)) ++collapsed;
    }
    if (collapsed == 0) break;  // nothing more can go without breaking the mesh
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
