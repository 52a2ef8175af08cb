// The thread pool (src/engine/threads.cpp) on its own: how it splits a loop, what a stalled worker
// costs, and that its lock-free job publication never runs a chunk of a job that is over. Built in
// the engine-only configuration, and by tools/test-engine.sh under ThreadSanitizer as well.
#include <gtest/gtest.h>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <random>
#include <thread>
#include <vector>

#include "lapsph/engine/threads.h"

using namespace lapsph;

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

// Jobs are published without a lock, so a worker can wake late, after the job it was woken for and
// the next ones have ended: it must never run a chunk of a job that is over, nor miss a job it slept
// through. Jobs of varying size and grain, with pauses long enough that the workers fall asleep
// (so the wake-up path runs too), each job's buffer freed after it (a late chunk writes freed
// memory: ASan's run reports it). A smoke test: the narrowest race, a worker that read one job's
// generation and the next job's chunk count, was found by a longer stress run and is ruled out by
// the claim word carrying its stretch's end (threads.h); this test did not reproduce it reliably.
TEST(ThreadPool, LateWakingWorkersRunOnlyLiveChunks) {
  std::mt19937 rng(7);
  for (int threads : {2, 3}) {
    ThreadPool pool(threads);
    for (int job = 0; job < 300; ++job) {
      const auto n = static_cast<std::int64_t>(rng() % 3000);
      auto hits = std::make_unique<std::vector<int>>(static_cast<std::size_t>(n), 0);  // freed after the job
      pool.parallel_for(n, [&](std::int64_t b, std::int64_t e) {
        for (std::int64_t i = b; i < e; ++i) ++(*hits)[static_cast<std::size_t>(i)];
      }, 1 + static_cast<std::int64_t>(rng() % 64));
      ASSERT_EQ(std::count(hits->begin(), hits->end(), 1), n) << "job " << job << ", " << threads << " threads";
      // past the workers' spin (20-30 ms of pauses and yields on an idle machine): asleep
      if (job % 30 == 29) std::this_thread::sleep_for(std::chrono::milliseconds(80));
      else if (job % 5 == 0) std::this_thread::sleep_for(std::chrono::microseconds(rng() % 200));
    }
  }
}
