// Tests of the real byte transports (hw/tcp_transport.hpp, hw/serial_transport.hpp)
// that need no simulated device: refusals (a closed port, an unresolvable name, a
// path that is no terminal or does not exist), time-outs and a vanished peer,
// against peers made here with plain POSIX calls on the loopback interface (ports
// chosen by the system). The round trips over the simulated devices' links are in
// tests/sim/device_links_test.cpp.
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "sawcal/hw/serial_transport.hpp"
#include "sawcal/hw/tcp_transport.hpp"
#include "support/loopback_socket.hpp"
#include "support/test_support.hpp"

namespace sawcal::hw {
namespace {

using test::Trace;
using Clock = std::chrono::steady_clock;

/// Long enough that a loaded machine never turns a pass into a timeout.
constexpr Timeout kGenerous{5000};
/// How far past its timeout a timed-out call may return on a loaded machine.
constexpr std::chrono::milliseconds kLateMargin{1500};

using test::LoopbackListener;

/// The time `call` took.
template <typename F>
std::chrono::milliseconds Timed(F&& call) {
  const auto start = Clock::now();
  call();
  return std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - start);
}

// [utest->req~hw.tcp-transport~1]
TEST(TcpTransportTest, GivenAPortBoundAndClosed_WhenConnecting_ThenDisconnectedNamingHostPortAndRefusal) {
  Trace("req~hw.tcp-transport~1");
  const std::uint16_t port = test::ClosedLoopbackPort();  // nothing listens on the port now
  const auto sut = TcpTransport::Connect("127.0.0.1", port, kGenerous);
  ASSERT_FALSE(sut.has_value());
  EXPECT_EQ(sut.error().kind, DeviceErrorKind::kDisconnected);
  EXPECT_NE(sut.error().reason.find("127.0.0.1:" + std::to_string(port)), std::string::npos) << sut.error().reason;
  EXPECT_NE(sut.error().reason.find("refused"), std::string::npos) << sut.error().reason;
}

// [utest->req~hw.tcp-transport~1]
TEST(TcpTransportTest, GivenAnUnresolvableHost_WhenConnecting_ThenDisconnectedNamingHostPortAndTheResolver) {
  Trace("req~hw.tcp-transport~1");
  // .invalid is reserved never to resolve (RFC 6761, section 6.4).
  const auto sut = TcpTransport::Connect("name.invalid", kNdiTcpPort, kGenerous);
  ASSERT_FALSE(sut.has_value());
  EXPECT_EQ(sut.error().kind, DeviceErrorKind::kDisconnected);
  EXPECT_NE(sut.error().reason.find("name.invalid:8765"), std::string::npos) << sut.error().reason;
  EXPECT_NE(sut.error().reason.find("cannot resolve"), std::string::npos) << sut.error().reason;
  EXPECT_EQ(kNdiTcpPort, 8765U);
}

// [utest->req~hw.tcp-transport~1]
TEST(TcpTransportTest, GivenAListenerWhoseQueueIsFull_WhenConnecting_ThenTimeoutAfterTheTimeoutNamingHostPort) {
  Trace("req~hw.tcp-transport~1");
  // Backlog 0: Linux queues one connection that nobody accepts and drops the SYNs after it.
  LoopbackListener full(0);
  std::vector<std::unique_ptr<TcpTransport>> queued;
  constexpr Timeout kShort{200};
  bool timed_out = false;
  for (int attempt = 0; (attempt < 8) && !timed_out; ++attempt) {
    DeviceResult<std::unique_ptr<TcpTransport>> sut{nullptr};
    const auto took = Timed([&]() { sut = TcpTransport::Connect("127.0.0.1", full.Port(), kShort); });
    if (sut.has_value()) {
      queued.push_back(std::move(*sut));
      continue;
    }
    timed_out = true;
    EXPECT_EQ(sut.error().kind, DeviceErrorKind::kTimeout) << sut.error().reason;
    EXPECT_NE(sut.error().reason.find("127.0.0.1:" + std::to_string(full.Port())), std::string::npos);
    EXPECT_NE(sut.error().reason.find("no answer within 200 ms"), std::string::npos) << sut.error().reason;
    EXPECT_GE(took, kShort);
    EXPECT_LT(took, kShort + kLateMargin);
  }
  EXPECT_TRUE(timed_out) << queued.size() << " connections were queued and none timed out";
}

// [utest->req~hw.tcp-transport~1]
TEST(TcpTransportTest, GivenASilentPeer_WhenReading_ThenTimeoutNoSoonerThanTheTimeout) {
  Trace("req~hw.tcp-transport~1");
  LoopbackListener listener;
  auto sut = TcpTransport::Connect("127.0.0.1", listener.Port(), kGenerous);
  ASSERT_TRUE(sut.has_value()) << sut.error().reason;
  const int peer = listener.Accept();
  ASSERT_GE(peer, 0);
  EXPECT_EQ((*sut)->Peer(), "127.0.0.1:" + std::to_string(listener.Port()));
  constexpr Timeout kShort{150};
  DeviceResult<std::vector<std::uint8_t>> read{};
  const auto took = Timed([&]() { read = (*sut)->Read(64U, kShort); });
  ASSERT_FALSE(read.has_value());
  EXPECT_EQ(read.error().kind, DeviceErrorKind::kTimeout);
  EXPECT_NE(read.error().reason.find("127.0.0.1:"), std::string::npos) << read.error().reason;
  EXPECT_GE(took, kShort);
  EXPECT_LT(took, kShort + kLateMargin);
  // A timeout loses nothing: the link still works.
  const std::string hello = "hello";
  ASSERT_EQ(::send(peer, hello.data(), hello.size(), MSG_NOSIGNAL), static_cast<ssize_t>(hello.size()));
  const auto got = (*sut)->Read(64U, kGenerous);
  ASSERT_TRUE(got.has_value()) << got.error().reason;
  EXPECT_EQ(std::string(got->begin(), got->end()), hello);
  ::close(peer);
}

// [utest->req~hw.tcp-transport~1]
TEST(TcpTransportTest, GivenAPeerThatClosed_WhenWritingAndReading_ThenDisconnectedForGoodAndNoSigpipe) {
  Trace("req~hw.tcp-transport~1");
  LoopbackListener listener;
  auto sut = TcpTransport::Connect("127.0.0.1", listener.Port(), kGenerous);
  ASSERT_TRUE(sut.has_value()) << sut.error().reason;
  ::close(listener.Accept());
  // The first write may still be accepted by the kernel; the peer's RST makes a later one EPIPE,
  // which without MSG_NOSIGNAL would be a SIGPIPE that ends this test binary.
  const std::vector<std::uint8_t> block(4096U, 0x55U);
  DeviceResult<void> wrote{};
  for (int attempt = 0; (attempt < 100) && wrote.has_value(); ++attempt) {
    wrote = (*sut)->Write(block, kGenerous);
  }
  ASSERT_FALSE(wrote.has_value());
  EXPECT_EQ(wrote.error().kind, DeviceErrorKind::kDisconnected);
  EXPECT_NE(wrote.error().reason.find("127.0.0.1:" + std::to_string(listener.Port())), std::string::npos);
  // No reconnect: every later call is kDisconnected, naming the first cause.
  const auto read = (*sut)->Read(16U, kGenerous);
  ASSERT_FALSE(read.has_value());
  EXPECT_EQ(read.error().kind, DeviceErrorKind::kDisconnected);
  EXPECT_NE(read.error().reason.find("lost earlier"), std::string::npos) << read.error().reason;
  const auto again = (*sut)->Write({0x01U}, kGenerous);
  ASSERT_FALSE(again.has_value());
  EXPECT_EQ(again.error().kind, DeviceErrorKind::kDisconnected);
}

// [utest->req~hw.tcp-transport~1]
TEST(TcpTransportTest, GivenAPeerThatClosed_WhenReading_ThenDisconnectedThenStillDisconnected) {
  Trace("req~hw.tcp-transport~1");
  LoopbackListener listener;
  auto sut = TcpTransport::Connect("localhost", listener.Port(), kGenerous);
  ASSERT_TRUE(sut.has_value()) << sut.error().reason;
  EXPECT_EQ((*sut)->Peer(), "localhost:" + std::to_string(listener.Port()));
  const int peer = listener.Accept();
  ASSERT_GE(peer, 0);
  const std::string last = "bye";
  ASSERT_EQ(::send(peer, last.data(), last.size(), MSG_NOSIGNAL), static_cast<ssize_t>(last.size()));
  ::close(peer);
  // What was sent before the close arrives first, then the close.
  std::string got;
  DeviceResult<std::vector<std::uint8_t>> read{};
  for (int attempt = 0; (attempt < 10) && read.has_value(); ++attempt) {
    read = (*sut)->Read(16U, kGenerous);
    if (read.has_value()) {
      got.append(read->begin(), read->end());
    }
  }
  EXPECT_EQ(got, last);
  ASSERT_FALSE(read.has_value());
  EXPECT_EQ(read.error().kind, DeviceErrorKind::kDisconnected);
  EXPECT_NE(read.error().reason.find("closed"), std::string::npos) << read.error().reason;
  const auto again = (*sut)->Read(16U, Timeout{10});
  ASSERT_FALSE(again.has_value());
  EXPECT_EQ(again.error().kind, DeviceErrorKind::kDisconnected);
}

// [utest->req~hw.tcp-transport~1]
TEST(TcpTransportTest, GivenMoreBytesThanTheSocketBuffers_WhenWritingToAReadingPeer_ThenEveryByteArrivesInOrder) {
  Trace("req~hw.tcp-transport~1");
  LoopbackListener listener;
  auto sut = TcpTransport::Connect("127.0.0.1", listener.Port(), kGenerous);
  ASSERT_TRUE(sut.has_value()) << sut.error().reason;
  const int peer = listener.Accept();
  ASSERT_GE(peer, 0);
  std::vector<std::uint8_t> bytes(std::size_t{8U} << 20U);  // 8 MiB: many partial sends
  for (std::size_t i = 0U; i < bytes.size(); ++i) {
    bytes[i] = static_cast<std::uint8_t>((i * 7U) >> 3U);
  }
  std::vector<std::uint8_t> received;
  std::thread reader([&]() {
    std::vector<std::uint8_t> chunk(65536U);
    const auto deadline = Clock::now() + kGenerous;
    while ((received.size() < bytes.size()) && (Clock::now() < deadline)) {
      pollfd entry{peer, POLLIN, 0};
      if (::poll(&entry, 1U, 100) == 1) {
        const ssize_t n = ::recv(peer, chunk.data(), chunk.size(), 0);
        if (n <= 0) {
          break;
        }
        received.insert(received.end(), chunk.begin(), chunk.begin() + n);
      }
    }
  });
  const auto wrote = (*sut)->Write(bytes, kGenerous);
  reader.join();
  ASSERT_TRUE(wrote.has_value()) << wrote.error().reason;
  EXPECT_TRUE(received == bytes) << received.size() << " of " << bytes.size() << " bytes, or out of order";
  ::close(peer);
}

// [utest->req~hw.tcp-transport~1]
TEST(TcpTransportTest, GivenAPeerThatNeverReads_WhenWritingMoreThanBuffers_ThenTimeoutAfterTheTimeoutNamingHowMany) {
  Trace("req~hw.tcp-transport~1");
  LoopbackListener listener;
  auto sut = TcpTransport::Connect("127.0.0.1", listener.Port(), kGenerous);
  ASSERT_TRUE(sut.has_value()) << sut.error().reason;
  const int peer = listener.Accept();
  ASSERT_GE(peer, 0);
  const std::vector<std::uint8_t> bytes(std::size_t{64U} << 20U, 0xA5U);  // 64 MiB: far above both buffers
  constexpr Timeout kShort{200};
  DeviceResult<void> wrote{};
  const auto took = Timed([&]() { wrote = (*sut)->Write(bytes, kShort); });
  ASSERT_FALSE(wrote.has_value());
  EXPECT_EQ(wrote.error().kind, DeviceErrorKind::kTimeout);
  EXPECT_NE(wrote.error().reason.find(" of 67108864 bytes sent before the deadline"), std::string::npos)
      << wrote.error().reason;
  EXPECT_GE(took, kShort);
  EXPECT_LT(took, kShort + kLateMargin);
  ::close(peer);
}

// [utest->req~hw.serial-transport~1]
TEST(SerialTransportTest, GivenAPathThatIsNoTerminal_WhenOpening_ThenDisconnectedNamingThePath) {
  Trace("req~hw.serial-transport~1");
  const auto sut = SerialTransport::Open("/dev/null");
  ASSERT_FALSE(sut.has_value());
  EXPECT_EQ(sut.error().kind, DeviceErrorKind::kDisconnected);
  EXPECT_NE(sut.error().reason.find("/dev/null"), std::string::npos) << sut.error().reason;
  EXPECT_NE(sut.error().reason.find("not a terminal"), std::string::npos) << sut.error().reason;
}

// [utest->req~hw.serial-transport~1]
TEST(SerialTransportTest, GivenANonexistentPath_WhenOpening_ThenDisconnectedNamingThePathAndTheCause) {
  Trace("req~hw.serial-transport~1");
  const test::ScratchDir dir;
  const std::string path = dir.Path("no-such-tty");
  const auto sut = SerialTransport::Open(path);
  ASSERT_FALSE(sut.has_value());
  EXPECT_EQ(sut.error().kind, DeviceErrorKind::kDisconnected);
  EXPECT_NE(sut.error().reason.find(path), std::string::npos) << sut.error().reason;
  EXPECT_NE(sut.error().reason.find("No such file"), std::string::npos) << sut.error().reason;
}

}  // namespace
}  // namespace sawcal::hw
