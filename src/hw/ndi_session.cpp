#include "sawcal/hw/ndi_session.hpp"

#include <algorithm>
#include <chrono>
#include <set>
#include <thread>
#include <utility>

#include "ndi_reply.hpp"
#include "sawcal/hw/ndi_protocol.hpp"

namespace sawcal::hw {
namespace {

using ndireply::DeviceFail;

// Protocol facts of the set-up (ndi_session.hpp names the sources).

/// Longest set-up reply accepted: a PHSR reply of 255 handles is 2 + 255 × 5
/// characters and its trailer; far above it, a line that never ends.
constexpr std::size_t kMaxSetupReplyBytes = 4096U;
/// How long the break holds the line (the device needs 300 to 500 ms).
constexpr std::chrono::milliseconds kBreakDuration{400};
/// How long the device takes to switch its rate after answering COMM (ndicapi waits 100 ms).
constexpr std::chrono::milliseconds kCommSwitchWait{100};
/// The longest command text a failure names whole (PHRQ's, 19 characters); a PVWR line is
/// named by its handle, address and first data.
constexpr std::size_t kCommandNameChars = 19U;
/// COMM's settings after the baud code: 8 data bits, no parity, 1 stop bit, no handshake.
constexpr char kComm8N1NoHandshake[] = "0000";
/// PHRQ's port description: any device, system, wired or wireless port 1 ("*********1****"
/// asks for a passive, wireless tool handle: PLUS's UpdatePortHandle).
constexpr char kPhrqPassive[] = "PHRQ:*********1****";
/// PHSR's reply option for the handles waiting to be freed.
constexpr char kPhsrToBeFreed[] = "PHSR:01";
/// Hexadecimal digits of a port handle and of a PVWR address.
constexpr std::size_t kHandleHexDigits = 2U;
constexpr std::size_t kAddressHexDigits = 4U;
/// The COMM baud-rate codes (ndicapi.h, NDI_9600 … NDI_1228739; 'A' for 230400, ndicapi.cxx's ndiCOMMHelper).
struct BaudCode {
  std::uint32_t baud;
  char code;
};
constexpr BaudCode kBaudCodes[] = {{9600U, '0'},   {14400U, '1'},  {19200U, '2'},   {38400U, '3'}, {57600U, '4'},
                                   {115200U, '5'}, {921600U, '6'}, {1228739U, '7'}, {230400U, 'A'}};

/// The command as a failure names it: its first characters (a PVWR line's handle and address).
std::string CommandName(const std::string& command) {
  return (command.size() <= kCommandNameChars) ? command : command.substr(0U, kCommandNameChars) + "...";
}

/// `value` as `digits` upper-case hexadecimal digits.
std::string Hex(std::uint32_t value, std::size_t digits) {
  const std::string four = Crc16Text(static_cast<std::uint16_t>(value));
  return four.substr(kCrcHexDigits - digits);
}

/// Reads one set-up reply, up to and including its CR, by `deadline`; kProtocol if
/// bytes follow the CR or the reply grows past kMaxSetupReplyBytes.
DeviceResult<std::string> ReadTextReply(ByteTransport& link, std::chrono::steady_clock::time_point deadline) {
  return ndireply::ReadReply(link, deadline, ndireply::ReplyShape{kMaxSetupReplyBytes, false, true, "reply"});
}

/// The reason of a set-up reply the parsers refused (ndireply::RefusedReason).
std::string Refused(const ProtocolError& error) { return ndireply::RefusedReason("reply", error); }

/// A failure of `command`: its name, then the reason.
tl::unexpected<DeviceError> CommandFail(const std::string& command, const DeviceError& error) {
  return DeviceFail(error.kind, "NDI command " + CommandName(command) + ": " + error.reason);
}

/// The checks of the options before any traffic: a known baud (serial only), every ROM 1 to 1024 bytes, names unique.
DeviceResult<void> CheckOptions(const NdiSessionOptions& options, bool serial) {
  if (serial && (NdiBaudCode(options.baud) == '\0')) {
    return DeviceFail(DeviceErrorKind::kDevice,
                      "NDI set-up: " + std::to_string(options.baud) + " baud is not a rate of the COMM command");
  }
  std::set<std::string> names;
  for (const NdiToolRom& tool : options.tools) {
    if (tool.bytes.empty() || (tool.bytes.size() > kNdiMaxRomBytes)) {
      return DeviceFail(DeviceErrorKind::kDevice, "NDI set-up: tool '" + tool.name + "': a ROM of " +
                                                      std::to_string(tool.bytes.size()) + " bytes (1 to " +
                                                      std::to_string(kNdiMaxRomBytes) + " fit the virtual SROM)");
    }
    if (!names.insert(tool.name).second) {
      return DeviceFail(DeviceErrorKind::kDevice, "NDI set-up: tool '" + tool.name + "' named twice");
    }
  }
  return {};
}

}  // namespace

char NdiBaudCode(std::uint32_t baud) {
  for (const BaudCode& b : kBaudCodes) {
    if (b.baud == baud) {
      return b.code;
    }
  }
  return '\0';
}

DeviceResult<std::string> NdiCommand(ByteTransport& link, const std::string& command, Timeout timeout) {
  // [impl->req~hw.ndi-session~1]
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  const std::string framed = FramedText(command);
  const DeviceResult<void> sent = link.Write(std::vector<std::uint8_t>(framed.begin(), framed.end()), timeout);
  if (!sent) {
    return CommandFail(command, sent.error());
  }
  const DeviceResult<std::string> reply = ReadTextReply(link, deadline);
  if (!reply) {
    return CommandFail(command, reply.error());
  }
  ProtocolResult<std::string> payload = CheckTextReply(*reply);
  if (!payload) {
    return CommandFail(command, DeviceError{payload.error().kind, Refused(payload.error())});
  }
  return std::move(*payload);
}

std::vector<std::string> NdiRomWriteCommands(std::uint8_t handle, const std::vector<std::uint8_t>& rom) {
  std::vector<std::string> out;
  for (std::size_t at = 0U; at < rom.size(); at += kNdiRomChunkBytes) {
    std::string line = "PVWR:" + Hex(handle, kHandleHexDigits) + Hex(static_cast<std::uint32_t>(at), kAddressHexDigits);
    for (std::size_t i = 0U; i < kNdiRomChunkBytes; ++i) {
      const std::uint8_t byte = (at + i < rom.size()) ? rom[at + i] : std::uint8_t{0U};
      line += Hex(byte, kHandleHexDigits);
    }
    out.push_back(line);
  }
  return out;
}

NdiSession::NdiSession(ByteTransport& link, SerialLine* serial, Timeout reply)
    : link_(link), serial_(serial), reply_(reply) {}

NdiSession::~NdiSession() {
  if (!stopped_) {
    (void)Stop();
  }
}

DeviceResult<void> NdiSession::Okay(const std::string& command, Timeout timeout) {
  const DeviceResult<std::string> payload = NdiCommand(link_, command, timeout);
  if (!payload) {
    return tl::make_unexpected(payload.error());
  }
  const ProtocolResult<void> okay = ParseOkay(*payload);
  if (!okay) {
    return DeviceFail(DeviceErrorKind::kProtocol, "NDI command " + CommandName(command) + ": " + Refused(okay.error()));
  }
  return {};
}

DeviceResult<void> NdiSession::Open(Timeout first_reply, std::uint32_t baud) {
  if (serial_ != nullptr) {
    const auto step = [](const DeviceResult<void>& r, const char* what) -> DeviceResult<void> {
      if (!r) {
        return DeviceFail(r.error().kind, std::string("NDI set-up: ") + what + ": " + r.error().reason);
      }
      return {};
    };
    DeviceResult<void> r = step(serial_->SetBaud(kNdiPowerUpBaud), "line to 9600 baud");
    r = r ? step(serial_->DiscardInput(), "discarding input") : r;
    r = r ? step(serial_->SendBreak(kBreakDuration), "serial break") : r;
    if (!r) {
      return r;
    }
    const DeviceResult<std::string> reset = ReadTextReply(link_, std::chrono::steady_clock::now() + first_reply);
    if (!reset && (reset.error().kind != DeviceErrorKind::kTimeout)) {
      return DeviceFail(reset.error().kind, "NDI set-up: RESET after the break: " + reset.error().reason);
    }
    if (reset) {
      const ProtocolResult<std::string> payload = CheckTextReply(*reset);
      if (!payload || (*payload != "RESET")) {
        return DeviceFail(DeviceErrorKind::kProtocol, "NDI set-up: the device did not answer the break with RESET");
      }
    }
  }
  DeviceResult<void> init = Okay("INIT:", first_reply);
  if (!init || (serial_ == nullptr)) {
    return init;
  }
  DeviceResult<void> comm = Okay(std::string("COMM:") + NdiBaudCode(baud) + kComm8N1NoHandshake, reply_);
  if (!comm) {
    return comm;
  }
  comm_set_ = true;
  std::this_thread::sleep_for(kCommSwitchWait);
  const DeviceResult<void> rate = serial_->SetBaud(baud);
  if (!rate) {
    return DeviceFail(rate.error().kind,
                      "NDI set-up: host line to " + std::to_string(baud) + " baud after COMM: " + rate.error().reason);
  }
  return {};
}

DeviceResult<void> NdiSession::FreeStaleHandles() {
  const DeviceResult<std::string> payload = NdiCommand(link_, kPhsrToBeFreed, reply_);
  if (!payload) {
    return tl::make_unexpected(payload.error());
  }
  const ProtocolResult<std::vector<NdiHandleStatus>> stale = ParsePhsrReply(*payload);
  if (!stale) {
    return DeviceFail(DeviceErrorKind::kProtocol,
                      std::string("NDI command ") + kPhsrToBeFreed + ": " + Refused(stale.error()));
  }
  for (const NdiHandleStatus& h : *stale) {
    DeviceResult<void> freed = Okay("PHF:" + Hex(h.handle, kHandleHexDigits), reply_);
    if (!freed) {
      return freed;
    }
  }
  return {};
}

DeviceResult<void> NdiSession::LoadTool(const NdiToolRom& tool) {
  const DeviceResult<std::string> payload = NdiCommand(link_, kPhrqPassive, reply_);
  if (!payload) {
    return DeviceFail(payload.error().kind, "tool '" + tool.name + "': " + payload.error().reason);
  }
  const ProtocolResult<std::uint8_t> handle = ParseHandleReply(*payload);
  if (!handle) {
    return DeviceFail(DeviceErrorKind::kProtocol,
                      "tool '" + tool.name + "': NDI command " + kPhrqPassive + ": " + Refused(handle.error()));
  }
  if (handles_.count(*handle) != 0U) {
    return DeviceFail(DeviceErrorKind::kProtocol, "tool '" + tool.name + "': NDI command " + kPhrqPassive +
                                                      ": handle " + Hex(*handle, kHandleHexDigits) + " given twice");
  }
  handles_[*handle] = tool.name;
  const std::string hh = Hex(*handle, kHandleHexDigits);
  std::vector<std::string> steps = NdiRomWriteCommands(*handle, tool.bytes);
  steps.push_back("PINIT:" + hh);
  steps.push_back("PENA:" + hh + "D");
  for (const std::string& command : steps) {
    const DeviceResult<void> okay = Okay(command, reply_);
    if (!okay) {
      return DeviceFail(okay.error().kind, "tool '" + tool.name + "': " + okay.error().reason);
    }
  }
  return {};
}

DeviceResult<std::unique_ptr<NdiSession>> NdiSession::Start(ByteTransport& link, SerialLine* serial,
                                                            const NdiSessionOptions& options) {
  // [impl->req~hw.ndi-session~1]
  const DeviceResult<void> checked = CheckOptions(options, serial != nullptr);
  if (!checked) {
    return tl::make_unexpected(checked.error());
  }
  std::unique_ptr<NdiSession> session(new NdiSession(link, serial, options.reply));
  DeviceResult<void> r = session->Open(options.first_reply, options.baud);
  r = r ? session->FreeStaleHandles() : r;
  for (std::size_t i = 0U; r && (i < options.tools.size()); ++i) {
    r = session->LoadTool(options.tools[i]);
  }
  if (r) {
    r = session->Okay("TSTART:", options.reply);
    session->tracking_ = r.has_value();
  }
  if (!r) {
    if (r.error().kind == DeviceErrorKind::kDevice) {
      (void)session->Stop();  // the link answers: undo what was loaded, best effort
    } else {
      session->stopped_ = true;  // the line's state is unknown: send nothing more
    }
    return tl::make_unexpected(r.error());
  }
  return session;
}

DeviceResult<void> NdiSession::Stop() {
  // [impl->req~hw.ndi-session~1]
  if (stopped_) {
    return {};
  }
  stopped_ = true;
  DeviceResult<void> first;
  const auto keep = [&first](const DeviceResult<void>& r) {
    if (first && !r) {
      first = r;
    }
  };
  if (tracking_) {
    keep(Okay("TSTOP:", reply_));
    tracking_ = false;
  }
  for (const auto& entry : handles_) {
    keep(Okay("PHF:" + Hex(entry.first, kHandleHexDigits), reply_));
  }
  if ((serial_ != nullptr) && comm_set_) {
    keep(Okay("COMM:00000", reply_));
    std::this_thread::sleep_for(kCommSwitchWait);
    const DeviceResult<void> rate = serial_->SetBaud(kNdiPowerUpBaud);
    keep(rate ? rate : DeviceFail(rate.error().kind, "NDI tear-down: host line to 9600 baud: " + rate.error().reason));
    comm_set_ = false;
  }
  return first;
}

}  // namespace sawcal::hw
