// Triangle mesh measures (see include/lapsph/engine/mesh.h).
#include "lapsph/engine/mesh.h"

#include <map>

namespace lapsph {

double TriangleMesh::enclosed_volume() const {
  double v = 0.0;
  for (const auto& t : triangles) v += vertices[t[0]].dot(vertices[t[1]].cross(vertices[t[2]]));
  return v / 6.0;
}

std::int64_t TriangleMesh::open_or_inconsistent_edges() const {
  std::map<std::pair<std::int32_t, std::int32_t>, int> directed;
  for (const auto& t : triangles)
    for (int e = 0; e < 3; ++e) ++directed[{t[e], t[(e + 1) % 3]}];
  std::int64_t bad = 0;
  for (const auto& [edge, count] : directed) {
    auto back = directed.find({edge.second, edge.first});
    if (count != 1 || back == directed.end() || back->second != 1) ++bad;
  }
  return bad;
}

}  // namespace lapsph
