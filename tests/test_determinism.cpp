// Determinism: the same scene, build and thread count give the same state hash after N ticks, and
// (our claim, see README) so do different thread counts: every stage writes only its own particles
// and sums in a fixed order, so results are bit-identical across thread counts.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <mutex>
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

// Chunks are claimed by whichever thread is free, but they are the same chunks every time for the
// same n and thread count: contiguous, covering each index once, between one and
// kChunksPerThread per thread.
TEST(ThreadPool, EveryIndexExactlyOnceInContiguousChunks) {
  for (int threads : {1, 2, 3, 5}) {
    ThreadPool pool(threads);
    for (std::int64_t n : {0, 1, 7, 100, 1001}) {
      std::vector<std::pair<std::int64_t, std::int64_t>> first;
      for (int run = 0; run < 3; ++run) {
        std::vector<int> hits(static_cast<std::size_t>(n), 0);
        std::vector<std::pair<std::int64_t, std::int64_t>> chunks;
        std::mutex m;
        pool.parallel_for(n, [&](std::int64_t b, std::int64_t e) {
          for (std::int64_t i = b; i < e; ++i) ++hits[static_cast<std::size_t>(i)];
          std::lock_guard<std::mutex> lock(m);
          chunks.emplace_back(b, e);
        }, /*grain=*/1);
        for (int h : hits) EXPECT_EQ(h, 1);
        std::sort(chunks.begin(), chunks.end());
        if (run == 0) first = chunks;
        EXPECT_EQ(chunks, first) << "the same chunks every time";
        if (n >= 2 * threads && threads > 1) {
          EXPECT_GE(chunks.size(), static_cast<std::size_t>(threads)) << "n " << n;
          EXPECT_LE(chunks.size(), static_cast<std::size_t>(threads * ThreadPool::kChunksPerThread)) << "n " << n;
        }
      }
    }
  }
}

// A worker that is busy elsewhere (here: blocked inside the first chunk it took) does not hold the
// loop up beyond that chunk: the caller takes every other chunk.
TEST(ThreadPool, AStalledWorkerCostsOnlyItsChunk) {
  ThreadPool pool(2);
  std::atomic<int> done{0};
  std::atomic<bool> release{false};
  std::thread::id caller = std::this_thread::get_id();
  std::atomic<int> by_caller{0};
  std::thread releaser([&] {
    // let the caller finish the others first, then release the stalled chunk
    for (int i = 0; i < 2000 && by_caller.load() < 7; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    release = true;
  });
  pool.parallel_for(8, [&](std::int64_t b, std::int64_t e) {
    if (std::this_thread::get_id() != caller) {
      while (!release.load()) std::this_thread::yield();
    } else {
      by_caller += static_cast<int>(e - b);
    }
    done += static_cast<int>(e - b);
  }, 1);
  releaser.join();
  EXPECT_EQ(done.load(), 8);
  EXPECT_GE(by_caller.load(), 7) << "the caller takes all but the stalled worker's chunk";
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
