// The live instrument over OpenIGTLink (src/app/igtl_device.cpp), against a client on 127.0.0.1 that
// plays 3D Slicer's part: poses to controls and back; a 10 s session at 1 kHz with a silent spell, a
// reconnect and bad messages, whose recording holds exactly the poses sent and replays to the same
// final state hash; and the device's settings refused by field. Loopback only; the client and the
// loop stop by themselves.
#include <gtest/gtest.h>
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <igtlMessageHeader.h>
#include <igtlSensorMessage.h>
#include <igtlStringMessage.h>
#include <igtlTransformMessage.h>
#include <igtlTrackingDataMessage.h>
#include <igtlQuaternionTrackingDataMessage.h>
#include <igtl_header.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <sstream>
#include <thread>

#include "lapsph/app/igtl_device.h"
#include "lapsph/app/scene_json.h"
#include "lapsph/build/build_model.h"
#include "lapsph/app/session.h"
#include "lapsph/engine/instrument.h"

namespace fs = std::filesystem;
using namespace lapsph;
using Wall = std::chrono::steady_clock;

namespace {

TEST(Igtl, ControlsFromAPoseInvertTheTrocarKinematics) {
  InstrumentModel tool;
  tool.trocar = Vec3(0.02, -0.01, 0.1), tool.direction = Vec3(0.1, 0.2, -1).normalized(), tool.up = Vec3(0, 1, 0);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> angle(-1.2, 1.2), depth(0.01, 0.2);
  for (int k = 0; k < 200; ++k) {
    const ToolControls c{depth(rng), angle(rng), angle(rng), 2.5 * angle(rng), 0.0};
    const ToolPose p = tool_pose(tool, c);
    double off = 1.0;
    const ToolControls back = controls_from_pose(tool, p.rotation, p.origin, &off);
    EXPECT_NEAR(back.insertion, c.insertion, 1e-12);
    EXPECT_NEAR(back.pitch, c.pitch, 1e-12);
    EXPECT_NEAR(back.yaw, c.yaw, 1e-12);
    EXPECT_NEAR(std::remainder(back.roll - c.roll, 2 * M_PI), 0.0, 1e-12);
    EXPECT_LT(off, 1e-12) << "a pose from the kinematics passes through the trocar";
  }
  // 5 mm off the port, sideways: projected onto the line from the trocar through the origin, and counted
  const ToolControls c{0.1, 0.2, -0.3, 0.4, 0.0};
  const ToolPose p = tool_pose(tool, c);
  const Vec3 shifted = p.origin + 0.005 * p.rotation.col(0);
  double off = 0.0;
  const ToolControls projected = controls_from_pose(tool, p.rotation, shifted, &off);
  EXPECT_NEAR(off, 0.005, 1e-12);
  const ToolPose q = tool_pose(tool, projected);
  EXPECT_LT((q.origin - shifted).norm(), 1e-12) << "the tool's origin stays where the tracker put it";
  EXPECT_LT(((q.origin - tool.trocar).normalized() - q.rotation.col(2)).norm(), 1e-12) << "and its shaft runs through the trocar";
}

// A 3 x 2 x 1.2 cm pad of 10 kPa tissue (4 mm spacing) and a 5 mm ball probe above it, for 10.2 s:
// light enough to run the pressed pad twice as fast as real time on a loaded two-core machine, in
// the real-time mode that interactive scenes choose (the linear correction).
std::string pad_scene() {
  return R"({"format": "lapsph-scene", "version": 1, "name": "live",
    "simulation": {"duration": 10.2, "gravity": [0, 0, 0]},
    "elasticity": {"damping": 10, "correction": "linear"},
    "materials": {"tissue": {"model": "hookean", "youngs_modulus": 10000, "poisson_ratio": 0.45, "density": 1000}},
    "bodies": [{"name": "pad", "material": "tissue", "spacing": 0.004,
                "shape": {"type": "box", "center": [0, 0, -0.006], "size": [0.03, 0.02, 0.012]}}],
    "fixed": [{"region": {"type": "box", "center": [0, 0, -0.011], "size": [1, 1, 0.003]}}],
    "instruments": [{"name": "probe", "spacing": 0.002,
      "parts": [{"sphere": {"radius": 0.005, "center": [0, 0, 0.003]}}],
      "trocar": [0, 0, 0.1], "direction": [0, 0, -1], "up": [0, 1, 0],
      "keyframes": [{"time": 0.0, "insertion": 0.085}]}],
    "outputs": {"particles_vtk": false, "surfaces_vtk": false, "probes_csv": false},
    "haptics": {"max_force": 2.0, "device_timeout": 0.1}})";
}

