// Scene description -> the engine's Model, and the run's configuration beside it (after MuJoCo's
// model compiler: mjSpec in, mjModel out). The Model holds only what the step reads; RunConfig holds
// what the application around it reads: how long to run, what to write and draw, the haptic
// device's limits, what each body is, the stages built and why, and the warnings.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "lapsph/build/scene.h"
#include "lapsph/engine/model.h"
#include "lapsph/engine/skinning.h"
#include "lapsph/organ/prepare.h"

namespace lapsph {

// What a body is, besides its particles: for reports, outputs and display.
struct BodyInfo {
  std::string shape;            // the primitive, or the organ's recipe
  double shape_volume = 0.0;    // m^3, analytic volume of the primitive or of the selected voxels
  double sampled_volume = 0.0;  // m^3, sum of particle volumes
  double mass = 0.0;            // kg
  TriangleMesh surface;         // organs: the display surface at rest (empty for primitives)
  SkinWeights skin;             // organs: surface vertex -> this body's particles (local indices), eq. 12
  // organs, where the frame's triangle budget (render.triangles) is below the display surfaces':
  // `surface` decimated to this organ's share, with its own skin weights; empty otherwise
  TriangleMesh decimated_surface;
  SkinWeights decimated_skin;
  // what the frames draw (the VTK surfaces are `surface` always)
  const TriangleMesh& drawn_surface() const { return decimated_surface.triangles.empty() ? surface : decimated_surface; }
  const SkinWeights& drawn_skin() const { return decimated_surface.triangles.empty() ? skin : decimated_skin; }
  Vec3 color = Vec3::Ones();    // display colour, linear RGB
};

// A probe reads the displacement at a rest point of a body, interpolated from the particles within
// the skinning kernel's support, with its weights: u = sum_j w_j u_j, the weights summing to 1 (the
// display surface's eq. 12), so a point between particles or on the surface reads the motion there.
struct ProbeModel {
  std::string name;
  Vec3 point = Vec3::Zero();      // rest position, m
  std::int32_t particle = -1;     // nearest rest particle of the probed body (global index)
  double distance = 0.0;          // from the point to that particle, m
  std::vector<std::int32_t> particles;  // global indices of the interpolating particles
  std::vector<double> weights;    // their weights, summing to 1
};

// The probe's displacement from rest in `position` (the State's), m.
inline Vec3 probe_displacement(const ProbeModel& p, const std::vector<Vec3>& rest_position, const std::vector<Vec3>& position) {
  Vec3 u = Vec3::Zero();
  for (std::size_t a = 0; a < p.particles.size(); ++a) {
    const auto j = static_cast<std::size_t>(p.particles[a]);
    u += p.weights[a] * (position[j] - rest_position[j]);
  }
  return u;
}

// One pipeline stage and whether this scene builds it. The engine's stages carry the names of
// stage_name() (include/lapsph/engine/scratch.h); the outputs and the renderer follow them.
struct Stage {
  std::string name;
  bool built = false;
  std::string reason;  // why built or why not
};

struct RunConfig {
  std::string scene_file;
  std::string scene_name;
  std::int64_t ticks_total = 0;        // duration * haptic_rate, rounded
  std::int64_t ticks_per_frame = 1;    // haptic_rate / frame_rate, rounded
  double rest_stable_dt = 0.0;         // s, CFL limit at rest (infinity without elasticity)
  std::vector<std::string> materials;  // (materials) names, in the order of ElasticModel::laws
  std::vector<BodyInfo> bodies;        // (bodies)
  std::vector<ProbeModel> probes;
  OutputDesc outputs;
  RenderDesc render;    // frames drawn off-screen (render.enabled)
  HapticsDesc haptics;  // the device's safety filter, and a recording to replay
  std::optional<TaskModel> task;  // a training task, scored every tick (include/lapsph/app/task.h)
  std::vector<Stage> stages;
  std::vector<std::string> warnings;  // found while building; copied to the run summary

  bool stage_built(const std::string& name) const;
};

// A built scene: the engine's model and the run's configuration.
struct BuiltScene {
  Model model;
  RunConfig config;
};

// Limits checked before any particle is allocated.
struct BuildLimits {
  std::uint64_t memory_budget_bytes = 0;        // 0 = ask the system (80 % of available memory)
  std::string cache_dir = default_cache_dir();  // prepared organs ("" = no cache)
  // Called while organs are prepared: (body name, stage, fraction).
  std::function<void(const std::string&, const std::string&, double)> progress;
};

// Bytes the built model, state and scratch need per particle (used by the memory estimate).
std::uint64_t bytes_per_particle(const ElasticityDesc& elasticity);

// Builds the Model and the RunConfig from a checked scene: samples bodies, selects regions, finds
// probes, plans stages. Refuses (with the estimate) a scene whose particles would not fit in memory.
Expected<BuiltScene> build_scene(const SceneDesc& scene, const BuildLimits& limits = {});

// Display colours: the body's own, else by organ name (liver, kidney, ...), else a palette.
Vec3 body_color(const BodyDesc* desc, const std::string& name, std::size_t index);

// Available physical memory in bytes (MemAvailable), or 0 when unknown.
std::uint64_t available_memory_bytes();

// The Model alone, for callers that step the engine themselves (tests, benchmarks).
Expected<Model> build_model(const SceneDesc& scene, const BuildLimits& limits = {});

// (scene, model particles) => (model.elastic): neighbours, kernel gradients, densities, correction
// (src/build/elastic_precompute.cpp, paper Sec. 3.1).
void precompute_elastic(Model& model, const ElasticityDesc& settings, const std::vector<MaterialDesc>& materials);

}  // namespace lapsph
