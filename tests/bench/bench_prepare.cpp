// Organ preparation speed (paper Sec. 2), against the bars:
//   - the liver from the shipped 122 x 101 x 112 label map at 5,000 particles: at most 2 s;
//   - a synthetic 512 x 512 x 300 volume (an ellipsoidal organ of 0.8 x 0.8 x 1 mm voxels): at most 15 s.
// Each run is the whole pipeline from the file: read, select, sample, surface, Taubin, decimate to
// 20,000 triangles, skin weights. The time of each stage is a counter (seconds), from the progress
// callback, so the slow stage shows.
//   ./build/tests/bench/bench_prepare --benchmark_counters_tabular=true
#include <benchmark/benchmark.h>

#include <chrono>
#include <filesystem>
#include <map>

#include "lapsph/organ/prepare.h"

using namespace lapsph;

namespace {

const std::string kLabels = std::string(LAPSPH_SOURCE_DIR) + "/assets/data/totalseg/example_seg_fast_force_split.nii.gz";

void run(benchmark::State& st, const OrganRecipe& recipe, double bar_s) {
  std::map<std::string, double> stage_seconds;
  std::size_t particles = 0, triangles = 0;
  double volume_error = 0;
  for (auto _ : st) {
    stage_seconds.clear();
    auto last = std::chrono::steady_clock::now();
    std::string stage;
    auto progress = [&](const std::string& next, double) {
      const auto now = std::chrono::steady_clock::now();
      if (!stage.empty()) stage_seconds[stage] += std::chrono::duration<double>(now - last).count();
      stage = next, last = now;
    };
    auto organ = prepare_organ(recipe, "bench", "", progress);
    if (!organ) { st.SkipWithError(organ.error().what().c_str()); return; }
    particles = organ->points.size(), triangles = organ->surface.triangles.size();
    double sum = 0;
    for (double v : organ->volumes) sum += v;
    volume_error = sum / organ->organ_volume - 1;
  }
  st.counters["particles"] = static_cast<double>(particles);
  st.counters["triangles"] = static_cast<double>(triangles);
  st.counters["vol_err_%"] = 100 * volume_error;
  st.counters["bar_s"] = bar_s;
  for (const auto& [name, s] : stage_seconds) st.counters[name + "_s"] = s;
}

void BM_PrepareLiver5000(benchmark::State& st) {
  OrganRecipe r;
  r.source.file = kLabels;
  r.source.label = 5;
  r.particles = 5000;
  r.triangles = 20000;
  run(st, r, 2.0);
}
BENCHMARK(BM_PrepareLiver5000)->Unit(benchmark::kMillisecond)->Iterations(3);

std::string synthetic_volume() {
  const std::string path = (std::filesystem::temp_directory_path() / "lapsph_bench_512x512x300.nii").string();
  if (std::filesystem::exists(path)) return path;
  Volume v;
  v.dims = {512, 512, 300};
  v.linear = Mat3(Vec3(0.8e-3, 0.8e-3, 1e-3).asDiagonal());
  v.values.assign(static_cast<std::size_t>(v.count()), 0.0f);
  const Vec3 centre = v.position(255.5, 255.5, 149.5), axes(0.15, 0.12, 0.10);  // a 7.5 L ellipsoid
  for (std::int64_t k = 0; k < v.dims[2]; ++k)
    for (std::int64_t j = 0; j < v.dims[1]; ++j)
      for (std::int64_t i = 0; i < v.dims[0]; ++i) {
        const Vec3 p = (v.position(static_cast<double>(i), static_cast<double>(j), static_cast<double>(k)) - centre).cwiseQuotient(axes);
        if (p.squaredNorm() <= 1.0) v.values[static_cast<std::size_t>(v.index(i, j, k))] = 5.0f;
      }
  (void)write_nifti(path, v, 2);
  return path;
}

void BM_PrepareSynthetic512x512x300(benchmark::State& st) {
  OrganRecipe r;
  r.source.file = synthetic_volume();
  r.source.label = 5;
  r.particles = 5000;
  r.triangles = 20000;
  run(st, r, 15.0);
}
BENCHMARK(BM_PrepareSynthetic512x512x300)->Unit(benchmark::kMillisecond)->Iterations(1);

}  // namespace

BENCHMARK_MAIN();
