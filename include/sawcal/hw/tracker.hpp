// sawcal — the tracker interface that acquisition code talks to, and that an
// integrator's own tracker driver implements. Results, not exceptions; every
// call takes a timeout; no vendor SDK in the interface.
#ifndef SAWCAL_HW_TRACKER_HPP
#define SAWCAL_HW_TRACKER_HPP

#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

#include <tl/expected.hpp>

#include "sawcal/geometry.hpp"

// Exported from a shared library build (DEV-007); everything else is hidden.
#pragma GCC visibility push(default)

namespace sawcal::hw {

using Timeout = std::chrono::milliseconds;

enum class DeviceErrorKind : std::uint8_t {
  kTimeout,       ///< no complete answer within the timeout
  kDisconnected,  ///< the link is gone
  kProtocol,      ///< bytes that do not form a valid reply (CRC, framing, digits)
  kDevice,        ///< the device answered with an error of its own
};

struct DeviceError {
  DeviceErrorKind kind{DeviceErrorKind::kProtocol};
  std::string reason;
};

template <typename T>
using DeviceResult = tl::expected<T, DeviceError>;

/// What a device is: its model and its serial number (or, for a simulated
/// device, what makes it one world and not another). Recorded in every session
/// it acquires, so that a resume against another device is refused.
struct DeviceIdentity {
  std::string model;
  std::string serial;
};

/// One tool as the tracker reported it in one frame.
struct ToolPose {
  std::string name;                       ///< the integrator's name for the tool ("marker", "probe")
  bool visible{false};                    ///< false: missing, disabled or out of volume
  Pose tracker_T_tool{Pose::Identity()};  ///< meaningful only when visible
  double quality_mm{0.0};                 ///< the tracker's own error figure (NDI: RMS marker error)
};

struct TrackerFrame {
  std::uint32_t frame_number{0U};
  std::chrono::steady_clock::time_point received{};  ///< host time the frame arrived
  std::vector<ToolPose> tools;
};

class Tracker {
 public:
  Tracker() = default;
  Tracker(const Tracker&) = delete;
  Tracker& operator=(const Tracker&) = delete;
  Tracker(Tracker&&) = delete;
  Tracker& operator=(Tracker&&) = delete;
  virtual ~Tracker() = default;
  /// The next frame with the poses of every configured tool.
  [[nodiscard]] virtual DeviceResult<TrackerFrame> ReadFrame(Timeout timeout) = 0;
  /// Model and serial number of the tracker.
  [[nodiscard]] virtual DeviceIdentity Identity() const = 0;
};

}  // namespace sawcal::hw

#pragma GCC visibility pop

#endif  // SAWCAL_HW_TRACKER_HPP
