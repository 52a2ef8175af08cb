// Rendering on llvmpipe (or a GPU, where EGL finds one), beside the paper's Table 2 integration
// (surface coupling, i.e. skinning) and rendering columns:
//   - a 1280x720 frame of the default liver scene (20k + 5k triangles): skinning, upload, draw and
//     read-back (bar: 25 ms on llvmpipe);
//   - the bare draw of the same meshes in the same run (our overhead: at most 20 % of the frame);
//   - skinning 20k vertices on the CPU (bar: 0.5 ms);
//   - a 320x240 regression frame (bar: 15 ms), with all triangles and at the frame's level of
//     detail (render.triangles "auto", the default: 6,400 triangles at 320x240);
//   - the frame at two render-mesh levels of detail (the scene's surface.triangles);
//   - the same frames skinned on the GPU (compute shaders; render.skinning = "gpu"): the frame minus
//     the bare draw is what skinning and upload cost on each side.
//   ./build/tests/bench/bench_render --benchmark_counters_tabular=true
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdlib>
#include <map>
#include <tuple>

#include "lapsph/app/scene_json.h"
#include "lapsph/render/render.h"
#include "lapsph/engine/skinning.h"

using namespace lapsph;

namespace {

// Table 2 of the paper (ms): integration (surface coupling) and rendering, 1,000-5,000 particles.
constexpr double kPaperIntegrationMs = 0.16, kPaperRenderingMs = 0.62;

struct Fixture {
  BuiltScene built;
  const Model& model() const { return built.model; }
  State state;
  std::unique_ptr<Renderer> renderer;
};

// The default scene with the liver's display mesh at `liver_triangles`, deformed a little, skinned
// on the CPU (gpu = 0) or the GPU (gpu = 1), drawn whole (fitted = 0: render.triangles "all") or at
// the frame's level of detail (fitted = 1: "auto", one triangle per 12 pixels).
Fixture& fixture(int width, int height, long long liver_triangles, long long gpu = 0, long long fitted = 0) {
  static std::map<std::tuple<int, int, long long, long long, long long>, Fixture> cache;
  auto key = std::make_tuple(width, height, liver_triangles, gpu, fitted);
  auto it = cache.find(key);
  if (it != cache.end()) return it->second;
  auto scene = load_scene(std::string(LAPSPH_SOURCE_DIR) + "/assets/scenes/default.json");
  if (!scene) std::abort();
  scene->render.width = width, scene->render.height = height;
  scene->render.skinning = gpu ? RenderDesc::kGpuSkinning : RenderDesc::kCpuSkinning;
  scene->bodies[0].organ->triangles = liver_triangles;
  scene->render.triangles = fitted ? RenderDesc::kAutoTriangles : 0;
  auto built = build_scene(*scene);
  if (!built) std::abort();
  Fixture f;
  f.built = std::move(*built);
  f.state.position = f.model().rest_position;
  for (std::size_t i = 0; i < f.state.position.size(); ++i) f.state.position[i].z() -= 0.002 * std::sin(40.0 * f.model().rest_position[i].x());
  f.state.velocity.assign(f.state.position.size(), Vec3::Zero());
  auto r = Renderer::create(f.built, f.built.config.render, default_shader_dir());
  if (!r) std::abort();
  f.renderer = std::move(*r);
  return cache.emplace(key, std::move(f)).first->second;
}

std::size_t triangles(const BuiltScene& scene) {
  std::size_t n = 0;
  for (const BodyInfo& b : scene.config.bodies) n += b.drawn_surface().triangles.size();
  return n;
}

void BM_Frame(benchmark::State& st) {
  Fixture& f = fixture(static_cast<int>(st.range(0)), static_cast<int>(st.range(1)), st.range(2), st.range(3), st.range(4));
  Image image;
  double skin = 0, upload = 0, draw = 0;
  for (auto _ : st) {
    if (!f.renderer->render(f.built, f.state, image)) st.SkipWithError("render failed");
    skin += f.renderer->last_skin_seconds(), upload += f.renderer->last_upload_seconds(), draw += f.renderer->last_draw_seconds();
  }
  const double n = static_cast<double>(st.iterations());
  st.counters["triangles"] = static_cast<double>(triangles(f.built));
  st.counters["skin_ms"] = 1e3 * skin / n;
  st.counters["upload_ms"] = 1e3 * upload / n;
  st.counters["draw_readback_ms"] = 1e3 * draw / n;
  st.counters["overhead_%"] = 100 * (skin + upload) / (skin + upload + draw);
  st.counters["paper_render_ms"] = kPaperRenderingMs;
  st.counters["paper_integr_ms"] = kPaperIntegrationMs;
  st.SetLabel(std::string(st.range(3) ? "gpu skinning, " : "cpu skinning, ") + f.renderer->gl_renderer());
}
BENCHMARK(BM_Frame)
    ->ArgNames({"w", "h", "tris", "gpu", "fitted"})
    ->Args({1280, 720, 20000, 0, 0})
    ->Args({1280, 720, 20000, 1, 0})
    ->Args({1280, 720, 5000, 0, 0})
    ->Args({1280, 720, 5000, 1, 0})
    ->Args({320, 240, 20000, 0, 0})
    ->Args({320, 240, 20000, 1, 0})
    ->Args({320, 240, 20000, 0, 1})
    ->Unit(benchmark::kMillisecond)
    ->MinTime(1.0);

void BM_BareDraw(benchmark::State& st) {
  Fixture& f = fixture(static_cast<int>(st.range(0)), static_cast<int>(st.range(1)), st.range(2), 0, st.range(3));
  Image image;
  if (!f.renderer->render(f.built, f.state, image)) st.SkipWithError("render failed");
  const CameraPose pose = camera_pose(f.built.config.render.camera, 0.0);
  for (auto _ : st)
    if (!f.renderer->redraw(pose, image)) st.SkipWithError("draw failed");
  st.counters["triangles"] = static_cast<double>(triangles(f.built));
}
BENCHMARK(BM_BareDraw)
    ->ArgNames({"w", "h", "tris", "fitted"})
    ->Args({1280, 720, 20000, 0})
    ->Args({1280, 720, 5000, 0})
    ->Args({320, 240, 20000, 0})
    ->Args({320, 240, 20000, 1})->Unit(benchmark::kMillisecond)->MinTime(1.0);

// CPU skinning (eq. 12) of the liver's display mesh at about 20k vertices (40k triangles).
void BM_Skin20kVertices(benchmark::State& st) {
  Fixture& f = fixture(320, 240, 40000);
  const BodyModel& liver = f.model().bodies[0];
  const BodyInfo& liver_surface = f.built.config.bodies[0];
  const std::vector<Vec3> rest(f.model().rest_position.begin() + liver.first, f.model().rest_position.begin() + liver.first + liver.count);
  const std::vector<Vec3> moved(f.state.position.begin() + liver.first, f.state.position.begin() + liver.first + liver.count);
  std::vector<Vec3> out;
  for (auto _ : st) {
    skin_vertices(liver_surface.skin, liver_surface.surface.vertices, rest, moved, {}, out);
    benchmark::DoNotOptimize(out.data());
  }
  st.counters["vertices"] = static_cast<double>(liver_surface.surface.vertices.size());
  st.counters["weights"] = static_cast<double>(liver_surface.skin.weight.size());
  st.counters["paper_integr_ms"] = kPaperIntegrationMs;
}
BENCHMARK(BM_Skin20kVertices)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
