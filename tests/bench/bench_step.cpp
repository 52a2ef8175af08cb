// Tick cost of the loop without elasticity (external forces, integration, constraints) against the
// particle count and the thread count, side by side in one run:
//   ./build/tests/bench/bench_step --benchmark_counters_tabular=true
#include <benchmark/benchmark.h>

#include "lapsph/app/scene_json.h"
#include "lapsph/build/build_model.h"
#include "lapsph/engine/step.h"

using namespace lapsph;

namespace {

struct Built {
  SceneDesc scene;
  Model model;
};

Built cube(double spacing) {
  const std::string text = R"({"format": "lapsph-scene", "version": 1, "simulation": {"max_substep": 2.5e-4},
    "materials": {"m": {"youngs_modulus": 1e4, "poisson_ratio": 0.45, "density": 1060}},
    "bodies": [{"name": "cube", "material": "m", "spacing": )" + std::to_string(spacing) + R"(,
                "shape": {"type": "box", "center": [0, 0, 0], "size": [0.1, 0.1, 0.1]}}],
    "fixed": [{"region": {"type": "box", "center": [0, 0, -0.05], "size": [1, 1, 0.02]}}]})";
  SceneDesc scene = parse_scene(text, "bench.json").value();
  Model model = build_model(scene).value();
  return {std::move(scene), std::move(model)};
}

void BM_Tick(benchmark::State& st) {
  const Built b = cube(0.1 / static_cast<double>(st.range(0)));  // range(0) particles per edge
  const Model& m = b.model;
  State s = initial_state(m);
  Scratch w = make_scratch(m);
  ThreadPool pool(static_cast<int>(st.range(1)));
  const Controls c = scripted_controls(m, 0.0);
  for (auto _ : st) step_tick(m, c, s, w, pool, nullptr);
  const double particle_substeps = static_cast<double>(m.particle_count()) * m.min_substeps_per_tick;
  st.counters["particles"] = m.particle_count();
  st.counters["particle_substeps_per_s"] =
      benchmark::Counter(particle_substeps * static_cast<double>(st.iterations()), benchmark::Counter::kIsRate);
}

}  // namespace

BENCHMARK(BM_Tick)->ArgsProduct({{10, 20, 40}, {1, 2}})->ArgNames({"edge", "threads"})->Unit(benchmark::kMicrosecond);
BENCHMARK_MAIN();
