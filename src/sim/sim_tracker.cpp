#include "sawcal/sim/sim_tracker.hpp"

#include <limits>
#include <utility>

namespace sawcal::sim {

SimulatedTracker::SimulatedTracker(SimTrackerOptions options) : options_(std::move(options)), rng_(options_.seed) {}

void SimulatedTracker::SetTruePose(const std::string& tool, const Pose& tracker_T_tool) {
  truth_[tool] = tracker_T_tool;
}

bool SimulatedTracker::Active(TrackerFault::Kind kind, const std::string& tool, std::uint32_t frame) const {
  for (const TrackerFault& f : options_.faults) {
    const bool in_range =
        (frame >= f.first_frame) && ((kind == TrackerFault::Kind::kDisconnect) || (frame <= f.last_frame));
    if ((f.kind == kind) && in_range && (f.tool.empty() || (f.tool == tool))) {
      return true;
    }
  }
  return false;
}

hw::DeviceResult<hw::TrackerFrame> SimulatedTracker::ReadFrame(hw::Timeout /*timeout*/) {
  // [impl->req~sim.tracker~1]
  const std::uint32_t frame = next_frame_;
  ++next_frame_;
  if (Active(TrackerFault::Kind::kDisconnect, "", frame)) {
    return tl::make_unexpected(hw::DeviceError{hw::DeviceErrorKind::kDisconnected, "simulated tracker disconnected"});
  }
  if (Active(TrackerFault::Kind::kDrop, "", frame)) {
    return tl::make_unexpected(
        hw::DeviceError{hw::DeviceErrorKind::kTimeout, "simulated frame " + std::to_string(frame) + " dropped"});
  }
  if (Active(TrackerFault::Kind::kStale, "", frame) && last_) {
    return *last_;
  }
  hw::TrackerFrame out;
  out.frame_number = frame;
  if (options_.clock != nullptr) {
    options_.clock->now += options_.period;
    out.received = options_.clock->now + options_.latency;
  } else {
    out.received = start_ + options_.period * frame + options_.latency;
  }
  for (const auto& [name, truth] : truth_) {
    hw::ToolPose tool;
    tool.name = name;
    // Draws happen for every tool in every frame, seen or not, so that a fault
    // script does not change the noise of the other frames.
    const Vec3 omega = rng_.NormalVec(options_.sigma_rad);
    const Vec3 eps = rng_.NormalVec(options_.sigma_mm);
    tool.visible = MarkerVisible(truth, options_.cone) && !Active(TrackerFault::Kind::kHide, name, frame);
    if (tool.visible) {
      Pose noise = Pose::Identity();
      noise.linear() = RotationExp(omega);
      noise.translation() = eps;
      tool.tracker_T_tool = truth * noise;
      tool.quality_mm = eps.norm();
    }
    if (Active(TrackerFault::Kind::kNaN, name, frame)) {
      tool.visible = true;
      tool.tracker_T_tool.translation().x() = std::numeric_limits<double>::quiet_NaN();
    }
    out.tools.push_back(tool);
  }
  last_ = out;
  return out;
}

}  // namespace sawcal::sim
