// Surface meshes from files, and closed meshes turned into voxel masks (so that organs and
// instruments from meshes are sampled exactly as organs from CT are).
#pragma once

#include "lapsph/organ/surface.h"

namespace lapsph {

struct MeshEdges {
  std::int64_t boundary = 0;      // edges used by one triangle: holes
  std::int64_t non_manifold = 0;  // edges used by more than two
};
MeshEdges count_edges(const TriangleMesh& mesh);

// Any format assimp reads (STL, OBJ, PLY, glTF, ...), all meshes of the file in one, vertices
// welded by position and scaled by `scale` (0.001 for a file in mm).
Expected<TriangleMesh> read_mesh(const std::string& path, double scale);

// The same, refused unless closed (the message counts the boundary edges); faces are then oriented
// consistently, with outward normals.
Expected<TriangleMesh> read_closed_mesh(const std::string& path, double scale);

// A label volume (1 inside, 0 outside) of cubic voxels of edge `voxel` over the mesh's bounds plus
// a voxel of margin, by ray parity along z through each column of voxel centres.
Volume voxelize(const TriangleMesh& closed_mesh, double voxel);

}  // namespace lapsph
