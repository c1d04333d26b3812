// sawcal — a simulated world's devices one caller at a time: decorators of a
// hw::Tracker and a hw::Arm that hold a mutex around every call of the device
// they wrap, so that the servers of two devices of one world (sim::DeviceWorld:
// an NDI device and OpenIGTLink servers, each on a thread of its own) take turns.
// Neither owns what it is given (the mutex and the device outlive it).
#ifndef SAWCAL_SIM_LOCKED_DEVICES_HPP
#define SAWCAL_SIM_LOCKED_DEVICES_HPP

#include <mutex>

#include "sawcal/hw/arm.hpp"
#include "sawcal/hw/tracker.hpp"

namespace sawcal::sim {

/// A tracker whose every call holds `mutex`.
// [impl->req~sim.device-world~1]
class LockedTracker final : public hw::Tracker {
 public:
  LockedTracker(std::mutex& mutex, hw::Tracker& inner) : mutex_(mutex), inner_(inner) {}
  /// The inner tracker's frame, the mutex held.
  [[nodiscard]] hw::DeviceResult<hw::TrackerFrame> ReadFrame(hw::Timeout timeout) override;
  /// The inner tracker's identity, the mutex held.
  [[nodiscard]] hw::DeviceIdentity Identity() const override;

 private:
  std::mutex& mutex_;
  hw::Tracker& inner_;
};

/// An arm whose every call holds `mutex`.
// [impl->req~sim.device-world~1]
class LockedArm final : public hw::Arm {
 public:
  LockedArm(std::mutex& mutex, hw::Arm& inner) : mutex_(mutex), inner_(inner) {}
  /// The inner arm's flange, the mutex held.
  [[nodiscard]] hw::DeviceResult<hw::FlangeSample> ReadFlange(hw::Timeout timeout) override;
  /// The inner arm's move, the mutex held throughout.
  [[nodiscard]] hw::DeviceResult<void> MoveTo(const Pose& base_T_flange, hw::Timeout timeout) override;
  /// The inner arm's status, the mutex held.
  [[nodiscard]] hw::DeviceResult<hw::ArmStatus> Status(hw::Timeout timeout) override;
  /// The inner arm's identity, the mutex held.
  [[nodiscard]] hw::DeviceIdentity Identity() const override;

 private:
  std::mutex& mutex_;
  hw::Arm& inner_;
};

}  // namespace sawcal::sim

#endif  // SAWCAL_SIM_LOCKED_DEVICES_HPP
