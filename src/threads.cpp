#include "lapsph/threads.h"

#include <algorithm>

namespace lapsph {
namespace {
// chunk c of `parts` over [0, n): contiguous, sizes differing by at most one
void chunk(std::int64_t n, int parts, int c, std::int64_t& begin, std::int64_t& end) {
  begin = n * c / parts;
  end = n * (c + 1) / parts;
}
}  // namespace

ThreadPool::ThreadPool(int threads) {
  for (int i = 1; i < std::max(1, threads); ++i) workers_.emplace_back([this, i] { worker_main(i); });
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  wake_.notify_all();
  for (std::thread& t : workers_) t.join();
}

void ThreadPool::parallel_for(std::int64_t n, const RangeFn& fn) {
  if (n <= 0) return;
  const int parts = size();
  if (parts == 1 || n < 2 * parts) {
    fn(0, n);
    return;
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    job_ = &fn;
    job_n_ = n;
    pending_ = parts - 1;
    ++generation_;
  }
  wake_.notify_all();
  std::int64_t begin, end;
  chunk(n, parts, 0, begin, end);
  fn(begin, end);
  std::unique_lock<std::mutex> lock(mutex_);
  done_.wait(lock, [this] { return pending_ == 0; });
  job_ = nullptr;
}

void ThreadPool::worker_main(int index) {
  std::uint64_t seen = 0;
  for (;;) {
    const RangeFn* job;
    std::int64_t n;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait(lock, [&] { return stopping_ || generation_ != seen; });
      if (stopping_) return;
      seen = generation_;
      job = job_;
      n = job_n_;
    }
    std::int64_t begin, end;
    chunk(n, size(), index, begin, end);
    (*job)(begin, end);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (--pending_ == 0) done_.notify_one();
    }
  }
}

}  // namespace lapsph
