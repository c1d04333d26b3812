#include "sawcal/sim/device_links.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <pty.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstring>
#include <thread>
#include <utility>

#include "hw/fd_io.hpp"

namespace sawcal::sim {
namespace {

using hw::DeviceErrorKind;
using hw::fdio::Clock;
using hw::fdio::Deadline;

/// How often a pty device looks whether a client has opened the slave (1 ms).
constexpr std::chrono::milliseconds kClientPollStep{1};
/// Pending connections the listener's queue holds (a simulator serves one client at a time).
constexpr int kListenBacklog = 4;
/// Wake-ups without a connection (EAGAIN, EINTR, an aborted connection) one Accept tolerates.
constexpr int kMaxAcceptRounds = 1000;
/// Reads of unread input Close discards before it closes a socket (so that the
/// close sends FIN, not RST), each of up to kDrainChunk bytes.
constexpr int kMaxDrainReads = 64;
/// Bytes per discarding read in Close.
constexpr std::size_t kDrainChunk = 4096U;
/// Room for the slave's path ("/dev/pts/N").
constexpr std::size_t kPtyPathBytes = 64U;
/// The loopback address a listener binds.
constexpr const char* kLoopback = "127.0.0.1";

/// A kDisconnected naming the call and errno's text.
tl::unexpected<hw::DeviceError> SystemFailure(const std::string& what, const std::string& call) {
  const int error = errno;
  return tl::make_unexpected(
      hw::fdio::Failure(DeviceErrorKind::kDisconnected, what, call + ": " + hw::fdio::ErrnoText(error)));
}

/// How the descriptor is written: a socket with send (MSG_NOSIGNAL), a pty's master with write.
hw::fdio::FdKind FdKindFor(bool socket) { return socket ? hw::fdio::FdKind::kSocket : hw::fdio::FdKind::kTerminal; }

/// Raw mode (no echo, no line editing, no translation, 8 bits) on the terminal `fd`.
bool MakeRaw(int fd) {
  termios settings{};
  if (::tcgetattr(fd, &settings) != 0) {
    return false;
  }
  ::cfmakeraw(&settings);
  return ::tcsetattr(fd, TCSANOW, &settings) == 0;
}

/// 127.0.0.1 port 0 as the generic address bind takes (copied, so that no pointer cast is needed).
sockaddr LoopbackAnyPort() {
  static_assert(sizeof(sockaddr_in) <= sizeof(sockaddr), "an IPv4 address fits a sockaddr");
  sockaddr_in ipv4{};
  ipv4.sin_family = AF_INET;
  ipv4.sin_port = 0U;
  (void)::inet_pton(AF_INET, kLoopback, &ipv4.sin_addr);
  sockaddr generic{};
  std::memcpy(&generic, &ipv4, sizeof(ipv4));
  return generic;
}

/// The port `fd` is bound to, or 0 when getsockname fails.
std::uint16_t BoundPort(int fd) {
  sockaddr generic{};
  socklen_t size = sizeof(generic);
  if (::getsockname(fd, &generic, &size) != 0) {
    return 0U;
  }
  sockaddr_in ipv4{};
  std::memcpy(&ipv4, &generic, sizeof(ipv4));
  return ntohs(ipv4.sin_port);
}

}  // namespace

// ---- DeviceLink ----

DeviceLink::DeviceLink(int fd, Kind kind, std::string what) : fd_(fd), kind_(kind), what_(std::move(what)) {}

DeviceLink::~DeviceLink() { hw::fdio::CloseFd(fd_); }

std::optional<hw::DeviceError> DeviceLink::Gone() const {
  if (closed_) {
    return hw::DeviceError{DeviceErrorKind::kDisconnected, what_ + ": closed by the device"};
  }
  if (lost_) {
    return hw::DeviceError{DeviceErrorKind::kDisconnected, lost_->reason + " (the link was lost earlier)"};
  }
  return std::nullopt;
}

template <typename T>
hw::DeviceResult<T> DeviceLink::Remember(hw::DeviceResult<T> result) {
  if (!result && (result.error().kind == DeviceErrorKind::kDisconnected)) {
    lost_ = result.error();
  }
  return result;
}

hw::DeviceResult<void> DeviceLink::AwaitClient(Deadline deadline) {
  if (kind_ == Kind::kSocket) {
    return {};
  }
  const auto left = std::max(deadline - Clock::now(), Clock::duration::zero());
  const auto rounds = (left / kClientPollStep) + 2;
  for (decltype(left / kClientPollStep) round = 0; round < rounds; ++round) {
    // Poll without waiting: while no client has the slave open, POLLHUP is reported at once.
    const hw::fdio::PollOutcome seen = hw::fdio::PollUntil(fd_, POLLIN, Clock::now());
    if (seen.error != 0) {
      return tl::make_unexpected(
          hw::fdio::Failure(DeviceErrorKind::kDisconnected, what_, "poll: " + hw::fdio::ErrnoText(seen.error)));
    }
    const auto events = static_cast<unsigned>(seen.revents);
    const bool data = (events & static_cast<unsigned>(POLLIN)) != 0U;
    const bool hung_up = (events & static_cast<unsigned>(POLLHUP)) != 0U;
    if (data || !hung_up) {
      client_seen_ = true;
      return {};
    }
    if (client_seen_) {
      return tl::make_unexpected(
          hw::fdio::Failure(DeviceErrorKind::kDisconnected, what_, "the client closed the pty's slave"));
    }
    const auto now = Clock::now();
    if (now >= deadline) {
      break;
    }
    std::this_thread::sleep_for(std::min<Clock::duration>(kClientPollStep, deadline - now));
  }
  return tl::make_unexpected(
      hw::fdio::Failure(DeviceErrorKind::kTimeout, what_, "no client opened the pty's slave before the deadline"));
}

hw::DeviceResult<void> DeviceLink::WritePaced(const std::vector<std::uint8_t>& bytes, Deadline deadline) {
  for (std::size_t i = 0U; i < bytes.size(); ++i) {
    if (i > 0U) {
      if (Clock::now() + pace_ > deadline) {
        return tl::make_unexpected(hw::fdio::Failure(
            DeviceErrorKind::kTimeout, what_,
            std::to_string(i) + " of " + std::to_string(bytes.size()) + " bytes sent at the pace before the deadline"));
      }
      std::this_thread::sleep_for(pace_);
    }
    hw::DeviceResult<void> ready = AwaitClient(deadline);
    if (!ready) {
      return ready;
    }
    const hw::fdio::FdKind fd_kind = FdKindFor(kind_ == Kind::kSocket);
    hw::DeviceResult<void> sent = hw::fdio::WriteAll(fd_, fd_kind, {bytes[i]}, deadline, what_);
    if (!sent) {
      return sent;
    }
  }
  return {};
}

hw::DeviceResult<void> DeviceLink::Write(const std::vector<std::uint8_t>& bytes, hw::Timeout timeout) {
  // [impl->req~sim.device-links~1]
  if (const std::optional<hw::DeviceError> gone = Gone()) {
    return tl::make_unexpected(*gone);
  }
  const Deadline deadline = hw::fdio::DeadlineIn(timeout);
  if (pace_ > std::chrono::microseconds{0}) {
    return Remember(WritePaced(bytes, deadline));
  }
  const hw::DeviceResult<void> ready = AwaitClient(deadline);
  if (!ready) {
    return Remember(ready);
  }
  const hw::fdio::FdKind fd_kind = FdKindFor(kind_ == Kind::kSocket);
  return Remember(hw::fdio::WriteAll(fd_, fd_kind, bytes, deadline, what_));
}

hw::DeviceResult<std::vector<std::uint8_t>> DeviceLink::Read(std::size_t max_bytes, hw::Timeout timeout) {
  // [impl->req~sim.device-links~1]
  if (const std::optional<hw::DeviceError> gone = Gone()) {
    return tl::make_unexpected(*gone);
  }
  const Deadline deadline = hw::fdio::DeadlineIn(timeout);
  const hw::DeviceResult<void> ready = AwaitClient(deadline);
  if (!ready) {
    return Remember(hw::DeviceResult<std::vector<std::uint8_t>>(tl::make_unexpected(ready.error())));
  }
  const hw::fdio::FdKind fd_kind = FdKindFor(kind_ == Kind::kSocket);
  return Remember(hw::fdio::ReadSome(fd_, fd_kind, max_bytes, deadline, what_));
}

void DeviceLink::Close() {
  // [impl->req~sim.device-links~1]
  if (closed_) {
    return;
  }
  closed_ = true;
  if (kind_ == Kind::kSocket) {
    (void)::shutdown(fd_, SHUT_WR);
    std::array<std::uint8_t, kDrainChunk> unread{};
    for (int i = 0; i < kMaxDrainReads; ++i) {
      if (::recv(fd_, unread.data(), unread.size(), MSG_DONTWAIT) <= 0) {
        break;
      }
    }
  }
  hw::fdio::CloseFd(fd_);
  fd_ = -1;
}

void DeviceLink::SetPace(std::chrono::microseconds per_byte) {
  // [impl->req~sim.device-links~1]
  pace_ = std::max(per_byte, std::chrono::microseconds{0});
}

// ---- TcpListener ----

TcpListener::TcpListener(int fd, std::uint16_t port) : fd_(fd), port_(port) {}

TcpListener::~TcpListener() { hw::fdio::CloseFd(fd_); }

hw::DeviceResult<std::unique_ptr<TcpListener>> TcpListener::Listen() {
  // [impl->req~sim.device-links~1]
  const std::string what = std::string("TCP listener on ") + kLoopback;
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd < 0) {
    return SystemFailure(what, "socket");
  }
  const sockaddr address = LoopbackAnyPort();
  // LCOV_EXCL_START bind to loopback port 0, listen and getsockname on a fresh socket fail only when the system is out of ports or memory, which no test can provoke
  if (::bind(fd, &address, sizeof(sockaddr_in)) != 0) {
    const auto failed = SystemFailure(what, "bind");
    hw::fdio::CloseFd(fd);
    return failed;
  }
  // LCOV_EXCL_STOP
  // LCOV_EXCL_START bind to loopback port 0, listen and getsockname on a fresh socket fail only when the system is out of ports or memory, which no test can provoke
  if (::listen(fd, kListenBacklog) != 0) {
    const auto failed = SystemFailure(what, "listen");
    hw::fdio::CloseFd(fd);
    return failed;
  }
  // LCOV_EXCL_STOP
  const std::uint16_t port = BoundPort(fd);
  // LCOV_EXCL_START bind to loopback port 0, listen and getsockname on a fresh socket fail only when the system is out of ports or memory, which no test can provoke
  if (port == 0U) {
    const auto failed = SystemFailure(what, "getsockname");
    hw::fdio::CloseFd(fd);
    return failed;
  }
  // LCOV_EXCL_STOP
  return std::unique_ptr<TcpListener>(new TcpListener(fd, port));
}

