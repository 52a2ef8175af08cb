// Initial state and the stable state hash.
#include <cstring>

#include "lapsph/state.h"

#include "lapsph/hash.h"

namespace lapsph {

State initial_state(const Model& model, const SceneDesc& scene) {
  State s;
  s.position = model.rest_position;
  s.velocity.assign(model.rest_position.size(), Vec3::Zero());
  for (std::int32_t i = 0; i < model.particle_count(); ++i)
    if (!model.clamped[i]) s.velocity[i] = scene.bodies[static_cast<std::size_t>(model.body_of[i])].velocity;
  return s;
}

std::uint64_t state_hash(const State& state) {
  Fnv1a h;
  h.mix(&state.tick, sizeof state.tick);
  const std::uint64_t n = state.position.size();
  h.mix(&n, sizeof n);
  for (const Vec3& x : state.position) h.mix(x.data(), 3 * sizeof(double));
  for (const Vec3& v : state.velocity) h.mix(v.data(), 3 * sizeof(double));
  return h.value;
}

}  // namespace lapsph
