#include "sawcal/hw/ndi_protocol.hpp"

#include <cmath>
#include <cstring>

namespace sawcal::hw {
namespace {

/// CRC-16/ARC over [first, last) of bytes or chars.
template <typename It>
std::uint16_t CrcOf(It first, It last) noexcept {
  std::uint16_t crc = 0U;
  for (It it = first; it != last; ++it) {
    crc = static_cast<std::uint16_t>(crc ^ static_cast<std::uint8_t>(*it));
    for (int bit = 0; bit < 8; ++bit) {
      crc = ((crc & 1U) != 0U) ? static_cast<std::uint16_t>((crc >> 1U) ^ 0xA001U)
                               : static_cast<std::uint16_t>(crc >> 1U);
    }
  }
  return crc;
}

tl::unexpected<ProtocolError> Fail(std::size_t offset, const std::string& reason) {
  return tl::make_unexpected(ProtocolError{offset, reason});
}

int HexValue(char c) noexcept {
  if ((c >= '0') && (c <= '9')) {
    return c - '0';
  }
  if ((c >= 'A') && (c <= 'F')) {
    return c - 'A' + 10;
  }
  if ((c >= 'a') && (c <= 'f')) {
    return c - 'a' + 10;
  }
  return -1;
}

/// Reads fields of a TX reply's text from left to right.
class TextCursor {
 public:
  explicit TextCursor(const std::string& text) : text_(text) {}
  [[nodiscard]] std::size_t Offset() const { return pos_; }
  [[nodiscard]] bool AtEnd() const { return pos_ == text_.size(); }
  [[nodiscard]] bool Next(const char* word) const {
    const std::size_t n = std::strlen(word);
    return (text_.size() - pos_ >= n) && (text_.compare(pos_, n, word) == 0);
  }
  void Skip(std::size_t n) { pos_ += n; }
  ProtocolResult<std::uint32_t> Hex(std::size_t digits, const char* field) {
    if (text_.size() - pos_ < digits) {
      return Fail(pos_, std::string(field) + ": reply ends early (needs " + std::to_string(digits) + " hex digits)");
    }
    std::uint32_t v = 0U;
    for (std::size_t i = 0U; i < digits; ++i) {
      const int d = HexValue(text_[pos_ + i]);
      if (d < 0) {
        return Fail(pos_ + i, std::string(field) + ": expected a hex digit");
      }
      v = (v << 4U) | static_cast<std::uint32_t>(d);
    }
    pos_ += digits;
    return v;
  }
  /// Sign and `digits` decimal digits, times `scale`.
  ProtocolResult<double> Signed(std::size_t digits, double scale, const char* field) {
    if (text_.size() - pos_ < digits + 1U) {
      return Fail(pos_, std::string(field) + ": reply ends early");
    }
    const char sign = text_[pos_];
    if ((sign != '+') && (sign != '-')) {
      return Fail(pos_, std::string(field) + ": expected '+' or '-'");
    }
    double v = 0.0;
    for (std::size_t i = 1U; i <= digits; ++i) {
      const char c = text_[pos_ + i];
      if ((c < '0') || (c > '9')) {
        return Fail(pos_ + i, std::string(field) + ": expected a decimal digit");
      }
      v = 10.0 * v + static_cast<double>(c - '0');
    }
    pos_ += digits + 1U;
    return ((sign == '-') ? -v : v) * scale;
  }
  ProtocolResult<void> Expect(char c, const char* what) {
    if (AtEnd() || (text_[pos_] != c)) {
      return Fail(pos_, std::string("expected ") + what);
    }
    ++pos_;
    return {};
  }

