// The collision column of the paper's Table 2: one uniform-grid rebuild plus instrument-organ
// contact (the pressure mask on and off), for 1,000-5,000 organ particles and one instrument (the
// LapGym grasper: shaft and jaws, 1.5 mm surface spacing) pressed 3 mm into the organ. The paper's
// time for the same particle count is printed beside ours (paper_ms, measured on its 2011 hardware).
//   ./build/tests/bench/bench_contact --benchmark_counters_tabular=true
#include <benchmark/benchmark.h>

#include "lapsph/app/scene_json.h"
#include "lapsph/build/build_model.h"
#include "lapsph/engine/step.h"

using namespace lapsph;

namespace {

// Table 2, "Collision (ms)", by physics point count
double paper_collision_ms(int n) {
  switch (n) {
    case 1000: return 0.7799;
    case 2000: return 1.8800;
    case 3000: return 2.8099;
    case 4000: return 4.0699;
    case 5000: return 5.0000;
    default: return 0.0;
  }
}

void BM_GridAndContact(benchmark::State& st) {
  const int n = static_cast<int>(st.range(0));
  const bool mask = st.range(1) != 0;
  const double dx = 0.004, height = dx * n / 100.0;  // a 10 x 10 column of n / 100 layers, top at z = 0
  const std::string text = R"({"format": "lapsph-scene", "version": 1, "simulation": {"gravity": [0, 0, 0]},
    "elasticity": {"correction": "linear"},
    "materials": {"m": {"youngs_modulus": 1e4, "poisson_ratio": 0.45, "density": 1060}},
    "bodies": [{"name": "organ", "material": "m", "spacing": 0.004,
                "shape": {"type": "box", "center": [0, 0, )" + std::to_string(-0.5 * height) + R"(], "size": [0.04, 0.04, )" +
                           std::to_string(height) + R"(]}}],
    "contact": {"pressure_mask": )" + std::string(mask ? "true" : "false") + R"(},
    "instruments": [{"name": "grasper", "spacing": 0.0015,
      "parts": [{"mesh": "assets/data/lapgym/instrument_shaft.stl"},
                {"mesh": "assets/data/lapgym/forceps_jaw_left.stl", "jaw": "left"},
                {"mesh": "assets/data/lapgym/forceps_jaw_right.stl", "jaw": "right"}],
      "trocar": [0, 0, 0.15], "direction": [0, 0, -1],
      "keyframes": [{"time": 0, "insertion": 0.127, "jaw_deg": 20}]}]})";
  SceneDesc scene = parse_scene(text, LAPSPH_SOURCE_DIR "/bench.json").value();
  Model m = build_model(scene).value();
  State s = initial_state(m);
  Scratch w = make_scratch(m);
  const Controls c = scripted_controls(m, 0.0);
  ThreadPool pool(1);
  begin_contact_tick(m, w);
  resolve_contacts(m, c, 0.0, 1.0, 1e-4, s, w, pool);  // the first pass pushes the organ out of the jaws
  std::int64_t pairs = 0;
  for (auto _ : st) {
    w.contact.pairs_tested = 0;
    resolve_contacts(m, c, 0.0, 1.0, 1e-4, s, w, pool);
    pairs = w.contact.pairs_tested;
  }
  st.counters["particles"] = m.particle_count();
  st.counters["tool_particles"] = static_cast<double>(m.instruments[0].points.size());
  st.counters["pairs_tested"] = static_cast<double>(pairs);
  st.counters["cells"] = static_cast<double>(w.contact.grid.cells());
  st.counters["paper_ms"] = paper_collision_ms(n);
  st.counters["ours_ms"] = benchmark::Counter(1e-3, benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}

}  // namespace

BENCHMARK(BM_GridAndContact)->ArgsProduct({{1000, 2000, 3000, 4000, 5000}, {1, 0}})->ArgNames({"particles", "mask"})->Unit(benchmark::kMicrosecond);
BENCHMARK_MAIN();
