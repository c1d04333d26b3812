// Tests of the NDI Combined API tracker over a byte transport (hw/ndi_tracker.hpp).
// The transport here replays scripted bytes in chunks: a real ByteTransport whose
// "device" is a script (what arrives when, a silent line, a pulled cable).
#include <chrono>
#include <deque>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "sawcal/hw/ndi_tracker.hpp"
#include "support/test_support.hpp"

namespace sawcal::hw {
namespace {

using test::Trace;

/// Delivers each scripted reply in chunks of `chunk` bytes, one chunk per Read;
/// an empty script is a silent line (kTimeout); `disconnected` a pulled cable.
class ScriptedTransport final : public ByteTransport {
 public:
  explicit ScriptedTransport(std::size_t chunk) : chunk_(chunk) {}
  void Queue(const std::vector<std::uint8_t>& bytes) { pending_.insert(pending_.end(), bytes.begin(), bytes.end()); }
  void Queue(const std::string& text) { pending_.insert(pending_.end(), text.begin(), text.end()); }
  bool disconnected{false};
  std::chrono::milliseconds delay{0};  ///< how long each chunk takes to arrive
  std::vector<std::vector<std::uint8_t>> written;

  DeviceResult<void> Write(const std::vector<std::uint8_t>& bytes, Timeout /*timeout*/) override {
    if (disconnected) {
      return tl::make_unexpected(DeviceError{DeviceErrorKind::kDisconnected, "cable pulled"});
    }
    written.push_back(bytes);
    return {};
  }
  DeviceResult<std::vector<std::uint8_t>> Read(std::size_t max_bytes, Timeout /*timeout*/) override {
    if (disconnected) {
      return tl::make_unexpected(DeviceError{DeviceErrorKind::kDisconnected, "cable pulled"});
    }
    if (pending_.empty()) {
      return tl::make_unexpected(DeviceError{DeviceErrorKind::kTimeout, "no bytes"});
    }
    std::this_thread::sleep_for(delay);
    const std::size_t n = std::min({chunk_, max_bytes, pending_.size()});
    std::vector<std::uint8_t> out(pending_.begin(), pending_.begin() + static_cast<std::ptrdiff_t>(n));
    pending_.erase(pending_.begin(), pending_.begin() + static_cast<std::ptrdiff_t>(n));
    return out;
  }