hw::DeviceResult<std::unique_ptr<DeviceLink>> TcpListener::Accept(hw::Timeout timeout) {
  // [impl->req~sim.device-links~1]
  const std::string endpoint = std::string(kLoopback) + ":" + std::to_string(port_);
  const std::string what = "TCP listener " + endpoint;
  const Deadline deadline = hw::fdio::DeadlineIn(timeout);
  for (int round = 0; round < kMaxAcceptRounds; ++round) {
    const hw::fdio::PollOutcome ready = hw::fdio::PollUntil(fd_, POLLIN, deadline);
    if (ready.error != 0) {
      return tl::make_unexpected(
          hw::fdio::Failure(DeviceErrorKind::kDisconnected, what, "poll: " + hw::fdio::ErrnoText(ready.error)));
    }
    if (ready.timed_out) {
      break;
    }
    const int fd = ::accept4(fd_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (fd >= 0) {
      const int on = 1;
      (void)::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &on, sizeof(on));
      return std::unique_ptr<DeviceLink>(new DeviceLink(fd, DeviceLink::Kind::kSocket, "device side of " + endpoint));
    }
    // LCOV_EXCL_START accept failing is provoked (EMFILE, tests/igtl), but not each errno it is told apart from: EINTR and ECONNABORTED need a signal or a client that resets at the moment of the accept
    if ((errno != EAGAIN) && (errno != EWOULDBLOCK) && (errno != EINTR) && (errno != ECONNABORTED)) {
      return SystemFailure(what, "accept");
    }
    // LCOV_EXCL_STOP
  }
  return tl::make_unexpected(hw::fdio::Failure(
      DeviceErrorKind::kTimeout, what, "no client connected within " + std::to_string(timeout.count()) + " ms"));
}

