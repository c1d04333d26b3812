#include "sawcal/hw/tcp_transport.hpp"

#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>

#include <cerrno>
#include <utility>

#include "fd_io.hpp"

namespace sawcal::hw {
namespace {

/// The most resolved addresses tried (a name with more is rare; each gets what is left of the deadline).
constexpr int kMaxAddresses = 16;

/// Frees getaddrinfo's list when it goes out of scope.
struct AddressList {
  addrinfo* head{nullptr};
  AddressList() = default;
  AddressList(const AddressList&) = delete;
  AddressList& operator=(const AddressList&) = delete;
  AddressList(AddressList&&) = delete;
  AddressList& operator=(AddressList&&) = delete;
  ~AddressList() {
    // LCOV_EXCL_START gcov -O1 counts the inlined destructor's test at its callers' lines; every Connect runs it
    if (head != nullptr) {
      ::freeaddrinfo(head);
    }
    // LCOV_EXCL_STOP
  }
};

/// "host:port", an IPv6 address in brackets ("[::1]:8765").
std::string Endpoint(const std::string& host, std::uint16_t port) {
  const bool ipv6 = host.find(':') != std::string::npos;
  return (ipv6 ? "[" + host + "]" : host) + ":" + std::to_string(port);
}

/// The addresses of `host` for a TCP connection to `port`, or kDisconnected naming the resolver's cause.
DeviceResult<void> Resolve(const std::string& host, std::uint16_t port, const std::string& what, AddressList& list) {
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_NUMERICSERV;
  const std::string service = std::to_string(port);
  const int rc = ::getaddrinfo(host.c_str(), service.c_str(), &hints, &list.head);
  if (rc != 0) {
    const std::string cause = (rc == EAI_SYSTEM) ? fdio::ErrnoText(errno) : std::string(::gai_strerror(rc));
    return tl::make_unexpected(
        fdio::Failure(DeviceErrorKind::kDisconnected, what, "cannot resolve the host name: " + cause));
  }
  return {};
}

/// Waits for a non-blocking connect on `fd` until the deadline and reads its outcome.
DeviceResult<void> AwaitConnect(int fd, fdio::Deadline deadline, Timeout timeout, const std::string& what) {
  const fdio::PollOutcome ready = fdio::PollUntil(fd, POLLOUT, deadline);
  // LCOV_EXCL_START poll() on a socket just made fails only on a bad descriptor or exhausted kernel memory, which no test can provoke
  if (ready.error != 0) {
    return tl::make_unexpected(
        fdio::Failure(DeviceErrorKind::kDisconnected, what, "poll: " + fdio::ErrnoText(ready.error)));
  }
  // LCOV_EXCL_STOP
  if (ready.timed_out) {
    return tl::make_unexpected(
        fdio::Failure(DeviceErrorKind::kTimeout, what, "no answer within " + std::to_string(timeout.count()) + " ms"));
  }
  int error = 0;
  socklen_t size = sizeof(error);
  // LCOV_EXCL_START getsockopt(SO_ERROR) on a socket just made fails only on a bad descriptor, which no test can provoke
  if (::getsockopt(fd, SOL_SOCKET, SO_ERROR, &error, &size) != 0) {
    error = errno;
  }
  // LCOV_EXCL_STOP
  if (error != 0) {
    return tl::make_unexpected(
        fdio::Failure(DeviceErrorKind::kDisconnected, what, "connect: " + fdio::ErrnoText(error)));
  }
  return {};
}

/// A connected, non-blocking socket to `address` with TCP_NODELAY, or the failure (the socket closed).
DeviceResult<int> ConnectOne(const addrinfo& address, fdio::Deadline deadline, Timeout timeout,
                             const std::string& what) {
  const int fd = ::socket(address.ai_family, address.ai_socktype | SOCK_NONBLOCK | SOCK_CLOEXEC, address.ai_protocol);
  if (fd < 0) {
    return tl::make_unexpected(
        fdio::Failure(DeviceErrorKind::kDisconnected, what, "socket: " + fdio::ErrnoText(errno)));
  }
  DeviceResult<void> connected{};
  if (::connect(fd, address.ai_addr, address.ai_addrlen) != 0) {
    const int error = errno;
    // EINTR: the connection goes on asynchronously, as for EINPROGRESS.
    connected = ((error == EINPROGRESS) || (error == EINTR))
                    ? AwaitConnect(fd, deadline, timeout, what)
                    : tl::make_unexpected(
                          fdio::Failure(DeviceErrorKind::kDisconnected, what, "connect: " + fdio::ErrnoText(error)));
  }
  const int on = 1;
  // LCOV_EXCL_START setsockopt(TCP_NODELAY) on a connected TCP socket fails only on a bad descriptor, which no test can provoke
  if (connected && (::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &on, sizeof(on)) != 0)) {
    connected = tl::make_unexpected(
        fdio::Failure(DeviceErrorKind::kDisconnected, what, "TCP_NODELAY: " + fdio::ErrnoText(errno)));
  }
  // LCOV_EXCL_STOP
  if (!connected) {
    fdio::CloseFd(fd);
    return tl::make_unexpected(connected.error());
  }
  return fd;
}

}  // namespace

