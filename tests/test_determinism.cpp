// Determinism: the same scene, build and thread count give the same state hash after N ticks, and
// (our claim, see README) so do different thread counts: every stage writes only its own particles
// and sums in a fixed order, so results are bit-identical across thread counts.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <random>
#include <thread>

#include "lapsph/app/loop.h"
#include "test_scenes.h"

using namespace lapsph;

namespace {

// The beam at 1 mm spacing without elasticity: 160,000 particles, enough that the per-particle
// stages split across 2 and 3 threads (ThreadPool::kTrivialGrain items per thread at least).
const std::string kFineBeam = lapsph::test::edit(
    lapsph::test::edit(lapsph::test::kBeamScene, "\"spacing\": 0.01", "\"spacing\": 0.001"), "\"outputs\"",
    "\"elasticity\": {\"enabled\": false}, \"outputs\"");
// The elastic beam at 2.5 mm: 2,560 particles, split by the SPH stages (kHeavyGrain per thread).
const std::string kElasticBeam = lapsph::test::edit(lapsph::test::kBeamScene, "\"spacing\": 0.01", "\"spacing\": 0.0025");

std::uint64_t run_hash(int threads, std::int64_t ticks, const std::string& text = kFineBeam) {
  auto scene = parse_scene(text, "t.json");
  auto built = build_scene(*scene);
  const Model* model = built ? &built->model : nullptr;
  State s = initial_state(*model);
  Scratch w = make_scratch(*model);
  ThreadPool pool(threads);
  SteadyClock clock;
  RunReport r = run_loop(*built, s, w, pool, {ticks, false}, clock, {});
  EXPECT_EQ(r.final_hash, state_hash(s));
  return r.final_hash;
}

}  // namespace

TEST(Determinism, SameThreadCountSameHash) {
  EXPECT_EQ(run_hash(1, 50), run_hash(1, 50));
  EXPECT_EQ(run_hash(2, 50), run_hash(2, 50));
}

TEST(Determinism, HashesAgreeAcrossThreadCounts) {
  const std::uint64_t one = run_hash(1, 50);
  EXPECT_EQ(one, run_hash(2, 50));
  EXPECT_EQ(one, run_hash(3, 50));
  EXPECT_EQ(run_hash(1, 50, lapsph::test::kBeamScene), run_hash(7, 50, lapsph::test::kBeamScene));
}

TEST(Determinism, ElasticHashesAgreeAcrossThreadCounts) {
  const std::uint64_t one = run_hash(1, 10, kElasticBeam);
  EXPECT_EQ(one, run_hash(1, 10, kElasticBeam));
  EXPECT_EQ(one, run_hash(2, 10, kElasticBeam));
  EXPECT_EQ(one, run_hash(3, 10, kElasticBeam));
  EXPECT_EQ(one, run_hash(5, 10, kElasticBeam)) << "more threads than this machine's cores: 512 particles each";
}

TEST(Determinism, HashSeesEveryTickAndOneUlp) {
  EXPECT_NE(run_hash(1, 5), run_hash(1, 6));
  State a;
  a.position = {Vec3(0.1, 0.2, 0.3)};
  a.velocity = {Vec3::Zero()};
  State b = a;
  b.position[0].y() = std::nextafter(0.2, 1.0);
  EXPECT_NE(state_hash(a), state_hash(b));
  State c = a;
  c.tick = 1;
  EXPECT_NE(state_hash(a), state_hash(c));
}

TEST(Determinism, HashOfAKnownStateIsStable) {
  // FNV-1a over the documented byte layout, computed independently here
  State s;
  s.tick = 3;
  s.position = {Vec3(1.0, -2.0, 0.5)};
  s.velocity = {Vec3(0.0, 0.25, -1.0)};
  std::uint64_t h = 14695981039346656037ull;
  auto mix = [&](const void* p, std::size_t n) {
    for (std::size_t i = 0; i < n; ++i) h = (h ^ static_cast<const unsigned char*>(p)[i]) * 1099511628211ull;
  };
  const std::int64_t tick = 3;
  const std::uint64_t n = 1;
  mix(&tick, 8), mix(&n, 8), mix(s.position[0].data(), 24), mix(s.velocity[0].data(), 24);
  EXPECT_EQ(state_hash(s), h);
}

TEST(Determinism, ResumingFromASavedStateIsBitIdentical) {
  auto scene = parse_scene(lapsph::test::kBeamScene, "t.json");
  auto built = build_scene(*scene);
  const Model* model = built ? &built->model : nullptr;
  ThreadPool pool(2);
  SteadyClock clock;
  State straight = initial_state(*model);
  Scratch w1 = make_scratch(*model);
  run_loop(*built, straight, w1, pool, {40, false}, clock, {});
  State resumed = initial_state(*model);
  Scratch w2 = make_scratch(*model);
  run_loop(*built, resumed, w2, pool, {17, false}, clock, {});
  State saved = resumed;  // what a replay stores
  Scratch w3 = make_scratch(*model);
  run_loop(*built, saved, w3, pool, {23, false}, clock, {});
  EXPECT_EQ(state_hash(saved), state_hash(straight));
}
