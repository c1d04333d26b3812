// A plain POSIX listening socket on 127.0.0.1 at a port the system picks, for
// the tests of the real transports and adapters (tests/hw/transport_test.cpp,
// tests/igtl/igtl_test.cpp) that need a peer made without the code under test
// (no sim::TcpListener, no hw::TcpTransport). Waits are bounded; nothing here
// reaches beyond loopback.
#ifndef SAWCAL_TESTS_SUPPORT_LOOPBACK_SOCKET_HPP
#define SAWCAL_TESTS_SUPPORT_LOOPBACK_SOCKET_HPP

#include <chrono>
#include <cstdint>

namespace sawcal::test {

/// A listening IPv4 socket on 127.0.0.1 (SOCK_CLOEXEC, blocking) at a port the
/// system picks; closed on destruction. A failed set-up is a test failure.
class LoopbackListener {
 public:
  /// Listens with this backlog (0: Linux queues one connection nobody accepts
  /// and drops the SYNs after it).
  explicit LoopbackListener(int backlog = 4);
  ~LoopbackListener();
  LoopbackListener(const LoopbackListener&) = delete;
  LoopbackListener& operator=(const LoopbackListener&) = delete;
  LoopbackListener(LoopbackListener&&) = delete;
  LoopbackListener& operator=(LoopbackListener&&) = delete;
  [[nodiscard]] std::uint16_t Port() const { return port_; }
  /// The next connection's descriptor (waiting at most `wait`), or -1.
  [[nodiscard]] int Accept(std::chrono::milliseconds wait = std::chrono::milliseconds(5000)) const;
  /// Closes the listening socket (once).
  void Close();

 private:
  int fd_{-1};
  std::uint16_t port_{0U};
};

/// A port the system gave and nobody listens on any more.
[[nodiscard]] std::uint16_t ClosedLoopbackPort();

}  // namespace sawcal::test

#endif  // SAWCAL_TESTS_SUPPORT_LOOPBACK_SOCKET_HPP
