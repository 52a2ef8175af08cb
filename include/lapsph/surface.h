// Organ surfaces for display (paper Sec. 2: "surface meshes of organs ... reconstructed by
// employing marching cube method"). Marching tetrahedra on the voxel-centre grid: each cube is split
// into the six Kuhn tetrahedra around its main diagonal, a split that neighbouring cubes share, so
// the surface is closed and every edge is shared by exactly two triangles. Then Taubin's
// lambda|mu smoothing, which removes the voxel steps without the shrinking of plain Laplacian
// smoothing.
#pragma once

#include <array>
#include <vector>

#include "lapsph/volume.h"

namespace lapsph {

struct TriangleMesh {
  std::vector<Vec3> vertices;                       // m, patient frame
  std::vector<std::array<std::int32_t, 3>> triangles;  // counter-clockwise seen from outside

  double enclosed_volume() const;  // signed: positive when the normals point outwards, m^3
  // Edges used other than exactly once in each direction (0 for a closed, consistently oriented mesh).
  std::int64_t open_or_inconsistent_edges() const;
};

// The boundary of the mask's voxels at the iso-level 1/2 between voxel centres.
TriangleMesh extract_surface(const OrganMask& mask);

// Taubin smoothing: `iterations` pairs of a shrinking (lambda) and an inflating (mu) Laplacian step.
void taubin_smooth(TriangleMesh& mesh, int iterations, double lambda = 0.5, double mu = -0.53);

// Quadric-error edge collapses down to `target_triangles` (or until no collapse keeps the mesh a
// closed, unflipped 2-manifold). A closed, outward-oriented input stays closed and outward-oriented.
// Deterministic.
TriangleMesh decimate(const TriangleMesh& mesh, std::int64_t target_triangles);

}  // namespace lapsph
