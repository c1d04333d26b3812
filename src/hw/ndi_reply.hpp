// Internal to the hw layer: reading one reply of the NDI Combined API off a byte
// link (the set-up's replies, ndi_session.cpp, and the tracking replies,
// ndi_tracker.cpp), the words a failure gives to a reply the parsers of
// ndi_protocol.hpp refused, and the failure these NDI sources return. Compiled
// into sawcal_hw alone.
#ifndef SAWCAL_SRC_HW_NDI_REPLY_HPP
#define SAWCAL_SRC_HW_NDI_REPLY_HPP

#include <chrono>
#include <cstddef>
#include <string>

#include "sawcal/hw/ndi_protocol.hpp"
#include "sawcal/hw/transport.hpp"

namespace sawcal::hw::ndireply {

/// Bits in a byte: a little-endian field's bytes (a BX reply's body length, a
/// BX float) are this far apart, and the CRC takes a byte in bit by bit.
inline constexpr unsigned kBitsPerByte = 8U;

/// How one reply is read: how long it may grow, and how it ends.
struct ReplyShape {
  /// Longer than this without its end: kProtocol.
  std::size_t max_bytes{0U};
  /// True: a reply beginning with kBxStartFirstByte is a BX frame, whole at its
  /// header's body length (the tracker's BX replies). Any other reply ends with CR.
  bool bx_frames{false};
  /// True: bytes after the CR are refused with kProtocol (a set-up command has one reply).
  bool refuse_after_cr{false};
  /// How a failure names the reply ("reply", "tracker reply").
  const char* what{"reply"};
};

/// A failure of `kind` with `reason`, as a DeviceResult returns it.
[[nodiscard]] tl::unexpected<DeviceError> DeviceFail(DeviceErrorKind kind, const std::string& reason);

/// Reads one whole reply from `link` by `deadline`, every read bounded by what
/// `shape` still allows. kTimeout when the deadline passes first, kProtocol when
/// the reply grows past shape.max_bytes without its end (or, with
/// shape.refuse_after_cr, when bytes follow its CR), the link's own failure otherwise.
// [impl->req~hw.ndi-session~1] [impl->req~hw.ndi-tracker~1]
[[nodiscard]] DeviceResult<std::string> ReadReply(ByteTransport& link, std::chrono::steady_clock::time_point deadline,
                                                  const ReplyShape& shape);

/// The reason of a refused reply: a device's "ERRORxx" (kind kDevice) as the
/// parser words it, anything else after the byte offset ("<what> byte 4: ...").
[[nodiscard]] std::string RefusedReason(const char* what, const ProtocolError& error);

}  // namespace sawcal::hw::ndireply

#endif  // SAWCAL_SRC_HW_NDI_REPLY_HPP
