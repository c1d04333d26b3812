#include "sawcal/sim/device_world.hpp"

#include <atomic>
#include <mutex>
#include <thread>
#include <utility>

#include "sawcal/hw/operator.hpp"
#include "sawcal/sim/device_links.hpp"
#include "sawcal/sim/locked_devices.hpp"

namespace sawcal::sim {
namespace {

/// A simulated tool definition file: 752 bytes (the size of the NDI passive
/// tool files in the public examples), its tool's name in ASCII first, then
/// bytes of a 32-bit linear congruential sequence seeded by the name
/// (Numerical Recipes' constants), so that the two tools' files differ.
constexpr std::size_t kRomBytes = 752U;
constexpr std::uint32_t kLcgMultiplier = 1664525U;
constexpr std::uint32_t kLcgIncrement = 1013904223U;
constexpr unsigned kLcgByteShift = 24U;
/// How long one wait for a client lasts before the stop flag is looked at again.
constexpr hw::Timeout kAcceptWait{100};
/// Commands one NDI client may send: far above any acquisition's (~10 000).
constexpr std::size_t kMaxNdiCommands = 10000000U;

}  // namespace

struct DeviceWorld::State {
  DeviceWorldOptions options;
  std::mutex mutex;
  std::unique_ptr<SimulatedWorld> world;
  std::unique_ptr<LockedTracker> tracker;  ///< the world's tracker under `mutex`
  std::unique_ptr<LockedArm> arm;          ///< the world's arm under `mutex`
  std::atomic<bool> stop{false};
  std::unique_ptr<TcpListener> listener;
  std::unique_ptr<PtyDevice> pty;
  std::thread ndi;
  std::unique_ptr<IgtlWorldServer> igtl_tracker;
  std::unique_ptr<IgtlWorldServer> igtl_arm;
  std::string tracker_uri;
  std::string arm_uri;

  [[nodiscard]] NdiDeviceOptions NdiOptions() const {
    NdiDeviceOptions device;
    device.roms = {{"marker", RomOf("marker")}, {"probe", RomOf("probe")}};
    device.faults = options.ndi_faults;
    return device;
  }

  [[nodiscard]] std::chrono::milliseconds Left(std::chrono::steady_clock::time_point end) const {
    return std::chrono::duration_cast<std::chrono::milliseconds>(end - std::chrono::steady_clock::now());
  }

  /// The NDI device on TCP: one client after the other, each with a device
  /// fresh from power-up, until stopped or max_run has passed.
  void ServeTcp() {
    const auto end = std::chrono::steady_clock::now() + options.max_run;
    while (!stop.load() && (std::chrono::steady_clock::now() < end)) {
      hw::DeviceResult<std::unique_ptr<DeviceLink>> link = listener->Accept(kAcceptWait);
      if (!link) {
        continue;
      }
      DeviceLink& client = **link;
      NdiDeviceModel model(*tracker, NdiOptions());
      (void)ServeNdi(client, model, stop, kMaxNdiCommands, Left(end), [&client]() { client.Close(); });
    }
  }

