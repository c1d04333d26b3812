#include "sawcal/sim/locked_devices.hpp"

namespace sawcal::sim {

hw::DeviceResult<hw::TrackerFrame> LockedTracker::ReadFrame(hw::Timeout timeout) {
  // [impl->req~sim.device-world~1]
  const std::lock_guard<std::mutex> hold(mutex_);
  return inner_.ReadFrame(timeout);
}

hw::DeviceIdentity LockedTracker::Identity() const {
  // [impl->req~sim.device-world~1]
  const std::lock_guard<std::mutex> hold(mutex_);
  return inner_.Identity();
}

hw::DeviceResult<hw::FlangeSample> LockedArm::ReadFlange(hw::Timeout timeout) {
  // [impl->req~sim.device-world~1]
  const std::lock_guard<std::mutex> hold(mutex_);
  return inner_.ReadFlange(timeout);
}

hw::DeviceResult<void> LockedArm::MoveTo(const Pose& base_T_flange, hw::Timeout timeout) {
  // [impl->req~sim.device-world~1]
  const std::lock_guard<std::mutex> hold(mutex_);
  return inner_.MoveTo(base_T_flange, timeout);
}

hw::DeviceResult<hw::ArmStatus> LockedArm::Status(hw::Timeout timeout) {
  // [impl->req~sim.device-world~1]
  const std::lock_guard<std::mutex> hold(mutex_);
  return inner_.Status(timeout);
}

hw::DeviceIdentity LockedArm::Identity() const {
  // [impl->req~sim.device-world~1]
  const std::lock_guard<std::mutex> hold(mutex_);
  return inner_.Identity();
}

}  // namespace sawcal::sim
