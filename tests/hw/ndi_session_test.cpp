// Tests of the NDI set-up replies (hw/ndi_protocol.hpp) and of the session's
// set-up and tear-down (hw/ndi_session.hpp) against a scripted device: a
// ByteTransport that answers each command line with the reply its script gives
// (by default OKAY), records every line, and can stay silent.
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <deque>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include "sawcal/hw/ndi_protocol.hpp"
#include "sawcal/hw/ndi_session.hpp"
#include "support/test_support.hpp"

namespace sawcal::hw {
namespace {

using test::Trace;

/// A device that answers each whole command line (up to CR) with `answer(line)`
/// framed with its CRC; an answer of "" is silence. Records every line written.
class ScriptedDevice final : public ByteTransport {
 public:
  std::function<std::string(const std::string&)> answer = [](const std::string&) { return std::string("OKAY"); };
  std::vector<std::string> lines;
  std::string raw_reply;  ///< when set, sent once as is (not framed) instead of the next answer
  std::size_t chunk{3U};  ///< the most bytes one Read returns
  bool trickle{false};    ///< with nothing to send, a Read waits 10 ms and returns one 'X' (a line that never ends)

  DeviceResult<void> Write(const std::vector<std::uint8_t>& bytes, Timeout /*timeout*/) override {
    const std::string line(bytes.begin(), bytes.end());
    lines.push_back(line);
    if (!raw_reply.empty()) {
      pending_.insert(pending_.end(), raw_reply.begin(), raw_reply.end());
      raw_reply.clear();
      return {};
    }
    // The text before the CRC and CR.
    const std::string text = line.substr(0U, line.size() - 5U);
    const std::string reply = answer(text);
    if (!reply.empty()) {
      const std::string framed = FramedText(reply);
      pending_.insert(pending_.end(), framed.begin(), framed.end());
    }
    return {};
  }
  DeviceResult<std::vector<std::uint8_t>> Read(std::size_t max_bytes, Timeout /*timeout*/) override {
    if (pending_.empty() && trickle) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
      return std::vector<std::uint8_t>{'X'};
    }
    if (pending_.empty()) {
      return tl::make_unexpected(DeviceError{DeviceErrorKind::kTimeout, "no bytes"});
    }
    const std::size_t n = std::min<std::size_t>({chunk, max_bytes, pending_.size()});
    std::vector<std::uint8_t> out(pending_.begin(), pending_.begin() + static_cast<std::ptrdiff_t>(n));
    pending_.erase(pending_.begin(), pending_.begin() + static_cast<std::ptrdiff_t>(n));
    return out;
  }
  /// Queues bytes as if the device had sent them unasked (RESET after a break).
  void Unasked(const std::string& framed) { pending_.insert(pending_.end(), framed.begin(), framed.end()); }
  /// The command texts (without CRC and CR).
  std::vector<std::string> Texts() const {
    std::vector<std::string> out;
    for (const std::string& l : lines) {
      out.push_back(l.substr(0U, l.size() - 5U));
    }
    return out;
  }

 private:
  std::deque<std::uint8_t> pending_;
};

/// A serial line that records its calls; its break makes `device` send `break_answer` (or
/// nothing); each call can be made to fail with `failure_kind`.
class FakeSerial final : public SerialLine {
 public:
  explicit FakeSerial(ScriptedDevice& device) : device_(device) {}
  std::vector<std::uint32_t> rates;
  std::vector<std::chrono::milliseconds> breaks;
  bool answers_break{true};
  std::string break_answer = FramedText("RESET");
  std::size_t fail_set_baud_call{SIZE_MAX};  ///< this SetBaud call (0-based) fails
  bool fail_discard{false};
  bool fail_break{false};
  DeviceErrorKind failure_kind{DeviceErrorKind::kDisconnected};
  DeviceResult<void> SetBaud(std::uint32_t baud) override {
    rates.push_back(baud);
    return (rates.size() - 1U == fail_set_baud_call) ? Failure("set baud") : DeviceResult<void>{};
  }
  DeviceResult<void> SendBreak(std::chrono::milliseconds duration) override {
    breaks.push_back(duration);
    if (fail_break) {
      return Failure("send break");
    }
    if (answers_break) {
      device_.Unasked(break_answer);
    }
    return {};
  }
  DeviceResult<void> DiscardInput() override { return fail_discard ? Failure("discard") : DeviceResult<void>{}; }

