// The run's outputs on their own thread (real time): the loop hands over a snapshot of the State
// after each tick and goes on; a second thread calls the observers with it, in tick order. Writing
// files and rendering then cost the tick only the copy. A frame's snapshot is the whole State, and
// so is every tick's when an observer reads the particles every tick; otherwise a tick's snapshot
// is the State without its particle arrays (RunObserver::reads_particles_every_tick). Either way
// the observers read what they would read in the loop, so they write the same bits.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>

#include "lapsph/app/loop.h"
#include "lapsph/engine/spatial_grid.h"

namespace lapsph {

class OutputThread {
 public:
  // `queue`: snapshots that may wait for the thread (at least 2). The observers must have released
  // the calling thread (RunObserver::release_thread) when they bind to one.
  OutputThread(const BuiltScene& scene, std::vector<RunObserver*> observers, std::size_t queue = 64);
  ~OutputThread();  // finish()
  OutputThread(const OutputThread&) = delete;
  OutputThread& operator=(const OutputThread&) = delete;

  // Queues the outputs of the tick that left `state`: on_frame when `frame`, else on_tick (the loop
  // posts a frame after its tick's on_tick). A frame due while the previous one is still queued or
  // being written is dropped: frames keep to the rate that fits, and every tick is still written.
  // Waits while the queue is full. Returns the first error an observer gave, which stops the run.
  Status post(const State& state, const TickFindings& found, bool frame);

  // Waits until every queued output is written; the thread goes on. Returns the first observer error.
  Status drain();

  // Waits until every queued output is written and stops the thread (the observers release it).
  // Returns the first observer error.
  Status finish();

  std::int64_t frames_written() const;
  std::int64_t frames_dropped() const;
  std::int64_t waits() const;  // posts that found the queue full

 private:
  struct Snapshot {
    State state;
    std::vector<Vec3> contact_points;                               // frames only
    std::vector<std::pair<std::int32_t, std::int32_t>> tool_touches;  // every tick (the task's)
    std::vector<Vec3> tool_body_impulse;                            // every tick (the task's)
    std::vector<Vec3> reactions;                                    // every tick (reactions.csv)
    std::vector<Vec3> force_probes;                                 // every tick (reactions.csv)
    std::vector<Mat3> deformation;                                  // every tick when the task scores tissue damage
    SpatialGrid grid;
    bool has_grid = false;
    bool frame = false;
  };
  void run();

  const BuiltScene& scene_;
  std::vector<RunObserver*> observers_;
  bool particles_every_tick_ = true;   // an observer reads the particles in on_tick
  bool contact_grid_ = false;          // an observer reads the contact grid in on_frame
  std::vector<Snapshot> queue_;        // a ring: [tail_, tail_ + count_) waits or is being written
  std::size_t head_ = 0, tail_ = 0, count_ = 0;
  bool frame_pending_ = false;         // a frame is queued or being written
  bool stop_ = false;
  std::optional<Error> error_;
  std::int64_t frames_written_ = 0, frames_dropped_ = 0, waits_ = 0;
  mutable std::mutex mutex_;
  std::condition_variable work_, space_;
  std::thread thread_;
};

}  // namespace lapsph
