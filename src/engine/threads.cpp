#include "lapsph/engine/threads.h"

#include <algorithm>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define LAPSPH_CPU_RELAX() _mm_pause()
#else
#define LAPSPH_CPU_RELAX() std::this_thread::yield()
#endif

namespace lapsph {
namespace {

constexpr int kSpinIterations = 20000;  // about 20-50 us before sleeping on the condition variable
constexpr int kPauseIterations = 2000;  // then yield between checks: an oversubscribed core stays usable

// chunk c of `parts` over [0, n): contiguous, sizes differing by at most one
void chunk(std::int64_t n, int parts, int c, std::int64_t& begin, std::int64_t& end) {
  begin = n * c / parts;
  end = n * (c + 1) / parts;
}

template <class Pred>
bool spin_until(Pred done) {
  for (int i = 0; i < kSpinIterations; ++i) {
    if (done()) return true;
    if (i < kPauseIterations) {
      LAPSPH_CPU_RELAX();
    } else {
      std::this_thread::yield();
    }
  }
  return done();
}

}  // namespace

ThreadPool::ThreadPool(int threads)
    : claims_(static_cast<std::size_t>(std::clamp(threads, 1, kMaxThreads))), finished_(claims_.size()) {
  for (int i = 1; i < static_cast<int>(claims_.size()); ++i) workers_.emplace_back([this, i] { worker_main(i); });
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_.store(true);
  }
  wake_.notify_all();
  for (std::thread& t : workers_) t.join();
}

std::int64_t ThreadPool::finished_chunks() const {
  std::int64_t total = 0;
  for (const Finished& f : finished_) total += f.chunks.load(std::memory_order_acquire);
  return total;
}

void ThreadPool::run_chunks(std::uint32_t gen, int slot) {
  // possibly a newer job's fields: then no claim below succeeds (see job_). A claim that succeeds
  // is one of this job's chunks, unclaimed, so the job cannot end (and the caller cannot publish
  // another) before it is done: the fields read here are then this job's.
  const RangeFn* job = job_.load(std::memory_order_relaxed);
  const std::int64_t n = job_n_.load(std::memory_order_relaxed);
  const std::int64_t chunks = job_chunks_.load(std::memory_order_relaxed);
  const int parts = size();
  std::atomic<std::int64_t>& finished = finished_[static_cast<std::size_t>(slot)].chunks;
  // its own stretch of chunks first (the same items as last time, still in this core's caches),
  // then what is left of the others'
  for (int k = 0; k < parts; ++k) {
    const int s = (slot + k) % parts;
    std::atomic<std::uint64_t>& claim = claims_[static_cast<std::size_t>(s)].next;
    for (;;) {
      std::uint64_t word = claim.load(std::memory_order_acquire);
      std::int64_t c, last;
      do {
        if ((word >> 32) != gen) return;
        c = static_cast<std::int64_t>(word & 0xffffu);
        last = static_cast<std::int64_t>((word >> 16) & 0xffffu);  // the stretch's end, from the word itself
        if (c >= last) break;
      } while (!claim.compare_exchange_weak(word, word + 1, std::memory_order_acq_rel));
      if (c >= last) break;
      std::int64_t begin, end;
      chunk(n, static_cast<int>(chunks), static_cast<int>(c), begin, end);
      (*job)(begin, end);
      finished.fetch_add(1, std::memory_order_seq_cst);
      if (caller_sleeping_.load(std::memory_order_seq_cst)) {
        std::lock_guard<std::mutex> lock(mutex_);
        done_.notify_all();
      }
    }
  }
}

void ThreadPool::parallel_for(std::int64_t n, const RangeFn& fn, std::int64_t grain) {
  if (n <= 0) return;
  const int parts = size();
  if (parts == 1 || n < std::max<std::int64_t>(2, grain) * parts) {
    fn(0, n);
    return;
  }
  // chunks of at least `grain` items, kChunksPerThread per thread at most
  const std::int64_t chunks = std::clamp<std::int64_t>(n / std::max<std::int64_t>(1, grain), parts, std::int64_t{parts} * kChunksPerThread);
  const std::int64_t target = finished_chunks() + chunks;  // the last job's chunks are all counted
  job_.store(&fn, std::memory_order_relaxed);
  job_n_.store(n, std::memory_order_relaxed);
  job_chunks_.store(chunks, std::memory_order_relaxed);
  const std::uint32_t gen = generation_.load(std::memory_order_relaxed) + 1;
  for (int s = 0; s < parts; ++s)
    claims_[static_cast<std::size_t>(s)].next.store(std::uint64_t{gen} << 32 | static_cast<std::uint64_t>(chunks * (s + 1) / parts) << 16 |
                                                        static_cast<std::uint64_t>(chunks * s / parts),
                                                    std::memory_order_release);
  generation_.store(gen, std::memory_order_seq_cst);
  if (sleepers_.load(std::memory_order_seq_cst) > 0) {  // a worker that went to sleep: wake it
    { std::lock_guard<std::mutex> lock(mutex_); }
    wake_.notify_all();
  }
  run_chunks(gen, 0);
  auto all_done = [&] { return finished_chunks() == target; };
  if (!spin_until(all_done)) {
    std::unique_lock<std::mutex> lock(mutex_);
    caller_sleeping_.store(true, std::memory_order_seq_cst);
    done_.wait(lock, all_done);
    caller_sleeping_.store(false, std::memory_order_relaxed);
  }
}

void ThreadPool::worker_main(int slot) {
  std::uint32_t seen = 0;
  for (;;) {
    auto ready = [&] { return stopping_.load(std::memory_order_acquire) || generation_.load(std::memory_order_seq_cst) != seen; };
    if (!spin_until(ready)) {
      std::unique_lock<std::mutex> lock(mutex_);
      sleepers_.fetch_add(1, std::memory_order_seq_cst);
      wake_.wait(lock, ready);
      sleepers_.fetch_sub(1, std::memory_order_relaxed);
    }
    if (stopping_.load()) return;
    seen = generation_.load(std::memory_order_acquire);
    run_chunks(seen, slot);
  }
}

}  // namespace lapsph
