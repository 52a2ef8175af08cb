// Initial state and the stable state hash.
#include <cstring>

#include "lapsph/state.h"

namespace lapsph {

State initial_state(const Model& model, const SceneDesc& scene) {
  State s;
  s.position = model.rest_position;
  s.velocity.assign(model.rest_position.size(), Vec3::Zero());
  for (std::int32_t i = 0; i < model.particle_count(); ++i)
    if (!model.clamped[i]) s.velocity[i] = scene.bodies[static_cast<std::size_t>(model.body_of[i])].velocity;
  return s;
}

namespace {
constexpr std::uint64_t kFnvOffset = 14695981039346656037ull;
constexpr std::uint64_t kFnvPrime = 1099511628211ull;

void mix(std::uint64_t& h, const void* data, std::size_t bytes) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < bytes; ++i) h = (h ^ p[i]) * kFnvPrime;
}
}  // namespace

std::uint64_t state_hash(const State& state) {
  std::uint64_t h = kFnvOffset;
  mix(h, &state.tick, sizeof state.tick);
  const std::uint64_t n = state.position.size();
  mix(h, &n, sizeof n);
  for (const Vec3& x : state.position) mix(h, x.data(), 3 * sizeof(double));
  for (const Vec3& v : state.velocity) mix(h, v.data(), 3 * sizeof(double));
  return h;
}

}  // namespace lapsph
