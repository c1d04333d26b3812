#include "cli/devices.hpp"

#include "sawcal/hw/serial_transport.hpp"
#include "sawcal/hw/tcp_transport.hpp"
#include "sawcal/igtl/igtl_devices.hpp"

namespace sawcal::cli {
namespace {

tl::unexpected<std::string> Refused(const char* option, const DeviceUri& uri, const std::string& reason) {
  return tl::make_unexpected(std::string(option) + " " + uri.text + ": " + reason);
}

}  // namespace

Devices::~Devices() {
  tracker_.reset();
  if (ndi_) {
    (void)ndi_->Stop();  // best effort: the session on file is complete either way
  }
  ndi_.reset();
  link_.reset();
  arm_.reset();
}

tl::expected<void, std::string> Devices::OpenNdi(const DeviceSetup& setup) {
  const DeviceUri& uri = setup.tracker;
  hw::SerialLine* serial = nullptr;
  if (uri.scheme == DeviceScheme::kNdiTcp) {
    hw::DeviceResult<std::unique_ptr<hw::TcpTransport>> tcp =
        hw::TcpTransport::Connect(uri.host, uri.port, kConnectTimeout);
    if (!tcp) {
      return Refused("--tracker", uri, "cannot connect: " + tcp.error().reason);
    }
    link_ = std::move(*tcp);
  } else {
    hw::DeviceResult<std::unique_ptr<hw::SerialTransport>> line = hw::SerialTransport::Open(uri.device);
    if (!line) {
      return Refused("--tracker", uri, "cannot open: " + line.error().reason);
    }
    serial = line->get();
    link_ = std::move(*line);
  }
  hw::NdiSessionOptions options;
  options.tools = setup.roms;
  options.baud = uri.baud;
  hw::DeviceResult<std::unique_ptr<hw::NdiSession>> session = hw::NdiSession::Start(*link_, serial, options);
  if (!session) {
    return Refused("--tracker", uri, "set-up failed: " + session.error().reason);
  }
  ndi_ = std::move(*session);
  tracker_ = std::make_unique<hw::NdiTracker>(*link_, hw::NdiReplyFormat::kBinary, ndi_->Handles(), ndi_->Serial());
  return {};
}

tl::expected<void, std::string> Devices::OpenTracker(const DeviceSetup& setup) {
  if (setup.tracker.scheme != DeviceScheme::kIgtl) {
    return OpenNdi(setup);
  }
  hw::IgtlTrackerOptions options;
  options.host = setup.tracker.host;
  options.port = setup.tracker.port;
  options.tools = setup.igtl_tools;
  options.connect_timeout = kConnectTimeout;
  hw::DeviceResult<std::unique_ptr<hw::IgtlTracker>> tracker = hw::IgtlTracker::Connect(options);
  if (!tracker) {
    return Refused("--tracker", setup.tracker, "cannot connect: " + tracker.error().reason);
  }
  tracker_ = std::move(*tracker);
  return {};
}

tl::expected<std::unique_ptr<Devices>, std::string> Devices::Open(const DeviceSetup& setup) {
  // [impl->req~cli.acquire-devices~2]
  auto devices = std::make_unique<Devices>();
  const tl::expected<void, std::string> tracker = devices->OpenTracker(setup);
  if (!tracker) {
    return tl::make_unexpected(tracker.error());
  }
  hw::IgtlArmOptions options;
  options.host = setup.arm.host;
  options.port = setup.arm.port;
  options.flange = setup.flange;
  options.target = setup.target;
  options.connect_timeout = kConnectTimeout;
  hw::DeviceResult<std::unique_ptr<hw::IgtlArm>> arm = hw::IgtlArm::Connect(options);
  if (!arm) {
    return Refused("--arm", setup.arm, "cannot connect: " + arm.error().reason);
  }
  devices->arm_ = std::move(*arm);
  return devices;
}

}  // namespace sawcal::cli
