// Skinning the display surface to the physics particles (paper Sec. 4, eq. 12): precomputed kernel
// weights from each surface vertex to the particles within the support h, normalised to sum to 1.
//   order 0 (eq. 12):  u_v = sum_j w_vj u_j                 exact for translations
//   order 1:           x_v = sum_j w_vj (x_j + F_j (X_v - X_j))   exact for rigid and affine motion
// The paper notes eq. 12 "is weak in preserving the deformation details"; order 1 uses each
// particle's deformation gradient to carry the vertex's offset from the particle along.
#pragma once

#include <vector>

#include "lapsph/engine/kernels.h"
#include "lapsph/engine/materials.h"
#include "lapsph/engine/model.h"

namespace lapsph {

struct SkinWeights {
  std::vector<std::int32_t> begin;     // (vertices + 1) CSR offsets
  std::vector<std::int32_t> particle;  // particle index
  std::vector<double> weight;          // normalised kernel weight
  std::int32_t fallback_vertices = 0;  // vertices with no particle within h, bound to their nearest ones
};

// A vertex with no particle within h falls back to its `fallback` nearest particles, weighted by
// inverse distance; no weight is ever divided by zero.
SkinWeights compute_skin_weights(const std::vector<Vec3>& rest_vertices, const std::vector<Vec3>& rest_particles, const Kernel& kernel,
                                 int fallback = 4);

// Deformed vertices. `deformation` may be empty (order 0, eq. 12) or hold each particle's F (order 1).
void skin_vertices(const SkinWeights& w, const std::vector<Vec3>& rest_vertices, const std::vector<Vec3>& rest_particles,
                   const std::vector<Vec3>& particles, const std::vector<Mat3>& deformation, std::vector<Vec3>& out);

// The F of each particle of `body` (in the body's order) for order-1 skinning, from `position`
// (the State's): eq. 4 with the correction, as the force pass forms it, so a rigid motion gives its
// rotation exactly; the identity for a body without elasticity. `displacement` is scratch.
void skinning_deformation(const Model& model, std::int32_t body, const std::vector<Vec3>& position, std::vector<Vec3>& displacement,
                          std::vector<Mat3>& deformation);

}  // namespace lapsph