 private:
  std::size_t chunk_;
  std::deque<std::uint8_t> pending_;
};

nlohmann::json Examples() {
  std::ifstream in(std::string(SAWCAL_EXTERNAL_DATA_DIR) + "/ndi_combined_api_tx_bx_crc.json");
  EXPECT_TRUE(in.good());
  return nlohmann::json::parse(in)["constructed_examples"];
}

/// The bytes written as pairs of hex digits (the data file's BX reply).
std::vector<std::uint8_t> FromHex(const std::string& hex) {
  std::vector<std::uint8_t> out;
  for (std::size_t i = 0; i + 1 < hex.size(); i += 2) {
    out.push_back(static_cast<std::uint8_t>(ParseHex(hex, i, 2U, "byte").value()));
  }
  return out;
}

const std::map<std::uint8_t, std::string> kTools = {{1U, "marker"}, {2U, "probe"}};
// The scripted transport answers at once (or reports a silent line at once), so
// this timeout is never reached by a test that expects a frame: it is long, so
// that a loaded or sanitizer-slowed machine cannot turn a pass into a timeout.
// Only the slow-line case below depends on the clock, with a 10x margin.
constexpr Timeout kTimeout{10000};

// [utest->req~acquire.recording~1]
TEST(NdiTrackerTest, GivenASerial_WhenAskingTheIdentity_ThenTheModelAndThatSerial) {
  Trace("req~acquire.recording~1");
  ScriptedTransport link(8U);
  const NdiTracker named(link, NdiReplyFormat::kText, kTools, "P9-01234");
  EXPECT_EQ(named.Identity().model, "NDI Combined API tracker");
  EXPECT_EQ(named.Identity().serial, "P9-01234");
  const NdiTracker unnamed(link, NdiReplyFormat::kBinary, kTools);
  EXPECT_EQ(unnamed.Identity().serial, "not queried");
  EXPECT_TRUE(link.written.empty());  // asking costs no device traffic
}

// [utest->req~hw.ndi-tracker~1]
TEST(NdiTrackerTest, GivenATxReplyInPieces_WhenReadingAFrame_ThenNamedToolsWithPoseVisibilityAndFrame) {
  Trace("req~hw.ndi-tracker~1");
  ScriptedTransport link(7U);
  link.Queue(Examples()["tx_reply"].get<std::string>());
  NdiTracker tracker(link, NdiReplyFormat::kText, kTools);
  const DeviceResult<TrackerFrame> sut = tracker.ReadFrame(kTimeout);
  ASSERT_TRUE(sut.has_value()) << sut.error().reason;
  // The command went out with its CRC: CRC-16/ARC of "TX:0001".
  ASSERT_EQ(link.written.size(), 1U);
  const std::vector<std::uint8_t> cmd = NdiTrackingCommand(NdiReplyFormat::kText);
  EXPECT_EQ(link.written[0], cmd);
  EXPECT_EQ(std::string(cmd.begin(), cmd.begin() + 7), "TX:0001");
  // 031A computed apart from this code (CRC-16/ARC: reflected polynomial 0xA001, initial value 0).
  EXPECT_EQ(std::string(cmd.begin() + 7, cmd.end()), "031A\r");
  const std::vector<std::uint8_t> bx = NdiTrackingCommand(NdiReplyFormat::kBinary);
  EXPECT_EQ(std::string(bx.begin(), bx.end()), "BX:0001C26D\r");
  EXPECT_EQ(Crc16Text(0x0000U), "0000");
  EXPECT_EQ(Crc16Text(0xABCDU), "ABCD");
  EXPECT_EQ(Crc16Text(0x0F01U), "0F01");
  EXPECT_EQ(sut->frame_number, 0xABCDU);
  ASSERT_EQ(sut->tools.size(), 2U);
  EXPECT_EQ(sut->tools[0].name, "marker");
  EXPECT_TRUE(sut->tools[0].visible);
  EXPECT_TRUE(test::PosesNear(test::MakePose(Mat3::Identity(), Vec3(123.45, -20.1, -1500.0)),
                              sut->tools[0].tracker_T_tool, 1e-9, 1e-12));
  EXPECT_NEAR(sut->tools[0].quality_mm, 0.0123, 1e-12);
  EXPECT_EQ(sut->tools[1].name, "probe");
  EXPECT_FALSE(sut->tools[1].visible);  // MISSING in the reply
}

// [utest->req~hw.ndi-tracker~1]
TEST(NdiTrackerTest, GivenABxReplyInPieces_WhenReadingAFrame_ThenTheSamePose) {
  Trace("req~hw.ndi-tracker~1");
  ScriptedTransport link(5U);
  link.Queue(FromHex(Examples()["bx_reply_hex"].get<std::string>()));
  NdiTracker tracker(link, NdiReplyFormat::kBinary, kTools);
  const DeviceResult<TrackerFrame> sut = tracker.ReadFrame(kTimeout);
  ASSERT_TRUE(sut.has_value()) << sut.error().reason;
  EXPECT_EQ(std::string(link.written[0].begin(), link.written[0].begin() + 7), "BX:0001");
  EXPECT_EQ(sut->frame_number, 0xABCDU);
  EXPECT_TRUE(sut->tools[0].visible);
  EXPECT_NEAR(sut->tools[0].tracker_T_tool.translation().z(), -1500.0, 1e-3);
  EXPECT_FALSE(sut->tools[1].visible);  // handle 2 not in the reply
}

// [utest->req~hw.ndi-tracker~1]
TEST(NdiTrackerTest, GivenBadRepliesSilenceOrAPulledCable_WhenReadingAFrame_ThenEachFailureKindAndNoPose) {
  Trace("req~hw.ndi-tracker~1");
  {
    ScriptedTransport link(64U);
    std::string corrupted = Examples()["tx_reply"].get<std::string>();
    corrupted[20] = '7';
    link.Queue(corrupted);
    NdiTracker tracker(link, NdiReplyFormat::kText, kTools);
    const DeviceResult<TrackerFrame> sut = tracker.ReadFrame(kTimeout);
    ASSERT_FALSE(sut.has_value());
    EXPECT_EQ(sut.error().kind, DeviceErrorKind::kProtocol);
    EXPECT_NE(sut.error().reason.find("CRC mismatch"), std::string::npos) << sut.error().reason;
  }
  {
    ScriptedTransport link(3U);
    link.Queue(FramedText("ERROR0D"));
    NdiTracker tracker(link, NdiReplyFormat::kBinary, kTools);
    const DeviceResult<TrackerFrame> sut = tracker.ReadFrame(kTimeout);
    ASSERT_FALSE(sut.has_value());
    EXPECT_EQ(sut.error().kind, DeviceErrorKind::kDevice);
    EXPECT_EQ(sut.error().reason, "tracker replied ERROR0D");  // the device's own error, without a byte offset
  }
  {
    ScriptedTransport link(8U);
    const std::string tx = Examples()["tx_reply"].get<std::string>();
    link.Queue(tx.substr(0, 30));  // the line goes quiet mid-reply
    NdiTracker tracker(link, NdiReplyFormat::kText, kTools);
    const DeviceResult<TrackerFrame> sut = tracker.ReadFrame(kTimeout);
    ASSERT_FALSE(sut.has_value());
    EXPECT_EQ(sut.error().kind, DeviceErrorKind::kTimeout);
  }
  {
    ScriptedTransport link(2U);  // a slow line: the whole reply would take about 1 s
    link.delay = std::chrono::milliseconds(20);
    link.Queue(Examples()["tx_reply"].get<std::string>());
    NdiTracker tracker(link, NdiReplyFormat::kText, kTools);
    const DeviceResult<TrackerFrame> sut = tracker.ReadFrame(Timeout{100});
    ASSERT_FALSE(sut.has_value());
    EXPECT_EQ(sut.error().kind, DeviceErrorKind::kTimeout);
    EXPECT_NE(sut.error().reason.find("incomplete after the timeout"), std::string::npos) << sut.error().reason;
  }
  {
    ScriptedTransport link(8U);
    link.disconnected = true;
    NdiTracker tracker(link, NdiReplyFormat::kText, kTools);
    const DeviceResult<TrackerFrame> sut = tracker.ReadFrame(kTimeout);
    ASSERT_FALSE(sut.has_value());
    EXPECT_EQ(sut.error().kind, DeviceErrorKind::kDisconnected);
  }
  {
    ScriptedTransport link(4096U);
    link.Queue(std::string(70000U, '0'));  // never a CR
    NdiTracker tracker(link, NdiReplyFormat::kText, kTools);
    const DeviceResult<TrackerFrame> sut = tracker.ReadFrame(Timeout{5000});
    ASSERT_FALSE(sut.has_value());
    EXPECT_EQ(sut.error().kind, DeviceErrorKind::kProtocol);
    EXPECT_NE(sut.error().reason.find("longer than 65536 bytes"), std::string::npos) << sut.error().reason;
  }
}

// [utest->req~hw.ndi-tracker~1]
TEST(NdiTrackerTest,
     GivenNoValidToolInTheReply_WhenReadingAFrame_ThenTheFrameNumberIsTheFirstSeenToolsAndNothingIsVisible) {
  Trace("req~hw.ndi-tracker~1");
  {
    // A disabled port reports a frame number too, but not one of a measurement:
    // the frame is the missing tool's (0x2222), the first one the cameras looked for.
    ScriptedTransport link(6U);
    link.Queue(
        FramedText("02"
                   "01DISABLED"
                   "00000031"
                   "00001111"
                   "\n"
                   "02MISSING"
                   "00000031"
                   "00002222"
                   "\n"
                   "0000"));
    NdiTracker tracker(link, NdiReplyFormat::kText, kTools);
    const DeviceResult<TrackerFrame> sut = tracker.ReadFrame(kTimeout);
    ASSERT_TRUE(sut.has_value()) << sut.error().reason;
    EXPECT_EQ(sut->frame_number, 0x2222U);
    ASSERT_EQ(sut->tools.size(), 2U);
    EXPECT_EQ(sut->tools[0].name, "marker");
    EXPECT_FALSE(sut->tools[0].visible);  // DISABLED
    EXPECT_EQ(sut->tools[1].name, "probe");
    EXPECT_FALSE(sut->tools[1].visible);  // MISSING
  }
  {
    // Only disabled and unoccupied ports: no frame number is taken from them.
    ScriptedTransport link(64U);
    link.Queue(
        FramedText("02"
                   "01DISABLED"
                   "00000031"
                   "00003333"
                   "\n"
                   "02UNOCCUPIED"
                   "\n"
                   "0000"));
    NdiTracker tracker(link, NdiReplyFormat::kText, kTools);
    const DeviceResult<TrackerFrame> sut = tracker.ReadFrame(kTimeout);
    ASSERT_TRUE(sut.has_value()) << sut.error().reason;
    EXPECT_EQ(sut->frame_number, 0U);
    ASSERT_EQ(sut->tools.size(), 2U);
    EXPECT_FALSE(sut->tools[0].visible);
    EXPECT_FALSE(sut->tools[1].visible);
  }
  {
    // No handle at all: both named tools are reported, neither visible.
    ScriptedTransport link(64U);
    link.Queue(
        FramedText("00"
                   "0000"));
    NdiTracker tracker(link, NdiReplyFormat::kText, kTools);
    const DeviceResult<TrackerFrame> sut = tracker.ReadFrame(kTimeout);
    ASSERT_TRUE(sut.has_value()) << sut.error().reason;
    EXPECT_EQ(sut->frame_number, 0U);
    ASSERT_EQ(sut->tools.size(), 2U);
    EXPECT_FALSE(sut->tools[0].visible);
    EXPECT_FALSE(sut->tools[1].visible);
  }
}

}  // namespace
}  // namespace sawcal::hw
