// The OpenIGTLink device (see include/lapsph/app/igtl_device.h).
#include "lapsph/app/igtl_device.h"

#include "lapsph/engine/instrument.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/socket.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>

#include <igtl_header.h>
#include <igtl_qtdata.h>
#include <igtl_string.h>
#include <igtl_tdata.h>
#include <igtl_transform.h>
#include <igtl_unit.h>
#include <igtlMessageHeader.h>
#include <igtlQuaternionTrackingDataMessage.h>
#include <igtlSensorMessage.h>
#include <igtlStringMessage.h>
#include <igtlTrackingDataMessage.h>
#include <igtlTransformMessage.h>

namespace lapsph {

ToolControls controls_from_pose(const InstrumentModel& tool, const Mat3& rotation, const Vec3& origin, double* off_trocar) {
  // the port frame at zero pivot, as port_pose builds it: shaft d0, up u0, right r0
  const Vec3 d0 = tool.direction.normalized();
  const Vec3 u0 = (tool.up - tool.up.dot(d0) * d0).normalized();
  const Vec3 r0 = d0.cross(u0);
  const Vec3 axis = rotation.col(2).normalized();
  const Vec3 w = origin - tool.trocar;
  if (off_trocar) {
    const Vec3 q = tool.trocar - origin;
    *off_trocar = (q - q.dot(axis) * axis).norm();
  }
  // the shaft through the trocar and the given origin (the projection of a pose off the port)
  double insertion = w.norm();
  Vec3 d = insertion > 1e-9 ? Vec3(w / insertion) : axis;
  if (d.dot(axis) < 0.0) d = -d, insertion = -insertion;  // the origin outside the port
  // d = cos(pitch) cos(yaw) d0 - cos(pitch) sin(yaw) r0 + sin(pitch) u0 (pivot = R(yaw, u0) R(pitch, r0))
  ToolControls c;
  c.insertion = insertion;
  c.pitch = std::asin(std::clamp(d.dot(u0), -1.0, 1.0));
  c.yaw = std::atan2(-d.dot(r0), d.dot(d0));
  const Vec3 zero_roll = (Eigen::AngleAxisd(c.yaw, u0) * Eigen::AngleAxisd(c.pitch, r0)).toRotationMatrix() * u0;
  Vec3 up = rotation.col(1) - rotation.col(1).dot(d) * d;
  if (up.norm() > 1e-9) {
    up.normalize();
    c.roll = std::atan2(zero_roll.cross(up).dot(d), zero_roll.dot(up));
  }
  return c;
}

namespace {

constexpr std::size_t kHeaderSize = IGTL_HEADER_SIZE;     // 58 bytes
constexpr std::uint64_t kMaxBody = 1u << 20;              // a pose or a string is far smaller
constexpr std::size_t kMaxOutbox = 4u << 20;              // a client that stops reading is dropped

// The header of a whole message held in `bytes`, unpacked (its CRC is checked with the body).
igtl::MessageHeader::Pointer header_of(const std::string& bytes) {
  igtl::MessageHeader::Pointer h = igtl::MessageHeader::New();
  h->InitPack();
  std::memcpy(h->GetPackPointer(), bytes.data(), kHeaderSize);
  h->Unpack();
  return h;
}

// Unpacks a message of type T from whole `bytes`, the CRC checked; null when it does not unpack.
template <class T>
typename T::Pointer unpack(const std::string& bytes) {
  igtl::MessageHeader::Pointer h = header_of(bytes);
  typename T::Pointer m = T::New();
  m->SetMessageHeader(h);
  m->AllocatePack();
  if (static_cast<std::size_t>(m->GetPackBodySize()) != bytes.size() - kHeaderSize) return nullptr;
  std::memcpy(m->GetPackBodyPointer(), bytes.data() + kHeaderSize, bytes.size() - kHeaderSize);
  if (!(m->Unpack(1) & igtl::MessageHeader::UNPACK_BODY)) return nullptr;
  return m;
}

Mat3 rotation_of(const igtl::Matrix4x4& m) {
  Mat3 r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r(i, j) = m[i][j];
  return r;
}

}  // namespace

Expected<std::unique_ptr<IgtlDevice>> IgtlDevice::open(const Model& model, const IgtlOptions& options, bool loopback) {
  const std::string where = "igtl:" + std::to_string(options.port);
  if (options.port < 0 || options.port > 65535) return bad_input(where, "--device", "expected a TCP port from 0 to 65535");
  std::unique_ptr<IgtlDevice> d(new IgtlDevice());
  d->options_ = options;
  d->model_ = &model;
  d->listen_fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (d->listen_fd_ < 0) return internal_error(where, std::string("cannot open a socket: ") + std::strerror(errno));
  const int yes = 1;
  ::setsockopt(d->listen_fd_, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(options.port));
  a.sin_addr.s_addr = htonl(loopback ? INADDR_LOOPBACK : INADDR_ANY);
  if (::bind(d->listen_fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 || ::listen(d->listen_fd_, 2) != 0)
    return bad_input(where, "--device", std::string("cannot listen on the port: ") + std::strerror(errno));
  socklen_t size = sizeof a;
  ::getsockname(d->listen_fd_, reinterpret_cast<sockaddr*>(&a), &size);
  d->port_ = ntohs(a.sin_port);
  d->target_.resize(model.instruments.size());
  for (std::size_t k = 0; k < model.instruments.size(); ++k) d->target_[k] = scripted_tool_controls(model.instruments[k], 0.0);
  d->moved_.assign(model.instruments.size(), 0);
  return d;
}

IgtlDevice::~IgtlDevice() {
  drop_client();
  if (listen_fd_ >= 0) ::close(listen_fd_);
}

void IgtlDevice::note(const std::string& what) {
  // the first message of each kind is kept in words; the rest are counted
  const std::string kind = what.substr(0, what.find(':'));
  if (std::find(logged_kinds_.begin(), logged_kinds_.end(), kind) != logged_kinds_.end()) return;
  logged_kinds_.push_back(kind);
  log_.push_back(what);
}

void IgtlDevice::drop_client() {
  if (client_fd_ >= 0) ::close(client_fd_);
  client_fd_ = -1;
  inbox_.clear(), outbox_.clear();
}

void IgtlDevice::accept_client() {
  if (client_fd_ >= 0) return;
  const int fd = ::accept4(listen_fd_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
  if (fd < 0) return;
  const int yes = 1;
  ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &yes, sizeof yes);
  client_fd_ = fd;
  ++stats_.connections;
  last_message_ = std::chrono::steady_clock::now();
}

void IgtlDevice::receive() {
  if (client_fd_ < 0) return;
  char buffer[65536];
  for (;;) {
    const ssize_t n = ::recv(client_fd_, buffer, sizeof buffer, MSG_DONTWAIT);
    if (n > 0) {
      inbox_.append(buffer, static_cast<std::size_t>(n));
      if (inbox_.size() > kMaxBody + kHeaderSize + sizeof buffer) break;  // parse before reading more
      continue;
    }
    if (n == 0 || (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)) {
      // the client hung up (or the connection broke): wait for the next one, holding the pose
      drop_client();
      return;
    }
    if (errno != EINTR) break;
  }
  while (inbox_.size() >= kHeaderSize) {
    igtl::MessageHeader::Pointer h = igtl::MessageHeader::New();
    h->InitPack();
    std::memcpy(h->GetPackPointer(), inbox_.data(), kHeaderSize);
    const int unpacked = h->Unpack();
    const std::uint64_t body = h->GetBodySizeToRead();
    if (!(unpacked & igtl::MessageHeader::UNPACK_HEADER) || body > kMaxBody) {
      // no way to find the next message in the stream: the client starts afresh
      ++stats_.malformed;
      note("malformed header: " + std::string(body > kMaxBody ? "a body of " + std::to_string(body) + " bytes" : "not an OpenIGTLink header") +
           "; the connection is closed");
      drop_client();
      return;
    }
    if (inbox_.size() < kHeaderSize + body) break;  // the rest is still on its way
    const std::string message = inbox_.substr(0, kHeaderSize + body);
    inbox_.erase(0, kHeaderSize + body);
    char type[IGTL_HEADER_TYPE_SIZE + 1] = {}, name[IGTL_HEADER_NAME_SIZE + 1] = {};
    std::strncpy(type, h->GetDeviceType(), IGTL_HEADER_TYPE_SIZE);
    std::strncpy(name, h->GetDeviceName(), IGTL_HEADER_NAME_SIZE);
    handle(type, name, message);
  }
}

void IgtlDevice::handle(const std::string& type, const std::string& name, const std::string& message) {
  const Model& m = *model_;
  ++stats_.messages;
  last_message_ = std::chrono::steady_clock::now();
  silent_ = false, spoke_ = true;
  auto tool_named = [&](const std::string& n) {
    for (std::size_t k = 0; k < m.instruments.size(); ++k)
      if (m.instruments[k].name == n) return static_cast<std::int32_t>(k);
    return -1;
  };
  auto malformed = [&](const std::string& why) {
    ++stats_.malformed;
    note("malformed " + type + " from \"" + name + "\": " + why);
  };
  auto apply = [&](const std::string& n, const Mat3& r, const Vec3& p) {
    const std::int32_t k = tool_named(n);
    if (k < 0) {
      ++stats_.unknown;
      note("unknown device: \"" + n + "\" names no instrument");
      return;
    }
    if (!r.allFinite() || !p.allFinite() || (r.transpose() * r - Mat3::Identity()).norm() > 1e-3) return malformed("not a rigid transform");
    double off = 0.0;
    const auto tool = static_cast<std::size_t>(k);
    const double jaw = target_[tool].jaw;
    target_[tool] = controls_from_pose(m.instruments[tool], r, p * options_.scale, &off);
    target_[tool].jaw = jaw;
    moved_[tool] = 1;
    ++stats_.poses;
    if (off > options_.off_trocar) {
      ++stats_.off_trocar;
      note("off the trocar: a pose of \"" + n + "\" missed its port by " + format_number(off * 1e3, 3) + " mm and was projected onto it");
    }
  };
  // each body's size checked before the library reads it (its unpackers trust the header's sizes)
  const std::size_t body = message.size() - kHeaderSize;
  std::uint32_t string_length = 0;
  if (type == "STRING" && body >= IGTL_STRING_HEADER_SIZE)
    string_length = (static_cast<std::uint32_t>(static_cast<unsigned char>(message[kHeaderSize + 2])) << 8) |
                    static_cast<unsigned char>(message[kHeaderSize + 3]);  // big-endian uint16 after the encoding
  if ((type == "TRANSFORM" && body != IGTL_TRANSFORM_SIZE) || (type == "TDATA" && body % IGTL_TDATA_ELEMENT_SIZE != 0) ||
      (type == "QTDATA" && body % IGTL_QTDATA_ELEMENT_SIZE != 0) ||
      (type == "STRING" && (body < IGTL_STRING_HEADER_SIZE || IGTL_STRING_HEADER_SIZE + string_length > body)))
    return malformed("a body of " + std::to_string(body) + " bytes, the wrong size for its type");
  if (type == "TRANSFORM") {
    auto t = unpack<igtl::TransformMessage>(message);
    if (!t) return malformed("the body does not unpack or its CRC is wrong");
    igtl::Matrix4x4 x;
    t->GetMatrix(x);
    apply(name, rotation_of(x), Vec3(x[0][3], x[1][3], x[2][3]));
  } else if (type == "TDATA") {
    auto t = unpack<igtl::TrackingDataMessage>(message);
    if (!t) return malformed("the body does not unpack or its CRC is wrong");
    for (int i = 0; i < t->GetNumberOfTrackingDataElements(); ++i) {
      igtl::TrackingDataElement::Pointer e;
      t->GetTrackingDataElement(i, e);
      igtl::Matrix4x4 x;
      e->GetMatrix(x);
      apply(e->GetName(), rotation_of(x), Vec3(x[0][3], x[1][3], x[2][3]));
    }
  } else if (type == "QTDATA") {
    auto t = unpack<igtl::QuaternionTrackingDataMessage>(message);
    if (!t) return malformed("the body does not unpack or its CRC is wrong");
    for (int i = 0; i < t->GetNumberOfQuaternionTrackingDataElements(); ++i) {
      igtl::QuaternionTrackingDataElement::Pointer e;
      t->GetQuaternionTrackingDataElement(i, e);
      float p[3], q[4];  // q: x, y, z, w
      e->GetPosition(p);
      e->GetQuaternion(q);
      const Eigen::Quaterniond quat(q[3], q[0], q[1], q[2]);
      if (std::abs(quat.norm() - 1.0) > 1e-3) {
        malformed("a quaternion of norm " + format_number(quat.norm(), 4));
        continue;
      }
      apply(e->GetName(), quat.normalized().toRotationMatrix(), Vec3(p[0], p[1], p[2]));
    }
  } else if (type == "STRING") {
    auto s = unpack<igtl::StringMessage>(message);
    if (!s) return malformed("the body does not unpack or its CRC is wrong");
    const std::int32_t k = tool_named(name);
    if (k < 0) {
      ++stats_.unknown;
      return note("unknown device: \"" + name + "\" names no instrument");
    }
    const std::string text = s->GetString();
    char* end = nullptr;
    const double degrees = std::strtod(text.c_str(), &end);
    if (text.empty() || *end != '\0' || !std::isfinite(degrees)) return malformed("a jaw opening in degrees, found \"" + text.substr(0, 40) + "\"");
    const InstrumentModel& tool = m.instruments[static_cast<std::size_t>(k)];
    target_[static_cast<std::size_t>(k)].jaw = std::clamp(degrees * M_PI / 180.0, tool.jaw_min, tool.jaw_max);
    moved_[static_cast<std::size_t>(k)] = 1;
  } else {
    ++stats_.unknown;
    note("unknown message: type \"" + type + "\" is not one lapsph reads (TRANSFORM, TDATA, QTDATA, STRING)");
  }
}

bool IgtlDevice::read(const Model& model, std::int64_t tick, std::vector<ToolControls>& controls) {
  accept_client();
  receive();
  const auto now = std::chrono::steady_clock::now();
  const double quiet = std::chrono::duration<double>(now - last_message_).count();
  if (!silent_ && (client_fd_ < 0 || quiet > options_.timeout)) {
    silent_ = true;
    ++stats_.timeouts;
    gain_at_ = now;
  }
  // the pose the client sent last, held while it is silent; the scene's keyframes until it has sent one
  controls.resize(model.instruments.size());
  for (std::size_t k = 0; k < model.instruments.size(); ++k)
    controls[k] = moved_[k] ? target_[k] : scripted_tool_controls(model.instruments[k], static_cast<double>(tick + 1) * model.tick_dt);
  return true;
}

void IgtlDevice::write(std::int64_t, const std::vector<Vec3>& force) {
  const auto now = std::chrono::steady_clock::now();
  // the force fades out over `fade` once the client falls silent (none before it has spoken)
  if (!silent_) gain_ = 1.0;
  else gain_ = spoke_ ? std::max(0.0, 1.0 - std::chrono::duration<double>(now - gain_at_).count() / std::max(options_.fade, 1e-9)) : 0.0;
  if (client_fd_ < 0) return;
  for (std::size_t k = 0; k < force.size() && k < model_->instruments.size(); ++k) {
    igtl::SensorMessage::Pointer s = igtl::SensorMessage::New();
    s->SetDeviceName(model_->instruments[k].name.c_str());
    s->SetLength(3);
    for (unsigned i = 0; i < 3; ++i) s->SetValue(i, force[k][static_cast<int>(i)] * gain_);
    igtl::Unit::Pointer newton = igtl::Unit::New();
    newton->SetPrefix(IGTL_UNIT_PREFIX_NONE);
    newton->Append(IGTL_UNIT_SI_DERIVED_NEWTON, 1);
    s->SetUnit(newton);
    s->Pack();
    outbox_.append(static_cast<const char*>(s->GetPackPointer()), static_cast<std::size_t>(s->GetPackSize()));
    ++stats_.forces_sent;
  }
  while (!outbox_.empty()) {
    const ssize_t n = ::send(client_fd_, outbox_.data(), outbox_.size(), MSG_DONTWAIT | MSG_NOSIGNAL);
    if (n > 0) {
      outbox_.erase(0, static_cast<std::size_t>(n));
      continue;
    }
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) break;
    if (n < 0 && errno == EINTR) continue;
    drop_client();
    return;
  }
  if (outbox_.size() > kMaxOutbox) {
    note("slow client: it read none of the last " + std::to_string(kMaxOutbox >> 20) + " MiB of forces; the connection is closed");
    drop_client();
  }
}

}  // namespace lapsph
