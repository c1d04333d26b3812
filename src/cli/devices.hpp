// sawcal — the real devices of `sawcal acquire --tracker URI --arm URI`: the
// tracker (an NDI Combined API tracker over TCP or a serial line, set up for
// its passive tools; or an OpenIGTLink server such as PLUS) and the arm (an
// OpenIGTLink bridge to the robot), opened from their URIs (device_uri.hpp) and
// closed in order (the NDI session torn down: TSTOP, PHF, COMM:00000).
#ifndef SAWCAL_CLI_DEVICES_HPP
#define SAWCAL_CLI_DEVICES_HPP

#include <chrono>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <tl/expected.hpp>

#include "cli/device_uri.hpp"
#include "sawcal/hw/arm.hpp"
#include "sawcal/hw/ndi_session.hpp"
#include "sawcal/hw/ndi_tracker.hpp"
#include "sawcal/hw/tracker.hpp"
#include "sawcal/hw/transport.hpp"

namespace sawcal::cli {

/// How long each device may take to answer its connection (and, for an NDI
/// tracker, the set-up's replies, each within the Combined API's 5 s): well
/// inside the 30 s within which an unreachable device is reported.
inline constexpr std::chrono::seconds kConnectTimeout{5};

struct DeviceSetup {
  DeviceUri tracker;
  DeviceUri arm;
  /// NDI: the tool definition files, one per tool the acquisition names.
  std::vector<hw::NdiToolRom> roms;
  /// OpenIGTLink tracker: (the acquisition's tool name, the device name).
  std::vector<std::pair<std::string, std::string>> igtl_tools;
  std::string flange;  ///< OpenIGTLink arm: the flange pose's device name
  std::string target;  ///< OpenIGTLink arm: the motion target's device name
};

/// The opened devices; the destructor closes them (the NDI session first).
class Devices {
 public:
  Devices() = default;
  Devices(const Devices&) = delete;
  Devices& operator=(const Devices&) = delete;
  Devices(Devices&&) = delete;
  Devices& operator=(Devices&&) = delete;
  ~Devices();
  [[nodiscard]] hw::Tracker& Tracker() { return *tracker_; }
  [[nodiscard]] hw::Arm& Arm() { return *arm_; }

  /// Opens the tracker, then the arm; the failure names the option and the URI
  /// ("--tracker ndi-tcp://vega:8765: …") and nothing stays open.
  // [impl->req~cli.acquire-devices~2]
  [[nodiscard]] static tl::expected<std::unique_ptr<Devices>, std::string> Open(const DeviceSetup& setup);

 private:
  [[nodiscard]] tl::expected<void, std::string> OpenTracker(const DeviceSetup& setup);
  [[nodiscard]] tl::expected<void, std::string> OpenNdi(const DeviceSetup& setup);
  std::unique_ptr<hw::ByteTransport> link_;
  std::unique_ptr<hw::NdiSession> ndi_;
  std::unique_ptr<hw::Tracker> tracker_;
  std::unique_ptr<hw::Arm> arm_;
};

}  // namespace sawcal::cli

#endif  // SAWCAL_CLI_DEVICES_HPP
