// Instruments built from their parts: closed meshes (read through mesh_io) or spheres, sampled into
// surface particles with outward normals (paper Sec. 4: "instruments represented by particles").
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>

#include "lapsph/build/instrument.h"
#include "lapsph/organ/mesh.h"

namespace lapsph {

namespace {

// Each triangle's walk from an end of its shortest edge, as sample_mesh_surface takes it: (a, b, c).
std::array<Vec3, 3> walk_corners(const TriangleMesh& mesh, const std::array<std::int32_t, 3>& t) {
  int s = 0;
  double shortest = std::numeric_limits<double>::infinity();
  for (int e = 0; e < 3; ++e)
    if (const double l = (mesh.vertices[t[(e + 1) % 3]] - mesh.vertices[t[e]]).norm(); l < shortest) shortest = l, s = e;
  return {mesh.vertices[t[s]], mesh.vertices[t[(s + 2) % 3]], mesh.vertices[t[(s + 1) % 3]]};
}

}  // namespace

double mesh_surface_candidates(const TriangleMesh& mesh, double spacing) {
  const double fine = 0.25 * spacing;
  double total = 0;
  for (const auto& t : mesh.triangles) {
    const auto [a, b, c] = walk_corners(mesh, t);
    const double ku = std::max(1.0, std::ceil((b - a).norm() / fine)), kv = std::max(1.0, std::ceil((c - a).norm() / fine));
    total += (ku + 1) * (kv + 1);  // at most; the walk keeps about half
  }
  return total;
}

void sample_mesh_surface(const TriangleMesh& mesh, double spacing, std::vector<Vec3>& points, std::vector<Vec3>& normals) {
  // dense candidates: a barycentric grid on every triangle, about spacing/4 apart
  struct Candidate { Vec3 x, n; };
  std::vector<Candidate> cand;
  const double fine = 0.25 * spacing;
  for (const auto& t : mesh.triangles) {
    // walk from an end of the shortest edge (a-c): a long sliver (a shaft facet) then gets a few
    // rows of many points, not a square of them
    const auto [a, b, c] = walk_corners(mesh, t);
    const Vec3 cross = (mesh.vertices[t[1]] - mesh.vertices[t[0]]).cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]);
    if (!(cross.norm() > 0.0)) continue;
    const Vec3 n = cross.normalized();  // (from the face's own winding: outward)
    // steps along each edge from a, so a sliver (a long shaft facet) gets few rows, not k^2 points
    const int ku = std::max(1, static_cast<int>(std::ceil((b - a).norm() / fine)));
    const int kv = std::max(1, static_cast<int>(std::ceil((c - a).norm() / fine)));
    for (int i = 0; i <= ku; ++i)
      for (int j = 0; j <= kv; ++j) {
        const double u = static_cast<double>(i) / ku, v = static_cast<double>(j) / kv;
        if (u + v > 1.0 + 1e-12) break;
        cand.push_back({a + u * (b - a) + v * (c - a), n});
      }
  }
  // thin to one per cell of a `spacing` grid: the candidate nearest the cell centre (ties by order)
  struct Keyed { std::int64_t key; double d2; std::int32_t index; };
  std::vector<Keyed> keyed(cand.size());
  for (std::size_t i = 0; i < cand.size(); ++i) {
    const Vec3 q = cand[i].x / spacing;
    const Eigen::Vector3d cell = q.array().floor();
    const std::int64_t key = ((static_cast<std::int64_t>(cell.x()) + (1 << 20)) << 42) |
                             ((static_cast<std::int64_t>(cell.y()) + (1 << 20)) << 21) | (static_cast<std::int64_t>(cell.z()) + (1 << 20));
    keyed[i] = {key, (q - (cell.array() + 0.5).matrix()).squaredNorm(), static_cast<std::int32_t>(i)};
  }
  std::sort(keyed.begin(), keyed.end(), [](const Keyed& a, const Keyed& b) {
    return a.key != b.key ? a.key < b.key : a.d2 != b.d2 ? a.d2 < b.d2 : a.index < b.index;
  });
  for (std::size_t i = 0; i < keyed.size();) {
    std::size_t j = i;
    Vec3 n = Vec3::Zero();
    for (; j < keyed.size() && keyed[j].key == keyed[i].key; ++j) n += cand[keyed[j].index].n;
    points.push_back(cand[keyed[i].index].x);
    normals.push_back(n.norm() > 1e-9 ? n.normalized() : cand[keyed[i].index].n);
    i = j;
  }
}

TriangleMesh sphere_mesh(const Vec3& center, double radius, int rings, int segments) {
  TriangleMesh m;
  m.vertices.push_back(center + radius * Vec3::UnitZ());
  for (int r = 1; r < rings; ++r) {
    const double th = M_PI * r / rings;
    for (int s = 0; s < segments; ++s) {
      const double ph = 2.0 * M_PI * s / segments;
      m.vertices.push_back(center + radius * Vec3(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th)));
    }
  }
  m.vertices.push_back(center - radius * Vec3::UnitZ());
  const auto ring = [&](int r, int s) { return 1 + (r - 1) * segments + (s % segments); };
  const int bottom = static_cast<int>(m.vertices.size()) - 1;
  for (int s = 0; s < segments; ++s) {
    m.triangles.push_back({0, ring(1, s), ring(1, s + 1)});
    for (int r = 1; r + 1 < rings; ++r) {
      m.triangles.push_back({ring(r, s), ring(r + 1, s), ring(r + 1, s + 1)});
      m.triangles.push_back({ring(r, s), ring(r + 1, s + 1), ring(r, s + 1)});
    }
    m.triangles.push_back({ring(rings - 1, s), bottom, ring(rings - 1, s + 1)});
  }
  return m;
}

