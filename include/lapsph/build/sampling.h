// Lattice sampling of primitive shapes into particles (paper Sec. 2 samples CT voxels; primitives
// use the same simple-cubic lattice). The lattice is aligned with the shape's bounding box and
// symmetric about its centre; a lattice point is a particle when it lies inside the shape, and each
// particle carries the cell volume dx^3.
#pragma once

#include <vector>

#include "lapsph/build/scene.h"

namespace lapsph {

// Number of lattice points per axis for an extent (round(extent / dx), at least 1).
long long lattice_points_per_axis(double extent, double spacing);

// Upper bound on the particles sample_lattice would make, computed without sampling.
double lattice_count_bound(const Shape& shape, double spacing);

std::vector<Vec3> sample_lattice(const Shape& shape, double spacing);

}  // namespace lapsph
