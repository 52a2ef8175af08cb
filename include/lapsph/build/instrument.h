// Instruments built from their scene description: parts read from closed meshes (through the organ
// pipeline's mesh reader) or spheres, sampled into surface particles with outward normals (paper
// Sec. 4: "instruments represented by particles"). The result is the engine's InstrumentModel.
#pragma once

#include <string>
#include <vector>

#include "lapsph/build/scene.h"
#include "lapsph/engine/instrument.h"

namespace lapsph {

// Surface particles of a closed mesh at about `spacing`: dense barycentric samples thinned to the
// one nearest each cell centre of a `spacing` grid, with the cell's mean face normal. Deterministic.
void sample_mesh_surface(const TriangleMesh& mesh, double spacing, std::vector<Vec3>& points, std::vector<Vec3>& normals);

// The dense samples sample_mesh_surface would make at `spacing` before thinning (its memory is
// about 56 bytes each), counted without making them.
double mesh_surface_candidates(const TriangleMesh& mesh, double spacing);

// The most surface samples one instrument part may need before thinning: 8 million (about 450 MB).
// A finer spacing is refused, naming the part and the spacing (the default grasper at 1.5 mm needs
// about 1 % of it).
inline constexpr double kMaxInstrumentCandidates = 8e6;

// A UV sphere, outward, for display.
TriangleMesh sphere_mesh(const Vec3& center, double radius, int rings = 16, int segments = 32);

// Builds an instrument: reads and checks its meshes, samples its surface. Errors name the part.
Expected<InstrumentModel> build_instrument(const std::string& scene_file, const InstrumentDesc& desc);

}  // namespace lapsph
