// The device force in wall time while ticks stall (see HapticWatchdog, include/lapsph/app/haptics.h).
#include <algorithm>

#include "lapsph/app/haptics.h"

namespace lapsph {

HapticWatchdog::HapticWatchdog(HapticDevice& device, const HapticsDesc& limits, double tick_dt)
    : device_(device), limits_(limits), tick_dt_(tick_dt), stall_(limits.stall) {
  thread_ = std::thread([this] { run(); });
}

HapticWatchdog::~HapticWatchdog() {
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
  }
  wake_.notify_one();
  thread_.join();
}

double HapticWatchdog::gain(Time now) const {
  const double since = std::chrono::duration<double>(now - since_).count();
  switch (mode_) {
    case Mode::kFading: return std::max(0.0, from_ - since / limits_.fade);
    case Mode::kRecovering: return limits_.ramp > 0.0 ? std::min(1.0, from_ + since / limits_.ramp) : 1.0;
    case Mode::kNormal: break;
  }
  return 1.0;
}

void HapticWatchdog::send(std::int64_t tick, const std::vector<Vec3>& force, double g) {
  scaled_.resize(force.size());
  for (std::size_t k = 0; k < force.size(); ++k) scaled_[k] = g * force[k];
  lowest_gain_ = std::min(lowest_gain_, g);
  device_.write(tick, scaled_);
}

void HapticWatchdog::write(std::int64_t tick, const std::vector<Vec3>& force) {
  std::unique_lock lock(mutex_);
  const bool first = last_tick_ < 0;
  const Time now = std::chrono::steady_clock::now();
  if (mode_ == Mode::kFading) from_ = gain(now), since_ = now, mode_ = Mode::kRecovering;
  const double g = gain(now);
  if (mode_ == Mode::kRecovering && g >= 1.0) mode_ = Mode::kNormal;
  send(tick, force, g);
  last_write_ = now, last_tick_ = tick, last_force_ = force;
  lock.unlock();
  if (first) wake_.notify_one();  // it waits for something to hold; later writes only move its deadline on
}

void HapticWatchdog::run() {
  std::unique_lock lock(mutex_);
  while (!stop_) {
    if (last_tick_ < 0) {  // nothing to hold yet
      wake_.wait(lock, [this] { return stop_ || last_tick_ >= 0; });
      continue;
    }
    Time now = std::chrono::steady_clock::now();
    if (mode_ != Mode::kFading) {
      const Time due = last_write_ + std::chrono::duration_cast<std::chrono::steady_clock::duration>(stall_);
      if (now < due) {  // a write moves `due` on; waking early only looks again
        wake_.wait_until(lock, due);
        continue;
      }
      from_ = gain(now), since_ = now, mode_ = Mode::kFading;  // the tick stalled
      ++stalls_;
    }
    // the last tick's force again, fading, once per tick of wall time until a tick ends
    send(last_tick_, last_force_, gain(now));
    wake_.wait_until(lock, now + std::chrono::duration_cast<std::chrono::steady_clock::duration>(tick_dt_));
  }
}

std::int64_t HapticWatchdog::stalls() const {
  std::lock_guard lock(mutex_);
  return stalls_;
}

double HapticWatchdog::lowest_gain() const {
  std::lock_guard lock(mutex_);
  return lowest_gain_;
}

}  // namespace lapsph