 private:
  tl::unexpected<DeviceError> Failure(const std::string& what) const {
    return tl::make_unexpected(DeviceError{failure_kind, "/dev/ttyFAKE: " + what + " failed"});
  }
  ScriptedDevice& device_;
};

/// The usual answers of a device with no stale handles that gives handles 01, 02, … to PHRQ.
std::function<std::string(const std::string&)> HappyDevice(int& next_handle) {
  return [&next_handle](const std::string& text) -> std::string {
    if (text.rfind("PHSR:", 0) == 0) {
      return "00";
    }
    if (text.rfind("PHRQ:", 0) == 0) {
      const char digits[] = "0123456789ABCDEF";
      ++next_handle;
      return std::string("0") + digits[next_handle];
    }
    return "OKAY";
  };
}

NdiSessionOptions TwoTools() {
  NdiSessionOptions o;
  o.tools.push_back({"marker", std::vector<std::uint8_t>(100, 0xA5)});
  o.tools.push_back({"probe", {0x01, 0x02, 0x03}});
  o.first_reply = Timeout{200};
  o.reply = Timeout{200};
  return o;
}

// [utest->req~hw.ndi-setup-replies~1]
TEST(NdiSetupRepliesTest, GivenOkayAndResetReplies_WhenChecked_ThenTheirPayloadsAndPublishedCrcs) {
  Trace("req~hw.ndi-setup-replies~1");
  // OKAYA896 and RESETBE6F as ndicapi's serial probe compares them.
  EXPECT_EQ(FramedText("OKAY"), "OKAYA896\r");
  EXPECT_EQ(FramedText("RESET"), "RESETBE6F\r");
  EXPECT_EQ(FramedText("INIT:"), "INIT:E3A5\r");
  const ProtocolResult<std::string> okay = CheckTextReply("OKAYA896\r");
  ASSERT_TRUE(okay.has_value()) << okay.error().reason;
  EXPECT_EQ(*okay, "OKAY");
  EXPECT_TRUE(ParseOkay(*okay).has_value());
  EXPECT_EQ(*CheckTextReply("RESETBE6F\r"), "RESET");
  const ProtocolResult<void> not_okay = ParseOkay("OKAX");
  ASSERT_FALSE(not_okay.has_value());
  EXPECT_EQ(not_okay.error().offset, 3U);
}

// [utest->req~hw.ndi-setup-replies~1]
TEST(NdiSetupRepliesTest, GivenBadFrames_WhenChecked_ThenRefusedWithOffsetAndReason) {
  Trace("req~hw.ndi-setup-replies~1");
  const ProtocolResult<std::string> crc = CheckTextReply("OKAYA897\r");
  ASSERT_FALSE(crc.has_value());
  EXPECT_EQ(crc.error().kind, DeviceErrorKind::kProtocol);
  EXPECT_EQ(crc.error().offset, 4U);
  EXPECT_NE(crc.error().reason.find("CRC mismatch"), std::string::npos);
  EXPECT_FALSE(CheckTextReply("OKAYA896").has_value());  // no CR
  EXPECT_FALSE(CheckTextReply("").has_value());
  const ProtocolResult<std::string> control = CheckTextReply(FramedText(std::string("OK\x01Y", 4)));
  ASSERT_FALSE(control.has_value());
  EXPECT_EQ(control.error().offset, 2U);
}

// [utest->req~hw.ndi-setup-replies~1]
TEST(NdiSetupRepliesTest, GivenErrorReplies_WhenChecked_ThenKindDeviceWithTheMeaning) {
  Trace("req~hw.ndi-setup-replies~1");
  const ProtocolResult<std::string> e = CheckTextReply(FramedText("ERROR0D"));
  ASSERT_FALSE(e.has_value());
  EXPECT_EQ(e.error().kind, DeviceErrorKind::kDevice);
  EXPECT_NE(e.error().reason.find("ERROR0D"), std::string::npos);
  EXPECT_NE(e.error().reason.find("no tool assigned"), std::string::npos);
  EXPECT_EQ(NdiErrorMeaning(0x01U), "invalid command");
  EXPECT_EQ(NdiErrorMeaning(0x04U), "invalid CRC calculated for the command");
  EXPECT_EQ(NdiErrorMeaning(0x0CU), "command invalid in the current mode");
  EXPECT_EQ(NdiErrorMeaning(0x42U), "device not present");
  EXPECT_EQ(NdiErrorMeaning(0xF1U), "too much environmental infrared");
  EXPECT_EQ(NdiErrorMeaning(0x26U), "device error code 26");  // reserved in ndicapi.h
  EXPECT_EQ(NdiErrorMeaning(0x99U), "device error code 99");
  // A malformed error reply is a protocol error, not a device's.
  const ProtocolResult<std::string> bad = CheckTextReply(FramedText("ERRORZZ"));
  ASSERT_FALSE(bad.has_value());
  EXPECT_EQ(bad.error().kind, DeviceErrorKind::kProtocol);
  EXPECT_EQ(bad.error().offset, 5U);
  EXPECT_FALSE(CheckTextReply(FramedText("ERROR0D1")).has_value());
}

// [utest->req~hw.ndi-setup-replies~1]
TEST(NdiSetupRepliesTest, GivenPhsrAndPhrqPayloads_WhenParsed_ThenExactLengthsOnly) {
  Trace("req~hw.ndi-setup-replies~1");
  const ProtocolResult<std::vector<NdiHandleStatus>> two = ParsePhsrReply("020A0310B001");
  ASSERT_TRUE(two.has_value()) << two.error().reason;
  ASSERT_EQ(two->size(), 2U);
  EXPECT_EQ((*two)[0].handle, 0x0AU);
  EXPECT_EQ((*two)[0].status, 0x031U);
  EXPECT_EQ((*two)[1].handle, 0x0BU);
  EXPECT_EQ((*two)[1].status, 0x001U);
  EXPECT_TRUE(ParsePhsrReply("00")->empty());
  // One character short, one too many, a count that promises more, a bad digit.
  EXPECT_EQ(ParsePhsrReply("020A0310B00").error().offset, 11U);
  EXPECT_FALSE(ParsePhsrReply("020A0310B0011").has_value());
  EXPECT_FALSE(ParsePhsrReply("030A0310B001").has_value());
  EXPECT_EQ(ParsePhsrReply("010G031").error().offset, 3U);
  EXPECT_FALSE(ParsePhsrReply("").has_value());
  EXPECT_EQ(*ParseHandleReply("0A"), 0x0AU);
  EXPECT_FALSE(ParseHandleReply("0").has_value());
  EXPECT_FALSE(ParseHandleReply("0A0").has_value());
  EXPECT_FALSE(ParseHandleReply("00").has_value());
  EXPECT_FALSE(ParseHandleReply("X1").has_value());
}

// [utest->req~hw.ndi-session~1]
TEST(NdiSessionTest, GivenATcpDevice_WhenStartingAndStopping_ThenTheDocumentedCommandsInOrder) {
  Trace("req~hw.ndi-session~1");
  ScriptedDevice device;
  int next = 0;
  device.answer = HappyDevice(next);
  DeviceResult<std::unique_ptr<NdiSession>> session = NdiSession::Start(device, nullptr, TwoTools());
  ASSERT_TRUE(session.has_value()) << session.error().reason;
  const std::map<std::uint8_t, std::string> expected_handles = {{1U, "marker"}, {2U, "probe"}};
  EXPECT_EQ((*session)->Handles(), expected_handles);
  EXPECT_EQ((*session)->Serial(), "not queried");
  // The PVWR lines of the marker's 100 bytes of A5, computed here: two chunks, the second
  // 36 bytes of A5 and 28 of zeros.
  std::string first = "PVWR:010000";
  std::string second = "PVWR:010040";
  for (int i = 0; i < 64; ++i) {
    first += "A5";
    second += (i < 36) ? "A5" : "00";
  }
  const std::vector<std::string> start = {"INIT:",
                                          "PHSR:01",
                                          "PHRQ:*********1****",
                                          first,
                                          second,
                                          "PINIT:01",
                                          "PENA:01D",
                                          "PHRQ:*********1****",
                                          "PVWR:020000010203" + std::string(122, '0'),
                                          "PINIT:02",
                                          "PENA:02D",
                                          "TSTART:"};
  EXPECT_EQ(device.Texts(), start);
  // Each line is framed with its CRC (an independent check of one: INIT:E3A5, ndicapi's probe).
  EXPECT_EQ(device.lines[0], "INIT:E3A5\r");
  ASSERT_TRUE((*session)->Stop().has_value());
  const std::vector<std::string> stop = {"TSTOP:", "PHF:01", "PHF:02"};
  const std::vector<std::string> texts = device.Texts();
  ASSERT_EQ(texts.size(), 15U);
  EXPECT_EQ(std::vector<std::string>(texts.begin() + 12, texts.end()), stop);
  ASSERT_TRUE((*session)->Stop().has_value());  // idempotent: nothing more sent
  EXPECT_EQ(device.lines.size(), 15U);
  session->reset();
  EXPECT_EQ(device.lines.size(), 15U);  // the destructor sends nothing after Stop
}

// [utest->req~hw.ndi-session~1]
TEST(NdiSessionTest, GivenStaleHandles_WhenStarting_ThenEachIsFreedFirst) {
  Trace("req~hw.ndi-session~1");
  ScriptedDevice device;
  int next = 4;
  const auto happy = HappyDevice(next);
  device.answer = [&happy](const std::string& text) { return (text == "PHSR:01") ? "020300104001" : happy(text); };
  NdiSessionOptions o = TwoTools();
  o.tools.resize(1U);
  const DeviceResult<std::unique_ptr<NdiSession>> session = NdiSession::Start(device, nullptr, o);
  ASSERT_TRUE(session.has_value()) << session.error().reason;
  const std::vector<std::string> texts = device.Texts();
  ASSERT_GE(texts.size(), 5U);
  EXPECT_EQ(texts[2], "PHF:03");
  EXPECT_EQ(texts[3], "PHF:04");
  EXPECT_EQ(texts[4], "PHRQ:*********1****");
  EXPECT_EQ((*session)->Handles().begin()->first, 5U);
}

// [utest->req~hw.ndi-session~1]
TEST(NdiSessionTest, GivenASerialLine_WhenStartingAndStopping_ThenBreakCommAndTheHostRates) {
  Trace("req~hw.ndi-session~1");
  ScriptedDevice device;
  int next = 0;
  device.answer = HappyDevice(next);
  FakeSerial serial(device);
  NdiSessionOptions o = TwoTools();
  o.baud = 230400U;
  DeviceResult<std::unique_ptr<NdiSession>> session = NdiSession::Start(device, &serial, o);
  ASSERT_TRUE(session.has_value()) << session.error().reason;
  ASSERT_EQ(serial.breaks.size(), 1U);
  EXPECT_GE(serial.breaks[0].count(), 300);
  EXPECT_LE(serial.breaks[0].count(), 500);
  ASSERT_GE(device.Texts().size(), 2U);
  EXPECT_EQ(device.Texts()[0], "INIT:");
  EXPECT_EQ(device.Texts()[1], "COMM:A0000");
  EXPECT_EQ(serial.rates, (std::vector<std::uint32_t>{9600U, 230400U}));
  ASSERT_TRUE((*session)->Stop().has_value());
  EXPECT_EQ(device.Texts().back(), "COMM:00000");
  EXPECT_EQ(serial.rates.back(), 9600U);
}

// [utest->req~hw.ndi-session~1]
TEST(NdiSessionTest, GivenALineWithoutBreak_WhenStarting_ThenNoResetIsAcceptedAndInitFollows) {
  Trace("req~hw.ndi-session~1");
  ScriptedDevice device;
  int next = 0;
  device.answer = HappyDevice(next);
  FakeSerial serial(device);
  serial.answers_break = false;  // a pty: the break never reaches the device
  DeviceResult<std::unique_ptr<NdiSession>> session = NdiSession::Start(device, &serial, TwoTools());
  ASSERT_TRUE(session.has_value()) << session.error().reason;
  EXPECT_EQ(device.Texts()[0], "INIT:");
  EXPECT_EQ(device.Texts()[1], "COMM:50000");
}

// [utest->req~hw.ndi-session~1]
TEST(NdiSessionTest, GivenAnErrorAtEachStep_WhenStarting_ThenTheCommandIsNamedAndLoadedHandlesFreed) {
  Trace("req~hw.ndi-session~1");
  for (const std::string& step :
       std::vector<std::string>{"INIT:", "PHSR:01", "PHRQ:", "PVWR:010040", "PINIT:02", "PENA:01", "TSTART:"}) {
    ScriptedDevice device;
    int next = 0;
    const auto happy = HappyDevice(next);
    device.answer = [&](const std::string& text) { return (text.rfind(step, 0) == 0) ? "ERROR0D" : happy(text); };
    const DeviceResult<std::unique_ptr<NdiSession>> session = NdiSession::Start(device, nullptr, TwoTools());
    ASSERT_FALSE(session.has_value()) << step;
    EXPECT_EQ(session.error().kind, DeviceErrorKind::kDevice) << step;
    EXPECT_NE(session.error().reason.find("NDI command " + step.substr(0U, 5U)), std::string::npos)
        << session.error().reason;
    EXPECT_NE(session.error().reason.find(": device replied ERROR0D (no tool assigned"), std::string::npos)
        << session.error().reason;
    EXPECT_EQ(session.error().reason.find("reply byte"), std::string::npos) << session.error().reason;
    // What was allocated is freed again; tracking never started, so no TSTOP.
    const std::vector<std::string> texts = device.Texts();
    EXPECT_EQ(std::count(texts.begin(), texts.end(), "TSTOP:"), 0) << step;
    const std::ptrdiff_t freed =
        std::count_if(texts.begin(), texts.end(), [](const std::string& t) { return t.rfind("PHF:", 0) == 0; });
    EXPECT_EQ(freed, static_cast<std::ptrdiff_t>(next)) << step;
  }
}

// [utest->req~hw.ndi-session~1]
TEST(NdiSessionTest, GivenASilentOrGarbledDevice_WhenStarting_ThenTimeoutOrProtocolAndNothingMoreSent) {
  Trace("req~hw.ndi-session~1");
  ScriptedDevice silent;
  silent.answer = [](const std::string&) { return std::string(); };
  const DeviceResult<std::unique_ptr<NdiSession>> none = NdiSession::Start(silent, nullptr, TwoTools());
  ASSERT_FALSE(none.has_value());
  EXPECT_EQ(none.error().kind, DeviceErrorKind::kTimeout);
  EXPECT_NE(none.error().reason.find("NDI command INIT:"), std::string::npos) << none.error().reason;
  EXPECT_EQ(silent.lines.size(), 1U);

  ScriptedDevice garbled;
  garbled.raw_reply = "OKAYA897\r";
  const DeviceResult<std::unique_ptr<NdiSession>> bad = NdiSession::Start(garbled, nullptr, TwoTools());
  ASSERT_FALSE(bad.has_value());
  EXPECT_EQ(bad.error().kind, DeviceErrorKind::kProtocol);
  EXPECT_NE(bad.error().reason.find("CRC mismatch"), std::string::npos) << bad.error().reason;
  EXPECT_EQ(garbled.lines.size(), 1U);

  ScriptedDevice two_replies;
  two_replies.raw_reply = "OKAYA896\rOKAYA896\r";
  const DeviceResult<std::unique_ptr<NdiSession>> extra = NdiSession::Start(two_replies, nullptr, TwoTools());
  ASSERT_FALSE(extra.has_value());
  EXPECT_EQ(extra.error().kind, DeviceErrorKind::kProtocol);

  ScriptedDevice not_okay;
  not_okay.answer = [](const std::string&) { return std::string("READY"); };
  const DeviceResult<std::unique_ptr<NdiSession>> word = NdiSession::Start(not_okay, nullptr, TwoTools());
  ASSERT_FALSE(word.has_value());
  EXPECT_NE(word.error().reason.find("expected OKAY"), std::string::npos) << word.error().reason;
}

// [utest->req~hw.ndi-session~1]
TEST(NdiSessionTest, GivenBadOptions_WhenStarting_ThenRefusedWithTheToolBeforeAnyTraffic) {
  Trace("req~hw.ndi-session~1");
  ScriptedDevice device;
  NdiSessionOptions empty = TwoTools();
  empty.tools[1].bytes.clear();
  const auto e = NdiSession::Start(device, nullptr, empty);
  ASSERT_FALSE(e.has_value());
  EXPECT_NE(e.error().reason.find("'probe'"), std::string::npos) << e.error().reason;
  NdiSessionOptions big = TwoTools();
  big.tools[0].bytes.assign(1025U, 1U);
  const auto b = NdiSession::Start(device, nullptr, big);
  ASSERT_FALSE(b.has_value());
  EXPECT_NE(b.error().reason.find("'marker'"), std::string::npos) << b.error().reason;
  EXPECT_NE(b.error().reason.find("1025"), std::string::npos);
  NdiSessionOptions twice = TwoTools();
  twice.tools[1].name = "marker";
  EXPECT_FALSE(NdiSession::Start(device, nullptr, twice).has_value());
  ScriptedDevice line;
  FakeSerial serial(line);
  NdiSessionOptions rate = TwoTools();
  rate.baud = 12345U;
  EXPECT_FALSE(NdiSession::Start(line, &serial, rate).has_value());
  EXPECT_TRUE(device.lines.empty());
  EXPECT_TRUE(line.lines.empty());
  EXPECT_TRUE(serial.breaks.empty());
  // The largest ROM fits: sixteen chunks.
  EXPECT_EQ(NdiRomWriteCommands(1U, std::vector<std::uint8_t>(1024U, 7U)).size(), 16U);
  EXPECT_EQ(NdiRomWriteCommands(1U, std::vector<std::uint8_t>(64U, 7U)).size(), 1U);
  EXPECT_EQ(NdiRomWriteCommands(1U, std::vector<std::uint8_t>(65U, 7U)).size(), 2U);
}

// [utest->req~hw.ndi-session~1]
TEST(NdiSessionTest, GivenATearDownStepFails_WhenStopping_ThenTheOthersAreStillSentAndTheFirstFailureReturned) {
  Trace("req~hw.ndi-session~1");
  ScriptedDevice device;
  int next = 0;
  const auto happy = HappyDevice(next);
  bool fail_tstop = false;
  device.answer = [&](const std::string& text) { return (fail_tstop && text == "TSTOP:") ? "ERROR11" : happy(text); };
  FakeSerial serial(device);
  DeviceResult<std::unique_ptr<NdiSession>> session = NdiSession::Start(device, &serial, TwoTools());
  ASSERT_TRUE(session.has_value()) << session.error().reason;
  fail_tstop = true;
  const DeviceResult<void> stopped = (*session)->Stop();
  ASSERT_FALSE(stopped.has_value());
  EXPECT_NE(stopped.error().reason.find("TSTOP:"), std::string::npos) << stopped.error().reason;
  EXPECT_NE(stopped.error().reason.find("unable to stop tracking"), std::string::npos);
  const std::vector<std::string> texts = device.Texts();
  EXPECT_EQ(std::vector<std::string>(texts.end() - 3, texts.end()),
            (std::vector<std::string>{"PHF:01", "PHF:02", "COMM:00000"}));
}

// [utest->req~hw.ndi-session~1]
TEST(NdiSessionTest, GivenAStartedSession_WhenDestroyedWithoutStop_ThenItTearsDown) {
  Trace("req~hw.ndi-session~1");
  ScriptedDevice device;
  int next = 0;
  device.answer = HappyDevice(next);
  {
    const DeviceResult<std::unique_ptr<NdiSession>> session = NdiSession::Start(device, nullptr, TwoTools());
    ASSERT_TRUE(session.has_value()) << session.error().reason;
  }
  EXPECT_EQ(device.Texts().back(), "PHF:02");
  EXPECT_EQ(device.Texts()[device.Texts().size() - 3U], "TSTOP:");
}

// [utest->req~hw.ndi-protocol~1]
TEST(NdiSetupRepliesTest, GivenAnOffsetBeyondTheText_WhenParsingHex_ThenRefusedAsEndingEarly) {
  Trace("req~hw.ndi-protocol~1");
  const ProtocolResult<std::uint32_t> beyond = ParseHex("AB", 3U, 1U, "field");
  ASSERT_FALSE(beyond.has_value());
  EXPECT_EQ(beyond.error().offset, 3U);
  EXPECT_NE(beyond.error().reason.find("field: reply ends early"), std::string::npos) << beyond.error().reason;
  EXPECT_EQ(*ParseHex("AB", 2U, 0U, "field"), 0U);  // no digits asked at the end: nothing to read
  EXPECT_EQ(*ParseHex("xAb", 1U, 2U, "field"), 0xABU);
}

// [utest->req~hw.ndi-setup-replies~1]
TEST(NdiSetupRepliesTest, GivenOkayShortOrLongAndABadPhsrStatus_WhenParsed_ThenTheOffsetOfTheFault) {
  Trace("req~hw.ndi-setup-replies~1");
  const ProtocolResult<void> shorter = ParseOkay("OKA");
  ASSERT_FALSE(shorter.has_value());
  EXPECT_EQ(shorter.error().offset, 3U);
  const ProtocolResult<void> longer = ParseOkay("OKAYX");
  ASSERT_FALSE(longer.has_value());
  EXPECT_EQ(longer.error().offset, 4U);
  EXPECT_NE(longer.error().reason.find("expected OKAY"), std::string::npos);
  // Count 01, handle 0A, then a status with a bad digit at offset 5.
  const ProtocolResult<std::vector<NdiHandleStatus>> status = ParsePhsrReply("010A0G1");
  ASSERT_FALSE(status.has_value());
  EXPECT_EQ(status.error().offset, 5U);
  EXPECT_NE(status.error().reason.find("status"), std::string::npos) << status.error().reason;
}

// [utest->req~hw.ndi-session~1]
TEST(NdiSessionTest, GivenRepliesThatNeverEndOrRunOn_WhenStarting_ThenTimeoutOrProtocolNamingInit) {
  Trace("req~hw.ndi-session~1");
  // A line that keeps sending bytes without a CR: the deadline ends the read.
  ScriptedDevice trickling;
  trickling.answer = [](const std::string&) { return std::string(); };
  trickling.trickle = true;
  const auto t0 = std::chrono::steady_clock::now();
  const DeviceResult<std::unique_ptr<NdiSession>> slow = NdiSession::Start(trickling, nullptr, TwoTools());
  ASSERT_FALSE(slow.has_value());
  EXPECT_GE(std::chrono::steady_clock::now() - t0, std::chrono::milliseconds(200));
  EXPECT_EQ(slow.error().kind, DeviceErrorKind::kTimeout);
  EXPECT_NE(slow.error().reason.find("NDI command INIT:: reply incomplete after the timeout ("), std::string::npos)
      << slow.error().reason;
  EXPECT_EQ(slow.error().reason.find("(0 bytes received)"), std::string::npos) << slow.error().reason;
  EXPECT_EQ(trickling.lines.size(), 1U);

  // More than 4096 bytes without a CR.
  ScriptedDevice endless;
  endless.raw_reply = std::string(5000U, 'A');
  const DeviceResult<std::unique_ptr<NdiSession>> long_reply = NdiSession::Start(endless, nullptr, TwoTools());
  ASSERT_FALSE(long_reply.has_value());
  EXPECT_EQ(long_reply.error().kind, DeviceErrorKind::kProtocol);
  EXPECT_NE(long_reply.error().reason.find("NDI command INIT:: reply longer than 4096 bytes without an end"),
            std::string::npos)
      << long_reply.error().reason;
  EXPECT_EQ(endless.lines.size(), 1U);

  // Bytes after the CR in the same read.
  ScriptedDevice run_on;
  run_on.chunk = 64U;
  run_on.raw_reply = "OKAYA896\rOK";
  const DeviceResult<std::unique_ptr<NdiSession>> after = NdiSession::Start(run_on, nullptr, TwoTools());
  ASSERT_FALSE(after.has_value());
  EXPECT_EQ(after.error().kind, DeviceErrorKind::kProtocol);
  EXPECT_NE(after.error().reason.find("NDI command INIT:: bytes after the reply's CR (byte 9)"), std::string::npos)
      << after.error().reason;
  EXPECT_EQ(run_on.lines.size(), 1U);
}

// [utest->req~hw.ndi-session~1]
TEST(NdiSessionTest, GivenASerialLineStepFails_WhenStarting_ThenTheStepIsNamedAndNoCommandSent) {
  Trace("req~hw.ndi-session~1");
  for (int failing = 0; failing < 3; ++failing) {
    ScriptedDevice device;
    int next = 0;
    device.answer = HappyDevice(next);
    FakeSerial serial(device);
    serial.fail_set_baud_call = (failing == 0) ? 0U : SIZE_MAX;
    serial.fail_discard = (failing == 1);
    serial.fail_break = (failing == 2);
    const DeviceResult<std::unique_ptr<NdiSession>> session = NdiSession::Start(device, &serial, TwoTools());
    ASSERT_FALSE(session.has_value()) << failing;
    EXPECT_EQ(session.error().kind, DeviceErrorKind::kDisconnected);
    const char* const names[] = {"NDI set-up: line to 9600 baud: /dev/ttyFAKE: set baud failed",
                                 "NDI set-up: discarding input: /dev/ttyFAKE: discard failed",
                                 "NDI set-up: serial break: /dev/ttyFAKE: send break failed"};
    EXPECT_EQ(session.error().reason, names[failing]);
    EXPECT_TRUE(device.lines.empty()) << failing;
    EXPECT_EQ(serial.breaks.size(), (failing == 2) ? 1U : 0U);
  }
}

// [utest->req~hw.ndi-session~1]
TEST(NdiSessionTest, GivenABadAnswerToTheBreak_WhenStarting_ThenProtocolAndNoInitSent) {
  Trace("req~hw.ndi-session~1");
  struct Case {
    std::string answer;
    std::string reason;
  };
  const std::vector<Case> cases = {
      {"RESETBE6F\rXY", "NDI set-up: RESET after the break: bytes after the reply's CR (byte 10)"},
      {FramedText("READY"), "NDI set-up: the device did not answer the break with RESET"},
      {"RESETBE6E\r", "NDI set-up: the device did not answer the break with RESET"}};
  for (const Case& c : cases) {
    ScriptedDevice device;
    device.chunk = 64U;
    int next = 0;
    device.answer = HappyDevice(next);
    FakeSerial serial(device);
    serial.break_answer = c.answer;
    const DeviceResult<std::unique_ptr<NdiSession>> session = NdiSession::Start(device, &serial, TwoTools());
    ASSERT_FALSE(session.has_value()) << c.answer;
    EXPECT_EQ(session.error().kind, DeviceErrorKind::kProtocol);
    EXPECT_EQ(session.error().reason, c.reason);
    EXPECT_TRUE(device.lines.empty()) << c.answer;
  }
}

// [utest->req~hw.ndi-session~1]
TEST(NdiSessionTest, GivenCommRefusedOrGarbled_WhenStarting_ThenCommIsNamedAndNotRestored) {
  Trace("req~hw.ndi-session~1");
  for (const std::string& reply : {std::string("ERROR06"), std::string("OKAX")}) {
    ScriptedDevice device;
    int next = 0;
    const auto happy = HappyDevice(next);
    device.answer = [&](const std::string& text) { return (text.rfind("COMM:", 0) == 0) ? reply : happy(text); };
    FakeSerial serial(device);
    const DeviceResult<std::unique_ptr<NdiSession>> session = NdiSession::Start(device, &serial, TwoTools());
    ASSERT_FALSE(session.has_value()) << reply;
    EXPECT_EQ(session.error().kind, (reply == "OKAX") ? DeviceErrorKind::kProtocol : DeviceErrorKind::kDevice);
    EXPECT_NE(session.error().reason.find("NDI command COMM:50000: "), std::string::npos) << session.error().reason;
    // The device never took the new rate: no COMM:00000, the host stays at 9600.
    EXPECT_EQ(device.Texts(), (std::vector<std::string>{"INIT:", "COMM:50000"})) << reply;
    EXPECT_EQ(serial.rates, (std::vector<std::uint32_t>{9600U})) << reply;
  }
}

// [utest->req~hw.ndi-session~1]
TEST(NdiSessionTest, GivenTheHostRateFailsAfterComm_WhenStarting_ThenNamedAndCommRestoredOnlyIfTheLineAnswers) {
  Trace("req~hw.ndi-session~1");
  for (const DeviceErrorKind kind : {DeviceErrorKind::kDevice, DeviceErrorKind::kDisconnected}) {
    ScriptedDevice device;
    int next = 0;
    device.answer = HappyDevice(next);
    FakeSerial serial(device);
    serial.fail_set_baud_call = 1U;
    serial.failure_kind = kind;
    NdiSessionOptions o = TwoTools();
    o.baud = 921600U;
    const DeviceResult<std::unique_ptr<NdiSession>> session = NdiSession::Start(device, &serial, o);
    ASSERT_FALSE(session.has_value());
    EXPECT_EQ(session.error().kind, kind);
    EXPECT_EQ(session.error().reason, "NDI set-up: host line to 921600 baud after COMM: /dev/ttyFAKE: set baud failed");
    if (kind == DeviceErrorKind::kDevice) {
      // Best effort: the device is put back to 9600 and so is the host.
      EXPECT_EQ(device.Texts(), (std::vector<std::string>{"INIT:", "COMM:60000", "COMM:00000"}));
      EXPECT_EQ(serial.rates, (std::vector<std::uint32_t>{9600U, 921600U, 9600U}));
    } else {
      EXPECT_EQ(device.Texts(), (std::vector<std::string>{"INIT:", "COMM:60000"}));
      EXPECT_EQ(serial.rates, (std::vector<std::uint32_t>{9600U, 921600U}));
    }
  }
}

// [utest->req~hw.ndi-session~1]
TEST(NdiSessionTest, GivenTheHostRateFailsAtTearDown_WhenStopping_ThenItIsReportedUnlessAnEarlierStepFailed) {
  Trace("req~hw.ndi-session~1");
  for (const bool tstop_fails : {false, true}) {
    ScriptedDevice device;
    int next = 0;
    const auto happy = HappyDevice(next);
    device.answer = [&](const std::string& text) {
      return (tstop_fails && text == "TSTOP:") ? "ERROR11" : happy(text);
    };
    FakeSerial serial(device);
    serial.fail_set_baud_call = 2U;  // 9600 at the break, 115200 after COMM, then 9600 at tear-down
    DeviceResult<std::unique_ptr<NdiSession>> session = NdiSession::Start(device, &serial, TwoTools());
    ASSERT_TRUE(session.has_value()) << session.error().reason;
    const DeviceResult<void> stopped = (*session)->Stop();
    ASSERT_FALSE(stopped.has_value());
    if (tstop_fails) {
      EXPECT_EQ(stopped.error().kind, DeviceErrorKind::kDevice);
      EXPECT_NE(stopped.error().reason.find("NDI command TSTOP:"), std::string::npos) << stopped.error().reason;
    } else {
      EXPECT_EQ(stopped.error().kind, DeviceErrorKind::kDisconnected);
      EXPECT_EQ(stopped.error().reason, "NDI tear-down: host line to 9600 baud: /dev/ttyFAKE: set baud failed");
    }
    EXPECT_EQ(device.Texts().back(), "COMM:00000");
    EXPECT_EQ(serial.rates, (std::vector<std::uint32_t>{9600U, 115200U, 9600U}));
    ASSERT_TRUE((*session)->Stop().has_value());  // stopped: nothing more is tried
    EXPECT_EQ(serial.rates.size(), 3U);
  }
}

// [utest->req~hw.ndi-session~1]
TEST(NdiSessionTest, GivenFreeingAStaleHandleFails_WhenStarting_ThenPhfIsNamedAndNoToolLoaded) {
  Trace("req~hw.ndi-session~1");
  ScriptedDevice device;
  int next = 0;
  const auto happy = HappyDevice(next);
  device.answer = [&](const std::string& text) -> std::string {
    if (text == "PHSR:01") {
      return "0103001";
    }
    return (text == "PHF:03") ? "ERROR08" : happy(text);
  };
  const DeviceResult<std::unique_ptr<NdiSession>> session = NdiSession::Start(device, nullptr, TwoTools());
  ASSERT_FALSE(session.has_value());
  EXPECT_EQ(session.error().kind, DeviceErrorKind::kDevice);
  EXPECT_EQ(session.error().reason.rfind("NDI command PHF:03: ", 0), 0U) << session.error().reason;
  // The device's own error, without a byte offset (the whole reply is the error).
  EXPECT_EQ(session.error().reason, "NDI command PHF:03: device replied ERROR08 (invalid port handle selected)");
  EXPECT_EQ(device.Texts(), (std::vector<std::string>{"INIT:", "PHSR:01", "PHF:03"}));
}

// [utest->req~hw.ndi-session~1]
TEST(NdiSessionTest, GivenPhrqGivesABadHandleOrOneTwice_WhenStarting_ThenProtocolNamingTheToolAndNothingMoreSent) {
  Trace("req~hw.ndi-session~1");
  struct Case {
    std::string handle;  ///< what every PHRQ answers
    std::string reason;
    std::size_t lines;  ///< commands sent before the failure, the failing PHRQ included
  };
  const std::vector<Case> cases = {
      {"00", "tool 'marker': NDI command PHRQ:*********1****: reply byte 0: port handle 00 is not a handle", 3U},
      {"X1", "tool 'marker': NDI command PHRQ:*********1****: reply byte 0: port handle: expected a hex digit", 3U},
      // The marker gets 01 (PHRQ, two PVWR, PINIT, PENA), then the probe is given 01 again.
      {"01", "tool 'probe': NDI command PHRQ:*********1****: handle 01 given twice", 8U}};
  for (const Case& c : cases) {
    ScriptedDevice device;
    int next = 0;
    const auto happy = HappyDevice(next);
    device.answer = [&](const std::string& text) { return (text.rfind("PHRQ:", 0) == 0) ? c.handle : happy(text); };
    const DeviceResult<std::unique_ptr<NdiSession>> session = NdiSession::Start(device, nullptr, TwoTools());
    ASSERT_FALSE(session.has_value()) << c.handle;
    EXPECT_EQ(session.error().kind, DeviceErrorKind::kProtocol);
    EXPECT_EQ(session.error().reason, c.reason);
    EXPECT_EQ(device.lines.size(), c.lines) << c.handle;
    EXPECT_EQ(device.Texts().back(), "PHRQ:*********1****");
  }
}

}  // namespace
}  // namespace sawcal::hw
