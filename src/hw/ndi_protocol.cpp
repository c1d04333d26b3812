#include "sawcal/hw/ndi_protocol.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "ndi_reply.hpp"

namespace sawcal::hw {
namespace {

using ndireply::kBitsPerByte;

// Protocol facts of the NDI Combined API replies (layouts as ndicapi implements
// them; see ndi_protocol.hpp and tests/data/external/ndi_combined_api_tx_bx_crc.json).

/// CRC-16/ARC's polynomial 0x8005, reflected: the CRC is computed least significant bit first.
constexpr unsigned kCrcPolynomialReflected = 0xA001U;
/// Bits in a hexadecimal digit, and a mask of one digit's bits.
constexpr unsigned kBitsPerHexDigit = 4U;
constexpr unsigned kHexDigitMask = 0xFU;
/// The value of the hexadecimal digit A (or a).
constexpr int kHexLetterValue = 10;
/// The base of the TX transform's decimal digits.
constexpr double kDecimalBase = 10.0;

/// The text framing's trailer: the CRC's hexadecimal digits and the CR.
constexpr std::size_t kTextTrailerChars = kCrcHexDigits + 1U;
/// An error reply's text begins with this word, then a 2-character code ("ERROR0D").
constexpr char kErrorWord[] = "ERROR";
constexpr std::size_t kErrorWordChars = sizeof(kErrorWord) - 1U;
/// Characters of an error reply's word and code.
constexpr std::size_t kErrorReplyChars = kErrorWordChars + 2U;

// TX fields: hexadecimal and signed decimal widths (digits after the sign) and their units.
constexpr std::size_t kTxHandleCountDigits = 2U;  ///< handles in the reply
constexpr std::size_t kTxHandleDigits = 2U;       ///< a port handle
constexpr std::size_t kTxPortStatusDigits = 8U;   ///< a handle's port status
constexpr std::size_t kTxFrameDigits = 8U;        ///< a handle's frame number
constexpr std::size_t kTxSystemStatusDigits = 4U;
constexpr std::size_t kTxQuaternionDigits = 5U;   ///< each of Q0 Qx Qy Qz
constexpr double kTxQuaternionScale = 1.0e-4;     ///< per unit of the last digit
constexpr std::size_t kTxTranslationDigits = 6U;  ///< each of Tx Ty Tz
constexpr double kTxTranslationScaleMm = 0.01;    ///< mm per unit of the last digit
constexpr std::size_t kTxErrorDigits = 5U;        ///< the RMS error
constexpr double kTxErrorScaleMm = 1.0e-4;        ///< mm per unit of the last digit
/// How far |q| of a TX transform may be from 1 (its components have four decimals).
constexpr double kTxUnitQuaternionTol = 1.0e-3;

// BX fields: offsets and sizes in bytes (little-endian), handle status codes.
constexpr std::size_t kBxHeaderCrcAt = 4U;  ///< uint16 CRC of the bytes before it
constexpr std::size_t kUint16Bytes = 2U;
constexpr std::size_t kUint32Bytes = 4U;
constexpr std::size_t kFloat32Bytes = 4U;
/// A handle's uint8 handle number and uint8 status.
constexpr std::size_t kBxHandleAndStatusBytes = 2U;
constexpr std::uint8_t kBxStatusValid = 0x01U;
constexpr std::uint8_t kBxStatusMissing = 0x02U;
constexpr std::uint8_t kBxStatusDisabled = 0x04U;
/// A valid handle's transform: Q0 Qx Qy Qz, Tx Ty Tz (mm), RMS error (mm), each a float32.
constexpr std::size_t kBxTransformFloats = 8U;
constexpr std::size_t kBxTransformBytes = kBxTransformFloats * kFloat32Bytes;
constexpr std::size_t kBxTranslationAt = 4U;  ///< the transform's float holding Tx
constexpr std::size_t kBxErrorAt = 7U;        ///< the transform's float holding the RMS error
/// A valid or missing handle's uint32 port status and uint32 frame number.
constexpr std::size_t kBxPortAndFrameBytes = 2U * kUint32Bytes;
/// How far |q| of a BX transform may be from 1.
constexpr double kBxUnitQuaternionTol = 1.0e-4;

/// CRC-16/ARC over [first, last) of bytes or chars.
template <typename It>
std::uint16_t CrcOf(It first, It last) noexcept {
  std::uint16_t crc = 0U;
  for (It it = first; it != last; ++it) {
    crc = static_cast<std::uint16_t>(crc ^ static_cast<std::uint8_t>(*it));
    for (unsigned bit = 0U; bit < kBitsPerByte; ++bit) {
      crc = ((crc & 1U) != 0U) ? static_cast<std::uint16_t>((crc >> 1U) ^ kCrcPolynomialReflected)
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
    return c - 'A' + kHexLetterValue;
  }
  if ((c >= 'a') && (c <= 'f')) {
    return c - 'a' + kHexLetterValue;
  }
  return -1;
}

}  // namespace

ProtocolResult<std::uint32_t> ParseHex(const std::string& text, std::size_t at, std::size_t digits, const char* field) {
  // [impl->req~hw.ndi-protocol~1]
  if ((at > text.size()) || (text.size() - at < digits)) {
    return Fail(at, std::string(field) + ": reply ends early (needs " + std::to_string(digits) + " hex digits)");
  }
  std::uint32_t v = 0U;
  for (std::size_t i = 0U; i < digits; ++i) {
    const int d = HexValue(text[at + i]);
    if (d < 0) {
      return Fail(at + i, std::string(field) + ": expected a hex digit");
    }
    v = (v << kBitsPerHexDigit) | static_cast<std::uint32_t>(d);
  }
  return v;
}

namespace {

/// Reads fields of a TX reply's text from left to right.
class TextCursor {
 public:
  explicit TextCursor(const std::string& text) : text_(text) {}
  [[nodiscard]] std::size_t Offset() const { return pos_; }
  [[nodiscard]] bool AtEnd() const { return pos_ == text_.size(); }
  /// Whether `word` comes next; if so, moves past it.
  [[nodiscard]] bool Take(const char* word) {
    const std::size_t n = std::strlen(word);
    if ((text_.size() - pos_ >= n) && (text_.compare(pos_, n, word) == 0)) {
      pos_ += n;
      return true;
    }
    return false;
  }
  /// `digits` hexadecimal digits (ParseHex).
  ProtocolResult<std::uint32_t> Hex(std::size_t digits, const char* field) {
    ProtocolResult<std::uint32_t> v = ParseHex(text_, pos_, digits, field);
    if (v) {
      pos_ += digits;
    }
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
      v = kDecimalBase * v + static_cast<double>(c - '0');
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
  // LCOV_EXCL_START the isfinite arm: |q| is finite here (TX components have 5 digits, BX floats are checked finite first)
  if (!std::isfinite(norm) || (std::abs(norm - 1.0) > tol)) {
    // LCOV_EXCL_STOP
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
  return tl::make_unexpected(
      ProtocolError{0U, "tracker replied " + text.substr(0U, kErrorReplyChars), DeviceErrorKind::kDevice});
}

/// Checks the CR and the 4-hex CRC at the end of a text reply; returns the text before the CRC.
ProtocolResult<std::string> CheckedText(const std::string& reply) {
  if ((reply.size() < kTextTrailerChars + 1U) || (reply.back() != '\r')) {
    return Fail(reply.size(), "reply must end with a 4-digit CRC and CR");
  }
  const std::size_t crc_at = reply.size() - kTextTrailerChars;
  const ProtocolResult<std::uint32_t> stated = ParseHex(reply, crc_at, kCrcHexDigits, "CRC");
  if (!stated) {
    return tl::make_unexpected(stated.error());
  }
  std::string text = reply.substr(0U, crc_at);
  const std::uint16_t actual = CrcOf(text.begin(), text.end());
  if (actual != *stated) {
    return Fail(crc_at, "CRC mismatch: reply says " + Crc16Text(static_cast<std::uint16_t>(*stated)) +
                            ", its bytes give " + Crc16Text(actual));
  }
  return text;
}

std::uint32_t Le(const std::vector<std::uint8_t>& b, std::size_t at, std::size_t bytes) {
  std::uint32_t v = 0U;
  for (std::size_t i = 0U; i < bytes; ++i) {
    v |= static_cast<std::uint32_t>(b[at + i]) << (kBitsPerByte * i);
  }
  return v;
}

float LeFloat(const std::vector<std::uint8_t>& b, std::size_t at) {
  const std::uint32_t bits = Le(b, at, kFloat32Bytes);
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
  std::string s(kCrcHexDigits, '0');
  for (std::size_t i = 0U; i < kCrcHexDigits; ++i) {
    s[kCrcHexDigits - 1U - i] = kDigits[(crc >> (kBitsPerHexDigit * i)) & kHexDigitMask];
  }
  return s;
}

std::string FramedText(const std::string& text) {
  // [impl->req~hw.ndi-protocol~1]
  return text + Crc16Text(CrcOf(text.begin(), text.end())) + '\r';
}

namespace {

/// A TX tool's transform: quaternion (4 × 5 digits, 1e-4), translation (3 × 6
/// digits, 0.01 mm) and RMS error (5 digits, 1e-4 mm).
ProtocolResult<void> ReadTxTransform(TextCursor& in, NdiToolReading& tool) {
  const std::size_t at = in.Offset();
  double q[4] = {0.0, 0.0, 0.0, 0.0};
  for (double& c : q) {
    const ProtocolResult<double> v = in.Signed(kTxQuaternionDigits, kTxQuaternionScale, "transform quaternion");
    if (!v) {
      return tl::make_unexpected(v.error());
    }
    c = *v;
  }
  Vec3 t = Vec3::Zero();
  for (Eigen::Index i = 0; i < 3; ++i) {
    const ProtocolResult<double> v = in.Signed(kTxTranslationDigits, kTxTranslationScaleMm, "transform translation");
    if (!v) {
      return tl::make_unexpected(v.error());
    }
    t(i) = *v;
  }
  const ProtocolResult<double> err = in.Signed(kTxErrorDigits, kTxErrorScaleMm, "transform error");
  if (!err) {
    return tl::make_unexpected(err.error());
  }
  const ProtocolResult<Pose> pose = MakeToolPose(q, t, kTxUnitQuaternionTol, at);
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
  if (in.Take("UNOCCUPIED")) {
    tool.state = ToolState::kUnoccupied;
  } else {
    if (in.Take("MISSING")) {
      tool.state = ToolState::kMissing;
    } else if (in.Take("DISABLED")) {
      tool.state = ToolState::kDisabled;
    } else {
      const ProtocolResult<void> transform = ReadTxTransform(in, tool);
      if (!transform) {
        return tl::make_unexpected(transform.error());
      }
    }
    const ProtocolResult<std::uint32_t> port = in.Hex(kTxPortStatusDigits, "port status");
    if (!port) {
      return tl::make_unexpected(port.error());
    }
    const ProtocolResult<std::uint32_t> frame = in.Hex(kTxFrameDigits, "frame number");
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
  if (text.compare(0U, kErrorWordChars, kErrorWord) == 0) {
    return ErrorReply(text);
  }
  TextCursor in(text);
  const ProtocolResult<std::uint32_t> count = in.Hex(kTxHandleCountDigits, "handle count");
  if (!count) {
    return tl::make_unexpected(count.error());
  }
  NdiTrackingReply out;
  for (std::uint32_t k = 0U; k < *count; ++k) {
    NdiToolReading tool;
    const ProtocolResult<std::uint32_t> handle = in.Hex(kTxHandleDigits, "handle");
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
  const ProtocolResult<std::uint32_t> system = in.Hex(kTxSystemStatusDigits, "system status");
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
  if (reply.size() < kBxFrameBytes) {
    return Fail(reply.size(), "binary reply shorter than its 8-byte frame");
  }
  if ((reply[0] != kBxStartFirstByte) || (reply[1] != kBxStartSecondByte)) {
    return Fail(0U, "binary reply does not start with C4 A5");
  }
  const std::size_t length = Le(reply, kBxLengthAt, kUint16Bytes);
  if (Le(reply, kBxHeaderCrcAt, kUint16Bytes) != Crc16(reply.data(), kBxHeaderCrcAt)) {
    return Fail(kBxHeaderCrcAt, "header CRC mismatch");
  }
  if (reply.size() != length + kBxFrameBytes) {
    return Fail(kBxLengthAt, "body length " + std::to_string(length) + " does not match the reply (" +
                                 std::to_string(reply.size()) + " bytes)");
  }
  const std::size_t end = kBxHeaderBytes + length;
  if (Le(reply, end, kUint16Bytes) != Crc16(reply.data() + kBxHeaderBytes, length)) {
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
  if (!need(kBxHandleAndStatusBytes)) {
    return Fail(at, "body ends inside a handle");
  }
  tool.handle = reply[at];
  const std::uint8_t status = reply[at + 1U];
  at += kBxHandleAndStatusBytes;
  if (status == kBxStatusDisabled) {
    tool.state = ToolState::kDisabled;
    return {};
  }
  if ((status != kBxStatusValid) && (status != kBxStatusMissing)) {
    return Fail(at - 1U, "unknown handle status " + std::to_string(status));
  }
  if (status == kBxStatusValid) {
    if (!need(kBxTransformBytes)) {
      return Fail(at, "body ends inside a transform");
    }
    double v[kBxTransformFloats];
    for (std::size_t i = 0U; i < kBxTransformFloats; ++i) {
      v[i] = static_cast<double>(LeFloat(reply, at + kFloat32Bytes * i));
      if (!std::isfinite(v[i])) {
        return Fail(at + kFloat32Bytes * i, "transform: value is not finite");
      }
    }
    const Vec3 t(v[kBxTranslationAt], v[kBxTranslationAt + 1U], v[kBxTranslationAt + 2U]);
    const ProtocolResult<Pose> pose = MakeToolPose(v, t, kBxUnitQuaternionTol, at);
    if (!pose) {
      return tl::make_unexpected(pose.error());
    }
    tool.state = ToolState::kValid;
    tool.tracker_T_tool = *pose;
    tool.rms_error_mm = v[kBxErrorAt];
    at += kBxTransformBytes;
  } else {
    tool.state = ToolState::kMissing;
  }
  if (!need(kBxPortAndFrameBytes)) {
    return Fail(at, "body ends inside port status and frame number");
  }
  tool.port_status = Le(reply, at, kUint32Bytes);
  tool.frame = Le(reply, at + kUint32Bytes, kUint32Bytes);
  at += kBxPortAndFrameBytes;
  return {};
}

}  // namespace

ProtocolResult<NdiTrackingReply> ParseBxReply(const std::vector<std::uint8_t>& reply) {
  // [impl->req~hw.ndi-protocol~1]
  if ((reply.size() >= kErrorWordChars) && (std::memcmp(reply.data(), kErrorWord, kErrorWordChars) == 0)) {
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
  const std::size_t end = kBxHeaderBytes + *length;
  std::size_t at = kBxHeaderBytes;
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
  if (end - at != kUint16Bytes) {
    return Fail(at, "body does not end with exactly the 2-byte system status");
  }
  out.system_status = static_cast<std::uint16_t>(Le(reply, at, kUint16Bytes));
  return out;
}

}  // namespace sawcal::hw

namespace sawcal::hw {
namespace {

/// One NDI error code and what it means.
struct ErrorMeaning {
  std::uint8_t code;
  const char* meaning;
};

// The error codes of the Combined API with their meanings, in our words, as
// ndicapi.h @652d9ea defines them (NDI_INVALID … NDI_NO_DEVICE, NDI_ENVIRONMENT,
// NDI_EEPROM_*); codes it marks reserved are not listed.
constexpr ErrorMeaning kErrorMeanings[] = {
    {0x01U, "invalid command"},
    {0x02U, "command too long"},
    {0x03U, "command too short"},
    {0x04U, "invalid CRC calculated for the command"},
    {0x05U, "time-out on command execution"},
    {0x06U, "unable to set up the new communication parameters"},
    {0x07U, "incorrect number of command parameters"},
    {0x08U, "invalid port handle selected"},
    {0x09U, "invalid tracking priority or mode selected"},
    {0x0AU, "invalid LED selected"},
    {0x0BU, "invalid LED state selected"},
    {0x0CU, "command invalid in the current mode"},
    {0x0DU, "no tool assigned to the selected port handle"},
    {0x0EU, "selected port handle not initialised"},
    {0x0FU, "selected port handle not enabled"},
    {0x10U, "system not initialised"},
    {0x11U, "unable to stop tracking"},
    {0x12U, "unable to start tracking"},
    {0x13U, "unable to initialise the tool in the port"},
    {0x14U, "invalid position sensor characterisation parameters"},
    {0x15U, "unable to initialise the measurement system"},
    {0x16U, "unable to start diagnostic mode"},
    {0x17U, "unable to stop diagnostic mode"},
    {0x19U, "unable to read the firmware version"},
    {0x1AU, "internal measurement system error"},
    {0x1CU, "unable to set the marker firing signature"},
    {0x1EU, "unable to read SROM data"},
    {0x1FU, "unable to write SROM data"},
    {0x21U, "unable to perform the tool current test"},
    {0x22U, "enabled tools not supported by the selected volume's parameters"},
    {0x23U, "command parameter out of range"},
    {0x24U, "no camera parameters for the selected volume"},
    {0x25U, "unable to determine the supported features"},
    {0x28U, "too many tools enabled, or this tool type not supported"},
    {0x2AU, "no memory available (heap full)"},
    {0x2BU, "the requested port handle has not been allocated"},
    {0x2CU, "the requested port handle has become unoccupied"},
    {0x2DU, "all port handles have been allocated"},
    {0x2EU, "incompatible firmware versions"},
    {0x2FU, "invalid port description"},
    {0x30U, "the requested port is already assigned a port handle"},
    {0x32U, "invalid operation for the device of the port handle"},
    {0x33U, "feature not available"},
    {0x34U, "user parameter does not exist"},
    {0x35U, "invalid value type"},
    {0x36U, "user parameter value out of range"},
    {0x37U, "user parameter array index out of range"},
    {0x38U, "user parameter size incorrect"},
    {0x39U, "permission denied"},
    {0x3BU, "file not found"},
    {0x3CU, "error writing to file"},
    {0x3DU, "error reading from file"},
    {0x40U, "tool definition file error (CRC or format)"},
    {0x41U, "tool characteristics not supported"},
    {0x42U, "device not present"},
    {0xF1U, "too much environmental infrared"},
    {0xF4U, "unable to erase the flash EEPROM"},
    {0xF5U, "unable to write the flash EEPROM"},
    {0xF6U, "unable to read the flash EEPROM"},
};

/// Hexadecimal digits of an error code, a PHRQ handle and a PHSR count or handle.
constexpr std::size_t kTwoHexDigits = 2U;
/// Hexadecimal digits of a PHSR handle's status.
constexpr std::size_t kPhsrStatusDigits = 3U;
/// The OKAY reply's payload.
constexpr char kOkayWord[] = "OKAY";
/// The printable ASCII range a text reply's payload is made of (and LF, which TX uses).
constexpr char kFirstPrintable = ' ';
constexpr char kLastPrintable = '~';

/// The code as two upper-case hexadecimal digits.
std::string TwoHex(std::uint8_t code) { return Crc16Text(code).substr(kCrcHexDigits - kTwoHexDigits); }

}  // namespace

std::string NdiErrorMeaning(std::uint8_t code) {
  // [impl->req~hw.ndi-setup-replies~1]
  for (const ErrorMeaning& e : kErrorMeanings) {
    if (e.code == code) {
      return e.meaning;
    }
  }
  return "device error code " + TwoHex(code);
}

ProtocolResult<std::string> CheckTextReply(const std::string& reply) {
  // [impl->req~hw.ndi-setup-replies~1]
  ProtocolResult<std::string> text = CheckedText(reply);
  if (!text) {
    return text;
  }
  for (std::size_t i = 0U; i < text->size(); ++i) {
    const char c = (*text)[i];
    if (((c < kFirstPrintable) || (c > kLastPrintable)) && (c != '\n')) {
      return Fail(
          i, "reply holds a byte that is not printable text (" + std::to_string(static_cast<unsigned char>(c)) + ")");
    }
  }
  if (text->compare(0U, kErrorWordChars, kErrorWord) == 0) {
    const ProtocolResult<std::uint32_t> code = ParseHex(*text, kErrorWordChars, kTwoHexDigits, "error code");
    if (!code) {
      return tl::make_unexpected(code.error());
    }
    if (text->size() != kErrorReplyChars) {
      return Fail(kErrorReplyChars, "unexpected characters after the error code");
    }
    const auto c = static_cast<std::uint8_t>(*code);
    return tl::make_unexpected(ProtocolError{0U, "device replied ERROR" + TwoHex(c) + " (" + NdiErrorMeaning(c) + ")",
                                             DeviceErrorKind::kDevice});
  }
  return text;
}

ProtocolResult<void> ParseOkay(const std::string& payload) {
  // [impl->req~hw.ndi-setup-replies~1]
  if (payload != kOkayWord) {
    std::size_t at = 0U;
    while ((at < payload.size()) && (at < sizeof(kOkayWord) - 1U) && (payload[at] == kOkayWord[at])) {
      ++at;
    }
    return Fail(at, "expected OKAY");
  }
  return {};
}

ProtocolResult<std::vector<NdiHandleStatus>> ParsePhsrReply(const std::string& payload) {
  // [impl->req~hw.ndi-setup-replies~1]
  const ProtocolResult<std::uint32_t> count = ParseHex(payload, 0U, kTwoHexDigits, "handle count");
  if (!count) {
    return tl::make_unexpected(count.error());
  }
  const std::size_t per_handle = kTwoHexDigits + kPhsrStatusDigits;
  const std::size_t expected = kTwoHexDigits + per_handle * static_cast<std::size_t>(*count);
  if (payload.size() != expected) {
    return Fail(std::min(payload.size(), expected), "reply of " + std::to_string(payload.size()) + " characters, " +
                                                        std::to_string(*count) + " handles need " +
                                                        std::to_string(expected));
  }
  std::vector<NdiHandleStatus> out;
  out.reserve(*count);
  for (std::size_t at = kTwoHexDigits; at < expected; at += per_handle) {
    const ProtocolResult<std::uint32_t> handle = ParseHex(payload, at, kTwoHexDigits, "handle");
    if (!handle) {
      return tl::make_unexpected(handle.error());
    }
    const ProtocolResult<std::uint32_t> status = ParseHex(payload, at + kTwoHexDigits, kPhsrStatusDigits, "status");
    if (!status) {
      return tl::make_unexpected(status.error());
    }
    out.push_back(NdiHandleStatus{static_cast<std::uint8_t>(*handle), static_cast<std::uint16_t>(*status)});
  }
  return out;
}

ProtocolResult<std::uint8_t> ParseHandleReply(const std::string& payload) {
  // [impl->req~hw.ndi-setup-replies~1]
  const ProtocolResult<std::uint32_t> handle = ParseHex(payload, 0U, kTwoHexDigits, "port handle");
  if (!handle) {
    return tl::make_unexpected(handle.error());
  }
  if (payload.size() != kTwoHexDigits) {
    return Fail(kTwoHexDigits, "unexpected characters after the port handle");
  }
  if (*handle == 0U) {
    return Fail(0U, "port handle 00 is not a handle");
  }
  return static_cast<std::uint8_t>(*handle);
}

}  // namespace sawcal::hw