// ---- PtyDevice ----

PtyDevice::PtyDevice(int master_fd, std::string path)
    : DeviceLink(master_fd, Kind::kPtyMaster, "pty device " + path), path_(std::move(path)) {}

hw::DeviceResult<std::unique_ptr<PtyDevice>> PtyDevice::Open() {
  // [impl->req~sim.device-links~1]
  const std::string what = "pty device";
  int master = -1;
  int slave = -1;
  if (::openpty(&master, &slave, nullptr, nullptr, nullptr) != 0) {
    return SystemFailure(what, "openpty");
  }
  std::array<char, kPtyPathBytes> name{};
  const bool named = ::ptsname_r(master, name.data(), name.size()) == 0;
  const bool raw = named && MakeRaw(slave) && MakeRaw(master);
  const int flags = ::fcntl(master, F_GETFL);
  const bool set = raw && (flags >= 0) && (::fcntl(master, F_SETFL, flags | O_NONBLOCK) == 0) &&
                   (::fcntl(master, F_SETFD, FD_CLOEXEC) == 0);
  const auto failed = SystemFailure(what, named ? (raw ? "fcntl" : "tcsetattr (raw mode)") : "ptsname_r");
  // The device keeps no descriptor of the slave: so it sees when the client closes it.
  hw::fdio::CloseFd(slave);
  // LCOV_EXCL_START ptsname_r, tcsetattr (raw mode) and fcntl on a pty just opened fail only on a bad descriptor, which no test can provoke
  if (!set) {
    hw::fdio::CloseFd(master);
    return failed;
  }
  // LCOV_EXCL_STOP
  return std::unique_ptr<PtyDevice>(new PtyDevice(master, std::string(name.data())));
}

hw::DeviceResult<void> PtyDevice::WaitForClient(hw::Timeout timeout) {
  // [impl->req~sim.device-links~1]
  return AwaitClient(hw::fdio::DeadlineIn(timeout));
}

}  // namespace sawcal::sim
