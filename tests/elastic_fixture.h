// Helpers for the elasticity tests: a block of particles built from a scene, and force evaluation
// at a prescribed configuration.
#pragma once

#include <string>

#include "lapsph/app/loop.h"
#include "lapsph/app/scene_json.h"
#include "lapsph/engine/elastic.h"
#include "lapsph/engine/step.h"

namespace lapsph::test {

struct Block {
  SceneDesc scene;
  Model model;
  RunConfig config;
};

// A box of nx x ny x nz particles at spacing dx, centred at the origin, no gravity.
// `material` and `elasticity` are JSON objects; `extra` goes into the top level.
inline Block make_block(int nx, int ny, int nz, double dx, const std::string& material,
                        const std::string& elasticity = "{}", const std::string& extra = "") {
  const std::string text = R"({"format": "lapsph-scene", "version": 1, "simulation": {"gravity": [0, 0, 0]},
    "elasticity": )" + elasticity + R"(, "materials": {"m": )" + material + R"(},
    "bodies": [{"name": "block", "material": "m", "spacing": )" + std::to_string(dx) + R"(,
      "shape": {"type": "box", "center": [0, 0, 0], "size": [)" + std::to_string(nx * dx) + ", " + std::to_string(ny * dx) +
                           ", " + std::to_string(nz * dx) + "]}}]" + extra + "}";
  auto scene = parse_scene(text, "block.json");
  if (!scene) throw std::runtime_error(scene.error().what());
  auto built = build_scene(*scene);
  if (!built) throw std::runtime_error(built.error().what());
  return {*scene, built->model, built->config};
}

inline const std::string kSoft = R"({"youngs_modulus": 10000, "poisson_ratio": 0.3, "density": 1000})";

// A state at positions x, at rest.
inline State still_at(const std::vector<Vec3>& x) {
  State s;
  s.position = x;
  s.velocity.assign(x.size(), Vec3::Zero());
  return s;
}

// Elastic (and hourglass) forces at positions x, with nothing else acting.
inline Scratch forces_at(const Model& m, const std::vector<Vec3>& x) {
  const State s = still_at(x);
  Scratch w = make_scratch(m);
  ThreadPool pool(1);
  for (Vec3& f : w.force) f.setZero();
  accumulate_elastic_forces(m, s, w, pool);
  if (m.elastic.settings.hourglass > 0) accumulate_hourglass_forces(m, s, w, pool);
  return w;
}

// Positions X -> F X for every particle.
inline std::vector<Vec3> affine(const Model& m, const Mat3& F, const Vec3& t = Vec3::Zero()) {
  std::vector<Vec3> x;
  for (const Vec3& X : m.rest_position) x.push_back(F * X + t);
  return x;
}

// Particles at least `depth` from every face of the block (their neighbours have full support too).
inline std::vector<int> interior(const Model& m, double half_x, double half_y, double half_z, double depth) {
  std::vector<int> out;
  for (int i = 0; i < m.particle_count(); ++i) {
    const Vec3& X = m.rest_position[i];
    if (half_x - std::abs(X.x()) >= depth && half_y - std::abs(X.y()) >= depth && half_z - std::abs(X.z()) >= depth) out.push_back(i);
  }
  return out;
}

}  // namespace lapsph::test