TcpTransport::TcpTransport(int fd, std::string peer) : fd_(fd), peer_(std::move(peer)) {}

TcpTransport::~TcpTransport() { fdio::CloseFd(fd_); }

DeviceResult<std::unique_ptr<TcpTransport>> TcpTransport::Connect(const std::string& host, std::uint16_t port,
                                                                  Timeout timeout) {
  // [impl->req~hw.tcp-transport~1]
  const fdio::Deadline deadline = fdio::DeadlineIn(timeout);
  const std::string peer = Endpoint(host, port);
  const std::string what = "TCP " + peer;
  AddressList list;
  const DeviceResult<void> resolved = Resolve(host, port, what, list);
  if (!resolved) {
    return tl::make_unexpected(resolved.error());
  }
  DeviceError last = fdio::Failure(DeviceErrorKind::kDisconnected, what, "the host name resolved to no address");
  const addrinfo* entry = list.head;
  for (int tried = 0; (tried < kMaxAddresses) && (entry != nullptr); ++tried) {
    // LCOV_EXCL_START a deadline passing between two resolved addresses needs a name resolving to several unreachable ones, which loopback cannot give
    if (fdio::Clock::now() >= deadline) {
      return tl::make_unexpected(fdio::Failure(DeviceErrorKind::kTimeout, what,
                                               "no answer within " + std::to_string(timeout.count()) + " ms"));
    }
    // LCOV_EXCL_STOP
    const DeviceResult<int> fd = ConnectOne(*entry, deadline, timeout, what);
    if (fd) {
      return std::unique_ptr<TcpTransport>(new TcpTransport(*fd, peer));
    }
    last = fd.error();
    if (last.kind == DeviceErrorKind::kTimeout) {
      break;
    }
    entry = entry->ai_next;
  }
  return tl::make_unexpected(last);
}

template <typename T>
DeviceResult<T> TcpTransport::Remember(DeviceResult<T> result) {
  if (!result && (result.error().kind == DeviceErrorKind::kDisconnected)) {
    lost_ = result.error();
  }
  return result;
}

DeviceError TcpTransport::Lost() const {
  return DeviceError{DeviceErrorKind::kDisconnected, lost_->reason + " (the link was lost earlier; no reconnect)"};
}

DeviceResult<void> TcpTransport::Write(const std::vector<std::uint8_t>& bytes, Timeout timeout) {
  // [impl->req~hw.tcp-transport~1]
  if (lost_) {
    return tl::make_unexpected(Lost());
  }
  return Remember(fdio::WriteAll(fd_, fdio::FdKind::kSocket, bytes, fdio::DeadlineIn(timeout), "TCP " + peer_));
}

DeviceResult<std::vector<std::uint8_t>> TcpTransport::Read(std::size_t max_bytes, Timeout timeout) {
  // [impl->req~hw.tcp-transport~1]
  if (lost_) {
    return tl::make_unexpected(Lost());
  }
  return Remember(fdio::ReadSome(fd_, fdio::FdKind::kSocket, max_bytes, fdio::DeadlineIn(timeout), "TCP " + peer_));
}

}  // namespace sawcal::hw
