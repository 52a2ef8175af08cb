// A fixed pool of worker threads owned by the run (no global pool). parallel_for splits [0, n) into
// contiguous chunks, always the same way for the same n and size(); the threads, the caller's among
// them, claim chunks until none is left. Work that writes only its own items is therefore
// bit-identical for any thread count, and for running serially. Because chunks are claimed rather
// than assigned, a worker that the OS does not schedule (cores shared with other processes) costs
// at most the chunk it holds: the others take the rest.
//
// A 1 kHz tick calls parallel_for a dozen times, so waking the workers must cost microseconds: they
// spin briefly on an atomic before sleeping on a condition variable. Work too small to repay even
// that (fewer than `grain` items per thread) runs on the caller's thread.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace lapsph {

class ThreadPool {
 public:
  using RangeFn = std::function<void(std::int64_t begin, std::int64_t end)>;

  explicit ThreadPool(int threads);  // clamped to [1, kMaxThreads]; the caller's thread is one of them
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  int size() const { return static_cast<int>(workers_.size()) + 1; }

  // Items per thread below which a loop is not worth splitting: trivial per-item work (an
  // integrator update) and heavy work (an SPH sum over neighbours).
  static constexpr std::int64_t kTrivialGrain = 16384;
  static constexpr std::int64_t kHeavyGrain = 64;

  // Runs fn on each chunk and returns when every chunk is done.
  void parallel_for(std::int64_t n, const RangeFn& fn, std::int64_t grain = kTrivialGrain);

  // Chunks per thread: enough that a stalled thread's share is taken over in small pieces.
  static constexpr int kChunksPerThread = 4;
  static constexpr int kMaxThreads = 0xffff / kChunksPerThread;  // a job's chunks fit a claim word's 16 bits

 private:
  void worker_main(int slot);
  // claims and runs chunks of generation `gen` until none is left: thread `slot`'s own stretch of
  // the chunks first, then the others'
  void run_chunks(std::uint32_t gen, int slot);

  struct alignas(64) Claim {  // a cache line each: the threads claim without contending
    // generation << 32 | the stretch's end << 16 | its next unclaimed chunk: a thread that read an
    // older job's generation sees the end of that job's stretch, never a newer one's
    std::atomic<std::uint64_t> next{0};
  };
  struct alignas(64) Finished {  // chunks this thread has finished, over all jobs: its own line
    std::atomic<std::int64_t> chunks{0};
  };
  std::int64_t finished_chunks() const;

  std::vector<std::thread> workers_;
  // The job is published without a lock: its fields first, then generation_ (release). A worker
  // that reads a newer job's fields cannot run them under the old generation: every claim word
  // carries its generation, and the old job's chunks were all claimed before the newer one began.
  std::atomic<const RangeFn*> job_{nullptr};
  std::atomic<std::int64_t> job_n_{0};
  std::atomic<std::int64_t> job_chunks_{0};
  std::vector<Claim> claims_;      // (threads) thread s owns chunks [chunks s / P, chunks (s + 1) / P)
  std::vector<Finished> finished_;  // (threads)
  std::atomic<std::uint32_t> generation_{0};
  std::atomic<bool> stopping_{false};
  // Sleeping is the slow path: the mutex and condition variables are touched only when a worker
  // sleeps (sleepers_ > 0) or the caller does (caller_sleeping_).
  std::mutex mutex_;
  std::condition_variable wake_, done_;
  std::atomic<int> sleepers_{0};
  std::atomic<bool> caller_sleeping_{false};
};

}  // namespace lapsph
