// sawcal — a simulated device served over OpenIGTLink, for the OpenIGTLink
// adapters' tests (igtl/igtl_devices.hpp) and for trying them without a device:
// a server on 127.0.0.1 (a port the OS chose, Port()) that serves one client at
// a time from a thread of its own, messages packed by OpenIGTLink 1.11.
//
// Tracker role: every `period`, one ReadFrame of the given hw::Tracker, sent as
// one TRANSFORM per visible tool (named by tool_devices; tools not listed and
// tools not visible send nothing, as PLUS does), all with the frame's `received`
// time as header timestamp; after the client sent STT_TDATA, each frame also as
// one TDATA message (its visible tools). A STATUS OK ("keep-alive") after every
// `status_every` frames, which clients must skip. A tracker read that fails
// kTimeout sends nothing that period; kDisconnected closes the client (the
// device is gone) and no other is served.
//
// Arm role: every `period`, the given hw::Arm's ReadFlange as TRANSFORM `flange`
// (header timestamp: the host's steady clock); a TRANSFORM `target` from the
// client is a MoveTo(target, move_timeout): on success the stream goes on (now
// at the target), on refusal a STATUS named `target` is sent, code 8 (the
// specification's "can't be reached") with error name "unreachable" and the
// arm's reason as text, or code 18 (hardware failure) when the arm is
// disconnected.
//
// Faults: close the client after `drop_after` messages and serve no other; send
// the message with index `corrupt_message` (0-based, counting every message
// sent) with a wrong CRC; before the message with index `pause_at`, send nothing
// for `pause`.
//
// Threads: the device is called only from the server's thread; servers of two
// devices of one simulated world, on two threads, take turns when they are
// given the world's devices under its mutex (sim/locked_devices.hpp, as
// sim::DeviceWorld does). The thread ends on Stop(), in
// the destructor (which joins it), or after `max_run`, whichever is first;
// every wait in it is bounded.
#ifndef SAWCAL_SIM_IGTL_SERVER_HPP
#define SAWCAL_SIM_IGTL_SERVER_HPP

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>

#include "sawcal/hw/arm.hpp"
#include "sawcal/hw/tracker.hpp"

namespace sawcal::sim {

enum class IgtlServerRole : std::uint8_t { kTracker, kArm };

struct IgtlServerFaults {
  std::optional<std::size_t> drop_after;       ///< close the client after this many messages; serve no other
  std::optional<std::size_t> corrupt_message;  ///< index of the message sent with a wrong CRC
  std::optional<std::size_t> pause_at;         ///< index of the message before which the server pauses
  std::chrono::milliseconds pause{0};
};

/// The server's defaults: one frame or flange pose every 10 ms (100 Hz), a move
/// given 5 s, and a thread that ends after 10 minutes whatever happens.
inline constexpr std::chrono::milliseconds kDefaultIgtlServerPeriod{10};
inline constexpr std::chrono::milliseconds kDefaultIgtlServerMoveTimeout{5000};
inline constexpr std::chrono::seconds kDefaultIgtlServerMaxRun{600};

struct IgtlServerOptions {
  IgtlServerRole role{IgtlServerRole::kTracker};
  hw::Tracker* tracker{nullptr};  ///< kTracker: the device served (not owned; outlives the server)
  hw::Arm* arm{nullptr};          ///< kArm: the device served (not owned; outlives the server)
  /// Tool name → OpenIGTLink device name.
  std::map<std::string, std::string> tool_devices{{"marker", "MarkerToTracker"}, {"probe", "ProbeToTracker"}};
  std::string flange{"FlangeToBase"};
  std::string target{"TargetFlangeToBase"};
  std::chrono::milliseconds period{kDefaultIgtlServerPeriod};
  std::size_t status_every{0U};  ///< a STATUS keep-alive after every this many frames; 0: none
  hw::Timeout move_timeout{kDefaultIgtlServerMoveTimeout};
  std::chrono::seconds max_run{kDefaultIgtlServerMaxRun};
  IgtlServerFaults faults;
};

class IgtlWorldServer {
 public:
  /// Listens on 127.0.0.1 (port chosen by the OS) and starts the thread.
  /// Refuses (kDevice) a role without its device, a period that is not
  /// positive, a device name that is not 1 to 20 bytes of printable ASCII, and
  /// a socket that cannot listen.
  // [impl->req~sim.igtl-server~1]
  [[nodiscard]] static hw::DeviceResult<std::unique_ptr<IgtlWorldServer>> Start(IgtlServerOptions options);
  ~IgtlWorldServer();
  IgtlWorldServer(const IgtlWorldServer&) = delete;
  IgtlWorldServer& operator=(const IgtlWorldServer&) = delete;
  IgtlWorldServer(IgtlWorldServer&&) = delete;
  IgtlWorldServer& operator=(IgtlWorldServer&&) = delete;
  [[nodiscard]] std::uint16_t Port() const noexcept;
  /// Messages sent so far, to every client.
  [[nodiscard]] std::size_t MessagesSent() const noexcept;
  /// Moves the arm role carried out (successful or refused).
  [[nodiscard]] std::size_t MovesReceived() const noexcept;
  /// Ends the thread and joins it (also done by the destructor).
  void Stop() noexcept;

 private:
  struct State;
  explicit IgtlWorldServer(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

}  // namespace sawcal::sim

#endif  // SAWCAL_SIM_IGTL_SERVER_HPP
