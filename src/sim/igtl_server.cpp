#include "sawcal/sim/igtl_server.hpp"

#include <igtlStatusMessage.h>
#include <igtlTrackingDataMessage.h>

#include <atomic>
#include <condition_variable>
#include <mutex>
#include <thread>
#include <utility>
#include <vector>

#include "igtl/igtl_stream.hpp"
#include "sawcal/igtl/igtl_devices.hpp"
#include "sawcal/sim/device_links.hpp"

namespace sawcal::sim {
namespace {

using Stream = hw::igtl_detail::IgtlStream;

/// The address the listener binds (sim::TcpListener: loopback only).
constexpr const char* kLoopback = "127.0.0.1";
/// How long one wait for a client lasts before the thread looks at its stop flag again.
constexpr hw::Timeout kAcceptPoll{20};
/// Time given to each send (loopback: far more than needed).
constexpr hw::Timeout kSendTimeout{1000};
/// STATUS codes (OpenIGTLink STATUS): 8 "overflow / can't be reached", 18 hardware failure.
constexpr int kStatusUnreachable = 8;
constexpr int kStatusHardwareFailure = 18;
/// Bits of a timestamp's whole seconds above its fraction (2^-32 s), and nanoseconds in a second.
constexpr unsigned kFractionBits = 32U;
constexpr std::uint64_t kNanosecondsPerSecond = 1000000000U;
constexpr std::uint64_t kFractionMask = 0xFFFFFFFFU;
/// The bits flipped in a message's first body byte to make its CRC wrong.
constexpr std::uint8_t kCorruptBits = 0xFFU;
/// At most this many client messages are served between two ticks.
constexpr std::size_t kMaxClientMessagesPerTick = 64U;

/// A time point as an OpenIGTLink timestamp (seconds since the clock's epoch << 32 | fraction).
std::uint64_t ToTimestamp(std::chrono::steady_clock::time_point t) {
  const auto since = t.time_since_epoch();
  const auto seconds = std::chrono::duration_cast<std::chrono::seconds>(since);
  const auto nanoseconds =
      static_cast<std::uint64_t>(std::chrono::duration_cast<std::chrono::nanoseconds>(since - seconds).count());
  const std::uint64_t fraction = (nanoseconds << kFractionBits) / kNanosecondsPerSecond;
  return (static_cast<std::uint64_t>(seconds.count()) << kFractionBits) | fraction;
}

/// The bytes the library packed.
std::vector<std::uint8_t> Packed(::igtl::MessageBase& message) {
  (void)message.Pack();
  const auto* bytes = static_cast<const std::uint8_t*>(message.GetPackPointer());
  return std::vector<std::uint8_t>(bytes, bytes + message.GetPackSize());
}

/// A STATUS message.
std::vector<std::uint8_t> StatusMessage(const std::string& device, int code, const std::string& error_name,
                                        const std::string& text) {
  const ::igtl::StatusMessage::Pointer m = ::igtl::StatusMessage::New();
  m->SetDeviceName(device.c_str());
  m->SetCode(code);
  m->SetSubCode(0);
  m->SetErrorName(error_name.c_str());
  m->SetStatusString(text.c_str());
  return Packed(*m);
}

/// Pose as the library's 4 × 4 float matrix.
void ToMatrix(const Pose& p, ::igtl::Matrix4x4& m) {
  for (int i = 0; i < 4; ++i) {
    for (int j = 0; j < 4; ++j) {
      m[i][j] = static_cast<float>(p.matrix()(i, j));
    }
  }
}

}  // namespace

struct IgtlWorldServer::State {
  IgtlServerOptions options;
  std::unique_ptr<TcpListener> listener;
  std::unique_ptr<Stream> client;
  std::atomic<bool> stopping{false};
  std::atomic<std::size_t> sent{0U};
  std::atomic<std::size_t> moves{0U};
  std::mutex wait_mutex;
  std::condition_variable wake;
  bool dropped{false};  ///< no other client is served
  bool paused{false};
  bool tdata{false};  ///< the client asked for TDATA
  std::size_t frames{0U};
  std::thread thread;

  /// Waits for `d` or until stopped.
  void WaitFor(std::chrono::milliseconds d) {
    std::unique_lock<std::mutex> lock(wait_mutex);
    (void)wake.wait_for(lock, d, [this]() { return stopping.load(); });
  }

