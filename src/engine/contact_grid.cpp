// Stage: uniform grid (paper Sec. 4). (state.position) => (scratch.contact.grid)
// N = L / h cells per axis over the box around the particles, h the contact search radius; each
// substep is one counting sort (include/lapsph/engine/spatial_grid.h). No allocation once the
// arrays have reached their largest size; bodies far apart coarsen the cells, keeping memory O(n).

#include "lapsph/engine/step.h"

namespace lapsph {

void build_grid(const Model& m, const State& s, SpatialGrid& g) { g.build(s.position, m.contact.cell); }

}  // namespace lapsph
