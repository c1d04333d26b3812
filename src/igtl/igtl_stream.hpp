// sawcal — internal: a stream of OpenIGTLink messages over a byte link
// (hw::ByteTransport), shared by the adapters (igtl_devices.hpp), whose link is a
// hw::TcpTransport, and the simulation's server (sim/igtl_server.hpp), whose link
// is a sim::DeviceLink its listener accepted; compiled into both.
//
// Why not OpenIGTLink's own sockets (igtl::ClientSocket, igtl::ServerSocket):
// ConnectToServer has no timeout; Socket::Send writes without MSG_NOSIGNAL, so a
// peer that has gone raises SIGPIPE and ends the process; a Receive that times
// out in the middle of a message loses the bytes it had, and with them the
// framing; ServerSocket binds every interface, where the tests must listen on
// loopback only. The transports wait against a deadline and never raise SIGPIPE
// (hw/tcp_transport.hpp, sim/device_links.hpp); this stream keeps the bytes
// received across timeouts and finds the messages in them; the messages
// themselves are OpenIGTLink's (packed and checked by the library,
// DecodeIgtlMessage).
#ifndef SAWCAL_IGTL_IGTL_STREAM_HPP
#define SAWCAL_IGTL_IGTL_STREAM_HPP

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "sawcal/hw/tracker.hpp"
#include "sawcal/hw/transport.hpp"
#include "sawcal/igtl/igtl_devices.hpp"

namespace sawcal::hw::igtl_detail {

using Deadline = std::chrono::steady_clock::time_point;

/// One message as it arrived: checked, and the host time it was complete.
struct ReceivedMessage {
  IgtlMessage message;
  std::chrono::steady_clock::time_point received{};
};

/// A connected byte link carrying OpenIGTLink messages; owns the link.
class IgtlStream {
 public:
  /// Takes `transport` (connected); `where` names the peer in every reason
  /// ("127.0.0.1:18944").
  IgtlStream(std::unique_ptr<ByteTransport> transport, std::string where);
  ~IgtlStream() = default;
  IgtlStream(const IgtlStream&) = delete;
  IgtlStream& operator=(const IgtlStream&) = delete;
  IgtlStream(IgtlStream&&) = delete;
  IgtlStream& operator=(IgtlStream&&) = delete;
  /// Connects a TcpTransport to host:port within the timeout: kDisconnected for
  /// a host that does not resolve or a refused or unreachable connection,
  /// kTimeout when it was not made in time.
  [[nodiscard]] static DeviceResult<std::unique_ptr<IgtlStream>> Connect(const std::string& host, std::uint16_t port,
                                                                         Timeout timeout);
  /// Sends every byte before the deadline (kTimeout otherwise), or kDisconnected
  /// (the link is then dropped).
  [[nodiscard]] DeviceResult<void> Send(const std::vector<std::uint8_t>& bytes, Deadline deadline);
  /// The next whole message: from the bytes already received, or waiting for
  /// more until the deadline (a deadline already past still takes what the
  /// link holds now). kTimeout: none complete; kProtocol: a message that
  /// DecodeIgtlMessage refuses (the next call goes on with the next message), or
  /// a header whose body size is beyond kIgtlMaxBodyBytes (framing lost: every
  /// later call fails so too); kDisconnected: the peer closed or the link broke
  /// (the link is then dropped).
  [[nodiscard]] DeviceResult<ReceivedMessage> Read(Deadline deadline);
  /// Drops the link at once (a simulated cable pull); later calls fail kDisconnected.
  void Close() noexcept { transport_.reset(); }
  [[nodiscard]] const std::string& Where() const noexcept { return where_; }
  /// Whether the link is gone (closed here, by the peer, or broken).
  [[nodiscard]] bool Closed() const noexcept { return transport_ == nullptr; }

 private:
  [[nodiscard]] DeviceResult<bool> TakeBuffered(ReceivedMessage& out);
  [[nodiscard]] DeviceResult<void> Fill(Deadline deadline);
  std::unique_ptr<ByteTransport> transport_;
  std::string where_;
  std::vector<std::uint8_t> buffer_;
  std::size_t start_{0U};  ///< first byte of buffer_ not yet taken
  bool framing_lost_{false};
};

/// "host:port".
[[nodiscard]] std::string HostPort(const std::string& host, std::uint16_t port);

}  // namespace sawcal::hw::igtl_detail

#endif  // SAWCAL_IGTL_IGTL_STREAM_HPP
