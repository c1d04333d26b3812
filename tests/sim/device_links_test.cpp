// Tests of the simulated devices' side of real byte links (sim/device_links.hpp),
// with the product's transports (hw/tcp_transport.hpp, hw/serial_transport.hpp)
// as the clients: loopback TCP at ports the system picks, and ptys. Every wait has
// a deadline; timing claims have a generous margin above and none below.
#include <fcntl.h>
#include <termios.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "sawcal/hw/serial_transport.hpp"
#include "sawcal/hw/tcp_transport.hpp"
#include "sawcal/sim/device_links.hpp"
#include "support/descriptor_limit.hpp"
#include "support/test_support.hpp"

namespace sawcal::sim {
namespace {

using hw::DeviceErrorKind;
using hw::DeviceResult;
using hw::Timeout;
using test::DescriptorLimit;
using test::Trace;
using Bytes = std::vector<std::uint8_t>;
using Clock = std::chrono::steady_clock;

/// Long enough that a loaded machine never turns a pass into a timeout.
constexpr Timeout kGenerous{5000};
/// How far past its timeout a timed-out call may return on a loaded machine.
constexpr std::chrono::milliseconds kLateMargin{1500};

Bytes ToBytes(const std::string& text) { return Bytes(text.begin(), text.end()); }

/// Reads until `count` bytes have come (or a read fails); `reads` counts the pieces.
DeviceResult<Bytes> ReadExactly(hw::ByteTransport& link, std::size_t count, int* reads = nullptr) {
  Bytes got;
  for (std::size_t attempt = 0U; (attempt < count + 10U) && (got.size() < count); ++attempt) {
    const DeviceResult<Bytes> piece = link.Read(count - got.size(), kGenerous);
    if (!piece) {
      return piece;
    }
    got.insert(got.end(), piece->begin(), piece->end());
    if (reads != nullptr) {
      ++*reads;
    }
  }
  return got;
}

/// Reads until a read fails (what arrived before is appended to `got`), at most 100 reads.
hw::DeviceError ReadUntilFailure(hw::ByteTransport& link, Bytes& got) {
  for (int attempt = 0; attempt < 100; ++attempt) {
    const DeviceResult<Bytes> piece = link.Read(4096U, kGenerous);
    if (!piece) {
      return piece.error();
    }
    got.insert(got.end(), piece->begin(), piece->end());
  }
  return hw::DeviceError{DeviceErrorKind::kProtocol, "never failed"};
}

template <typename F>
std::chrono::milliseconds Timed(F&& call) {
  const auto start = Clock::now();
  call();
  return std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - start);
}

/// A listener, a TcpTransport connected to it and the device's side of that connection.
struct TcpPair {
  std::unique_ptr<TcpListener> listener;
  std::unique_ptr<hw::TcpTransport> client;
  std::unique_ptr<DeviceLink> device;
};

TcpPair Connected() {
  TcpPair pair;
  auto listener = TcpListener::Listen();
  EXPECT_TRUE(listener.has_value()) << listener.error().reason;
  pair.listener = std::move(*listener);
  auto client = hw::TcpTransport::Connect("127.0.0.1", pair.listener->Port(), kGenerous);
  EXPECT_TRUE(client.has_value()) << client.error().reason;
  pair.client = std::move(*client);
  auto device = pair.listener->Accept(kGenerous);
  EXPECT_TRUE(device.has_value()) << device.error().reason;
  pair.device = std::move(*device);
  return pair;
}

/// A pty device and a SerialTransport on its slave.
struct PtyPair {
  std::unique_ptr<PtyDevice> device;
  std::unique_ptr<hw::SerialTransport> client;
};

PtyPair Opened() {
  PtyPair pair;
  auto device = PtyDevice::Open();
  EXPECT_TRUE(device.has_value()) << device.error().reason;
  pair.device = std::move(*device);
  auto client = hw::SerialTransport::Open(pair.device->Path());
  EXPECT_TRUE(client.has_value()) << client.error().reason;
  pair.client = std::move(*client);
  EXPECT_TRUE(pair.device->WaitForClient(kGenerous).has_value());
  return pair;
}

// ---- TCP ----

// [utest->req~sim.device-links~1] [utest->req~hw.tcp-transport~1]
TEST(DeviceLinksTest, GivenALoopbackListener_WhenAClientConnects_ThenBytesGoBothWaysUnchanged) {
  Trace("req~sim.device-links~1,req~hw.tcp-transport~1");
  TcpPair pair = Connected();
  ASSERT_TRUE(pair.device && pair.client);
  EXPECT_GT(pair.listener->Port(), 0U);
  EXPECT_EQ(pair.client->Peer(), "127.0.0.1:" + std::to_string(pair.listener->Port()));
  const Bytes command = ToBytes("TX:0001031A\r");
  ASSERT_TRUE(pair.client->Write(command, kGenerous).has_value());
  const auto heard = ReadExactly(*pair.device, command.size());
  ASSERT_TRUE(heard.has_value()) << heard.error().reason;
  EXPECT_EQ(*heard, command);
  Bytes reply = ToBytes("OKAY\r");
  reply.push_back(0x00U);  // binary bytes pass unchanged
  reply.push_back(0xFFU);
  ASSERT_TRUE(pair.device->Write(reply, kGenerous).has_value());
  const auto answered = ReadExactly(*pair.client, reply.size());
  ASSERT_TRUE(answered.has_value()) << answered.error().reason;
  EXPECT_EQ(*answered, reply);
}

// [utest->req~sim.device-links~1] [utest->req~hw.tcp-transport~1]
TEST(DeviceLinksTest, GivenASlowPace_WhenTheDeviceWritesAReply_ThenItArrivesInManyPiecesInOrderAndTakesThePace) {
  Trace("req~sim.device-links~1,req~hw.tcp-transport~1");
  TcpPair pair = Connected();
  ASSERT_TRUE(pair.device && pair.client);
  Bytes reply;
  for (int i = 0; i < 100; ++i) {
    reply.push_back(static_cast<std::uint8_t>(i));
  }
  constexpr std::chrono::microseconds kPace{1000};
  pair.device->SetPace(kPace);
  std::thread writer([&]() { EXPECT_TRUE(pair.device->Write(reply, kGenerous).has_value()); });
  int reads = 0;
  DeviceResult<Bytes> got{};
  const auto took = Timed([&]() { got = ReadExactly(*pair.client, reply.size(), &reads); });
  writer.join();
  ASSERT_TRUE(got.has_value()) << got.error().reason;
  EXPECT_EQ(*got, reply);
  EXPECT_GT(reads, 10) << "a paced reply comes in pieces";
  EXPECT_GE(took, std::chrono::milliseconds{99});  // 99 gaps of 1 ms
  // Pace 0 again: at once.
  pair.device->SetPace(std::chrono::microseconds{0});
  const auto fast = Timed([&]() { EXPECT_TRUE(pair.device->Write(reply, kGenerous).has_value()); });
  EXPECT_LT(fast, std::chrono::milliseconds{50});
  EXPECT_TRUE(ReadExactly(*pair.client, reply.size()).has_value());
}

// [utest->req~sim.device-links~1] [utest->req~hw.tcp-transport~1]
TEST(DeviceLinksTest, GivenTheDeviceClosesMidReply_WhenTheClientReads_ThenThePartThenDisconnectedForGood) {
  Trace("req~sim.device-links~1,req~hw.tcp-transport~1");
  TcpPair pair = Connected();
  ASSERT_TRUE(pair.device && pair.client);
  const Bytes half = ToBytes("BX\xA5\xC4");
  ASSERT_TRUE(pair.device->Write(half, kGenerous).has_value());
  pair.device->Close();
  Bytes got;
  const hw::DeviceError error = ReadUntilFailure(*pair.client, got);
  EXPECT_EQ(got, half);
  EXPECT_EQ(error.kind, DeviceErrorKind::kDisconnected) << error.reason;
  EXPECT_NE(error.reason.find("127.0.0.1:"), std::string::npos) << error.reason;
  const auto again = pair.client->Read(16U, Timeout{10});
  ASSERT_FALSE(again.has_value());
  EXPECT_EQ(again.error().kind, DeviceErrorKind::kDisconnected);
  const auto write = pair.client->Write({0x01U}, Timeout{10});
  ASSERT_FALSE(write.has_value());
  EXPECT_EQ(write.error().kind, DeviceErrorKind::kDisconnected);
  // The device's side is closed too.
  const auto device_read = pair.device->Read(16U, Timeout{10});
  ASSERT_FALSE(device_read.has_value());
  EXPECT_EQ(device_read.error().kind, DeviceErrorKind::kDisconnected);
  EXPECT_NE(device_read.error().reason.find("closed by the device"), std::string::npos);
}

// [utest->req~sim.device-links~1]
TEST(DeviceLinksTest, GivenTheClientHasGone_WhenTheDeviceReadsAndWrites_ThenDisconnectedForGoodWithoutSigpipe) {
  Trace("req~sim.device-links~1");
  TcpPair pair = Connected();
  ASSERT_TRUE(pair.device && pair.client);
  pair.client.reset();
  Bytes got;
  const hw::DeviceError error = ReadUntilFailure(*pair.device, got);
  EXPECT_TRUE(got.empty());
  EXPECT_EQ(error.kind, DeviceErrorKind::kDisconnected) << error.reason;
  const auto write = pair.device->Write(Bytes(4096U, 0x20U), kGenerous);
  ASSERT_FALSE(write.has_value());
  EXPECT_EQ(write.error().kind, DeviceErrorKind::kDisconnected);
}

// [utest->req~sim.device-links~1]
TEST(DeviceLinksTest, GivenNoClient_WhenAccepting_ThenTimeoutNoSoonerThanTheTimeout) {
  Trace("req~sim.device-links~1");
  auto listener = TcpListener::Listen();
  ASSERT_TRUE(listener.has_value()) << listener.error().reason;
  constexpr Timeout kShort{100};
  DeviceResult<std::unique_ptr<DeviceLink>> sut{nullptr};
  const auto took = Timed([&]() { sut = (*listener)->Accept(kShort); });
  ASSERT_FALSE(sut.has_value());
  EXPECT_EQ(sut.error().kind, DeviceErrorKind::kTimeout);
  EXPECT_NE(sut.error().reason.find(std::to_string((*listener)->Port())), std::string::npos);
  EXPECT_GE(took, kShort);
  EXPECT_LT(took, kShort + kLateMargin);
  // Two listeners get two ports.
  auto other = TcpListener::Listen();
  ASSERT_TRUE(other.has_value());
  EXPECT_NE((*other)->Port(), (*listener)->Port());
}

// ---- pty ----

// [utest->req~sim.device-links~1] [utest->req~hw.serial-transport~1]
TEST(DeviceLinksTest, GivenAPty_WhenASerialTransportOpensItsSlave_ThenRawBytesGoBothWaysUnchanged) {
  Trace("req~sim.device-links~1,req~hw.serial-transport~1");
  PtyPair pair = Opened();
  ASSERT_TRUE(pair.device && pair.client);
  EXPECT_EQ(pair.client->Path(), pair.device->Path());
  EXPECT_EQ(pair.device->Path().rfind("/dev/pts/", 0), 0U) << pair.device->Path();
  // CR, LF, NUL, ^C, ^D, ^S, ^Q, 0xFF: a raw line translates, swallows and signals nothing.
  const Bytes awkward = {'\r', '\n', 0x00U, 0x03U, 0x04U, 0x13U, 0x11U, 0xFFU, 'T', 'X', '\r'};
  ASSERT_TRUE(pair.client->Write(awkward, kGenerous).has_value());
  const auto heard = ReadExactly(*pair.device, awkward.size());
  ASSERT_TRUE(heard.has_value()) << heard.error().reason;
  EXPECT_EQ(*heard, awkward);
  ASSERT_TRUE(pair.device->Write(awkward, kGenerous).has_value());
  const auto answered = ReadExactly(*pair.client, awkward.size());
  ASSERT_TRUE(answered.has_value()) << answered.error().reason;
  EXPECT_EQ(*answered, awkward);
}

// [utest->req~hw.serial-transport~1]
TEST(DeviceLinksTest, GivenASerialTransportJustOpened_WhenReadingTheLineSettings_ThenTheCombinedApiPowerUp9600_8N1) {
  Trace("req~hw.serial-transport~1");
  PtyPair pair = Opened();
  ASSERT_TRUE(pair.device && pair.client);
  const int fd = ::open(pair.device->Path().c_str(), O_RDWR | O_NOCTTY | O_CLOEXEC);
  ASSERT_GE(fd, 0);
  termios settings{};
  ASSERT_EQ(::tcgetattr(fd, &settings), 0);
  ::close(fd);
  EXPECT_EQ(::cfgetospeed(&settings), static_cast<speed_t>(B9600));
  EXPECT_EQ(::cfgetispeed(&settings), static_cast<speed_t>(B9600));
  EXPECT_EQ(settings.c_cflag & CSIZE, static_cast<tcflag_t>(CS8));
  EXPECT_EQ(settings.c_cflag & (PARENB | CSTOPB | CRTSCTS), 0U);
  EXPECT_EQ(settings.c_cflag & (CLOCAL | CREAD), static_cast<tcflag_t>(CLOCAL | CREAD));
  EXPECT_EQ(settings.c_iflag & (IXON | IXOFF | ICRNL | INLCR | IGNCR), 0U);
  EXPECT_EQ(settings.c_lflag & (ICANON | ECHO | ISIG), 0U);
  EXPECT_EQ(settings.c_oflag & OPOST, 0U);
  EXPECT_EQ(hw::kNdiPowerUpBaud, 9600U);
}

// [utest->req~hw.serial-transport~1]
TEST(DeviceLinksTest, GivenASerialTransport_WhenSettingRates_ThenTheComRatesAcceptedAndAnOddOneRefusedNamingIt) {
  Trace("req~hw.serial-transport~1");
  PtyPair pair = Opened();
  ASSERT_TRUE(pair.device && pair.client);
  for (const std::uint32_t baud : {115200U, 230400U, 921600U, 57600U, 38400U, 19200U, 9600U}) {
    const auto set = pair.client->SetBaud(baud);
    EXPECT_TRUE(set.has_value()) << baud << ": " << set.error().reason;
  }
  ASSERT_TRUE(pair.client->SetBaud(230400U).has_value());
  for (const std::uint32_t odd : {12345U, 14400U, 1228739U, 0U}) {
    const auto refused = pair.client->SetBaud(odd);
    ASSERT_FALSE(refused.has_value()) << odd;
    EXPECT_EQ(refused.error().kind, DeviceErrorKind::kDevice);
    EXPECT_NE(refused.error().reason.find(std::to_string(odd) + " baud"), std::string::npos) << refused.error().reason;
    EXPECT_NE(refused.error().reason.find(pair.client->Path()), std::string::npos);
  }
  // The refused rates left the line at 230400.
  const int fd = ::open(pair.device->Path().c_str(), O_RDWR | O_NOCTTY | O_CLOEXEC);
  ASSERT_GE(fd, 0);
  termios settings{};
  ASSERT_EQ(::tcgetattr(fd, &settings), 0);
  ::close(fd);
  EXPECT_EQ(::cfgetospeed(&settings), static_cast<speed_t>(B230400));
  // The line still carries bytes (a pty has no rate of its own).
  ASSERT_TRUE(pair.client->Write(ToBytes("COMM:50000\r"), kGenerous).has_value());
  const auto heard = ReadExactly(*pair.device, 11U);
  ASSERT_TRUE(heard.has_value()) << heard.error().reason;
  EXPECT_EQ(*heard, ToBytes("COMM:50000\r"));
}

// [utest->req~hw.serial-transport~1]
TEST(DeviceLinksTest, GivenASerialTransport_WhenSendingABreak_ThenItReturnsAfterTheDurationAndThePtySeesNothing) {
  Trace("req~hw.serial-transport~1");
  PtyPair pair = Opened();
  ASSERT_TRUE(pair.device && pair.client);
  constexpr std::chrono::milliseconds kBreak{100};
  DeviceResult<void> sent{};
  const auto took = Timed([&]() { sent = pair.client->SendBreak(kBreak); });
  ASSERT_TRUE(sent.has_value()) << sent.error().reason;
  EXPECT_GE(took, kBreak);
  EXPECT_LT(took, kBreak + kLateMargin);
  const auto seen = pair.device->Read(16U, Timeout{50});
  ASSERT_FALSE(seen.has_value());
  EXPECT_EQ(seen.error().kind, DeviceErrorKind::kTimeout);  // a pty carries no break
  for (const std::chrono::milliseconds bad : {std::chrono::milliseconds{-1}, std::chrono::milliseconds{2001}}) {
    const auto refused = pair.client->SendBreak(bad);
    ASSERT_FALSE(refused.has_value());
    EXPECT_EQ(refused.error().kind, DeviceErrorKind::kDevice);
    EXPECT_NE(refused.error().reason.find(std::to_string(bad.count()) + " ms"), std::string::npos);
  }
}

// [utest->req~hw.serial-transport~1]
TEST(DeviceLinksTest, GivenBytesPendingOnTheSerialLine_WhenDiscardingInput_ThenOnlyLaterBytesAreRead) {
  Trace("req~hw.serial-transport~1");
  PtyPair pair = Opened();
  ASSERT_TRUE(pair.device && pair.client);
  ASSERT_TRUE(pair.device->Write(ToBytes("stale reply\r"), kGenerous).has_value());
  std::this_thread::sleep_for(std::chrono::milliseconds{100});  // let it reach the slave's queue
  ASSERT_TRUE(pair.client->DiscardInput().has_value());
  ASSERT_TRUE(pair.device->Write(ToBytes("OKAY\r"), kGenerous).has_value());
  const auto got = ReadExactly(*pair.client, 5U);
  ASSERT_TRUE(got.has_value()) << got.error().reason;
  EXPECT_EQ(*got, ToBytes("OKAY\r"));
  const auto nothing = pair.client->Read(16U, Timeout{50});
  ASSERT_FALSE(nothing.has_value());
  EXPECT_EQ(nothing.error().kind, DeviceErrorKind::kTimeout);
}

// [utest->req~hw.serial-transport~1]
TEST(DeviceLinksTest, GivenASilentDevice_WhenTheSerialTransportReads_ThenTimeoutNoSoonerThanTheTimeout) {
  Trace("req~hw.serial-transport~1");
  PtyPair pair = Opened();
  ASSERT_TRUE(pair.device && pair.client);
  constexpr Timeout kShort{150};
  DeviceResult<Bytes> read{};
  const auto took = Timed([&]() { read = pair.client->Read(64U, kShort); });
  ASSERT_FALSE(read.has_value());
  EXPECT_EQ(read.error().kind, DeviceErrorKind::kTimeout);
  EXPECT_NE(read.error().reason.find(pair.device->Path()), std::string::npos) << read.error().reason;
  EXPECT_GE(took, kShort);
  EXPECT_LT(took, kShort + kLateMargin);
}

// [utest->req~sim.device-links~1]
TEST(DeviceLinksTest, GivenAPtyNobodyOpened_WhenTheDeviceReads_ThenTimeoutThenTheClientIsSeenWhenItOpens) {
  Trace("req~sim.device-links~1");
  auto device = PtyDevice::Open();
  ASSERT_TRUE(device.has_value()) << device.error().reason;
  constexpr Timeout kShort{100};
  DeviceResult<Bytes> read{};
  const auto took = Timed([&]() { read = (*device)->Read(16U, kShort); });
  ASSERT_FALSE(read.has_value());
  EXPECT_EQ(read.error().kind, DeviceErrorKind::kTimeout) << read.error().reason;
  EXPECT_NE(read.error().reason.find("no client"), std::string::npos) << read.error().reason;
  EXPECT_GE(took, kShort);
  EXPECT_LT(took, kShort + kLateMargin);
  const auto wait = (*device)->WaitForClient(Timeout{20});
  ASSERT_FALSE(wait.has_value());
  EXPECT_EQ(wait.error().kind, DeviceErrorKind::kTimeout);
  // A client opening the path while the device waits is seen, and what it sends read.
  std::unique_ptr<hw::SerialTransport> client;
  std::thread opener([&]() {
    std::this_thread::sleep_for(std::chrono::milliseconds{50});
    auto opened = hw::SerialTransport::Open((*device)->Path());
    EXPECT_TRUE(opened.has_value());
    if (opened) {
      client = std::move(*opened);
      EXPECT_TRUE(client->Write(ToBytes("APIREV \r"), kGenerous).has_value());
    }
  });
  const auto heard = ReadExactly(**device, 8U);
  opener.join();
  ASSERT_TRUE(heard.has_value()) << heard.error().reason;
  EXPECT_EQ(*heard, ToBytes("APIREV \r"));
}

// [utest->req~sim.device-links~1]
TEST(DeviceLinksTest, GivenNoDescriptorsLeft_WhenOpeningAPtyOrWaitingForItsClient_ThenFailuresNamingTheCall) {
  Trace("req~sim.device-links~1");
  auto device = PtyDevice::Open();
  ASSERT_TRUE(device.has_value()) << device.error().reason;
  DeviceResult<std::unique_ptr<PtyDevice>> another{};
  DeviceResult<void> wait{};
  {
    const DescriptorLimit none(true);  // openpty: EMFILE; poll of one descriptor: EINVAL
    ASSERT_TRUE(none.Ok());
    another = PtyDevice::Open();
    wait = (*device)->WaitForClient(Timeout{200});
  }
  ASSERT_FALSE(another.has_value());
  EXPECT_NE(another.error().reason.find("pty device: openpty: "), std::string::npos) << another.error().reason;
  ASSERT_FALSE(wait.has_value());
  EXPECT_EQ(wait.error().kind, DeviceErrorKind::kDisconnected) << wait.error().reason;
  EXPECT_NE(wait.error().reason.find("poll: "), std::string::npos) << wait.error().reason;
  // With the limit restored a pty opens again.
  EXPECT_TRUE(PtyDevice::Open().has_value());
}

// [utest->req~sim.device-links~1] [utest->req~hw.serial-transport~1]
TEST(DeviceLinksTest, GivenTheClientClosesThePty_WhenTheDeviceReads_ThenDisconnectedForGood) {
  Trace("req~sim.device-links~1,req~hw.serial-transport~1");
  PtyPair pair = Opened();
  ASSERT_TRUE(pair.device && pair.client);
  ASSERT_TRUE(pair.client->Write(ToBytes("last\r"), kGenerous).has_value());
  pair.client.reset();
  Bytes got;
  const hw::DeviceError error = ReadUntilFailure(*pair.device, got);
  EXPECT_EQ(got, ToBytes("last\r"));  // what came before the close is read first
  EXPECT_EQ(error.kind, DeviceErrorKind::kDisconnected) << error.reason;
  EXPECT_NE(error.reason.find(pair.device->Path()), std::string::npos) << error.reason;
  const auto write = pair.device->Write(ToBytes("OKAY\r"), Timeout{10});
  ASSERT_FALSE(write.has_value());
  EXPECT_EQ(write.error().kind, DeviceErrorKind::kDisconnected);
  const auto wait = pair.device->WaitForClient(Timeout{10});
  ASSERT_FALSE(wait.has_value());
  EXPECT_EQ(wait.error().kind, DeviceErrorKind::kDisconnected);
}

// [utest->req~sim.device-links~1] [utest->req~hw.serial-transport~1]
TEST(DeviceLinksTest, GivenThePtyDeviceCloses_WhenTheSerialTransportReadsAndWrites_ThenDisconnectedForGood) {
  Trace("req~sim.device-links~1,req~hw.serial-transport~1");
  PtyPair pair = Opened();
  ASSERT_TRUE(pair.device && pair.client);
  ASSERT_TRUE(pair.device->Write(ToBytes("OKA"), kGenerous).has_value());
  const auto part = ReadExactly(*pair.client, 3U);  // read before the close: a hang-up drops unread bytes
  ASSERT_TRUE(part.has_value()) << part.error().reason;
  pair.device->Close();
  Bytes got;
  const hw::DeviceError error = ReadUntilFailure(*pair.client, got);
  EXPECT_TRUE(got.empty());
  EXPECT_EQ(error.kind, DeviceErrorKind::kDisconnected) << error.reason;
  EXPECT_NE(error.reason.find(pair.client->Path()), std::string::npos) << error.reason;
  const auto write = pair.client->Write(ToBytes("Y\r"), Timeout{10});
  ASSERT_FALSE(write.has_value());
  EXPECT_EQ(write.error().kind, DeviceErrorKind::kDisconnected);
  // The line control is lost with the line.
  const auto disconnected = [](const DeviceResult<void>& r) {
    return !r.has_value() && (r.error().kind == DeviceErrorKind::kDisconnected);
  };
  const auto again = pair.client->Read(8U, Timeout{10});  // and again: lost for good
  ASSERT_FALSE(again.has_value());
  EXPECT_EQ(again.error().kind, DeviceErrorKind::kDisconnected);
  EXPECT_TRUE(disconnected(pair.client->SetBaud(115200U)));
  EXPECT_TRUE(disconnected(pair.client->DiscardInput()));
  EXPECT_TRUE(disconnected(pair.client->SendBreak(std::chrono::milliseconds{1})));
}

// [utest->req~sim.device-links~1]
TEST(DeviceLinksTest, GivenAPaceTooSlowForTheTimeout_WhenTheDeviceWrites_ThenTimeoutNamingTheBytesThatWent) {
  Trace("req~sim.device-links~1");
  TcpPair pair = Connected();
  ASSERT_TRUE(pair.device && pair.client);
  pair.device->SetPace(std::chrono::milliseconds{20});
  const auto sent = pair.device->Write(ToBytes("0123456789"), Timeout{50});  // 10 bytes need 180 ms
  ASSERT_FALSE(sent.has_value());
  EXPECT_EQ(sent.error().kind, DeviceErrorKind::kTimeout);
  EXPECT_NE(sent.error().reason.find(" of 10 bytes sent at the pace before the deadline"), std::string::npos)
      << sent.error().reason;
}

// [utest->req~sim.device-links~1]
TEST(DeviceLinksTest, GivenTheClientHasGone_WhenTheDeviceWritesPaced_ThenDisconnectedBeforeTheLastByte) {
  Trace("req~sim.device-links~1");
  TcpPair pair = Connected();
  ASSERT_TRUE(pair.device && pair.client);
  pair.client.reset();  // the client closes its end
  std::this_thread::sleep_for(std::chrono::milliseconds{20});
  pair.device->SetPace(std::chrono::microseconds{200});
  // The first byte may still be taken by the kernel; the reset that answers it fails a later one.
  const auto sent = pair.device->Write(Bytes(2000U, 0x55U), kGenerous);
  ASSERT_FALSE(sent.has_value());
  EXPECT_EQ(sent.error().kind, DeviceErrorKind::kDisconnected) << sent.error().reason;
}

// [utest->req~sim.device-links~1]
TEST(DeviceLinksTest, GivenAPtyNobodyOpened_WhenTheDeviceWritesAtOnceOrPaced_ThenTimeoutEachTime) {
  Trace("req~sim.device-links~1");
  auto device = PtyDevice::Open();
  ASSERT_TRUE(device.has_value()) << device.error().reason;
  const auto at_once = (*device)->Write(ToBytes("OKAY"), Timeout{30});
  ASSERT_FALSE(at_once.has_value());
  EXPECT_EQ(at_once.error().kind, DeviceErrorKind::kTimeout) << at_once.error().reason;
  (*device)->SetPace(std::chrono::milliseconds{1});
  const auto paced = (*device)->Write(ToBytes("OKAY"), Timeout{30});
  ASSERT_FALSE(paced.has_value());
  EXPECT_EQ(paced.error().kind, DeviceErrorKind::kTimeout) << paced.error().reason;
  EXPECT_NE(paced.error().reason.find("no client opened the pty's slave"), std::string::npos) << paced.error().reason;
}

}  // namespace
}  // namespace sawcal::sim
