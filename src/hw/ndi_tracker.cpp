#include "sawcal/hw/ndi_tracker.hpp"

#include <utility>

#include "ndi_reply.hpp"

namespace sawcal::hw {
namespace {

using ndireply::DeviceFail;

/// Longest reply accepted: far above any TX/BX reply with the handles a Polaris has.
constexpr std::size_t kMaxReplyBytes = std::size_t{64U} * 1024U;

}  // namespace

std::vector<std::uint8_t> NdiTrackingCommand(NdiReplyFormat format) {
  const std::string framed = FramedText((format == NdiReplyFormat::kText) ? "TX:0001" : "BX:0001");
  return std::vector<std::uint8_t>(framed.begin(), framed.end());
}

NdiTracker::NdiTracker(ByteTransport& transport, NdiReplyFormat format, std::map<std::uint8_t, std::string> tools,
                       std::string serial)
    : transport_(transport), format_(format), tools_(std::move(tools)), serial_(std::move(serial)) {}

DeviceResult<TrackerFrame> NdiTracker::ReadFrame(Timeout timeout) {
  // [impl->req~hw.ndi-tracker~1]
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  const DeviceResult<void> sent = transport_.Write(NdiTrackingCommand(format_), timeout);
  if (!sent) {
    return tl::make_unexpected(sent.error());
  }
  // A text reply (TX, or any "ERROR") ends with CR; a binary one is 6 + length + 2 bytes.
  const bool binary = (format_ == NdiReplyFormat::kBinary);
  const DeviceResult<std::string> bytes =
      ndireply::ReadReply(transport_, deadline, ndireply::ReplyShape{kMaxReplyBytes, binary, false, "tracker reply"});
  if (!bytes) {
    return tl::make_unexpected(bytes.error());
  }
  const ProtocolResult<NdiTrackingReply> reply =
      binary ? ParseBxReply(std::vector<std::uint8_t>(bytes->begin(), bytes->end())) : ParseTxReply(*bytes);
  if (!reply) {
    return DeviceFail(reply.error().kind, ndireply::RefusedReason("tracker reply", reply.error()));
  }
  TrackerFrame frame;
  frame.received = std::chrono::steady_clock::now();
  for (const NdiToolReading& t : reply->tools) {
    if (t.state == ToolState::kValid || t.state == ToolState::kMissing) {
      frame.frame_number = t.frame;
      break;
    }
  }
  for (const auto& [handle, name] : tools_) {
    ToolPose pose;
    pose.name = name;
    for (const NdiToolReading& t : reply->tools) {
      if ((t.handle == handle) && (t.state == ToolState::kValid)) {
        pose.visible = true;
        pose.tracker_T_tool = t.tracker_T_tool;
        pose.quality_mm = t.rms_error_mm;
      }
    }
    frame.tools.push_back(pose);
  }
  return frame;
}

}  // namespace sawcal::hw