 private:
  const std::string& text_;
  std::size_t pos_{0U};
};

/// A pose from a quaternion (w, x, y, z) and a translation, refused unless the
/// quaternion is unit within `tol` and the pose passes ValidatePose.
ProtocolResult<Pose> MakeToolPose(const double q[4], const Vec3& t, double tol, std::size_t offset) {
  const Eigen::Quaterniond quat(q[0], q[1], q[2], q[3]);
  const double norm = quat.norm();
  if (!std::isfinite(norm) || (std::abs(norm - 1.0) > tol)) {
    return Fail(offset, "transform: quaternion is not a unit quaternion (|q| = " + std::to_string(norm) + ")");
  }
  Pose p = Pose::Identity();
  p.linear() = quat.normalized().toRotationMatrix();
  p.translation() = t;
  const Result<Pose> valid = ValidatePose(p.matrix());
  if (!valid) {
    return Fail(offset, std::string("transform: ") + Describe(valid.error()));
  }
  return *valid;
}

/// "ERRORxx" + CRC + CR, either command.
ProtocolResult<NdiTrackingReply> ErrorReply(const std::string& text) {
  return tl::make_unexpected(ProtocolError{0U, "tracker replied " + text.substr(0U, 7U), DeviceErrorKind::kDevice});
}

/// Checks the CR and the 4-hex CRC at the end of a text reply; returns the text before the CRC.
ProtocolResult<std::string> CheckedText(const std::string& reply) {
  if ((reply.size() < 6U) || (reply.back() != '\r')) {
    return Fail(reply.size(), "reply must end with a 4-digit CRC and CR");
  }
  const std::size_t crc_at = reply.size() - 5U;
  std::uint32_t stated = 0U;
  for (std::size_t i = 0U; i < 4U; ++i) {
    const int d = HexValue(reply[crc_at + i]);
    if (d < 0) {
      return Fail(crc_at + i, "CRC: expected a hex digit");
    }
    stated = (stated << 4U) | static_cast<std::uint32_t>(d);
  }
  std::string text = reply.substr(0U, crc_at);
  const std::uint16_t actual = CrcOf(text.begin(), text.end());
  if (actual != stated) {
    return Fail(crc_at, "CRC mismatch: reply says " + Crc16Text(static_cast<std::uint16_t>(stated)) +
                            ", its bytes give " + Crc16Text(actual));
  }
  return text;
}

std::uint32_t Le(const std::vector<std::uint8_t>& b, std::size_t at, std::size_t bytes) {
  std::uint32_t v = 0U;
  for (std::size_t i = 0U; i < bytes; ++i) {
    v |= static_cast<std::uint32_t>(b[at + i]) << (8U * i);
  }
  return v;
}

float LeFloat(const std::vector<std::uint8_t>& b, std::size_t at) {
  const std::uint32_t bits = Le(b, at, 4U);
  float f = 0.0F;
  static_assert(sizeof(f) == sizeof(bits), "IEEE single precision");
  std::memcpy(&f, &bits, sizeof(f));
  return f;
}

}  // namespace

std::uint16_t Crc16(const std::uint8_t* data, std::size_t size) noexcept {
  // [impl->req~hw.ndi-protocol~1]
  return CrcOf(data, data + size);
}

std::string Crc16Text(std::uint16_t crc) {
  static const char* const kDigits = "0123456789ABCDEF";
  std::string s(4U, '0');
  for (std::size_t i = 0U; i < 4U; ++i) {
    s[3U - i] = kDigits[(crc >> (4U * i)) & 0xFU];
  }
  return s;
}

namespace {

/// A TX tool's transform: quaternion (4 × 5 digits, 1e-4), translation (3 × 6
/// digits, 0.01 mm) and RMS error (5 digits, 1e-4 mm).
ProtocolResult<void> ReadTxTransform(TextCursor& in, NdiToolReading& tool) {
  const std::size_t at = in.Offset();
  double q[4] = {0.0, 0.0, 0.0, 0.0};
  for (double& c : q) {
    const ProtocolResult<double> v = in.Signed(5U, 1.0e-4, "transform quaternion");
    if (!v) {
      return tl::make_unexpected(v.error());
    }
    c = *v;
  }
  Vec3 t = Vec3::Zero();
  for (Eigen::Index i = 0; i < 3; ++i) {
    const ProtocolResult<double> v = in.Signed(6U, 0.01, "transform translation");
    if (!v) {
      return tl::make_unexpected(v.error());
    }
    t(i) = *v;
  }
  const ProtocolResult<double> err = in.Signed(5U, 1.0e-4, "transform error");
  if (!err) {
    return tl::make_unexpected(err.error());
  }
  const ProtocolResult<Pose> pose = MakeToolPose(q, t, 1.0e-3, at);
  if (!pose) {
    return tl::make_unexpected(pose.error());
  }
  tool.state = ToolState::kValid;
  tool.tracker_T_tool = *pose;
  tool.rms_error_mm = *err;
  return {};
}

/// One TX handle's reading after its handle number: UNOCCUPIED, or MISSING,
/// DISABLED or a transform followed by the port status and frame number; then
/// the line feed.
ProtocolResult<void> ReadTxTool(TextCursor& in, NdiToolReading& tool) {
  if (in.Next("UNOCCUPIED")) {
    in.Skip(10U);
    tool.state = ToolState::kUnoccupied;
  } else {
    if (in.Next("MISSING")) {
      in.Skip(7U);
      tool.state = ToolState::kMissing;
    } else if (in.Next("DISABLED")) {
      in.Skip(8U);
      tool.state = ToolState::kDisabled;
    } else {
      const ProtocolResult<void> transform = ReadTxTransform(in, tool);
      if (!transform) {
        return tl::make_unexpected(transform.error());
      }
    }
    const ProtocolResult<std::uint32_t> port = in.Hex(8U, "port status");
    if (!port) {
      return tl::make_unexpected(port.error());
    }
    const ProtocolResult<std::uint32_t> frame = in.Hex(8U, "frame number");
    if (!frame) {
      return tl::make_unexpected(frame.error());
    }
    tool.port_status = *port;
    tool.frame = *frame;
  }
  return in.Expect('\n', "a line feed after the handle");
}

}  // namespace

ProtocolResult<NdiTrackingReply> ParseTxReply(const std::string& reply) {
  // [impl->req~hw.ndi-protocol~1]
  const ProtocolResult<std::string> checked = CheckedText(reply);
  if (!checked) {
    return tl::make_unexpected(checked.error());
  }
  const std::string& text = *checked;
  if (text.compare(0U, 5U, "ERROR") == 0) {
    return ErrorReply(text);
  }
  TextCursor in(text);
  const ProtocolResult<std::uint32_t> count = in.Hex(2U, "handle count");
  if (!count) {
    return tl::make_unexpected(count.error());
  }
  NdiTrackingReply out;
  for (std::uint32_t k = 0U; k < *count; ++k) {
    NdiToolReading tool;
    const ProtocolResult<std::uint32_t> handle = in.Hex(2U, "handle");
    if (!handle) {
      return tl::make_unexpected(handle.error());
    }
    tool.handle = static_cast<std::uint8_t>(*handle);
    const ProtocolResult<void> read = ReadTxTool(in, tool);
    if (!read) {
      return tl::make_unexpected(read.error());
    }
    out.tools.push_back(tool);
  }
  const ProtocolResult<std::uint32_t> system = in.Hex(4U, "system status");
  if (!system) {
    return tl::make_unexpected(system.error());
  }
  if (!in.AtEnd()) {
    return Fail(in.Offset(), "unexpected characters after the system status");
  }
  out.system_status = static_cast<std::uint16_t>(*system);
  return out;
}

namespace {

/// The checks of a BX reply's frame: its size, the C4 A5 start, the header's
/// CRC, the body length against the reply, the body's CRC. The body's length.
ProtocolResult<std::size_t> CheckBxFrame(const std::vector<std::uint8_t>& reply) {
  if (reply.size() < 8U) {
    return Fail(reply.size(), "binary reply shorter than its 8-byte frame");
  }
  if ((reply[0] != 0xC4U) || (reply[1] != 0xA5U)) {
    return Fail(0U, "binary reply does not start with C4 A5");
  }
  const std::size_t length = Le(reply, 2U, 2U);
  if (Le(reply, 4U, 2U) != Crc16(reply.data(), 4U)) {
    return Fail(4U, "header CRC mismatch");
  }
  if (reply.size() != length + 8U) {
    return Fail(2U, "body length " + std::to_string(length) + " does not match the reply (" +
                        std::to_string(reply.size()) + " bytes)");
  }
  const std::size_t end = 6U + length;
  if (Le(reply, end, 2U) != Crc16(reply.data() + 6U, length)) {
    return Fail(end, "body CRC mismatch");
  }
  return length;
}

/// One BX handle from `at` (moved past it), the body ending at `end`: handle,
/// status, then for a valid tool the transform (8 floats), and but for a
/// disabled one the port status and frame number.
ProtocolResult<void> ReadBxTool(const std::vector<std::uint8_t>& reply, std::size_t& at, std::size_t end,
                                NdiToolReading& tool) {
  const auto need = [&](std::size_t n) { return end - at >= n; };
  if (!need(2U)) {
    return Fail(at, "body ends inside a handle");
  }
  tool.handle = reply[at];
  const std::uint8_t status = reply[at + 1U];
  at += 2U;
  if (status == 0x04U) {
    tool.state = ToolState::kDisabled;
    return {};
  }
  if ((status != 0x01U) && (status != 0x02U)) {
    return Fail(at - 1U, "unknown handle status " + std::to_string(status));
  }
  if (status == 0x01U) {
    if (!need(32U)) {
      return Fail(at, "body ends inside a transform");
    }
    double v[8];
    for (std::size_t i = 0U; i < 8U; ++i) {
      v[i] = static_cast<double>(LeFloat(reply, at + 4U * i));
      if (!std::isfinite(v[i])) {
        return Fail(at + 4U * i, "transform: value is not finite");
      }
    }
    const ProtocolResult<Pose> pose = MakeToolPose(v, Vec3(v[4], v[5], v[6]), 1.0e-4, at);
    if (!pose) {
      return tl::make_unexpected(pose.error());
    }
    tool.state = ToolState::kValid;
    tool.tracker_T_tool = *pose;
    tool.rms_error_mm = v[7];
    at += 32U;
  } else {
    tool.state = ToolState::kMissing;
  }
  if (!need(8U)) {
    return Fail(at, "body ends inside port status and frame number");
  }
  tool.port_status = Le(reply, at, 4U);
  tool.frame = Le(reply, at + 4U, 4U);
  at += 8U;
  return {};
}

}  // namespace

ProtocolResult<NdiTrackingReply> ParseBxReply(const std::vector<std::uint8_t>& reply) {
  // [impl->req~hw.ndi-protocol~1]
  if ((reply.size() >= 5U) && (std::memcmp(reply.data(), "ERROR", 5U) == 0)) {
    const ProtocolResult<std::string> text = CheckedText(std::string(reply.begin(), reply.end()));
    if (!text) {
      return tl::make_unexpected(text.error());
    }
    return ErrorReply(*text);
  }
  const ProtocolResult<std::size_t> length = CheckBxFrame(reply);
  if (!length) {
    return tl::make_unexpected(length.error());
  }
  const std::size_t end = 6U + *length;
  std::size_t at = 6U;
  if (end - at < 1U) {
    return Fail(at, "body ends before the handle count");
  }
  const std::size_t count = reply[at];
  ++at;
  NdiTrackingReply out;
  for (std::size_t k = 0U; k < count; ++k) {
    NdiToolReading tool;
    const ProtocolResult<void> read = ReadBxTool(reply, at, end, tool);
    if (!read) {
      return tl::make_unexpected(read.error());
    }
    out.tools.push_back(tool);
  }
  if (end - at != 2U) {
    return Fail(at, "body does not end with exactly the 2-byte system status");
  }
  out.system_status = static_cast<std::uint16_t>(Le(reply, at, 2U));
  return out;
}

}  // namespace sawcal::hw
