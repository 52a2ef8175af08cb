// Haptics (paper Sec. 4; README.md, "Physics notes", haptic safety): the force on each instrument,
// every 1 kHz tick, through a safety filter, to a device; and the device interface that supplies the
// controls. The engine computes the reaction force (update_tool_forces, include/lapsph/engine/step.h);
// everything between it and the device is here.
#pragma once

#include <chrono>
#include <condition_variable>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "lapsph/build/build_model.h"
#include "lapsph/engine/controls.h"
#include "lapsph/engine/state.h"

namespace lapsph {

// The safety filter for one tick of one instrument: `raw` is the physics' reaction force, `valid`
// false when the tick failed or `raw` is not finite. In order:
//   failure: the gain falls linearly to 0 over `fade` s and scales the last output down with it;
//   ramp-in: raw * min(1, time in contact / ramp) from the first contact;
//   clamp:   |F| <= max_force;
//   rate:    |F - F_last| <= max_rate * dt.
// Updates tool.haptic_force, tool.engaged and tool.gain.
void haptic_filter(const HapticsDesc& limits, const Vec3& raw, bool touching, bool valid, double dt, ToolState& tool);

// The filter for every instrument after a tick that completed: the reaction force step_tick left in
// state.tools[k].contact_force, touching while the instrument has contacts or holds tissue.
// (limits, state.tools, state.grasped) => (state.tools haptic_force, engaged, gain)
void filter_haptics(const HapticsDesc& limits, const Model& model, State& state);

// Roughness of a force signal: its total variation per second, sum |F_k - F_{k-1}| / (N dt).
double roughness(const std::vector<Vec3>& force, double dt);

// The pressure mask's effect (paper Fig. 6, right): the scene run twice, with contact.pressure_mask
// on and off, recording the first instrument's contact force every tick.
struct MaskStudy {
  std::vector<double> time;                    // s, the end of each tick
  std::vector<Vec3> with_mask, without_mask;   // N
  double from = 0.0;                           // s: the statistics use the ticks from here on
  double roughness_with = 0.0, roughness_without = 0.0;  // N/s
  double mean_with = 0.0, mean_without = 0.0;  // N, mean |F|
};
Expected<MaskStudy> run_mask_study(const SceneDesc& scene, int threads, double from);

// mask_study.csv (time and both forces, every tick) and mask_study.png (the two |F| curves) in `out`.
Status write_mask_study(const std::string& out, const std::string& scene_name, const MaskStudy& study);

// Where the instruments' controls come from, and where their forces go.
class HapticDevice {
 public:
  virtual ~HapticDevice() = default;
  // The controls the instruments hold at tick `tick`, where a run starts (before its first output).
  // False when the device has no say there, and the scene's keyframes place them.
  virtual bool start(const Model&, std::int64_t /*tick*/, std::vector<ToolControls>& /*controls*/) { return false; }
  // The controls every instrument should reach at the end of tick `tick` (time (tick + 1) dt).
  // False when the device has no more (the end of a recording): the run ends there.
  virtual bool read(const Model& model, std::int64_t tick, std::vector<ToolControls>& controls) = 0;
  // The filtered force of every instrument after tick `tick`.
  virtual void write(std::int64_t tick, const std::vector<Vec3>& force) = 0;
};

// The scene's keyframes; it keeps every force it was sent (tests and the mask study read them).
class ScriptedDevice final : public HapticDevice {
 public:
  bool read(const Model& model, std::int64_t tick, std::vector<ToolControls>& controls) override;
  void write(std::int64_t tick, const std::vector<Vec3>& force) override;
  std::vector<std::vector<Vec3>> sent;  // (ticks) (instruments)
};

// A recording: the instruments.csv a run wrote. Rows hold the controls at each tick; a file cut off
// mid-row replays up to its last whole tick.
class ReplayDevice final : public HapticDevice {
 public:
  // Reads and checks the recording against the model's instruments.
  static Expected<ReplayDevice> open(const std::string& path, const Model& model);
  // The recording's own row for the starting tick: a recording from another source (a live device,
  // another scene's keyframes) starts where it was recorded, not where the scene's keyframes are.
  bool start(const Model& model, std::int64_t tick, std::vector<ToolControls>& controls) override;
  bool read(const Model& model, std::int64_t tick, std::vector<ToolControls>& controls) override;
  void write(std::int64_t, const std::vector<Vec3>&) override {}
  std::int64_t last_tick() const { return static_cast<std::int64_t>(rows_.size()) - 1; }  // the last whole tick
  bool truncated() const { return truncated_; }

 private:
  std::vector<std::vector<ToolControls>> rows_;  // (ticks) (instruments), from tick 0
  bool truncated_ = false;
};

// Real time: the device force in wall time. The loop's writes pass through; when no tick has ended
// for `limits.stall` s of wall time (a stalled tick), a thread of its own fades the last force
// linearly to zero over `limits.fade` s, writing it again every tick_dt of wall time. When ticks
// resume, the force comes back over `limits.ramp` s from where the fade had reached. The gain scales
// only what the device receives: the State and instruments.csv keep the simulated force, so a
// replay has the same bits. Device writes are serialised; the device's read stays on the loop's thread.
class HapticWatchdog {
 public:
  HapticWatchdog(HapticDevice& device, const HapticsDesc& limits, double tick_dt);
  ~HapticWatchdog();
  HapticWatchdog(const HapticWatchdog&) = delete;
  HapticWatchdog& operator=(const HapticWatchdog&) = delete;

  void write(std::int64_t tick, const std::vector<Vec3>& force);  // the loop's write after `tick`
  std::int64_t stalls() const;      // fades begun
  double lowest_gain() const;       // the lowest gain a write had

 private:
  using Time = std::chrono::steady_clock::time_point;
  enum class Mode { kNormal, kFading, kRecovering };
  double gain(Time now) const;      // under mutex_
  void send(std::int64_t tick, const std::vector<Vec3>& force, double g);  // under mutex_
  void run();

  HapticDevice& device_;
  HapticsDesc limits_;
  std::chrono::duration<double> tick_dt_, stall_;
  Mode mode_ = Mode::kNormal;
  Time since_{};                    // when the fade or the recovery began
  double from_ = 1.0;               // ... and the gain it began from
  Time last_write_{};
  std::int64_t last_tick_ = -1;
  std::vector<Vec3> last_force_, scaled_;
  std::int64_t stalls_ = 0;
  double lowest_gain_ = 1.0;
  bool stop_ = false;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::thread thread_;
};

// The header and the rows of instruments.csv (one row per instrument per tick, from tick 0).
std::string instruments_csv_header();
std::string instruments_csv_rows(const Model& model, const State& state);

}  // namespace lapsph