Expected<InstrumentModel> build_instrument(const std::string& scene_file, const InstrumentDesc& d) {
  InstrumentModel t;
  t.name = d.name;
  t.trocar = d.trocar;
  t.direction = d.direction.normalized();
  t.up = d.up;
  t.spacing = d.spacing;
  t.jaw_min = d.jaw_min;
  t.jaw_max = d.jaw_max;
  t.grasp_below = d.grasp_below;
  t.friction = d.friction;
  t.holding_force = d.holding_force;
  t.held_tissue_clearance = d.held_tissue_clearance;
  t.held_tissue_rigid = d.held_tissue_rigid;
  t.keyframes = d.keyframes;
  double x_lo = 0.0, x_hi = 0.0;
  for (std::size_t p = 0; p < d.parts.size(); ++p) {
    const InstrumentPartDesc& pd = d.parts[p];
    InstrumentPartModel part;
    part.jaw = pd.jaw;
    part.first = static_cast<std::int32_t>(t.points.size());
    if (pd.kind == InstrumentPartDesc::kSphere) {
      part.sphere = true;
      part.radius = pd.radius;
      part.center = pd.center;
      part.mesh = sphere_mesh(pd.center, pd.radius);
      // a Fibonacci lattice: near-uniform points at about `spacing`, normals radial
      const double want = 4.0 * M_PI * pd.radius * pd.radius / (d.spacing * d.spacing);
      if (!(want <= kMaxInstrumentCandidates))
        return bad_input(scene_file, d.json_path + ".spacing", "a spacing of " + std::to_string(d.spacing) + " m would put " + std::to_string(want) +
                                                                  " particles on " + pd.json_path + " (a sphere), more than the limit of 8e6; choose a larger spacing");
      const int n = std::max(12, static_cast<int>(std::lround(want)));
      const double golden = M_PI * (3.0 - std::sqrt(5.0));
      for (int i = 0; i < n; ++i) {
        const double z = 1.0 - (2.0 * i + 1.0) / n, r = std::sqrt(1.0 - z * z);
        const Vec3 u(r * std::cos(golden * i), r * std::sin(golden * i), z);
        t.points.push_back(pd.center + pd.radius * u);
        t.normals.push_back(u);
      }
    } else {
      // closed (no boundary edge) is required; an edge shared by more than two faces, as CAD
      // exports have, does not matter to surface sampling or to a convex hull
      Expected<TriangleMesh> mesh = read_mesh(pd.file, pd.scale);
      if (!mesh) return bad_input(scene_file, pd.json_path + ".mesh", mesh.error().what());
      const MeshEdges edges = count_edges(*mesh);
      if (edges.boundary > 0)
        return bad_input(scene_file, pd.json_path + ".mesh", pd.file + ": the mesh is not closed: " + std::to_string(edges.boundary) +
                                                                 " boundary edges; an instrument part must be a closed surface");
      part.mesh = std::move(*mesh);
      if (const double want = mesh_surface_candidates(part.mesh, d.spacing); !(want <= kMaxInstrumentCandidates))
        return bad_input(scene_file, d.json_path + ".spacing", "a spacing of " + std::to_string(d.spacing) + " m would take " + std::to_string(want) +
                                                                  " surface samples on " + pd.json_path + " (" + pd.file +
                                                                  "), more than the limit of 8e6; choose a larger spacing");
      if (part.mesh.enclosed_volume() < 0.0)  // inward faces: turn them outward
        for (auto& t : part.mesh.triangles) std::swap(t[1], t[2]);
      sample_mesh_surface(part.mesh, d.spacing, t.points, t.normals);
    }
    part.count = static_cast<std::int32_t>(t.points.size()) - part.first;
    // sorted along the part's z (the shaft's axis): contact then searches only the stretch of a
    // long shaft that reaches the organs
    {
      std::vector<std::int32_t> order(static_cast<std::size_t>(part.count));
      std::iota(order.begin(), order.end(), part.first);
      std::stable_sort(order.begin(), order.end(), [&](std::int32_t a, std::int32_t b) { return t.points[a].z() < t.points[b].z(); });
      std::vector<Vec3> p(order.size()), n(order.size());
      for (std::size_t k = 0; k < order.size(); ++k) p[k] = t.points[order[k]], n[k] = t.normals[order[k]];
      std::copy(p.begin(), p.end(), t.points.begin() + part.first);
      std::copy(n.begin(), n.end(), t.normals.begin() + part.first);
    }
    if (part.jaw != JawSide::kFixed) {
      t.can_grasp = true;
      for (const Vec3& v : part.mesh.vertices) {
        t.jaw_length = std::max(t.jaw_length, v.z());
        x_lo = std::min(x_lo, v.x()), x_hi = std::max(x_hi, v.x());
      }
    }
    t.part_of.insert(t.part_of.end(), static_cast<std::size_t>(part.count), static_cast<std::int32_t>(p));
    t.parts.push_back(std::move(part));
  }
  t.jaw_half_width = 0.5 * (x_hi - x_lo);
  return t;
}

}  // namespace lapsph