  /// The NDI device on the pty: its one client.
  void ServePty() {
    const auto end = std::chrono::steady_clock::now() + options.max_run;
    NdiDeviceModel model(*tracker, NdiOptions());
    PtyDevice& line = *pty;
    (void)ServeNdi(line, model, stop, kMaxNdiCommands, Left(end), [&line]() { line.Close(); });
  }
};

namespace {

hw::DeviceResult<std::unique_ptr<IgtlWorldServer>> StartIgtl(DeviceWorld::State& s, IgtlServerRole role) {
  IgtlServerOptions o;
  o.role = role;
  o.max_run = s.options.max_run;
  if (role == IgtlServerRole::kArm) {
    o.arm = s.arm.get();
    o.faults = s.options.arm_faults;
  } else {
    o.tracker = s.tracker.get();
    o.faults = s.options.tracker_faults;
  }
  return IgtlWorldServer::Start(o);
}
// LCOV_EXCL_START a loopback listener, a pty or an OpenIGTLink server fails to start only when the system is out of descriptors, ports or memory, which no test can provoke

tl::unexpected<hw::DeviceError> Refuse(const std::string& what, const hw::DeviceError& e) {
  return tl::make_unexpected(hw::DeviceError{hw::DeviceErrorKind::kDevice, what + ": " + e.reason});
}
// LCOV_EXCL_STOP

/// The tracker's device: an NDI device on TCP or a pty (its thread started),
/// or an OpenIGTLink server.
hw::DeviceResult<void> StartTracker(DeviceWorld::State& s) {
  switch (s.options.tracker) {
    case TrackerLink::kNdiTcp: {
      hw::DeviceResult<std::unique_ptr<TcpListener>> listener = TcpListener::Listen();
      // LCOV_EXCL_START a loopback listener, a pty or an OpenIGTLink server fails to start only when the system is out of descriptors, ports or memory, which no test can provoke
      if (!listener) {
        return Refuse("NDI device", listener.error());
      }
      // LCOV_EXCL_STOP
      s.listener = std::move(*listener);
      s.tracker_uri = "ndi-tcp://127.0.0.1:" + std::to_string(s.listener->Port());
      s.ndi = std::thread([&s]() { s.ServeTcp(); });
      return {};
    }
    case TrackerLink::kNdiPty: {
      hw::DeviceResult<std::unique_ptr<PtyDevice>> pty = PtyDevice::Open();
      // LCOV_EXCL_START a loopback listener, a pty or an OpenIGTLink server fails to start only when the system is out of descriptors, ports or memory, which no test can provoke
      if (!pty) {
        return Refuse("NDI device", pty.error());
      }
      // LCOV_EXCL_STOP
      s.pty = std::move(*pty);
      s.tracker_uri = "ndi-serial://" + s.pty->Path();
      s.ndi = std::thread([&s]() { s.ServePty(); });
      return {};
    }
    case TrackerLink::kIgtl:
      break;
  }
  hw::DeviceResult<std::unique_ptr<IgtlWorldServer>> server = StartIgtl(s, IgtlServerRole::kTracker);
  // LCOV_EXCL_START a loopback listener, a pty or an OpenIGTLink server fails to start only when the system is out of descriptors, ports or memory, which no test can provoke
  if (!server) {
    return Refuse("OpenIGTLink tracker", server.error());
  }
  // LCOV_EXCL_STOP
  s.igtl_tracker = std::move(*server);
  s.tracker_uri = "igtl://127.0.0.1:" + std::to_string(s.igtl_tracker->Port());
  return {};
}

}  // namespace

DeviceWorld::DeviceWorld(std::unique_ptr<State> state) : state_(std::move(state)) {}

DeviceWorld::~DeviceWorld() {
  state_->stop.store(true);
  if (state_->ndi.joinable()) {
    state_->ndi.join();
  }
  state_->igtl_tracker.reset();
  state_->igtl_arm.reset();
}

hw::DeviceResult<std::unique_ptr<DeviceWorld>> DeviceWorld::Start(const DeviceWorldOptions& options) {
  // [impl->req~sim.device-world~1]
  auto state = std::make_unique<State>();
  state->options = options;
  Result<std::unique_ptr<SimulatedWorld>> world = SimulatedWorld::Create(options.world);
  if (!world) {
    return tl::make_unexpected(hw::DeviceError{hw::DeviceErrorKind::kDevice, "world: " + Describe(world.error())});
  }
  state->world = std::move(*world);
  state->tracker = std::make_unique<LockedTracker>(state->mutex, state->world->Tracker());
  state->arm = std::make_unique<LockedArm>(state->mutex, state->world->Arm());
  // The object that owns the threads exists before any starts, so that a
  // failure below stops and joins what was started.
  std::unique_ptr<DeviceWorld> served(new DeviceWorld(std::move(state)));
  State& s = *served->state_;
  const hw::DeviceResult<void> tracker = StartTracker(s);
  // LCOV_EXCL_START a loopback listener, a pty or an OpenIGTLink server fails to start only when the system is out of descriptors, ports or memory, which no test can provoke
  if (!tracker) {
    return tl::make_unexpected(tracker.error());
  }
  // LCOV_EXCL_STOP
  hw::DeviceResult<std::unique_ptr<IgtlWorldServer>> arm = StartIgtl(s, IgtlServerRole::kArm);
  // LCOV_EXCL_START a loopback listener, a pty or an OpenIGTLink server fails to start only when the system is out of descriptors, ports or memory, which no test can provoke
  if (!arm) {
    return Refuse("OpenIGTLink arm", arm.error());
  }
  // LCOV_EXCL_STOP
  s.igtl_arm = std::move(*arm);
  s.arm_uri = "igtl://127.0.0.1:" + std::to_string(s.igtl_arm->Port());
  return served;
}

std::string DeviceWorld::TrackerUri() const { return state_->tracker_uri; }
std::string DeviceWorld::ArmUri() const { return state_->arm_uri; }
const WorldTruth& DeviceWorld::Truth() const { return state_->world->Truth(); }

void DeviceWorld::Hear(const std::string& line) {
  // [impl->req~sim.device-world~1]
  const std::optional<hw::Prompt> prompt = hw::ParsePromptLine(line);
  if (prompt) {
    const std::lock_guard<std::mutex> hold(state_->mutex);
    state_->world->Person().Show(*prompt);
  }
}

std::vector<std::uint8_t> DeviceWorld::RomOf(const std::string& tool) {
  // [impl->req~sim.device-world~1]
  const std::string head = "sawcal simulated tool " + tool;
  std::vector<std::uint8_t> rom(head.begin(), head.end());
  std::uint32_t x = 0U;
  for (const char ch : tool) {
    x = (x * kLcgMultiplier) + static_cast<std::uint8_t>(ch);
  }
  while (rom.size() < kRomBytes) {
    x = (x * kLcgMultiplier) + kLcgIncrement;
    rom.push_back(static_cast<std::uint8_t>(x >> kLcgByteShift));
  }
  rom.resize(kRomBytes);
  return rom;
}

}  // namespace sawcal::sim
