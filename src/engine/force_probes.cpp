// Stage: force probes. (model.force_probe_*, scratch.force, scratch.probe_external,
// scratch.volume.solved_force) => (scratch.probe_force)
//
// A force probe reads the tissue's internal force on a region R: F_R = sum over i in R of f_i^int,
// where f^int is the force of the elastic stress (eqs. 6-7; with the split integrator, its explicit
// part plus the implicit pressure's force), and of the hourglass control. Every pair's force acts
// on both particles, equal and opposite (f_ij = V_i V_j (P_i B_i + P_j B_j) grad W_ij), so the pairs
// inside R cancel and F_R is the force that the rest of the body exerts on R across its boundary:
// the section force of a cut there. At rest it balances what acts on R from outside the tissue
// (gravity, loads, contact): a load cell inside the tissue. The external part of each particle's
// force is what accumulate_external_forces recorded for it, taken off again.
#include "lapsph/engine/elastic.h"
#include "lapsph/engine/step.h"

namespace lapsph {

void force_probe_forces(const Model& model, Scratch& w) {
  const bool pressure = model.integrator == IntegratorKind::kSplit && model.elastic.enabled;
  for (std::size_t p = 0; p < model.force_probe_names.size(); ++p) {
    Vec3 f = Vec3::Zero();
    if (model.elastic.enabled) {
      for (std::int32_t k = model.force_probe_begin[p]; k < model.force_probe_begin[p + 1]; ++k) {
        const std::int32_t i = model.force_probe_particles[static_cast<std::size_t>(k)];
        f += w.force[i] - w.probe_external[static_cast<std::size_t>(k)];
        if (pressure) f += w.volume.solved_force[i].head<3>();
      }
    }
    w.probe_force[p] = f;
  }
}

}  // namespace lapsph
