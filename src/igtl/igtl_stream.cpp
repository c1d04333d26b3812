#include "igtl/igtl_stream.hpp"

#include <algorithm>
#include <utility>

#include "sawcal/hw/tcp_transport.hpp"

namespace sawcal::hw::igtl_detail {
namespace {

/// Where an OpenIGTLink header holds its body size (uint64, big-endian): after
/// uint16 version, char[12] type, char[20] device name and uint64 timestamp.
constexpr std::size_t kBodySizeAt = 42U;
/// Bytes in a uint64 and bits in a byte (big-endian decoding).
constexpr std::size_t kUint64Bytes = 8U;
constexpr unsigned kBitsPerByte = 8U;
/// Bytes asked of the link at a time (a TcpTransport returns at most 64 KiB).
constexpr std::size_t kChunkBytes = std::size_t{64U} * 1024U;
/// Taken bytes are dropped from the front of the buffer once this many (or all) are taken.
constexpr std::size_t kCompactAfterBytes = std::size_t{1024U} * 1024U;
/// A count bound beside the deadline on the link reads of one Read (each takes
/// at least one byte, so this is never what ends a Read of a valid message).
constexpr std::size_t kMaxFillsPerRead = std::size_t{1U} << 24U;

tl::unexpected<DeviceError> Fail(DeviceErrorKind kind, const std::string& reason) {
  return tl::make_unexpected(DeviceError{kind, reason});
}

/// What is left of the deadline, in whole milliseconds rounded up; 0 once it has passed.
Timeout Left(Deadline deadline) {
  return std::max(std::chrono::ceil<Timeout>(deadline - std::chrono::steady_clock::now()), Timeout{0});
}

}  // namespace

std::string HostPort(const std::string& host, std::uint16_t port) { return host + ":" + std::to_string(port); }

IgtlStream::IgtlStream(std::unique_ptr<ByteTransport> transport, std::string where)
    : transport_(std::move(transport)), where_(std::move(where)) {}

DeviceResult<std::unique_ptr<IgtlStream>> IgtlStream::Connect(const std::string& host, std::uint16_t port,
                                                              Timeout timeout) {
  const std::string where = HostPort(host, port);
  DeviceResult<std::unique_ptr<TcpTransport>> tcp = TcpTransport::Connect(host, port, timeout);
  if (!tcp) {
    if (tcp.error().kind == DeviceErrorKind::kTimeout) {
      return Fail(DeviceErrorKind::kTimeout,
                  where + ": no connection within " + std::to_string(timeout.count()) + " ms");
    }
    return Fail(tcp.error().kind, where + ": cannot connect (" + tcp.error().reason + ")");
  }
  return std::make_unique<IgtlStream>(std::move(*tcp), where);
}

DeviceResult<void> IgtlStream::Send(const std::vector<std::uint8_t>& bytes, Deadline deadline) {
  if (!transport_) {
    return Fail(DeviceErrorKind::kDisconnected, where_ + ": link closed");
  }
  const DeviceResult<void> sent = transport_->Write(bytes, Left(deadline));
  if (sent) {
    return {};
  }
  if (sent.error().kind == DeviceErrorKind::kTimeout) {
    return Fail(DeviceErrorKind::kTimeout,
                where_ + ": send not finished by the deadline (" + sent.error().reason + ")");
  }
  Close();
  return Fail(sent.error().kind, where_ + ": send failed (" + sent.error().reason + ")");
}

DeviceResult<bool> IgtlStream::TakeBuffered(ReceivedMessage& out) {
  const std::size_t available = buffer_.size() - start_;
  if (available < kIgtlHeaderBytes) {
    return false;
  }
  const std::uint8_t* header = buffer_.data() + start_;
  std::uint64_t body_size = 0U;
  for (std::size_t i = 0U; i < kUint64Bytes; ++i) {
    body_size = (body_size << kBitsPerByte) | header[kBodySizeAt + i];
  }
  if (body_size > kIgtlMaxBodyBytes) {
    framing_lost_ = true;
    return Fail(DeviceErrorKind::kProtocol, where_ + ": a message states a body of " + std::to_string(body_size) +
                                                " bytes, over " + std::to_string(kIgtlMaxBodyBytes) +
                                                " (framing lost)");
  }
  const auto body_bytes = static_cast<std::size_t>(body_size);
  if (available - kIgtlHeaderBytes < body_bytes) {
    return false;
  }
  const DeviceResult<IgtlMessage> decoded =
      DecodeIgtlMessage(header, kIgtlHeaderBytes, header + kIgtlHeaderBytes, body_bytes);
  start_ += kIgtlHeaderBytes + body_bytes;
  if (start_ == buffer_.size()) {
    buffer_.clear();
    start_ = 0U;
  } else if (start_ >= kCompactAfterBytes) {
    buffer_.erase(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(start_));
    start_ = 0U;
  } else {
    // Kept: the next message's bytes follow.
  }
  if (!decoded) {
    return Fail(decoded.error().kind, where_ + ": " + decoded.error().reason);
  }
  out.message = *decoded;
  out.received = std::chrono::steady_clock::now();
  return true;
}

DeviceResult<void> IgtlStream::Fill(Deadline deadline) {
  if (!transport_) {
    return Fail(DeviceErrorKind::kDisconnected, where_ + ": link closed");
  }
  const DeviceResult<std::vector<std::uint8_t>> got = transport_->Read(kChunkBytes, Left(deadline));
  if (got) {
    buffer_.insert(buffer_.end(), got->begin(), got->end());
    return {};
  }
  if (got.error().kind == DeviceErrorKind::kTimeout) {
    return Fail(DeviceErrorKind::kTimeout, where_ + ": no whole message by the deadline (" +
                                               std::to_string(buffer_.size() - start_) + " bytes pending)");
  }
  Close();
  return Fail(got.error().kind, where_ + ": link lost (" + got.error().reason + ")");
}

DeviceResult<ReceivedMessage> IgtlStream::Read(Deadline deadline) {
  if (framing_lost_) {
    return Fail(DeviceErrorKind::kProtocol, where_ + ": framing lost earlier, link unusable");
  }
  ReceivedMessage out;
  for (std::size_t fills = 0U; fills < kMaxFillsPerRead; ++fills) {  // LCOV_EXCL_LINE its bound: 2^24 receives
    const DeviceResult<bool> taken = TakeBuffered(out);
    if (!taken) {
      return tl::make_unexpected(taken.error());
    }
    if (*taken) {
      return out;
    }
    const DeviceResult<void> filled = Fill(deadline);
    if (!filled) {
      return tl::make_unexpected(filled.error());
    }
  }
  // LCOV_EXCL_START a count bound no valid stream reaches: 2^24 receives of one message
  return Fail(DeviceErrorKind::kTimeout,
              where_ + ": no whole message after " + std::to_string(kMaxFillsPerRead) + " reads");
  // LCOV_EXCL_STOP
}

}  // namespace sawcal::hw::igtl_detail
