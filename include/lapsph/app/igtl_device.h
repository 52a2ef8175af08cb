// A live instrument over OpenIGTLink (the protocol of 3D Slicer and the PLUS toolkit): lapsph is the
// server, on a TCP port. A client sends each instrument's pose as a TRANSFORM message named after the
// instrument (or as an element of a TDATA or QTDATA message of that name), and its jaw opening in
// degrees as a STRING message of that name; every tick it receives each instrument's device force
// back as a SENSOR message of that name (3 values, N). The poses become the controls of the
// instrument about its trocar, which the State holds and instruments.csv records, so a live session
// replays bit for bit like a scripted one. OpenIGTLink is used in src/app/igtl_device.cpp and
// nowhere else (it packs and checks the messages; the socket is plain POSIX, non-blocking, so a tick
// never waits on the network).
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "lapsph/app/haptics.h"

namespace lapsph {

// The controls about the trocar that put the instrument's frame (jaw pivot at `origin`, the shaft
// towards the tip along rotation.col(2), its up rotation.col(1)) where a tracker says it is: the inverse
// of tool_pose. A pose whose shaft misses the trocar is projected onto it: the shaft then runs from the
// trocar through `origin`, and `off_trocar` (if given) is how far the given shaft passed from the port, m.
ToolControls controls_from_pose(const InstrumentModel& tool, const Mat3& rotation, const Vec3& origin, double* off_trocar = nullptr);

struct IgtlOptions {
  int port = 18944;             // the OpenIGTLink default; 0: any free port (IgtlDevice::port says which)
  double scale = 1e-3;          // the client's length unit in m (Slicer and PLUS send mm)
  double timeout = 0.1;         // s of wall time without a message before the client counts as silent
  double fade = 0.01;           // s: a silent client's force fades to zero over this
  double off_trocar = 0.002;    // m: a pose whose shaft misses the trocar by more is counted
};

struct IgtlStats {
  std::int64_t messages = 0;    // messages read whole
  std::int64_t poses = 0;       // poses applied to an instrument
  std::int64_t malformed = 0;   // bad headers, failed CRCs, bodies that do not unpack, jaw strings that are not numbers
  std::int64_t unknown = 0;     // message types or device names it does not use
  std::int64_t off_trocar = 0;  // poses projected onto the trocar from farther than IgtlOptions::off_trocar
  std::int64_t connections = 0; // clients accepted (a reconnect is another)
  std::int64_t timeouts = 0;    // times the client fell silent
  std::int64_t forces_sent = 0; // SENSOR messages sent
};

class IgtlDevice final : public HapticDevice {
 public:
  // Listens on 127.0.0.1 (`loopback`) or every interface. An error names the port and the reason.
  static Expected<std::unique_ptr<IgtlDevice>> open(const Model& model, const IgtlOptions& options, bool loopback = false);
  ~IgtlDevice() override;
  IgtlDevice(const IgtlDevice&) = delete;
  IgtlDevice& operator=(const IgtlDevice&) = delete;

  // The scene's keyframes place the instruments until the client moves them.
  bool read(const Model& model, std::int64_t tick, std::vector<ToolControls>& controls) override;
  void write(std::int64_t tick, const std::vector<Vec3>& force) override;

  int port() const { return port_; }
  const IgtlStats& stats() const { return stats_; }
  // Each problem message, once per kind and then counted: "malformed TRANSFORM from ...: ...".
  const std::vector<std::string>& log() const { return log_; }

 private:
  IgtlDevice() = default;
  void accept_client();
  void receive();
  void handle(const std::string& type, const std::string& name, const std::string& message);
  void note(const std::string& what);
  void drop_client();

  IgtlOptions options_;
  const Model* model_ = nullptr;
  int listen_fd_ = -1, client_fd_ = -1, port_ = 0;
  std::string inbox_;                         // bytes received and not yet parsed
  std::string outbox_;                        // forces packed and not yet sent
  std::vector<ToolControls> target_;          // (instruments) the latest pose the client sent
  std::vector<std::uint8_t> moved_;           // (instruments) the client has placed it
  std::chrono::steady_clock::time_point last_message_{};
  bool silent_ = true, spoke_ = false;
  double gain_ = 0.0;                         // the force's fade while the client is silent
  std::chrono::steady_clock::time_point gain_at_{};
  IgtlStats stats_;
  std::vector<std::string> log_;
  std::vector<std::string> logged_kinds_;
};

}  // namespace lapsph
