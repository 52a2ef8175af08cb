// Organ surfaces for display (paper Sec. 2: "surface meshes of organs ... reconstructed by
// employing marching cube method"). Marching tetrahedra on the voxel-centre grid: each cube is split
// into the six Kuhn tetrahedra around its main diagonal, a split that neighbouring cubes share, so
// the surface is closed and every edge is shared by exactly two triangles. Then Taubin's
// lambda|mu smoothing, which removes the voxel steps without the shrinking of plain Laplacian
// smoothing.
#pragma once

#include <array>
#include <vector>

#include "lapsph/engine/mesh.h"
#include "lapsph/organ/volume.h"

namespace lapsph {


// The boundary of the mask's voxels at the iso-level 1/2 between voxel centres. With
// `blur_voxels` > 0 the indicator (1 inside, 0 outside) is first blurred by a Gaussian of that sigma
// (in voxels, along each axis), and each vertex is placed where the blurred field crosses the
// iso-level along its edge. The binary surface's vertices sit on the voxel staircase, whose terraces
// on a gently sloping face are many voxels long and survive any Taubin smoothing that keeps the
// shape; the blurred field crosses the level smoothly there. At level 1/2 the blur would shrink a
// convex region of radius R by about sigma^2 / R (0.3 mm at R = 3 cm and sigma = one 3 mm voxel);
// the level is instead the one that keeps as many grid nodes inside as the mask has voxels, so the
// volume is kept. Parts thinner than about a sigma still fade out.
TriangleMesh extract_surface(const OrganMask& mask, double blur_voxels = 0.0);

// Taubin smoothing: `iterations` pairs of a shrinking (lambda) and an inflating (mu) Laplacian step.
void taubin_smooth(TriangleMesh& mesh, int iterations, double lambda = 0.5, double mu = -0.53);

// Quadric-error edge collapses down to `target_triangles` (or until no collapse keeps the mesh a
// closed, unflipped 2-manifold). A closed, outward-oriented input stays closed and outward-oriented.
// Deterministic.
TriangleMesh decimate(const TriangleMesh& mesh, std::int64_t target_triangles);

}  // namespace lapsph
