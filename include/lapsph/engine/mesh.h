// Triangle meshes: the organs' display surfaces, the instruments' parts and the static environment.
// The engine reads them only as rigid geometry for Bullet (src/engine/rigid_world.cpp); building
// them is the organ pipeline's work (include/lapsph/organ/surface.h).
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "lapsph/engine/types.h"

namespace lapsph {

struct TriangleMesh {
  std::vector<Vec3> vertices;                          // m, patient frame
  std::vector<std::array<std::int32_t, 3>> triangles;  // counter-clockwise seen from outside
  double enclosed_volume() const;                      // signed: positive when the normals point outwards, m^3
  // Edges used other than exactly once in each direction (0 for a closed, consistently oriented mesh).
  std::int64_t open_or_inconsistent_edges() const;
};

}  // namespace lapsph
