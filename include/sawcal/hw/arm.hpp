// sawcal — the robot-arm interface that acquisition code talks to, and that an
// integrator's own arm driver implements. Results, not exceptions; every call
// takes a timeout; no vendor SDK in the interface.
#ifndef SAWCAL_HW_ARM_HPP
#define SAWCAL_HW_ARM_HPP

#include <chrono>
#include <cstdint>
#include <string>

#include "sawcal/geometry.hpp"
#include "sawcal/hw/tracker.hpp"

// Exported from a shared library build (DEV-007); everything else is hidden.
#pragma GCC visibility push(default)

namespace sawcal::hw {

struct FlangeSample {
  Pose base_T_flange{Pose::Identity()};
  std::chrono::steady_clock::time_point stamp{};  ///< when the controller measured it
};

enum class ArmState : std::uint8_t { kIdle, kMoving, kFault };

struct ArmStatus {
  ArmState state{ArmState::kIdle};
  std::string message;
};

class Arm {
 public:
  Arm() = default;
  Arm(const Arm&) = delete;
  Arm& operator=(const Arm&) = delete;
  Arm(Arm&&) = delete;
  Arm& operator=(Arm&&) = delete;
  virtual ~Arm() = default;
  /// The flange pose the controller reports now.
  [[nodiscard]] virtual DeviceResult<FlangeSample> ReadFlange(Timeout timeout) = 0;
  /// Moves to base_T_flange and returns when the arm has stopped there; a pose
  /// the arm cannot reach is refused (kDevice) and the arm stays where it was.
  [[nodiscard]] virtual DeviceResult<void> MoveTo(const Pose& base_T_flange, Timeout timeout) = 0;
  [[nodiscard]] virtual DeviceResult<ArmStatus> Status(Timeout timeout) = 0;
  /// Model and serial number of the arm.
  [[nodiscard]] virtual DeviceIdentity Identity() const = 0;
};

}  // namespace sawcal::hw

#pragma GCC visibility pop

#endif  // SAWCAL_HW_ARM_HPP
