// The run's outputs on their own thread (see include/lapsph/app/output_thread.h).
#include "lapsph/app/output_thread.h"

#include <algorithm>

#ifdef __linux__
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>
#endif

namespace lapsph {

OutputThread::OutputThread(const BuiltScene& scene, std::vector<RunObserver*> observers, std::size_t queue)
    : scene_(scene), observers_(std::move(observers)), queue_(std::max<std::size_t>(queue, 2)) {
  particles_every_tick_ = std::any_of(observers_.begin(), observers_.end(), [](const RunObserver* o) { return o->reads_particles_every_tick(); });
  contact_grid_ = std::any_of(observers_.begin(), observers_.end(), [](const RunObserver* o) { return o->reads_contact_grid(); });
  thread_ = std::thread([this] { run(); });
}

OutputThread::~OutputThread() { (void)finish(); }

Status OutputThread::post(const State& state, const TickFindings& found, bool frame) {
  std::size_t slot = 0;
  {
    std::unique_lock lock(mutex_);
    if (error_) return *error_;
    if (frame && frame_pending_) {  // the tick's own outputs (on_tick) were posted before its frame
      ++frames_dropped_;
      return Ok{};
    }
    if (count_ == queue_.size()) {
      ++waits_;
      space_.wait(lock, [this] { return count_ < queue_.size() || error_; });
      if (error_) return *error_;
    }
    slot = head_;
  }
  // the slot is the producer's until it is counted: copying needs no lock (copy-assignment reuses
  // the vectors' storage, so a steady run allocates nothing here)
  Snapshot& s = queue_[slot];
  if (frame || particles_every_tick_) {
    s.state = state;
  } else {  // no observer reads this tick's particles: all but them (clear keeps the storage for the next frame)
    static_assert(sizeof(State) == sizeof(std::int64_t) + 7 * sizeof(std::vector<Vec3>), "a new State field: copy it here too");
    s.state.tick = state.tick;
    s.state.position.clear(), s.state.velocity.clear(), s.state.pressure_increment.clear();
    s.state.tools = state.tools;
    s.state.grasped = state.grasped;
    s.state.tool_contact = state.tool_contact;
    s.state.tool_contact_normal = state.tool_contact_normal;
  }
  s.frame = frame;
  s.has_grid = frame && contact_grid_ && found.contact_grid;
  if (frame) s.contact_points.assign(found.contact_points.begin(), found.contact_points.end());
  s.tool_touches.assign(found.tool_touches.begin(), found.tool_touches.end());
  s.tool_body_impulse.assign(found.tool_body_impulse.begin(), found.tool_body_impulse.end());
  s.reactions.assign(found.reactions.begin(), found.reactions.end());
  s.force_probes.assign(found.force_probes.begin(), found.force_probes.end());
  if (scene_.config.task && scene_.config.task->desc.damage.enabled) s.deformation.assign(found.deformation.begin(), found.deformation.end());
  if (s.has_grid) s.grid = *found.contact_grid;
  bool wake = false;
  {
    std::lock_guard lock(mutex_);
    if (frame) frame_pending_ = true;
    head_ = (head_ + 1) % queue_.size();
    ++count_;
    // the thread is woken for a frame, or when half the queue waits, not for every tick: a wake-up
    // a tick would take the core from the tick's own worker a thousand times a second. A busy
    // thread drains the queue before it sleeps, so the ticks' rows are written at least every frame.
    wake = frame || count_ >= queue_.size() / 2;
  }
  if (wake) work_.notify_one();
  return Ok{};
}

void OutputThread::run() {
#ifdef __linux__
  // below the simulation's threads: when the cores are shared, the tick wins them
  setpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)), 10);
#endif
  std::unique_lock lock(mutex_);
  for (;;) {
    work_.wait(lock, [this] { return count_ > 0 || stop_; });
    if (count_ == 0) break;  // stopped, and nothing is left
    Snapshot& s = queue_[tail_];
    const bool skip = error_.has_value();
    lock.unlock();
    Status st = Ok{};
    if (!skip) {
      const TickFindings found{s.contact_points, s.has_grid ? &s.grid : nullptr, s.tool_touches, s.tool_body_impulse, s.deformation, s.reactions, s.force_probes};
      for (RunObserver* o : observers_) {
        st = s.frame ? o->on_frame(scene_, s.state, found) : o->on_tick(scene_, s.state, found);
        if (!st) break;
      }
    }
    lock.lock();
    if (!st && !error_) error_ = st.error();
    if (s.frame) frame_pending_ = false, frames_written_ += st.ok() && !skip ? 1 : 0;
    tail_ = (tail_ + 1) % queue_.size();
    --count_;
    space_.notify_one();
  }
  lock.unlock();
  for (RunObserver* o : observers_) o->release_thread();
}

Status OutputThread::drain() {
  work_.notify_one();  // a tick's snapshot may wait unannounced (see post)
  std::unique_lock lock(mutex_);
  space_.wait(lock, [this] { return count_ == 0 || error_; });
  if (error_) return *error_;
  return Ok{};
}

Status OutputThread::finish() {
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
  }
  work_.notify_one();
  if (thread_.joinable()) thread_.join();
  std::lock_guard lock(mutex_);
  if (error_) return *error_;
  return Ok{};
}

std::int64_t OutputThread::frames_written() const {
  std::lock_guard lock(mutex_);
  return frames_written_;
}
std::int64_t OutputThread::frames_dropped() const {
  std::lock_guard lock(mutex_);
  return frames_dropped_;
}
std::int64_t OutputThread::waits() const {
  std::lock_guard lock(mutex_);
  return waits_;
}

}  // namespace lapsph