int free_port() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET, a.sin_port = 0, a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t n = sizeof a;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &n);
  ::close(fd);
  return ntohs(a.sin_port);
}

// The client: Slicer's side of the link.
struct Client {
  int fd = -1;
  std::string inbox;
  std::vector<std::pair<Wall::time_point, Vec3>> forces;  // each SENSOR received

  bool connect_to(int port, double within_s) {
    const auto until = Wall::now() + std::chrono::duration<double>(within_s);
    while (Wall::now() < until) {
      fd = ::socket(AF_INET, SOCK_STREAM, 0);
      sockaddr_in a{};
      a.sin_family = AF_INET, a.sin_port = htons(static_cast<std::uint16_t>(port)), a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
      if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0) return true;
      ::close(fd), fd = -1;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return false;
  }
  void close_link() {
    if (fd >= 0) ::close(fd);
    fd = -1, inbox.clear();
  }
  void send_message(igtl::MessageBase* m) {
    m->Pack();
    (void)::send(fd, m->GetPackPointer(), static_cast<std::size_t>(m->GetPackSize()), MSG_NOSIGNAL);
  }
  void send_raw(const std::string& bytes) { (void)::send(fd, bytes.data(), bytes.size(), MSG_NOSIGNAL); }
  void read_forces() {
    char buffer[65536];
    for (ssize_t n; (n = ::recv(fd, buffer, sizeof buffer, MSG_DONTWAIT)) > 0;) inbox.append(buffer, static_cast<std::size_t>(n));
    while (inbox.size() >= IGTL_HEADER_SIZE) {
      igtl::MessageHeader::Pointer h = igtl::MessageHeader::New();
      h->InitPack();
      std::memcpy(h->GetPackPointer(), inbox.data(), IGTL_HEADER_SIZE);
      h->Unpack();
      const std::size_t size = IGTL_HEADER_SIZE + h->GetBodySizeToRead();
      if (inbox.size() < size) return;
      if (std::strncmp(h->GetDeviceType(), "SENSOR", 6) == 0) {
        igtl::SensorMessage::Pointer s = igtl::SensorMessage::New();
        s->SetMessageHeader(h);
        s->AllocatePack();
        std::memcpy(s->GetPackBodyPointer(), inbox.data() + IGTL_HEADER_SIZE, size - IGTL_HEADER_SIZE);
        if ((s->Unpack(1) & igtl::MessageHeader::UNPACK_BODY) && s->GetLength() == 3)
          forces.emplace_back(Wall::now(), Vec3(s->GetValue(0), s->GetValue(1), s->GetValue(2)));
      }
      inbox.erase(0, size);
    }
  }
};

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(Igtl, ALiveSessionAtOneKilohertzForTenSecondsRecordsThePosesAndReplaysBitForBit) {
  const fs::path dir = fs::temp_directory_path() / ("lapsph-igtl-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream(dir / "live.json") << pad_scene();
  const int port = free_port();
  auto scene = load_and_build((dir / "live.json").string(), nullptr);
  ASSERT_TRUE(scene) << scene.error().what();
  const InstrumentModel tool = scene->model.instruments[0];

  // the script: press 4.5 mm into the pad over 2 s, sway and roll; silent from 5.0 to 5.3 s;
  // hang up and reconnect at 7 s; a malformed jaw string and an unknown message type at 3 s
  std::vector<ToolControls> sent;  // the controls each pose sent means, as lapsph converts it
  std::atomic<bool> done{false};
  Client client;
  bool connected = false, reconnected = false;
  Wall::time_point silent_from, silent_to;
  std::thread slicer([&] {
    connected = client.connect_to(port, 30.0);
    if (!connected) return;
    const auto start = Wall::now();
    for (int i = 0; i < 10000; ++i) {
      std::this_thread::sleep_until(start + std::chrono::microseconds(1000 * i));
      client.read_forces();
      if (i >= 5000 && i < 5300) {
        if (i == 5000) silent_from = Wall::now();
        continue;
      }
      if (i == 5300) silent_to = Wall::now();
      if (i == 7000) {
        client.close_link();
        reconnected = client.connect_to(port, 5.0);
        if (!reconnected) return;
      }
      if (i == 3000) {
        igtl::StringMessage::Pointer jaw = igtl::StringMessage::New();
        jaw->SetDeviceName("probe");
        jaw->SetString("wide");
        client.send_message(jaw);
        igtl::TransformMessage::Pointer odd = igtl::TransformMessage::New();
        odd->SetDeviceName("forceps");  // no such instrument
        igtl::Matrix4x4 id;
        igtl::IdentityMatrix(id);
        odd->SetMatrix(id);
        client.send_message(odd);
        // a TRANSFORM whose body is 4 bytes, not 48, and a STRING whose length runs past its body:
        // refused before the library's unpackers read past them (the sanitizer run would see it)
        auto raw = [](const char* type, const std::string& body) {
          std::string m(IGTL_HEADER_SIZE, '\0');
          m[1] = 1;  // version 1, big-endian
          std::memcpy(&m[2], type, std::strlen(type));
          std::memcpy(&m[14], "probe", 5);
          for (int b = 0; b < 8; ++b) m[42 + 7 - b] = static_cast<char>((body.size() >> (8 * b)) & 0xff);
          return m + body;
        };
        client.send_raw(raw("TRANSFORM", "abcd"));
        client.send_raw(raw("STRING", std::string("\0\3\xff\xff", 4) + "35"));
      }
      const double t = i * 1e-3;
      const double press = std::min(1.0, t / 2.0);
      const ToolControls c{0.085 + 0.0115 * press, 0.02 * std::sin(2 * M_PI * t / 4.0), 0.03 * std::sin(2 * M_PI * t / 3.0), 0.05 * t, 0.0};
      const ToolPose p = tool_pose(tool, c);
      igtl::Matrix4x4 x;
      igtl::IdentityMatrix(x);
      for (int r = 0; r < 3; ++r) {
        for (int col = 0; col < 3; ++col) x[r][col] = static_cast<float>(p.rotation(r, col));
        x[r][3] = static_cast<float>(p.origin[r] * 1e3);  // mm, as Slicer sends
      }
      igtl::TransformMessage::Pointer m = igtl::TransformMessage::New();
      m->SetDeviceName("probe");
      m->SetMatrix(x);
      client.send_message(m);
      Mat3 rf;
      for (int r = 0; r < 3; ++r)
        for (int col = 0; col < 3; ++col) rf(r, col) = x[r][col];
      sent.push_back(controls_from_pose(tool, rf, Vec3(x[0][3], x[1][3], x[2][3]) * 1e-3));
    }
    const auto until = Wall::now() + std::chrono::milliseconds(150);
    while (Wall::now() < until) client.read_forces(), std::this_thread::sleep_for(std::chrono::milliseconds(1));
    client.close_link();
    done = true;
  });

  SessionOptions o;
  o.scene = (dir / "live.json").string();
  o.out = (dir / "live").string();
  o.threads = 1;
  o.device = "igtl:localhost:" + std::to_string(port);
  std::ostringstream log, warn;
  auto live = run_session(o, log, warn);
  slicer.join();
  ASSERT_TRUE(live) << live.error().what();
  ASSERT_TRUE(connected && reconnected);
  EXPECT_TRUE(live->report.completed) << live->report.failure;
  EXPECT_TRUE(live->report.pacing.realtime) << "a live device runs in real time";
  std::printf("live: %.2f s wall, %lld of %lld deadlines missed\n", live->report.pacing.wall_seconds,
              static_cast<long long>(live->report.pacing.deadlines_missed), static_cast<long long>(live->report.ticks));
  ASSERT_TRUE(live->device_stats);
  const IgtlStats& d = *live->device_stats;
  EXPECT_EQ(d.connections, 2) << "the reconnect";
  EXPECT_GE(d.malformed, 3) << "the jaw string and the two short bodies";
  EXPECT_GE(d.unknown, 1) << "the transform of no instrument";
  EXPECT_GE(d.timeouts, 1) << "the silent spell";
  EXPECT_EQ(d.off_trocar, 0);
  EXPECT_GE(d.poses, static_cast<std::int64_t>(sent.size()) - 200) << "the loop read what was sent (but the last ticks' worth)";
  EXPECT_NE(warn.str().find("malformed STRING"), std::string::npos) << warn.str();
  EXPECT_NE(warn.str().find("malformed TRANSFORM"), std::string::npos) << warn.str();

  // every recorded row holds the scene's start or a pose the client sent, in the order it sent them
  std::istringstream csv(slurp(dir / "live" / "instruments.csv"));
  std::string line;
  std::getline(csv, line);
  std::size_t at = 0, rows = 0, from_client = 0;
  while (std::getline(csv, line)) {
    std::vector<double> v;
    std::stringstream cells(line);
    std::string cell;
    for (int c = 0; std::getline(cells, cell, ','); ++c)
      if (c != 2) v.push_back(std::stod(cell));
    ++rows;
    const ToolControls row{v[2], v[3], v[4], v[5], v[6]};
    auto same = [&](const ToolControls& c) {
      return c.insertion == row.insertion && c.pitch == row.pitch && c.yaw == row.yaw && c.roll == row.roll;
    };
    if (from_client == 0 && row.insertion == 0.085 && row.pitch == 0.0) continue;  // the keyframes, before the first pose
    while (at < sent.size() && !same(sent[at])) ++at;
    ASSERT_LT(at, sent.size()) << "row " << rows << " holds a pose the client never sent (or out of order)";
    ++from_client;
  }
  EXPECT_EQ(rows, 10201u) << "ticks 0 to 10200";
  EXPECT_GT(from_client, 9000u);

  // the forces came back: finite and within the device limit, pressing, fading while the client was
  // silent, and back after it spoke again
  // (one a tick while both run: about 10,000 on an idle machine, fewer where the loop falls behind
  // real time, which the test does not time: 947 in a sanitizer run that was 11x slower than real
  // time, so the bound is 200, enough for the three spells below)
  ASSERT_GT(client.forces.size(), 200u);
  double before = 0.0, during = 1e9, after = 0.0;
  for (const auto& [when, f] : client.forces) {
    ASSERT_TRUE(f.allFinite());
    EXPECT_LE(f.norm(), 2.0 + 1e-9);
    if (when < silent_from) before = std::max(before, f.norm());
    if (when > silent_from + std::chrono::milliseconds(150) && when < silent_to) during = std::min(during, f.norm());
    if (when > silent_to + std::chrono::milliseconds(100)) after = std::max(after, f.norm());
  }
  EXPECT_GT(before, 0.1) << "the probe pressed the pad";
  EXPECT_EQ(during, 0.0) << "the force faded out while the client was silent";
  EXPECT_GT(after, 0.1) << "and came back";

  // the recording replays to the live session's final state, bit for bit
  o.out = (dir / "replay").string();
  o.device.clear();
  o.replay = (dir / "live" / "instruments.csv").string();
  auto replay = run_session(o, log, warn);
  ASSERT_TRUE(replay) << replay.error().what();
  EXPECT_EQ(replay->report.final_hash, live->report.final_hash);
  std::printf("replay: %.2f s wall\n", replay->report.pacing.wall_seconds);
  EXPECT_EQ(replay->report.ticks, live->report.ticks);
  fs::remove_all(dir);
}

TEST(Igtl, DeviceSettingsAreRefusedByField) {
  const fs::path dir = fs::temp_directory_path() / ("lapsph-igtl-bad-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream(dir / "live.json") << pad_scene();
  SessionOptions o;
  o.scene = (dir / "live.json").string();
  o.out = (dir / "o").string();
  std::ostringstream log, warn;
  for (const char* spec : {"igtl:", "igtl:port", "igtl:70000", "usb:1"}) {
    o.device = spec;
    auto r = run_session(o, log, warn);
    ASSERT_FALSE(r) << spec;
    EXPECT_NE(std::string(r.error().what()).find("--device"), std::string::npos) << r.error().what();
  }
  o.device = "igtl:localhost:0";
  o.replay = (dir / "missing.csv").string();
  auto both = run_session(o, log, warn);
  ASSERT_FALSE(both);
  std::string scene = pad_scene();
  scene.replace(scene.find(R"("device_timeout": 0.1)"), 21, R"("device": "serial:3")");
  std::ofstream(dir / "bad.json") << scene;
  o = SessionOptions{};
  o.scene = (dir / "bad.json").string();
  auto bad = run_session(o, log, warn);
  ASSERT_FALSE(bad);
  EXPECT_NE(std::string(bad.error().what()).find("haptics.device"), std::string::npos) << bad.error().what();
  fs::remove_all(dir);
}

// Trackers (PLUS, Slicer's tracking) send TDATA, several named 4x4 matrices in one message, or
// QTDATA, a position and a quaternion each: each places the instrument it names as a TRANSFORM does,
// in the client's millimetres. An element naming no instrument is counted and skipped; a quaternion
// that is not unit is refused, leaving the pose as it was. The tolerances are the messages' floats.
TEST(Igtl, TrackingDataAndQuaternionTrackingDataPlaceTheInstrument) {
  auto scene = parse_scene(pad_scene(), "live.json");
  ASSERT_TRUE(scene) << scene.error().what();
  auto built = build_scene(*scene);
  ASSERT_TRUE(built) << built.error().what();
  const Model& model = built->model;
  const InstrumentModel& tool = model.instruments[0];
  IgtlOptions options;
  options.port = 0;
  auto device = IgtlDevice::open(model, options, /*loopback=*/true);
  ASSERT_TRUE(device) << device.error().what();
  Client client;
  ASSERT_TRUE(client.connect_to((*device)->port(), 5.0));
  std::vector<ToolControls> controls;
  // reads until `poses` poses were applied, or 5 s of wall time
  auto read_until = [&](std::int64_t poses) {
    for (const auto until = Wall::now() + std::chrono::seconds(5); (*device)->stats().poses < poses && Wall::now() < until;) {
      (*device)->read(model, 0, controls);
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    (*device)->read(model, 0, controls);
    return (*device)->stats().poses >= poses;
  };
  auto expect_controls = [&](const ToolControls& want, const char* what) {
    ASSERT_EQ(controls.size(), 1u);
    EXPECT_NEAR(controls[0].insertion, want.insertion, 1e-6) << what;
    EXPECT_NEAR(controls[0].pitch, want.pitch, 1e-5) << what;
    EXPECT_NEAR(controls[0].yaw, want.yaw, 1e-5) << what;
    EXPECT_NEAR(std::remainder(controls[0].roll - want.roll, 2 * M_PI), 0.0, 1e-5) << what;
  };

  const ToolControls a{0.07, 0.2, -0.15, 0.5, 0.0};
  const ToolPose pa = tool_pose(tool, a);
  igtl::TrackingDataMessage::Pointer td = igtl::TrackingDataMessage::New();
  td->SetDeviceName("tracker");
  for (const char* name : {"stylus", "probe"}) {  // the first names no instrument
    igtl::TrackingDataElement::Pointer e = igtl::TrackingDataElement::New();
    e->SetName(name);
    e->SetType(igtl::TrackingDataElement::TYPE_6D);
    igtl::Matrix4x4 x;
    igtl::IdentityMatrix(x);
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) x[i][j] = static_cast<float>(pa.rotation(i, j));
      x[i][3] = static_cast<float>(pa.origin[i] * 1e3);  // mm
    }
    e->SetMatrix(x);
    td->AddTrackingDataElement(e);
  }
  client.send_message(td);
  ASSERT_TRUE(read_until(1)) << "the TDATA element named after the instrument";
  expect_controls(a, "TDATA");
  EXPECT_EQ((*device)->stats().unknown, 1) << "the element naming no instrument";

  const ToolControls b{0.09, -0.1, 0.25, -0.8, 0.0};
  const ToolPose pb = tool_pose(tool, b);
  const Eigen::Quaterniond q(pb.rotation);
  auto qtdata = [&](double scale) {
    igtl::QuaternionTrackingDataMessage::Pointer m = igtl::QuaternionTrackingDataMessage::New();
    m->SetDeviceName("tracker");
    igtl::QuaternionTrackingDataElement::Pointer e = igtl::QuaternionTrackingDataElement::New();
    e->SetName("probe");
    e->SetType(igtl::QuaternionTrackingDataElement::TYPE_6D);
    e->SetPosition(static_cast<float>(pb.origin.x() * 1e3), static_cast<float>(pb.origin.y() * 1e3), static_cast<float>(pb.origin.z() * 1e3));
    e->SetQuaternion(static_cast<float>(scale * q.x()), static_cast<float>(scale * q.y()), static_cast<float>(scale * q.z()),
                     static_cast<float>(scale * q.w()));
    m->AddQuaternionTrackingDataElement(e);
    return m;
  };
  auto bad = qtdata(1.5);
  client.send_message(bad);
  auto good = qtdata(1.0);
  client.send_message(good);
  ASSERT_TRUE(read_until(2)) << "the QTDATA element";
  expect_controls(b, "QTDATA");
  EXPECT_EQ((*device)->stats().malformed, 1) << "the quaternion of norm 1.5";
  EXPECT_EQ((*device)->stats().poses, 2);
}

}  // namespace
