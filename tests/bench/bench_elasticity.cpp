// The deformation column of the paper's Table 2: one full physics step for elastic cubes of 1,000
// to 5,000 particles (and up to 100,000 for scaling), on 1 and 2 threads, with the paper's time and
// the speed-up beside ours. One step = velocity Verlet substep: kick, drift, constraints, external
// and elastic forces (eqs. 4-10), kick.
//   ./build/tests/bench/bench_elasticity --benchmark_counters_tabular=true
//   (--benchmark_out=table2.csv --benchmark_out_format=csv writes CSV)
#include <benchmark/benchmark.h>

#include <chrono>

#include "lapsph/engine/elastic.h"
#include "lapsph/app/scene_json.h"
#include "lapsph/build/build_model.h"
#include "lapsph/engine/step.h"

using namespace lapsph;

namespace {

// Table 2 (ms): 1000..5000 physics points, deformation.
double paper_ms(std::int64_t n) {
  switch (n) {
    case 1000: return 5.3099;
    case 2000: return 11.3999;
    case 3000: return 17.6499;
    case 4000: return 23.7500;
    case 5000: return 30.1599;
  }
  return 0.0;
}

// A box of nx x ny x nz particles (spacing 5 mm) of the paper's liver law, clamped at its base,
// slightly deformed so every stage does real work.
struct Cube {
  SceneDesc scene;
  Model model;
};
Cube cube(int nx, int ny, int nz) {
  const double dx = 0.005;
  const std::string text = R"({"format": "lapsph-scene", "version": 1,
    "elasticity": {"correction": "linear"},
    "materials": {"liver": {"model": "organ_paper", "preset": "liver"}},
    "bodies": [{"name": "cube", "material": "liver", "spacing": 0.005,
      "shape": {"type": "box", "center": [0, 0, 0], "size": [)" + std::to_string(nx * dx) + ", " + std::to_string(ny * dx) + ", " +
                           std::to_string(nz * dx) + R"(]}}],
    "fixed": [{"region": {"type": "box", "center": [0, 0, )" + std::to_string(-0.5 * nz * dx) + R"(], "size": [1, 1, 0.006]}}]})";
  SceneDesc scene = parse_scene(text, "bench.json").value();
  Model model = build_model(scene).value();
  return {std::move(scene), std::move(model)};
}

void BM_DeformationStep(benchmark::State& st) {
  static const int dims[][3] = {{10, 10, 10}, {10, 10, 20}, {10, 15, 20}, {10, 20, 20}, {10, 20, 25}, {20, 20, 50}, {40, 50, 50}};
  const int* d = dims[st.range(0)];
  const Cube c = cube(d[0], d[1], d[2]);
  const Model& m = c.model;
  State s = initial_state(m);
  for (std::int32_t i = 0; i < m.particle_count(); ++i) s.position[i] += 1e-3 * Vec3(std::sin(i * 0.7), std::cos(i * 1.3), std::sin(i * 0.1));
  Scratch w = make_scratch(m);
  ThreadPool pool(static_cast<int>(st.range(1)));
  const Controls ctl = scripted_controls(m, 0.0);
  const double dt = rest_stable_substep(m);
  accumulate_external_forces(m, ctl, s, w, pool);
  accumulate_elastic_forces(m, s, w, pool);
  double seconds = 0;
  for (auto _ : st) {
    const auto t0 = std::chrono::steady_clock::now();
    kick(m, w, 0.5 * dt, s, pool);
    drift(m, dt, s, w, pool);
    apply_constraints(m, s, pool);
    accumulate_external_forces(m, ctl, s, w, pool);
    accumulate_elastic_forces(m, s, w, pool);
    kick(m, w, 0.5 * dt, s, pool);
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  const double ours = 1e3 * seconds / static_cast<double>(st.iterations());
  const std::int64_t n = m.particle_count();
  st.counters["particles"] = static_cast<double>(n);
  st.counters["ours_ms"] = ours;
  st.counters["ns_per_particle"] = 1e6 * ours / static_cast<double>(n);
  st.counters["paper_ms"] = paper_ms(n);
  st.counters["speedup"] = paper_ms(n) > 0 ? paper_ms(n) / ours : 0.0;
}

}  // namespace

BENCHMARK(BM_DeformationStep)->ArgsProduct({{0, 1, 2, 3, 4, 5, 6}, {1, 2}})->ArgNames({"size", "threads"})->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
