#include "ndi_reply.hpp"

#include <cstdint>
#include <vector>

namespace sawcal::hw::ndireply {
namespace {

/// The byte at `at` of `reply`, unsigned.
std::size_t ByteAt(const std::string& reply, std::size_t at) {
  return static_cast<std::size_t>(static_cast<std::uint8_t>(reply[at]));
}

/// Whether `reply` is whole: a BX frame (when `bx_frames`) by its length, any other reply by its final CR.
bool Whole(const std::string& reply, bool bx_frames) {
  if (reply.empty()) {
    return false;
  }
  if (!bx_frames || (ByteAt(reply, 0U) != kBxStartFirstByte)) {
    return reply.back() == '\r';
  }
  if (reply.size() < kBxHeaderBytes) {
    return false;
  }
  const std::size_t length = ByteAt(reply, kBxLengthAt) | (ByteAt(reply, kBxLengthAt + 1U) << kBitsPerByte);
  return reply.size() >= length + kBxFrameBytes;
}

}  // namespace

tl::unexpected<DeviceError> DeviceFail(DeviceErrorKind kind, const std::string& reason) {
  return tl::make_unexpected(DeviceError{kind, reason});
}

DeviceResult<std::string> ReadReply(ByteTransport& link, std::chrono::steady_clock::time_point deadline,
                                    const ReplyShape& shape) {
  // [impl->req~hw.ndi-session~1] [impl->req~hw.ndi-tracker~1]
  std::string reply;
  while (!Whole(reply, shape.bx_frames)) {
    const auto now = std::chrono::steady_clock::now();
    if (now >= deadline) {
      return DeviceFail(DeviceErrorKind::kTimeout, std::string(shape.what) + " incomplete after the timeout (" +
                                                       std::to_string(reply.size()) + " bytes received)");
    }
    if (reply.size() >= shape.max_bytes) {
      return DeviceFail(DeviceErrorKind::kProtocol, std::string(shape.what) + " longer than " +
                                                        std::to_string(shape.max_bytes) + " bytes without an end");
    }
    const DeviceResult<std::vector<std::uint8_t>> chunk =
        link.Read(shape.max_bytes - reply.size(), std::chrono::duration_cast<Timeout>(deadline - now));
    if (!chunk) {
      return tl::make_unexpected(chunk.error());
    }
    reply.append(chunk->begin(), chunk->end());
    const std::size_t cr = shape.refuse_after_cr ? reply.find('\r') : std::string::npos;
    if ((cr != std::string::npos) && (cr + 1U != reply.size())) {
      return DeviceFail(DeviceErrorKind::kProtocol,
                        std::string("bytes after the ") + shape.what + "'s CR (byte " + std::to_string(cr + 1U) + ")");
    }
  }
  return reply;
}

std::string RefusedReason(const char* what, const ProtocolError& error) {
  if (error.kind == DeviceErrorKind::kDevice) {
    return error.reason;
  }
  return std::string(what) + " byte " + std::to_string(error.offset) + ": " + error.reason;
}

}  // namespace sawcal::hw::ndireply
