// Skin weights and skinning (see include/lapsph/engine/skinning.h).
#include "lapsph/engine/skinning.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "lapsph/engine/elastic.h"
#include "lapsph/engine/spatial_grid.h"

namespace lapsph {

SkinWeights compute_skin_weights(const std::vector<Vec3>& vertices, const std::vector<Vec3>& particles, const Kernel& kernel, int fallback) {
  SpatialGrid grid;  // cells of edge >= h: the 27 around a vertex hold every particle within h
  grid.build(particles, kernel.h);
  SkinWeights w;
  w.begin.push_back(0);
  for (const Vec3& v : vertices) {
    std::vector<std::pair<std::int32_t, double>> found;
    grid.for_each_near(v, [&](std::int32_t j) {
      const double W = kernel.value((particles[j] - v).norm());
      if (W > 0.0) found.emplace_back(j, W);
    });
    if (found.empty() && !particles.empty()) {
      // no particle within h: the nearest ones, by inverse distance (offset so a coincident one is finite)
      ++w.fallback_vertices;
      std::vector<std::pair<double, std::int32_t>> by_distance;
      for (std::size_t j = 0; j < particles.size(); ++j) by_distance.emplace_back((particles[j] - v).norm(), static_cast<std::int32_t>(j));
      const std::size_t k = std::min<std::size_t>(static_cast<std::size_t>(std::max(1, fallback)), by_distance.size());
      std::partial_sort(by_distance.begin(), by_distance.begin() + static_cast<std::ptrdiff_t>(k), by_distance.end());
      for (std::size_t a = 0; a < k; ++a) found.emplace_back(by_distance[a].second, 1.0 / (by_distance[a].first + 1e-6 * kernel.h));
    }
    std::sort(found.begin(), found.end());
    double total = 0.0;
    for (const auto& f : found) total += f.second;
    for (const auto& f : found) w.particle.push_back(f.first), w.weight.push_back(f.second / total);
    w.begin.push_back(static_cast<std::int32_t>(w.particle.size()));
  }
  return w;
}

void skin_vertices(const SkinWeights& w, const std::vector<Vec3>& rest_vertices, const std::vector<Vec3>& rest_particles,
                   const std::vector<Vec3>& particles, const std::vector<Mat3>& deformation, std::vector<Vec3>& out) {
  out.resize(rest_vertices.size());
  if (deformation.empty()) {
    // eq. 12, with the weights summing to 1: x_v = X_v + sum_j w_vj u_j, each particle's
    // displacement u_j = x_j - X_j computed once (a vertex has about 15 weights)
    thread_local std::vector<double> u;  // x, y, z interleaved with a pad, for aligned gathers
    u.resize(4 * particles.size());
    for (std::size_t j = 0; j < particles.size(); ++j) {
      const Vec3 d = particles[j] - rest_particles[j];
      u[4 * j] = d.x(), u[4 * j + 1] = d.y(), u[4 * j + 2] = d.z(), u[4 * j + 3] = 0.0;
    }
    const double* weight = w.weight.data();
    const std::int32_t* particle = w.particle.data();
    for (std::size_t v = 0; v + 1 < w.begin.size(); ++v) {
      double dx = 0, dy = 0, dz = 0;
      for (std::int32_t a = w.begin[v]; a < w.begin[v + 1]; ++a) {
        const double* uj = &u[4 * static_cast<std::size_t>(particle[a])];
        dx += weight[a] * uj[0], dy += weight[a] * uj[1], dz += weight[a] * uj[2];
      }
      out[v] = rest_vertices[v] + Vec3(dx, dy, dz);
    }
    return;
  }
  for (std::size_t v = 0; v + 1 < w.begin.size(); ++v) {
    Vec3 x = Vec3::Zero();
    for (std::int32_t a = w.begin[v]; a < w.begin[v + 1]; ++a) {
      const std::int32_t j = w.particle[a];
      x += w.weight[a] * (particles[j] + deformation[j] * (rest_vertices[v] - rest_particles[j]));
    }
    out[v] = x;
  }
}

void skinning_deformation(const Model& model, std::int32_t body, const std::vector<Vec3>& position, std::vector<Vec3>& displacement,
                          std::vector<Mat3>& deformation) {
  const BodyModel& b = model.bodies[static_cast<std::size_t>(body)];
  deformation.assign(static_cast<std::size_t>(b.count), Mat3::Identity());
  const ElasticModel& e = model.elastic;
  if (!e.enabled || e.neighbor_begin.empty()) return;
  displacement.resize(position.size());
  for (std::size_t i = 0; i < position.size(); ++i) displacement[i] = position[i] - model.rest_position[i];
  for (std::int32_t j = 0; j < b.count; ++j) {
    // a particle whose neighbours do not span 3D (a few on thin edges, or one left alone by the
    // sampling) has no F of its own: it takes the F of the body's nearest particle that has one
    const auto i = static_cast<std::size_t>(b.first + j);
    std::int32_t from = b.first + j;
    if (e.rank[i] < 3) {
      double best = std::numeric_limits<double>::infinity();
      for (std::int32_t k = b.first; k < b.first + b.count; ++k) {
        const double d = (model.rest_position[static_cast<std::size_t>(k)] - model.rest_position[i]).squaredNorm();
        if (e.rank[static_cast<std::size_t>(k)] == 3 && d < best) best = d, from = k;
      }
      if (e.rank[static_cast<std::size_t>(from)] < 3) continue;  // none in the body: the identity (eq. 12 for it)
    }
    deformation[static_cast<std::size_t>(j)] = deformation_gradient(e, displacement, from);
  }
}

}  // namespace lapsph
