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

ThreadPool::ThreadPool(int threads) {
  for (int i = 1; i < std::max(1, threads); ++i) workers_.emplace_back([this, i] { worker_main(i); });
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_.store(true);
  }
  wake_.notify_all();
  for (std::thread& t : workers_) t.join();
}

void ThreadPool::parallel_for(std::int64_t n, const RangeFn& fn, std::int64_t grain) {
  if (n <= 0) return;
  const int parts = size();
  if (parts == 1 || n < std::max<std::int64_t>(2, grain) * parts) {
    fn(0, n);
    return;
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    job_ = &fn;
    job_n_ = n;
    pending_.store(parts - 1, std::memory_order_relaxed);
    generation_.fetch_add(1, std::memory_order_release);
  }
  wake_.notify_all();
  std::int64_t begin, end;
  chunk(n, parts, 0, begin, end);
  fn(begin, end);
  if (!spin_until([this] { return pending_.load(std::memory_order_acquire) == 0; })) {
    std::unique_lock<std::mutex> lock(mutex_);
    done_.wait(lock, [this] { return pending_.load(std::memory_order_acquire) == 0; });
  }
}

void ThreadPool::worker_main(int index) {
  std::uint64_t seen = 0;
  for (;;) {
    auto ready = [&] { return stopping_.load(std::memory_order_acquire) || generation_.load(std::memory_order_acquire) != seen; };
    if (!spin_until(ready)) {
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait(lock, ready);
    }
    if (stopping_.load()) return;
    const RangeFn* job;
    std::int64_t n;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      seen = generation_.load();
      job = job_;
      n = job_n_;
    }
    std::int64_t begin, end;
    chunk(n, size(), index, begin, end);
    (*job)(begin, end);
    if (pending_.fetch_sub(1, std::memory_order_acq_rel) == 1) {
      std::lock_guard<std::mutex> lock(mutex_);
      done_.notify_one();
    }
  }
}

}  // namespace lapsph
