// sawcal — a Tracker over the NDI Combined API (Polaris class) on any byte
// transport (serial, TCP, or a simulated one in tests): sends TX or BX with reply
// option 0x0001, reads one whole reply within the timeout, checks it with
// ParseTxReply / ParseBxReply (ndi_protocol.hpp), and maps port handles to the
// integrator's tool names. Tracking must already have been started (TSTART);
// initialisation of the device is the integrator's driver's business.
#ifndef SAWCAL_HW_NDI_TRACKER_HPP
#define SAWCAL_HW_NDI_TRACKER_HPP

#include <cstddef>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "sawcal/hw/ndi_protocol.hpp"
#include "sawcal/hw/tracker.hpp"
#include "sawcal/hw/transport.hpp"

// Exported from a shared library build (DEV-007); everything else is hidden.
#pragma GCC visibility push(default)

namespace sawcal::hw {

enum class NdiReplyFormat : std::uint8_t { kText, kBinary };

/// The command bytes: "TX:0001" or "BX:0001", its CRC-16 in 4 hex digits, CR.
[[nodiscard]] std::vector<std::uint8_t> NdiTrackingCommand(NdiReplyFormat format);

class NdiTracker final : public Tracker {
 public:
  /// `tools` maps port handles to tool names; handles not listed are ignored.
  /// `serial` is the device's serial number as the integrator's set-up read it
  /// (this class does not query it).
  NdiTracker(ByteTransport& transport, NdiReplyFormat format, std::map<std::uint8_t, std::string> tools,
             std::string serial = "not queried");
  // [impl->req~hw.ndi-tracker~1]
  [[nodiscard]] DeviceResult<TrackerFrame> ReadFrame(Timeout timeout) override;
  [[nodiscard]] DeviceIdentity Identity() const override { return {"NDI Combined API tracker", serial_}; }

 private:
  ByteTransport& transport_;
  NdiReplyFormat format_;
  std::map<std::uint8_t, std::string> tools_;
  std::string serial_;
};

}  // namespace sawcal::hw

#pragma GCC visibility pop

#endif  // SAWCAL_HW_NDI_TRACKER_HPP
