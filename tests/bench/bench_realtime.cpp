// Real time: wall milliseconds per simulated millisecond (one haptic tick at 1 kHz), the explicit
// reference (velocity Verlet, CFL 0.3) and the split integrator (CFL 0.3 and 0.9 of its measured
// stability limit; on the default scene also at 0.9 in the accurate mode) side by side in one run:
//   - the default scene (the CT liver and kidney, the paper's liver law, the grasper), rendering
//     and file outputs off, as `lapsph run` steps it;
//   - liver cubes (the paper's liver law, clamped base, gravity) of about 1k, 5k, 20k and 100k
//     particles.
// ms_per_sim_ms below 1 is real time. Rerun with
//   ./build/tests/bench/bench_realtime --benchmark_counters_tabular=true
// (add --benchmark_filter=Cube/1 etc. for one case; threads is the second argument).
#include <benchmark/benchmark.h>

#include <cmath>
#include <memory>

#include "lapsph/app/scene_json.h"
#include "lapsph/build/build_model.h"
#include "lapsph/engine/rigid.h"
#include "lapsph/engine/step.h"

using namespace lapsph;

namespace {

// the variants compared: 0 the explicit reference as shipped (velocity Verlet, CFL 0.3 of the
// dx / c_p estimate), 1 split at CFL 0.3 and 2 split at CFL 0.9 of the measured limit; the default
// scene also 3: split at CFL 0.9 in the accurate mode (the quadratic correction with the
// second-order quadrature, README Physics notes 9 and 11)
const char* integrator_name(int k) { return k == 0 ? "velocity_verlet" : "split"; }
const char* variant_name(int k) {
  return k == 0 ? "velocity_verlet cfl 0.3" : k == 1 ? "split cfl 0.3" : k == 2 ? "split cfl 0.9" : "split cfl 0.9 accurate";
}
double variant_cfl(int k) { return k >= 2 ? 0.9 : 0.3; }

struct Run {
  Model model;
  std::unique_ptr<RigidWorld> rigid;
};

// Steps a model as the loop does and reports wall time per simulated time.
void step_and_report(benchmark::State& st, const Model& m, RigidWorld* rigid, int threads) {
  State s = initial_state(m);
  ThreadPool pool(threads);
  if (TickFailure f; !settle(m, s, pool, f)) {  // as `lapsph run` starts: settled, when the scene says so
    st.SkipWithError(f.message.c_str());
    return;
  }
  Scratch w = make_scratch(m);
  std::int64_t ticks = 0;
  for (auto _ : st) {
    const Controls c = scripted_controls(m, state_time(m, s));
    step_tick(m, c, s, w, pool, rigid);
    if (w.failure.failed) {
      st.SkipWithError(w.failure.message.c_str());
      break;
    }
    ++ticks;
  }
  st.counters["particles"] = m.particle_count();
  st.counters["neighbours"] = m.particle_count() ? static_cast<double>(m.elastic.neighbor.size()) / static_cast<double>(m.particle_count()) : 0.0;
  st.counters["substeps_per_tick"] = ticks ? static_cast<double>(w.timers.calls[static_cast<int>(StageId::kConstraints)]) /
                                                 static_cast<double>(ticks)
                                           : 0.0;
  st.counters["cg_per_substep"] =
      w.volume.iterations_total > 0 ? static_cast<double>(w.volume.iterations_total) /
                                          static_cast<double>(w.timers.calls[static_cast<int>(StageId::kVolumeSolve)])
                                    : 0.0;
  // where a tick's time goes: ms per tick in the three costly stages
  for (auto [id, name] : {std::pair{StageId::kElasticity, "elastic_ms"}, std::pair{StageId::kVolumeSolve, "volume_ms"},
                          std::pair{StageId::kContact, "contact_ms"}})
    st.counters[name] = ticks ? 1e3 * w.timers.seconds[static_cast<int>(id)] / static_cast<double>(ticks) : 0.0;
  // seconds per tick over tick_dt: benchmark's own time per iteration, as a ratio
  st.counters["ms_per_sim_ms"] = benchmark::Counter(static_cast<double>(ticks) * m.tick_dt,
                                                    benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

// The default scene as shipped (variant 2: split, CFL 0.9), with the liver sampled at the shipped
// count or at `liver` particles (the finer real-time variant). Past the script's 0.3 s the
// instruments hold their last keyframe, so a long run measures the grasper held against the liver.
void BM_DefaultScene(benchmark::State& st) {
  SceneDesc scene = load_scene(LAPSPH_SOURCE_DIR "/assets/scenes/default.json").value();
  scene.simulation.integrator = st.range(0) == 0 ? IntegratorKind::kVelocityVerlet : IntegratorKind::kSplit;
  scene.simulation.cfl = variant_cfl(static_cast<int>(st.range(0)));
  scene.simulation.duration = 1.0;
  if (st.range(0) == 3) scene.elasticity.correction_order = 2, scene.elasticity.second_order_quadrature = true;
  if (st.range(2) > 0)
    for (BodyDesc& b : scene.bodies)
      if (b.name == "liver") b.particles = b.organ->particles = st.range(2);
  // The finer variant's split runs at CFL 0.8, not the shipped 0.9: at 0.9 the kidney's surface
  // under the finer liver rings near its step's limit, and whether it runs away within 10 s moves
  // with small changes (README "Benchmarks"; at 0.8 it runs clean, at about 2 substeps a tick)
  const bool finer = st.range(2) > 0 && st.range(0) == 2;
  if (finer) scene.simulation.cfl = 0.8;
  Model m = build_model(scene).value();
  auto rigid = RigidWorld::create(m);
  st.SetLabel(finer ? "split cfl 0.8" : variant_name(static_cast<int>(st.range(0))));
  step_and_report(st, m, rigid.get(), static_cast<int>(st.range(1)));
}

// A cube of the paper's liver with `n` particles per edge at 5 mm, its base clamped, under gravity.
void BM_LiverCube(benchmark::State& st) {
  const int edge = static_cast<int>(st.range(0));
  const double dx = 0.005, side = edge * dx;
  const std::string text = R"({"format": "lapsph-scene", "version": 1,
    "simulation": {"gravity": [0, 0, -9.81], "integrator": ")" + std::string(integrator_name(static_cast<int>(st.range(1)))) +
                           R"(", "cfl": )" + std::to_string(variant_cfl(static_cast<int>(st.range(1)))) + R"(},
    "elasticity": {"damping": 5, "correction": "linear"},  // the real-time mode, as the default scene
    "materials": {"liver": {"model": "organ_paper", "preset": "liver"}},
    "bodies": [{"name": "cube", "material": "liver", "spacing": 0.005,
                "shape": {"type": "box", "center": [0, 0, 0], "size": [)" + std::to_string(side) + ", " + std::to_string(side) + ", " +
                           std::to_string(side) + R"(]}}],
    "fixed": [{"region": {"type": "box", "center": [0, 0, )" + std::to_string(-0.5 * side) + R"(], "size": [1, 1, 0.0055]}}]})";
  SceneDesc scene = parse_scene(text, LAPSPH_SOURCE_DIR "/bench.json").value();
  Model m = build_model(scene).value();
  st.SetLabel(variant_name(static_cast<int>(st.range(1))));
  step_and_report(st, m, nullptr, static_cast<int>(st.range(2)));
}

}  // namespace

BENCHMARK(BM_DefaultScene)->ArgsProduct({{0, 1, 2, 3}, {1, 2}, {0, 5500}})->ArgNames({"variant", "threads", "liver"})->Unit(benchmark::kMillisecond)->MinTime(2.0);
// 10^3, 17^3, 27^3, 46^3 particles: about 1k, 5k, 20k and 100k
BENCHMARK(BM_LiverCube)->ArgsProduct({{10, 17, 27, 46}, {0, 1, 2}, {2}})->ArgNames({"edge", "variant", "threads"})->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK_MAIN();