  /// Closes the client and serves no other.
  void Drop() {
    if (client) {
      client->Close();
      client.reset();
    }
    dropped = true;
  }

  /// Sends one message with the scripted faults; false when the client is gone.
  bool Send(std::vector<std::uint8_t> bytes) {
    const std::size_t index = sent.load();
    const IgtlServerFaults& f = options.faults;
    if (f.pause_at && (*f.pause_at == index) && !paused) {
      paused = true;
      WaitFor(f.pause);
    }
    if (f.corrupt_message && (*f.corrupt_message == index) && (bytes.size() > hw::kIgtlHeaderBytes)) {
      bytes[hw::kIgtlHeaderBytes] = static_cast<std::uint8_t>(bytes[hw::kIgtlHeaderBytes] ^ kCorruptBits);
    }
    if (!client || !client->Send(bytes, std::chrono::steady_clock::now() + kSendTimeout)) {
      client.reset();
      return false;
    }
    sent.store(index + 1U);
    if (f.drop_after && (sent.load() >= *f.drop_after)) {
      Drop();
      return false;
    }
    return true;
  }

  /// One tracker frame: its TRANSFORMs, its TDATA when asked for, a keep-alive now and then.
  void TrackerTick() {
    const hw::DeviceResult<hw::TrackerFrame> frame = options.tracker->ReadFrame(options.period);
    if (!frame) {
      if (frame.error().kind == hw::DeviceErrorKind::kDisconnected) {
        Drop();
      }
      return;
    }
    const std::uint64_t timestamp = ToTimestamp(frame->received);
    const ::igtl::TrackingDataMessage::Pointer tdata_message = ::igtl::TrackingDataMessage::New();
    tdata_message->SetDeviceName("Tracker");
    (void)tdata_message->SetTimeStamp(static_cast<unsigned>(timestamp >> kFractionBits),
                                      static_cast<unsigned>(timestamp & kFractionMask));
    for (const hw::ToolPose& tool : frame->tools) {
      const auto device = options.tool_devices.find(tool.name);
      if (!tool.visible || (device == options.tool_devices.end())) {
        continue;
      }
      const hw::DeviceResult<std::vector<std::uint8_t>> bytes =
          hw::EncodeIgtlTransform(device->second, tool.tracker_T_tool, timestamp);
      if (!bytes || !Send(*bytes)) {
        continue;  // a pose the protocol cannot carry (NaN) is not sent
      }
      ::igtl::TrackingDataElement::Pointer element = ::igtl::TrackingDataElement::New();
      (void)element->SetName(device->second.c_str());
      (void)element->SetType(::igtl::TrackingDataElement::TYPE_6D);
      ::igtl::Matrix4x4 m;
      ToMatrix(tool.tracker_T_tool, m);
      element->SetMatrix(m);
      (void)tdata_message->AddTrackingDataElement(element);
    }
    if (tdata && client) {
      (void)Send(Packed(*tdata_message));
    }
    ++frames;
    if ((options.status_every > 0U) && ((frames % options.status_every) == 0U)) {
      (void)Send(StatusMessage("", ::igtl::StatusMessage::STATUS_OK, "", "keep-alive"));
    }
  }

  /// One flange pose.
  void ArmTick() {
    const hw::DeviceResult<hw::FlangeSample> flange = options.arm->ReadFlange(options.period);
    if (!flange) {
      if (flange.error().kind == hw::DeviceErrorKind::kDisconnected) {
        Drop();
      }
      return;
    }
    const hw::DeviceResult<std::vector<std::uint8_t>> bytes =
        hw::EncodeIgtlTransform(options.flange, flange->base_T_flange, ToTimestamp(std::chrono::steady_clock::now()));
    if (bytes) {
      (void)Send(*bytes);
    }
  }

  /// A target from the client: the move, and a STATUS when it is refused.
  void Move(const Pose& base_T_target) {
    const hw::DeviceResult<void> moved = options.arm->MoveTo(base_T_target, options.move_timeout);
    moves.store(moves.load() + 1U);
    if (!moved) {
      const bool gone = moved.error().kind == hw::DeviceErrorKind::kDisconnected;
      (void)Send(StatusMessage(options.target, gone ? kStatusHardwareFailure : kStatusUnreachable,
                               gone ? "hardware failure" : "unreachable", moved.error().reason));
    }
  }

  /// What the client sent: STT_TDATA, and (arm) targets. A message that fails its checks is ignored.
  void ServeClientMessages() {
    for (std::size_t n = 0U; client && (n < kMaxClientMessagesPerTick); ++n) {
      const hw::DeviceResult<hw::igtl_detail::ReceivedMessage> r = client->Read(std::chrono::steady_clock::now());
      if (!r) {
        if (r.error().kind == hw::DeviceErrorKind::kDisconnected) {
          client.reset();
        }
        if (r.error().kind != hw::DeviceErrorKind::kProtocol) {
          return;
        }
        continue;
      }
      if (r->message.type == "STT_TDATA") {
        tdata = true;
      } else if ((options.role == IgtlServerRole::kArm) && (r->message.kind == hw::IgtlMessageKind::kTransform) &&
                 (r->message.device_name == options.target)) {
        Move(r->message.base_T_x);
      } else {
        // Nothing else is served.
      }
    }
  }

  /// The thread: clients one at a time, a tick every period, until stopped or max_run.
  void Run() {
    const auto end = std::chrono::steady_clock::now() + options.max_run;
    while (!stopping.load() && (std::chrono::steady_clock::now() < end)) {
      if (!client) {
        if (dropped) {
          WaitFor(options.period);
          continue;
        }
        hw::DeviceResult<std::unique_ptr<DeviceLink>> accepted = listener->Accept(kAcceptPoll);
        if (accepted) {
          client = std::make_unique<Stream>(std::move(*accepted),
                                            "client of " + hw::igtl_detail::HostPort(kLoopback, listener->Port()));
          tdata = false;
        }
        continue;
      }
      ServeClientMessages();
      if (!client) {
        continue;
      }
      if (options.role == IgtlServerRole::kTracker) {
        TrackerTick();
      } else {
        ArmTick();
      }
      WaitFor(options.period);
    }
  }
};

IgtlWorldServer::IgtlWorldServer(std::unique_ptr<State> state) : state_(std::move(state)) {}

IgtlWorldServer::~IgtlWorldServer() { Stop(); }

hw::DeviceResult<std::unique_ptr<IgtlWorldServer>> IgtlWorldServer::Start(IgtlServerOptions options) {
  // [impl->req~sim.igtl-server~1]
  const bool device =
      (options.role == IgtlServerRole::kTracker) ? (options.tracker != nullptr) : (options.arm != nullptr);
  bool names = hw::IgtlDeviceNameValid(options.flange) && hw::IgtlDeviceNameValid(options.target);
  for (const auto& [tool, name] : options.tool_devices) {
    names = names && hw::IgtlDeviceNameValid(name);
  }
  if (!device || !names || (options.period.count() <= 0)) {
    return tl::make_unexpected(hw::DeviceError{hw::DeviceErrorKind::kDevice,
                                               "OpenIGTLink server: no device for its role, a device name not 1 to 20 "
                                               "bytes of printable ASCII, or a period that is not positive"});
  }
  hw::DeviceResult<std::unique_ptr<TcpListener>> listener = TcpListener::Listen();
  if (!listener) {
    return tl::make_unexpected(
        hw::DeviceError{hw::DeviceErrorKind::kDevice, "OpenIGTLink server: " + listener.error().reason});
  }
  auto state = std::make_unique<State>();
  state->options = std::move(options);
  state->listener = std::move(*listener);
  State* running = state.get();
  std::unique_ptr<IgtlWorldServer> server(new IgtlWorldServer(std::move(state)));
  running->thread = std::thread([running]() { running->Run(); });
  return server;
}

std::uint16_t IgtlWorldServer::Port() const noexcept { return state_->listener->Port(); }

std::size_t IgtlWorldServer::MessagesSent() const noexcept { return state_->sent.load(); }

std::size_t IgtlWorldServer::MovesReceived() const noexcept { return state_->moves.load(); }

void IgtlWorldServer::Stop() noexcept {
  {
    const std::lock_guard<std::mutex> lock(state_->wait_mutex);
    state_->stopping.store(true);
  }
  state_->wake.notify_all();
  if (state_->thread.joinable()) {
    state_->thread.join();
  }
}

}  // namespace sawcal::sim
