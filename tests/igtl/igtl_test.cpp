// Tests of the OpenIGTLink adapters (igtl/igtl_devices.hpp): the message checks
// on messages packed by OpenIGTLink itself and on one laid out by hand; the
// tracker and the arm over loopback against the simulation's server
// (sim/igtl_server.hpp) streaming a simulated tracker and a simulated arm.
#include <igtlStatusMessage.h>
#include <igtlTrackingDataMessage.h>
#include <igtlTransformMessage.h>

#include <fcntl.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "igtl/igtl_stream.hpp"
#include "sawcal/igtl/igtl_devices.hpp"
#include "sawcal/sim/arm_model.hpp"
#include "sawcal/sim/device_links.hpp"
#include "sawcal/sim/igtl_server.hpp"
#include "sawcal/sim/locked_devices.hpp"
#include "sawcal/sim/sim_arm.hpp"
#include "sawcal/sim/sim_tracker.hpp"
#include "support/descriptor_limit.hpp"
#include "support/loopback_socket.hpp"
#include "support/test_support.hpp"

namespace sawcal::hw {
namespace {

using std::chrono::milliseconds;
using std::chrono::steady_clock;
using test::DescriptorLimit;
using test::MakePose;
using test::PosesNear;
using test::RotationFromTenthsOfDegree;
using test::Trace;

/// The marker and the probe 1.5 m down the tracker's z axis, facing it.
const Pose kMarker = MakePose(RotationFromTenthsOfDegree(1800, 0, 0), Vec3(100.0, -50.0, 1500.0));
const Pose kProbe = MakePose(RotationFromTenthsOfDegree(1750, 100, 300), Vec3(-80.0, 40.0, 1400.0));

/// The bytes OpenIGTLink packed.
std::vector<std::uint8_t> Packed(::igtl::MessageBase& m) {
  m.Pack();
  const auto* p = static_cast<const std::uint8_t*>(m.GetPackPointer());
  return std::vector<std::uint8_t>(p, p + m.GetPackSize());
}

/// A TRANSFORM packed by the library from a 3 × 4 block given row by row.
std::vector<std::uint8_t> LibraryTransform(const std::string& name, const float (&rows)[3][4], unsigned sec = 7U,
                                           unsigned frac = 0x40000000U) {
  ::igtl::TransformMessage::Pointer m = ::igtl::TransformMessage::New();
  m->SetDeviceName(name.c_str());
  m->SetTimeStamp(sec, frac);
  ::igtl::Matrix4x4 matrix;
  ::igtl::IdentityMatrix(matrix);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 4; ++j) {
      matrix[i][j] = rows[i][j];
    }
  }
  m->SetMatrix(matrix);
  return Packed(*m);
}

DeviceResult<IgtlMessage> Decode(const std::vector<std::uint8_t>& bytes) {
  const std::size_t body = bytes.size() - kIgtlHeaderBytes;
  return DecodeIgtlMessage(bytes.data(), kIgtlHeaderBytes, body > 0U ? bytes.data() + kIgtlHeaderBytes : nullptr, body);
}

/// Rz(30°), t = (10, -20, 1500) mm, row by row.
const float kRows[3][4] = {
    {0.8660254F, -0.5F, 0.0F, 10.0F}, {0.5F, 0.8660254F, 0.0F, -20.0F}, {0.0F, 0.0F, 1.0F, 1500.0F}};

/// CRC-64/ECMA-182 (polynomial 0x42F0E1EBA9EA3693, not reflected, initial 0, no
/// final xor), bit by bit: the checksum OpenIGTLink's specification names.
std::uint64_t Crc64Ecma(const std::uint8_t* data, std::size_t size) {
  std::uint64_t crc = 0U;
  for (std::size_t i = 0; i < size; ++i) {
    crc ^= static_cast<std::uint64_t>(data[i]) << 56U;
    for (int b = 0; b < 8; ++b) {
      crc = (crc & (std::uint64_t{1} << 63U)) != 0U ? (crc << 1U) ^ 0x42F0E1EBA9EA3693ULL : crc << 1U;
    }
  }
  return crc;
}

// [utest->req~igtl.message~1]
TEST(IgtlMessageTest, GivenMessagesPackedByTheLibrary_WhenDecoding_ThenTheirFieldsAndPosesComeBack) {
  Trace("req~igtl.message~1");
  const DeviceResult<IgtlMessage> t = Decode(LibraryTransform("ProbeToTracker", kRows));
  ASSERT_TRUE(t.has_value()) << t.error().reason;
  EXPECT_EQ(t->kind, IgtlMessageKind::kTransform);
  EXPECT_EQ(t->type, "TRANSFORM");
  EXPECT_EQ(t->device_name, "ProbeToTracker");
  EXPECT_EQ(t->timestamp, (std::uint64_t{7U} << 32U) | 0x40000000U);
  EXPECT_DOUBLE_EQ(IgtlTimestampSeconds(t->timestamp), 7.25);
  EXPECT_TRUE(
      PosesNear(MakePose(RotationFromTenthsOfDegree(0, 0, 300), Vec3(10.0, -20.0, 1500.0)), t->base_T_x, 1e-4, 1e-6));
  // TDATA with two elements.
  ::igtl::TrackingDataMessage::Pointer td = ::igtl::TrackingDataMessage::New();
  td->SetDeviceName("Tracker");
  for (const char* name : {"MarkerToTracker", "ProbeToTracker"}) {
    ::igtl::TrackingDataElement::Pointer e = ::igtl::TrackingDataElement::New();
    e->SetName(name);
    e->SetType(::igtl::TrackingDataElement::TYPE_6D);
    ::igtl::Matrix4x4 m;
    ::igtl::IdentityMatrix(m);
    m[2][3] = (std::string(name) == "ProbeToTracker") ? 1234.5F : -10.0F;
    e->SetMatrix(m);
    td->AddTrackingDataElement(e);
  }
  const DeviceResult<IgtlMessage> d = Decode(Packed(*td));
  ASSERT_TRUE(d.has_value()) << d.error().reason;
  EXPECT_EQ(d->kind, IgtlMessageKind::kTrackingData);
  ASSERT_EQ(d->elements.size(), 2U);
  EXPECT_EQ(d->elements[1].name, "ProbeToTracker");
  EXPECT_DOUBLE_EQ(d->elements[1].base_T_x.translation().z(), 1234.5);
  EXPECT_DOUBLE_EQ(d->elements[0].base_T_x.translation().z(), -10.0);
  // STATUS.
  ::igtl::StatusMessage::Pointer s = ::igtl::StatusMessage::New();
  s->SetDeviceName("TargetFlangeToBase");
  s->SetCode(8);
  s->SetSubCode(-3);
  s->SetErrorName("unreachable");
  s->SetStatusString("pose unreachable\n");
  const DeviceResult<IgtlMessage> st = Decode(Packed(*s));
  ASSERT_TRUE(st.has_value()) << st.error().reason;
  EXPECT_EQ(st->kind, IgtlMessageKind::kStatus);
  EXPECT_EQ(st->status.code, 8U);
  EXPECT_EQ(st->status.subcode, -3);
  EXPECT_EQ(st->status.error_name, "unreachable");
  EXPECT_EQ(st->status.text, "pose unreachable?");  // control bytes shown as '?'
  // Another type: header and CRC only.
  ::igtl::StartTrackingDataMessage::Pointer stt = ::igtl::StartTrackingDataMessage::New();
  stt->SetResolution(50);
  const DeviceResult<IgtlMessage> o = Decode(Packed(*stt));
  ASSERT_TRUE(o.has_value()) << o.error().reason;
  EXPECT_EQ(o->kind, IgtlMessageKind::kOther);
  EXPECT_EQ(o->type, "STT_TDATA");
  // A header-only message.
  ::igtl::GetTransformMessage::Pointer get = ::igtl::GetTransformMessage::New();
  const DeviceResult<IgtlMessage> g = Decode(Packed(*get));
  ASSERT_TRUE(g.has_value()) << g.error().reason;
  EXPECT_EQ(g->type, "GET_TRANS");
}

// [utest->req~igtl.message~1]
TEST(IgtlMessageTest, GivenBrokenMessages_WhenDecoding_ThenEachIsRefusedWithItsReason) {
  Trace("req~igtl.message~1");
  const std::vector<std::uint8_t> good = LibraryTransform("ProbeToTracker", kRows);
  const auto refused = [](const std::vector<std::uint8_t>& bytes, std::size_t header, std::size_t body,
                          const std::string& words) {
    const DeviceResult<IgtlMessage> r =
        DecodeIgtlMessage(bytes.data(), header, body > 0U ? bytes.data() + kIgtlHeaderBytes : nullptr, body);
    if (r.has_value()) {
      return ::testing::AssertionFailure() << "accepted";
    }
    if (r.error().kind != DeviceErrorKind::kProtocol || r.error().reason.find(words) == std::string::npos) {
      return ::testing::AssertionFailure() << r.error().reason;
    }
    return ::testing::AssertionSuccess() << r.error().reason;
  };
  // Bad CRC: one body byte changed.
  std::vector<std::uint8_t> crc = good;
  crc[kIgtlHeaderBytes + 5U] ^= 0x01U;
  EXPECT_TRUE(refused(crc, kIgtlHeaderBytes, 48U, "CRC"));
  // Truncated: the header states 48 bytes, 47 given; a short header.
  EXPECT_TRUE(refused(good, kIgtlHeaderBytes, 47U, "states a body of 48 bytes, 47 given"));
  EXPECT_TRUE(refused(good, kIgtlHeaderBytes - 1U, 48U, "header of 57 bytes"));
  // NaN, non-orthonormal, too far, left-handed.
  float nan_rows[3][4] = {{1.0F, 0.0F, 0.0F, 0.0F}, {0.0F, 1.0F, 0.0F, 0.0F}, {0.0F, 0.0F, 1.0F, 0.0F}};
  nan_rows[1][3] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_TRUE(refused(LibraryTransform("ProbeToTracker", nan_rows), kIgtlHeaderBytes, 48U, "not finite"));
  float skew_rows[3][4] = {{1.001F, 0.0F, 0.0F, 0.0F}, {0.0F, 1.0F, 0.0F, 0.0F}, {0.0F, 0.0F, 1.0F, 0.0F}};
  EXPECT_TRUE(refused(LibraryTransform("ProbeToTracker", skew_rows), kIgtlHeaderBytes, 48U, "not orthonormal"));
  float mirror_rows[3][4] = {{-1.0F, 0.0F, 0.0F, 0.0F}, {0.0F, 1.0F, 0.0F, 0.0F}, {0.0F, 0.0F, 1.0F, 0.0F}};
  EXPECT_TRUE(refused(LibraryTransform("ProbeToTracker", mirror_rows), kIgtlHeaderBytes, 48U, "right-handed"));
  float far_rows[3][4] = {{1.0F, 0.0F, 0.0F, 0.0F}, {0.0F, 1.0F, 0.0F, 0.0F}, {0.0F, 0.0F, 1.0F, 10001.0F}};
  EXPECT_TRUE(refused(LibraryTransform("ProbeToTracker", far_rows), kIgtlHeaderBytes, 48U, "beyond 10000 mm"));
  // Just within float32 rounding and the 10 m bound: accepted.
  float near_rows[3][4] = {{1.00004F, 0.0F, 0.0F, 0.0F}, {0.0F, 1.0F, 0.0F, 0.0F}, {0.0F, 0.0F, 1.0F, 9999.0F}};
  EXPECT_TRUE(Decode(LibraryTransform("ProbeToTracker", near_rows)).has_value());
  // Wrong version; a device name with a control byte.
  std::vector<std::uint8_t> version = good;
  version[1] = 2U;
  EXPECT_TRUE(refused(version, kIgtlHeaderBytes, 48U, "header version 2"));
  EXPECT_TRUE(refused(LibraryTransform("Probe\x1b[2J", kRows), kIgtlHeaderBytes, 48U, "not printable"));
  // TDATA of 69 bytes, STATUS without its terminating NUL: wrong layouts.
  ::igtl::TrackingDataMessage::Pointer td = ::igtl::TrackingDataMessage::New();
  ::igtl::TrackingDataElement::Pointer e = ::igtl::TrackingDataElement::New();
  e->SetName("Probe");
  td->AddTrackingDataElement(e);
  std::vector<std::uint8_t> tdata = Packed(*td);
  EXPECT_TRUE(refused(tdata, kIgtlHeaderBytes, 69U, "states a body of 70"));
  ::igtl::StatusMessage::Pointer s = ::igtl::StatusMessage::New();
  s->SetStatusString("x");
  std::vector<std::uint8_t> status = Packed(*s);
  status.back() = 'y';
  EXPECT_TRUE(refused(status, kIgtlHeaderBytes, status.size() - kIgtlHeaderBytes, "not a STATUS"));
  // A huge stated body.
  std::vector<std::uint8_t> huge = good;
  huge[42] = 0x01U;
  EXPECT_TRUE(refused(huge, kIgtlHeaderBytes, 48U, "at most 16777216"));
  // No body bytes for a stated body; an element or error name with a control byte; no type.
  EXPECT_FALSE(DecodeIgtlMessage(good.data(), kIgtlHeaderBytes, nullptr, 48U).has_value());
  ::igtl::TrackingDataMessage::Pointer td_bad = ::igtl::TrackingDataMessage::New();
  ::igtl::TrackingDataElement::Pointer e_bad = ::igtl::TrackingDataElement::New();
  e_bad->SetName("Probe\x07");
  td_bad->AddTrackingDataElement(e_bad);
  std::vector<std::uint8_t> td_bytes = Packed(*td_bad);
  EXPECT_TRUE(refused(td_bytes, kIgtlHeaderBytes, td_bytes.size() - kIgtlHeaderBytes, "element 0: name not printable"));
  ::igtl::StatusMessage::Pointer s_bad = ::igtl::StatusMessage::New();
  s_bad->SetErrorName("bad\x1b");
  s_bad->SetStatusString("x");
  std::vector<std::uint8_t> s_bytes = Packed(*s_bad);
  EXPECT_TRUE(refused(s_bytes, kIgtlHeaderBytes, s_bytes.size() - kIgtlHeaderBytes, "error name not printable"));
  std::vector<std::uint8_t> no_type = good;
  std::fill(no_type.begin() + 2, no_type.begin() + 14, std::uint8_t{0});
  EXPECT_TRUE(refused(no_type, kIgtlHeaderBytes, 48U, "type or device name empty"));
}

// [utest->req~igtl.message~1]
TEST(IgtlMessageTest, GivenOneTransform_WhenEncoded_ThenItsBytesAreTheSpecifiedLayout) {
  Trace("req~igtl.message~1");
  // Rz(90°) written exactly: columns (0 1 0), (-1 0 0), (0 0 1); t = (1, 2, 3) mm; 5.5 s.
  Mat3 r;
  r << 0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0;
  const Pose p = MakePose(r, Vec3(1.0, 2.0, 3.0));
  const DeviceResult<std::vector<std::uint8_t>> sut = EncodeIgtlTransform("Probe", p, (5ULL << 32U) | 0x80000000U);
  ASSERT_TRUE(sut.has_value()) << sut.error().reason;
  std::vector<std::uint8_t> expected = {0x00, 0x01, 'T', 'R', 'A', 'N', 'S', 'F', 'O', 'R',
                                        'M',  0,    0,   0,   'P', 'r', 'o', 'b', 'e'};
  expected.resize(2U + 12U + 20U, 0U);
  const std::vector<std::uint8_t> stamp = {0, 0, 0, 5, 0x80, 0, 0, 0};  // timestamp: 5 s and half a second
  const std::vector<std::uint8_t> size = {0, 0, 0, 0, 0, 0, 0, 48};     // body size
  expected.insert(expected.end(), stamp.begin(), stamp.end());
  expected.insert(expected.end(), size.begin(), size.end());
  const std::vector<std::vector<std::uint8_t>> floats = {
      {0x00, 0x00, 0x00, 0x00}, {0x3F, 0x80, 0x00, 0x00}, {0x00, 0x00, 0x00, 0x00},   // column 1: 0 1 0
      {0xBF, 0x80, 0x00, 0x00}, {0x00, 0x00, 0x00, 0x00}, {0x00, 0x00, 0x00, 0x00},   // column 2: -1 0 0
      {0x00, 0x00, 0x00, 0x00}, {0x00, 0x00, 0x00, 0x00}, {0x3F, 0x80, 0x00, 0x00},   // column 3: 0 0 1
      {0x3F, 0x80, 0x00, 0x00}, {0x40, 0x00, 0x00, 0x00}, {0x40, 0x40, 0x00, 0x00}};  // t: 1 2 3
  std::vector<std::uint8_t> body;
  for (const auto& f : floats) {
    body.insert(body.end(), f.begin(), f.end());
  }
  const std::uint64_t crc = Crc64Ecma(body.data(), body.size());
  for (int shift = 56; shift >= 0; shift -= 8) {
    expected.push_back(static_cast<std::uint8_t>(crc >> static_cast<unsigned>(shift)));
  }
  expected.insert(expected.end(), body.begin(), body.end());
  EXPECT_EQ(*sut, expected);
  const DeviceResult<IgtlMessage> back = Decode(*sut);
  ASSERT_TRUE(back.has_value()) << back.error().reason;
  EXPECT_TRUE(PosesNear(p, back->base_T_x, 1e-6, 1e-7));
  // Refused: a name of 21 bytes, an empty one, a NaN pose.
  EXPECT_FALSE(EncodeIgtlTransform(std::string(21U, 'a'), p, 0U).has_value());
  EXPECT_FALSE(EncodeIgtlTransform("", p, 0U).has_value());
  Pose nan = p;
  nan.translation().x() = std::nan("");
  EXPECT_EQ(EncodeIgtlTransform("Probe", nan, 0U).error().kind, DeviceErrorKind::kProtocol);
}

/// A simulated tracker seeing the marker and the probe, and its server.
struct TrackerWorld {
  explicit TrackerWorld(std::vector<sim::TrackerFault> faults = {}, sim::IgtlServerFaults server_faults = {},
                        std::mutex* world = nullptr) {
    sim::SimTrackerOptions o;
    o.seed = 3U;
    o.sigma_mm = 0.1;
    o.sigma_rad = ToRadians(0.1);
    o.faults = std::move(faults);
    tracker = std::make_unique<sim::SimulatedTracker>(o);
    tracker->SetTruePose("marker", kMarker);
    tracker->SetTruePose("probe", kProbe);
    sim::IgtlServerOptions s;
    s.role = sim::IgtlServerRole::kTracker;
    s.tracker = tracker.get();
    if (world != nullptr) {  // the tracker served under the world's mutex, as sim::DeviceWorld serves it
      locked = std::make_unique<sim::LockedTracker>(*world, *tracker);
      s.tracker = locked.get();
    }
    s.period = milliseconds(4);
    s.status_every = 2U;
    s.faults = server_faults;
    auto started = sim::IgtlWorldServer::Start(s);
    EXPECT_TRUE(started.has_value());
    server = std::move(*started);
  }
  [[nodiscard]] IgtlTrackerOptions Options(bool tdata = false) const {
    IgtlTrackerOptions o;
    o.host = "127.0.0.1";
    o.port = server->Port();
    o.tdata = tdata;
    o.connect_timeout = milliseconds(2000);
    return o;
  }
  std::unique_ptr<sim::SimulatedTracker> tracker;
  std::unique_ptr<sim::LockedTracker> locked;
  std::unique_ptr<sim::IgtlWorldServer> server;
};

// [utest->req~igtl.tracker~1]
// [utest->req~sim.igtl-server~1]
TEST(IgtlTrackerTest, GivenAServerStreamingASimulatedTracker_WhenReadingFrames_ThenPosesWithinNoiseAndStatusSkipped) {
  Trace("req~igtl.tracker~1,req~sim.igtl-server~1");
  TrackerWorld world;
  DeviceResult<std::unique_ptr<IgtlTracker>> sut = IgtlTracker::Connect(world.Options());
  ASSERT_TRUE(sut.has_value()) << sut.error().reason;
  EXPECT_EQ((*sut)->Identity().model, "OpenIGTLink tracker");
  EXPECT_EQ((*sut)->Identity().serial, "127.0.0.1:" + std::to_string(world.server->Port()));
  std::uint64_t last_stamp = 0U;
  std::uint32_t previous = 0U;
  steady_clock::time_point last_received{};
  for (std::uint32_t k = 0U; k < 20U; ++k) {
    const DeviceResult<TrackerFrame> f = (*sut)->ReadFrame(milliseconds(1000));
    ASSERT_TRUE(f.has_value()) << f.error().reason;
    if (k > 0U) {  // frames that arrived while this loop ran are dropped: numbers may skip
      EXPECT_GT(f->frame_number, previous);
    }
    previous = f->frame_number;
    EXPECT_GE(f->received, last_received);
    last_received = f->received;
    if (k > 0U) {  // the simulated tracker's first frame is at its clock's time 0
      EXPECT_GT((*sut)->LastHeaderTimestamp(), last_stamp);
    }
    last_stamp = (*sut)->LastHeaderTimestamp();
    ASSERT_EQ(f->tools.size(), 2U);
    EXPECT_EQ(f->tools[0].name, "marker");
    EXPECT_EQ(f->tools[1].name, "probe");
    ASSERT_TRUE(f->tools[0].visible && f->tools[1].visible);
    // 0.1 mm and 0.1° per axis: within 6σ in norm.
    EXPECT_TRUE(PosesNear(kMarker, f->tools[0].tracker_T_tool, 1.0, ToRadians(1.0)));
    EXPECT_TRUE(PosesNear(kProbe, f->tools[1].tracker_T_tool, 1.0, ToRadians(1.0)));
  }
  // The server sent STATUS keep-alives between the frames (one after every 2nd):
  // 20 frames of two TRANSFORMs each and 9 keep-alives, less the last message,
  // which the server may not have counted yet when its bytes arrived here.
  EXPECT_GE(world.server->MessagesSent(), 40U + 9U - 1U);
}

// [utest->req~igtl.tracker~1]
TEST(IgtlTrackerTest, GivenFramesThatArrivedWhileNotReading_WhenReadingAFrame_ThenTheNewestAndTheOlderDropped) {
  Trace("req~igtl.tracker~1");
  TrackerWorld world;  // a frame every 4 ms
  DeviceResult<std::unique_ptr<IgtlTracker>> sut = IgtlTracker::Connect(world.Options());
  ASSERT_TRUE(sut.has_value()) << sut.error().reason;
  const DeviceResult<TrackerFrame> before = (*sut)->ReadFrame(milliseconds(1000));
  ASSERT_TRUE(before.has_value()) << before.error().reason;
  const std::uint64_t stamp_before = (*sut)->LastHeaderTimestamp();
  std::this_thread::sleep_for(milliseconds(200));  // about 50 frames arrive meanwhile
  const DeviceResult<TrackerFrame> after = (*sut)->ReadFrame(milliseconds(1000));
  ASSERT_TRUE(after.has_value()) << after.error().reason;
  // Not the frame sent right after `before`: at least 10 frames on (a loaded machine sends fewer than 50).
  EXPECT_GE(after->frame_number, before->frame_number + 10U);
  EXPECT_GT((*sut)->LastHeaderTimestamp(), stamp_before);
  // Read again at once: nothing newer has arrived yet, so the next frame is waited for.
  const DeviceResult<TrackerFrame> next = (*sut)->ReadFrame(milliseconds(1000));
  ASSERT_TRUE(next.has_value()) << next.error().reason;
  EXPECT_GT(next->frame_number, after->frame_number);
  EXPECT_LE(next->frame_number, after->frame_number + 10U);  // the few sent while reading, on a loaded machine
}

// [utest->req~igtl.tracker~1]
TEST(IgtlTrackerTest, GivenAHiddenTool_WhenReadingFrames_ThenItIsNotVisibleAndTheOtherIs) {
  Trace("req~igtl.tracker~1");
  TrackerWorld world({sim::TrackerFault{sim::TrackerFault::Kind::kHide, "probe", 0U, 1000000U}});
  DeviceResult<std::unique_ptr<IgtlTracker>> sut = IgtlTracker::Connect(world.Options());
  ASSERT_TRUE(sut.has_value()) << sut.error().reason;
  for (int k = 0; k < 10; ++k) {
    const DeviceResult<TrackerFrame> f = (*sut)->ReadFrame(milliseconds(1000));
    ASSERT_TRUE(f.has_value()) << f.error().reason;
    EXPECT_TRUE(f->tools[0].visible);
    EXPECT_FALSE(f->tools[1].visible);
    EXPECT_TRUE(PosesNear(kMarker, f->tools[0].tracker_T_tool, 1.0, ToRadians(1.0)));
  }
}

// [utest->req~igtl.tracker~1]
// [utest->req~sim.igtl-server~1]
TEST(IgtlTrackerTest, GivenTdataMode_WhenReadingFrames_ThenEachTdataIsAFrame) {
  Trace("req~igtl.tracker~1,req~sim.igtl-server~1");
  TrackerWorld world({sim::TrackerFault{sim::TrackerFault::Kind::kHide, "marker", 5U, 1000000U}});
  DeviceResult<std::unique_ptr<IgtlTracker>> sut = IgtlTracker::Connect(world.Options(true));
  ASSERT_TRUE(sut.has_value()) << sut.error().reason;
  int hidden = 0;
  for (std::uint32_t k = 0U; k < 15U; ++k) {
    const DeviceResult<TrackerFrame> f = (*sut)->ReadFrame(milliseconds(1000));
    ASSERT_TRUE(f.has_value()) << f.error().reason;
    EXPECT_EQ(f->frame_number, k);
    EXPECT_TRUE(f->tools[1].visible);
    EXPECT_TRUE(PosesNear(kProbe, f->tools[1].tracker_T_tool, 1.0, ToRadians(1.0)));
    hidden += f->tools[0].visible ? 0 : 1;
  }
  EXPECT_GE(hidden, 9);  // the marker is hidden from the tracker's 6th frame on
}

// [utest->req~igtl.tracker~1]
// [utest->req~sim.igtl-server~1]
TEST(IgtlTrackerTest, GivenFaultsOfTheLink_WhenReading_ThenEachFailsWithItsKind) {
  Trace("req~igtl.tracker~1,req~sim.igtl-server~1");
  // A message with a bad CRC: one kProtocol naming the device, then frames again.
  {
    sim::IgtlServerFaults f;
    f.corrupt_message = 5U;
    TrackerWorld world({}, f);
    auto sut = IgtlTracker::Connect(world.Options());
    ASSERT_TRUE(sut.has_value()) << sut.error().reason;
    int protocol = 0;
    int frames = 0;
    for (int k = 0; k < 12; ++k) {
      const DeviceResult<TrackerFrame> r = (*sut)->ReadFrame(milliseconds(1000));
      if (!r) {
        EXPECT_EQ(r.error().kind, DeviceErrorKind::kProtocol);
        EXPECT_NE(r.error().reason.find("CRC"), std::string::npos) << r.error().reason;
        EXPECT_NE(r.error().reason.find("127.0.0.1:"), std::string::npos) << r.error().reason;
        ++protocol;
      } else {
        ++frames;
      }
    }
    EXPECT_EQ(protocol, 1);
    EXPECT_EQ(frames, 11);
  }
  // The server drops the link: kDisconnected naming host:port.
  {
    sim::IgtlServerFaults f;
    f.drop_after = 9U;
    TrackerWorld world({}, f);
    auto sut = IgtlTracker::Connect(world.Options());
    ASSERT_TRUE(sut.has_value()) << sut.error().reason;
    DeviceResult<TrackerFrame> r;
    for (int k = 0; (k < 20) && r.has_value(); ++k) {
      r = (*sut)->ReadFrame(milliseconds(1000));
    }
    ASSERT_FALSE(r.has_value());
    EXPECT_EQ(r.error().kind, DeviceErrorKind::kDisconnected) << r.error().reason;
    EXPECT_NE(r.error().reason.find("127.0.0.1:" + std::to_string(world.server->Port())), std::string::npos);
    EXPECT_EQ((*sut)->ReadFrame(milliseconds(10)).error().kind, DeviceErrorKind::kDisconnected);
  }
  // A pause: kTimeout after the timeout, not before, not much after.
  {
    sim::IgtlServerFaults f;
    f.pause_at = 0U;
    f.pause = milliseconds(5000);
    TrackerWorld world({}, f);
    auto sut = IgtlTracker::Connect(world.Options());
    ASSERT_TRUE(sut.has_value()) << sut.error().reason;
    const auto t0 = steady_clock::now();
    const DeviceResult<TrackerFrame> r = (*sut)->ReadFrame(milliseconds(200));
    const auto took = steady_clock::now() - t0;
    ASSERT_FALSE(r.has_value());
    EXPECT_EQ(r.error().kind, DeviceErrorKind::kTimeout);
    EXPECT_GE(took, milliseconds(200));
    EXPECT_LT(took, milliseconds(1000));
  }
}

// [utest->req~igtl.tracker~1]
TEST(IgtlTrackerTest, GivenNoServer_WhenConnecting_ThenDisconnectedNamingHostAndPort) {
  Trace("req~igtl.tracker~1");
  std::uint16_t port = 0U;
  {
    TrackerWorld world;  // a port the OS gave, closed again
    port = world.server->Port();
  }
  IgtlTrackerOptions o;
  o.host = "127.0.0.1";
  o.port = port;
  o.connect_timeout = milliseconds(1000);
  const auto sut = IgtlTracker::Connect(o);
  ASSERT_FALSE(sut.has_value());
  EXPECT_EQ(sut.error().kind, DeviceErrorKind::kDisconnected);
  EXPECT_NE(sut.error().reason.find("127.0.0.1:" + std::to_string(port)), std::string::npos) << sut.error().reason;
  // Options refused before connecting.
  IgtlTrackerOptions bad = o;
  bad.tools = {{"probe", std::string(21U, 'p')}};
  EXPECT_EQ(IgtlTracker::Connect(bad).error().kind, DeviceErrorKind::kDevice);
  bad.tools.clear();
  EXPECT_EQ(IgtlTracker::Connect(bad).error().kind, DeviceErrorKind::kDevice);
}

// [utest->req~sim.igtl-server~1]
TEST(IgtlServerTest, GivenAWorldMutex_WhenItIsHeld_ThenTheServerWaitsForItAndRefusesBadOptions) {
  Trace("req~sim.igtl-server~1");
  std::mutex world_mutex;
  TrackerWorld world({}, {}, &world_mutex);
  TrackerWorld other;
  EXPECT_NE(world.server->Port(), other.server->Port());
  auto sut = IgtlTracker::Connect(world.Options());
  ASSERT_TRUE(sut.has_value()) << sut.error().reason;
  ASSERT_TRUE((*sut)->ReadFrame(milliseconds(1000)).has_value());
  {
    const std::lock_guard<std::mutex> lock(world_mutex);
    const std::size_t before = world.server->MessagesSent();
    std::this_thread::sleep_for(milliseconds(100));
    EXPECT_LE(world.server->MessagesSent(), before + 3U);  // at most the frame under way
  }
  EXPECT_TRUE((*sut)->ReadFrame(milliseconds(1000)).has_value());
  sim::IgtlServerOptions no_device;
  EXPECT_EQ(sim::IgtlWorldServer::Start(no_device).error().kind, DeviceErrorKind::kDevice);
}

/// A simulated AUBO-i5 and its server.
struct ArmWorld {
  explicit ArmWorld(sim::IgtlServerFaults faults = {}) {
    arm = std::make_unique<sim::SimulatedArm>(sim::AuboI5(), sim::SimArmOptions{});
    sim::IgtlServerOptions s;
    s.role = sim::IgtlServerRole::kArm;
    s.arm = arm.get();
    s.period = milliseconds(4);
    s.status_every = 0U;
    s.faults = faults;
    auto started = sim::IgtlWorldServer::Start(s);
    EXPECT_TRUE(started.has_value());
    server = std::move(*started);
  }
  [[nodiscard]] IgtlArmOptions Options() const {
    IgtlArmOptions o;
    o.host = "127.0.0.1";
    o.port = server->Port();
    o.connect_timeout = milliseconds(2000);
    return o;
  }
  std::unique_ptr<sim::SimulatedArm> arm;
  std::unique_ptr<sim::IgtlWorldServer> server;
};

// [utest->req~igtl.arm~1]
// [utest->req~sim.igtl-server~1]
TEST(IgtlArmTest, GivenAReachablePose_WhenMoving_ThenItArrivesAndTheFlangeAgrees) {
  Trace("req~igtl.arm~1,req~sim.igtl-server~1");
  ArmWorld world;
  auto sut = IgtlArm::Connect(world.Options());
  ASSERT_TRUE(sut.has_value()) << sut.error().reason;
  EXPECT_EQ((*sut)->Identity().serial, "127.0.0.1:" + std::to_string(world.server->Port()) + "/FlangeToBase");
  const DeviceResult<FlangeSample> home = (*sut)->ReadFlange(milliseconds(1000));
  ASSERT_TRUE(home.has_value()) << home.error().reason;
  EXPECT_TRUE(
      PosesNear(*sim::ForwardKinematics(sim::AuboI5(), sim::kDefaultArmStart), home->base_T_flange, 1e-3, 1e-6));
  const Pose target = *sim::ForwardKinematics(sim::AuboI5(), sim::JointVector{{0.4, 0.2, -1.0, 0.3, 1.2, -0.5}});
  const DeviceResult<void> moved = (*sut)->MoveTo(target, milliseconds(3000));
  ASSERT_TRUE(moved.has_value()) << moved.error().reason;
  EXPECT_EQ(world.server->MovesReceived(), 1U);
  EXPECT_EQ((*sut)->Status(milliseconds(10))->state, ArmState::kIdle);
  steady_clock::time_point last = home->stamp;
  for (int k = 0; k < 3; ++k) {
    const auto before = steady_clock::now();
    const DeviceResult<FlangeSample> f = (*sut)->ReadFlange(milliseconds(1000));
    ASSERT_TRUE(f.has_value()) << f.error().reason;
    EXPECT_TRUE(PosesNear(target, f->base_T_flange, 1e-3, 1e-6));  // float32 of ~1 m: 0.1 µm
    EXPECT_GT(f->stamp, last);                                     // each one newer than the last returned
    EXPECT_LE(f->stamp, steady_clock::now());
    EXPECT_GE(f->stamp, before - milliseconds(100));
    last = f->stamp;
  }
}

// [utest->req~igtl.arm~1]
// [utest->req~sim.igtl-server~1]
TEST(IgtlArmTest, GivenAnUnreachablePose_WhenMoving_ThenRefusedWithTheBridgesStatusAndTheArmStays) {
  Trace("req~igtl.arm~1,req~sim.igtl-server~1");
  ArmWorld world;
  auto sut = IgtlArm::Connect(world.Options());
  ASSERT_TRUE(sut.has_value()) << sut.error().reason;
  const DeviceResult<FlangeSample> home = (*sut)->ReadFlange(milliseconds(1000));
  ASSERT_TRUE(home.has_value());
  const Pose far = MakePose(Mat3::Identity(), Vec3(3000.0, 0.0, 500.0));
  const DeviceResult<void> moved = (*sut)->MoveTo(far, milliseconds(3000));
  ASSERT_FALSE(moved.has_value());
  EXPECT_EQ(moved.error().kind, DeviceErrorKind::kDevice);
  EXPECT_NE(moved.error().reason.find("unreachable"), std::string::npos) << moved.error().reason;
  EXPECT_NE(moved.error().reason.find("TargetFlangeToBase"), std::string::npos) << moved.error().reason;
  EXPECT_NE(moved.error().reason.find("127.0.0.1:"), std::string::npos) << moved.error().reason;
  const DeviceResult<ArmStatus> status = (*sut)->Status(milliseconds(10));
  EXPECT_EQ(status->state, ArmState::kIdle);  // code 8 is a refusal, not a fault
  EXPECT_NE(status->message.find("refused"), std::string::npos);
  const DeviceResult<FlangeSample> after = (*sut)->ReadFlange(milliseconds(1000));
  ASSERT_TRUE(after.has_value());
  EXPECT_TRUE(PosesNear(home->base_T_flange, after->base_T_flange, 1e-3, 1e-6));
  // A pose that cannot be sent at all.
  Pose nan = far;
  nan.translation().y() = std::nan("");
  EXPECT_EQ((*sut)->MoveTo(nan, milliseconds(100)).error().kind, DeviceErrorKind::kDevice);
}

// [utest->req~igtl.arm~1]
TEST(IgtlArmTest, GivenASilentOrLostBridge_WhenMovingOrReading_ThenTimeoutOrDisconnected) {
  Trace("req~igtl.arm~1");
  {
    sim::IgtlServerFaults f;
    f.pause_at = 0U;
    f.pause = milliseconds(5000);
    ArmWorld world(f);
    auto sut = IgtlArm::Connect(world.Options());
    ASSERT_TRUE(sut.has_value()) << sut.error().reason;
    const Pose target = *sim::ForwardKinematics(sim::AuboI5(), sim::JointVector{{0.4, 0.2, -1.0, 0.3, 1.2, -0.5}});
    auto t0 = steady_clock::now();
    const DeviceResult<void> moved = (*sut)->MoveTo(target, milliseconds(300));
    auto took = steady_clock::now() - t0;
    ASSERT_FALSE(moved.has_value());
    EXPECT_EQ(moved.error().kind, DeviceErrorKind::kTimeout);
    EXPECT_GE(took, milliseconds(300));
    EXPECT_LT(took, milliseconds(1100));
    t0 = steady_clock::now();
    EXPECT_EQ((*sut)->ReadFlange(milliseconds(200)).error().kind, DeviceErrorKind::kTimeout);
    took = steady_clock::now() - t0;
    EXPECT_GE(took, milliseconds(200));
    EXPECT_LT(took, milliseconds(1000));
    EXPECT_EQ((*sut)->Status(milliseconds(10))->state, ArmState::kIdle);
  }
  {
    sim::IgtlServerFaults f;
    f.drop_after = 5U;
    ArmWorld world(f);
    auto sut = IgtlArm::Connect(world.Options());
    ASSERT_TRUE(sut.has_value()) << sut.error().reason;
    DeviceResult<FlangeSample> r;
    for (int k = 0; (k < 20) && r.has_value(); ++k) {
      r = (*sut)->ReadFlange(milliseconds(1000));
    }
    ASSERT_FALSE(r.has_value());
    EXPECT_EQ(r.error().kind, DeviceErrorKind::kDisconnected) << r.error().reason;
    EXPECT_NE(r.error().reason.find("FlangeToBase"), std::string::npos) << r.error().reason;
    EXPECT_EQ((*sut)->Status(milliseconds(10)).error().kind, DeviceErrorKind::kDisconnected);
  }
  // Options refused before connecting.
  IgtlArmOptions bad;
  bad.host = "127.0.0.1";
  bad.still_messages = 0U;
  EXPECT_EQ(IgtlArm::Connect(bad).error().kind, DeviceErrorKind::kDevice);
  bad.still_messages = 3U;
  bad.arrive_mm = std::nan("");
  EXPECT_EQ(IgtlArm::Connect(bad).error().kind, DeviceErrorKind::kDevice);
}

// [utest->req~igtl.tracker~1]
TEST(IgtlTrackerTest, GivenAHeaderStatingAHugeBody_WhenReading_ThenProtocolAndTheLinkIsGivenUp) {
  Trace("req~igtl.tracker~1");
  auto listener = sim::TcpListener::Listen();
  ASSERT_TRUE(listener.has_value()) << listener.error().reason;
  IgtlTrackerOptions o;
  o.host = "127.0.0.1";
  o.port = (*listener)->Port();
  o.connect_timeout = milliseconds(1000);
  auto sut = IgtlTracker::Connect(o);
  ASSERT_TRUE(sut.has_value()) << sut.error().reason;
  auto peer = (*listener)->Accept(milliseconds(1000));
  ASSERT_TRUE(peer.has_value()) << peer.error().reason;
  std::vector<std::uint8_t> bytes = LibraryTransform("ProbeToTracker", kRows);
  bytes[42] = 0x40U;  // a body of 2^62 bytes
  ASSERT_TRUE((*peer)->Write(bytes, milliseconds(1000)).has_value());
  const DeviceResult<TrackerFrame> first = (*sut)->ReadFrame(milliseconds(1000));
  ASSERT_FALSE(first.has_value());
  EXPECT_EQ(first.error().kind, DeviceErrorKind::kProtocol);
  EXPECT_NE(first.error().reason.find("framing lost"), std::string::npos) << first.error().reason;
  const DeviceResult<TrackerFrame> second = (*sut)->ReadFrame(milliseconds(10));
  ASSERT_FALSE(second.has_value());
  EXPECT_NE(second.error().reason.find("framing lost earlier"), std::string::npos) << second.error().reason;
  // Nobody accepting within the timeout: the listener says so.
  EXPECT_EQ((*listener)->Accept(milliseconds(20)).error().kind, DeviceErrorKind::kTimeout);
}

// [utest->req~igtl.arm~1]
// [utest->req~sim.igtl-server~1]
TEST(IgtlArmTest, GivenAnArmThatFailsOnItsMove_WhenMoving_ThenRefusedAndTheStateIsFault) {
  Trace("req~igtl.arm~1,req~sim.igtl-server~1");
  sim::SimArmOptions a;
  a.disconnect_at = 0U;
  sim::SimulatedArm arm(sim::AuboI5(), a);
  sim::IgtlServerOptions s;
  s.role = sim::IgtlServerRole::kArm;
  s.arm = &arm;
  s.period = milliseconds(4);
  auto server = sim::IgtlWorldServer::Start(s);
  ASSERT_TRUE(server.has_value()) << server.error().reason;
  IgtlArmOptions o;
  o.host = "127.0.0.1";
  o.port = (*server)->Port();
  auto sut = IgtlArm::Connect(o);
  ASSERT_TRUE(sut.has_value()) << sut.error().reason;
  ASSERT_TRUE((*sut)->ReadFlange(milliseconds(1000)).has_value());
  const Pose target = *sim::ForwardKinematics(sim::AuboI5(), sim::JointVector{{0.4, 0.2, -1.0, 0.3, 1.2, -0.5}});
  const DeviceResult<void> moved = (*sut)->MoveTo(target, milliseconds(2000));
  ASSERT_FALSE(moved.has_value());
  EXPECT_EQ(moved.error().kind, DeviceErrorKind::kDevice);
  EXPECT_NE(moved.error().reason.find("hardware failure"), std::string::npos) << moved.error().reason;
  EXPECT_NE(moved.error().reason.find("code 18"), std::string::npos) << moved.error().reason;
  const DeviceResult<ArmStatus> status = (*sut)->Status(milliseconds(10));
  ASSERT_TRUE(status.has_value());
  EXPECT_EQ(status->state, ArmState::kFault);
  // The server then finds the arm gone and closes the link.
  EXPECT_EQ((*sut)->ReadFlange(milliseconds(1000)).error().kind, DeviceErrorKind::kDisconnected);
}

/// The big-endian bytes of a float32.
void PutFloat(std::vector<std::uint8_t>& out, float f) {
  std::uint32_t bits = 0U;
  std::memcpy(&bits, &f, sizeof(bits));
  for (int shift = 24; shift >= 0; shift -= 8) {
    out.push_back(static_cast<std::uint8_t>(bits >> static_cast<unsigned>(shift)));
  }
}

/// A 3 × 4 block given row by row as OpenIGTLink's 12 float32: the rotation's columns, then the translation.
std::vector<std::uint8_t> PoseBody(const float (&rows)[3][4]) {
  std::vector<std::uint8_t> body;
  for (int j = 0; j < 4; ++j) {
    for (int i = 0; i < 3; ++i) {
      PutFloat(body, rows[i][j]);
    }
  }
  return body;
}

/// One message laid out by hand: version 1, the type and the name (cut to their fields, NUL-padded),
/// the timestamp, the body's size and CRC-64, then the body.
std::vector<std::uint8_t> RawMessage(const std::string& type, const std::string& name,
                                     const std::vector<std::uint8_t>& body, std::uint64_t timestamp = 0U) {
  std::vector<std::uint8_t> m(kIgtlHeaderBytes, 0U);
  m[1] = 1U;
  std::copy_n(type.begin(), std::min<std::size_t>(type.size(), 12U), m.begin() + 2);
  std::copy_n(name.begin(), std::min<std::size_t>(name.size(), 20U), m.begin() + 14);
  const auto put = [&m](std::size_t at, std::uint64_t v) {
    for (std::size_t i = 0U; i < 8U; ++i) {
      m[at + i] = static_cast<std::uint8_t>(v >> (56U - (8U * i)));
    }
  };
  put(34U, timestamp);
  put(42U, body.size());
  put(50U, Crc64Ecma(body.data(), body.size()));
  m.insert(m.end(), body.begin(), body.end());
  return m;
}

/// A STATUS body: code, subcode 0, the error name, the text and its NUL.
std::vector<std::uint8_t> StatusBody(std::uint16_t code, const std::string& error_name, const std::string& text) {
  std::vector<std::uint8_t> b(30U, 0U);
  b[0] = static_cast<std::uint8_t>(code >> 8U);
  b[1] = static_cast<std::uint8_t>(code & 0xFFU);
  std::copy_n(error_name.begin(), std::min<std::size_t>(error_name.size(), 20U), b.begin() + 10);
  b.resize(30U + text.size() + 1U, 0U);  // the text and its NUL
  std::copy(text.begin(), text.end(), b.begin() + 30);
  return b;
}

/// The rows of a pose (a 3 × 4 block).
void ToRows(const Pose& p, float (&rows)[3][4]) {
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 4; ++j) {
      rows[i][j] = static_cast<float>(p.matrix()(i, j));
    }
  }
}

// [utest->req~igtl.message~1]
TEST(IgtlMessageTest, GivenMessagesLaidOutByHand_WhenDecoding_ThenEachLayoutFaultIsRefusedAndFullFieldsAccepted) {
  Trace("req~igtl.message~1");
  const auto refused = [](const std::vector<std::uint8_t>& bytes, const std::string& words) {
    const DeviceResult<IgtlMessage> r = Decode(bytes);
    if (r.has_value()) {
      return ::testing::AssertionFailure() << "accepted";
    }
    if (r.error().kind != DeviceErrorKind::kProtocol || r.error().reason.find(words) == std::string::npos) {
      return ::testing::AssertionFailure() << r.error().reason;
    }
    return ::testing::AssertionSuccess() << r.error().reason;
  };
  const std::vector<std::uint8_t> pose = PoseBody(kRows);
  // A device name filling its 20 bytes (no NUL): accepted whole.
  const DeviceResult<IgtlMessage> full = Decode(RawMessage("TRANSFORM", "ABCDEFGHIJKLMNOPQRST", pose));
  ASSERT_TRUE(full.has_value()) << full.error().reason;
  EXPECT_EQ(full->device_name, "ABCDEFGHIJKLMNOPQRST");
  EXPECT_DOUBLE_EQ(full->base_T_x.translation().z(), 1500.0);
  // TRANSFORM bodies of 44 and 52 bytes.
  EXPECT_TRUE(refused(RawMessage("TRANSFORM", "Probe", std::vector<std::uint8_t>(pose.begin(), pose.end() - 4)),
                      "body of 44 bytes, not 48"));
  std::vector<std::uint8_t> longer = pose;
  longer.resize(52U, 0U);
  EXPECT_TRUE(refused(RawMessage("TRANSFORM", "Probe", longer), "body of 52 bytes, not 48"));
  // A NaN in the rotation (not the translation).
  float nan_rotation[3][4] = {{1.0F, 0.0F, 0.0F, 0.0F}, {0.0F, 1.0F, 0.0F, 0.0F}, {0.0F, 0.0F, 1.0F, 0.0F}};
  nan_rotation[2][1] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_TRUE(refused(RawMessage("TRANSFORM", "Probe", PoseBody(nan_rotation)), "not finite"));
  // A type with a control byte.
  EXPECT_TRUE(refused(RawMessage("TRANS\x01", "Probe", pose), "type or device name empty or not printable"));
  // TDATA: 69 bytes; a bad CRC; an element whose pose is not a rotation.
  EXPECT_TRUE(refused(RawMessage("TDATA", "Tracker", std::vector<std::uint8_t>(69U, 0U)), "not a multiple of 70"));
  std::vector<std::uint8_t> element(22U, 0U);
  const std::string probe = "ProbeToTracker";
  std::copy(probe.begin(), probe.end(), element.begin());
  element[20] = 1U;  // 6D
  float skew[3][4] = {{1.01F, 0.0F, 0.0F, 0.0F}, {0.0F, 1.0F, 0.0F, 0.0F}, {0.0F, 0.0F, 1.0F, 0.0F}};
  std::vector<std::uint8_t> bad_element = element;
  const std::vector<std::uint8_t> skew_body = PoseBody(skew);
  bad_element.insert(bad_element.end(), skew_body.begin(), skew_body.end());
  EXPECT_TRUE(refused(RawMessage("TDATA", "Tracker", bad_element), "element 0 'ProbeToTracker': rotation not"));
  std::vector<std::uint8_t> good_element = element;
  good_element.insert(good_element.end(), pose.begin(), pose.end());
  std::vector<std::uint8_t> tdata_crc = RawMessage("TDATA", "Tracker", good_element);
  tdata_crc.back() ^= 0x01U;
  EXPECT_TRUE(refused(tdata_crc, "TDATA 'Tracker': body CRC"));
  const DeviceResult<IgtlMessage> tdata = Decode(RawMessage("TDATA", "Tracker", good_element));
  ASSERT_TRUE(tdata.has_value()) << tdata.error().reason;
  ASSERT_EQ(tdata->elements.size(), 1U);
  EXPECT_EQ(tdata->elements[0].name, "ProbeToTracker");
  // STATUS: 10 bytes; a bad CRC; a text of 300 bytes, of which 256 are kept.
  EXPECT_TRUE(refused(RawMessage("STATUS", "Target", std::vector<std::uint8_t>(10U, 0U)), "body of 10 bytes is not"));
  std::vector<std::uint8_t> status_crc = RawMessage("STATUS", "Target", StatusBody(8U, "unreachable", "far"));
  status_crc[kIgtlHeaderBytes] ^= 0x01U;
  EXPECT_TRUE(refused(status_crc, "STATUS 'Target': body CRC"));
  const DeviceResult<IgtlMessage> long_text =
      Decode(RawMessage("STATUS", "Target", StatusBody(8U, "unreachable", std::string(300U, 'x'))));
  ASSERT_TRUE(long_text.has_value()) << long_text.error().reason;
  EXPECT_EQ(long_text->status.text, std::string(256U, 'x'));
  EXPECT_EQ(long_text->status.error_name, "unreachable");
  // Names the encoder refuses: a control byte, a byte beyond '~'.
  EXPECT_FALSE(IgtlDeviceNameValid("Probe\x07"));
  EXPECT_FALSE(IgtlDeviceNameValid("Probe\x7f"));
  EXPECT_FALSE(IgtlDeviceNameValid("Sond\xc3\xa9"));
  EXPECT_TRUE(IgtlDeviceNameValid("Probe ~"));
  EXPECT_EQ(EncodeIgtlTransform("Probe\x7f", Pose::Identity(), 0U).error().kind, DeviceErrorKind::kProtocol);
}

/// A peer on loopback: the simulation's listener (a port the OS chose), and the
/// client it accepted as a stream of messages.
struct Peer {
  Peer() {
    auto opened = sim::TcpListener::Listen();
    EXPECT_TRUE(opened.has_value());
    listener = std::move(*opened);
  }
  [[nodiscard]] bool Accept() {
    auto accepted = listener->Accept(milliseconds(2000));
    if (!accepted) {
      return false;
    }
    stream = std::make_unique<igtl_detail::IgtlStream>(std::move(*accepted), "peer");
    return true;
  }
  [[nodiscard]] bool Send(const std::vector<std::uint8_t>& bytes) const {
    return stream->Send(bytes, steady_clock::now() + milliseconds(2000)).has_value();
  }
  [[nodiscard]] std::uint16_t Port() const { return listener->Port(); }
  std::unique_ptr<sim::TcpListener> listener;
  std::unique_ptr<igtl_detail::IgtlStream> stream;
};

/// A port the OS gave and nobody listens on any more.
std::uint16_t ClosedPort() { return test::ClosedLoopbackPort(); }

/// The adapter's arm options for a peer.
IgtlArmOptions ArmOptionsFor(std::uint16_t port) {
  IgtlArmOptions o;
  o.host = "127.0.0.1";
  o.port = port;
  o.connect_timeout = milliseconds(2000);
  return o;
}

/// A TRANSFORM of the flange at this pose.
std::vector<std::uint8_t> FlangeMessage(const Pose& p, const std::string& name = "FlangeToBase") {
  float rows[3][4];
  ToRows(p, rows);
  return RawMessage("TRANSFORM", name, PoseBody(rows));
}

// [utest->req~igtl.arm~1]
TEST(IgtlArmTest, GivenOtherMessagesAmongTheFlanges_WhenReadingAndMoving_ThenTheyAreSkippedAndTheMoveArrives) {
  Trace("req~igtl.arm~1");
  Peer peer;
  auto sut = IgtlArm::Connect(ArmOptionsFor(peer.Port()));
  ASSERT_TRUE(sut.has_value()) << sut.error().reason;
  ASSERT_TRUE(peer.Accept());
  const Pose home = MakePose(Mat3::Identity(), Vec3(300.0, 0.0, 400.0));
  const Pose target = MakePose(RotationFromTenthsOfDegree(0, 0, 900), Vec3(250.0, 50.0, 450.0));
  // Reading: a STATUS and another device's TRANSFORM, then the flange.
  ASSERT_TRUE(peer.Send(RawMessage("STATUS", "Controller", StatusBody(1U, "", "ok"))));
  ASSERT_TRUE(peer.Send(FlangeMessage(target, "ToolToBase")));
  ASSERT_TRUE(peer.Send(FlangeMessage(home)));
  const DeviceResult<FlangeSample> read = (*sut)->ReadFlange(milliseconds(1000));
  ASSERT_TRUE(read.has_value()) << read.error().reason;
  EXPECT_TRUE(PosesNear(home, read->base_T_flange, 1e-4, 1e-6));
  // Moving: a STATUS OK of the target, a refusal of another device, another device at the target, a
  // TRANSFORM of the target's own name, then three flanges at the target.
  ASSERT_TRUE(peer.Send(RawMessage("STATUS", "TargetFlangeToBase", StatusBody(1U, "", "accepted"))));
  ASSERT_TRUE(peer.Send(RawMessage("STATUS", "Gripper", StatusBody(3U, "panic", "gripper"))));
  ASSERT_TRUE(peer.Send(FlangeMessage(target, "ToolToBase")));
  ASSERT_TRUE(peer.Send(RawMessage("GET_STATUS", "FlangeToBase", {})));
  for (int k = 0; k < 3; ++k) {
    ASSERT_TRUE(peer.Send(FlangeMessage(target)));
  }
  const DeviceResult<void> moved = (*sut)->MoveTo(target, milliseconds(2000));
  ASSERT_TRUE(moved.has_value()) << moved.error().reason;
  const DeviceResult<ArmStatus> status = (*sut)->Status(milliseconds(10));
  ASSERT_TRUE(status.has_value());
  EXPECT_EQ(status->state, ArmState::kIdle);
  EXPECT_EQ(status->message, "arrived at the target");
  // The bridge received the target.
  const DeviceResult<igtl_detail::ReceivedMessage> sent = peer.stream->Read(steady_clock::now() + milliseconds(1000));
  ASSERT_TRUE(sent.has_value()) << sent.error().reason;
  EXPECT_EQ(sent->message.device_name, "TargetFlangeToBase");
  EXPECT_TRUE(PosesNear(target, sent->message.base_T_x, 1e-4, 1e-6));
}

// [utest->req~igtl.arm~1]
TEST(IgtlArmTest, GivenARefusalWithAPanicOrShutDownCode_WhenMoving_ThenTheStateIsFault) {
  Trace("req~igtl.arm~1");
  Peer peer;
  auto sut = IgtlArm::Connect(ArmOptionsFor(peer.Port()));
  ASSERT_TRUE(sut.has_value()) << sut.error().reason;
  ASSERT_TRUE(peer.Accept());
  const Pose target = MakePose(Mat3::Identity(), Vec3(250.0, 50.0, 450.0));
  for (const std::uint16_t code : {std::uint16_t{3U}, std::uint16_t{19U}, std::uint16_t{8U}}) {
    ASSERT_TRUE(peer.Send(RawMessage("STATUS", "TargetFlangeToBase", StatusBody(code, "stopped", "by the bridge"))));
    const DeviceResult<void> moved = (*sut)->MoveTo(target, milliseconds(1000));
    ASSERT_FALSE(moved.has_value());
    EXPECT_EQ(moved.error().kind, DeviceErrorKind::kDevice);
    EXPECT_NE(moved.error().reason.find("code " + std::to_string(code)), std::string::npos) << moved.error().reason;
    const DeviceResult<ArmStatus> status = (*sut)->Status(milliseconds(10));
    ASSERT_TRUE(status.has_value());
    EXPECT_EQ(status->state, (code == 8U) ? ArmState::kIdle : ArmState::kFault) << code;
  }
}

// [utest->req~igtl.arm~1]
TEST(IgtlArmTest, GivenABridgeThatClosed_WhenMoving_ThenTheTargetIsNotSentAndDisconnected) {
  Trace("req~igtl.arm~1");
  Peer peer;
  auto sut = IgtlArm::Connect(ArmOptionsFor(peer.Port()));
  ASSERT_TRUE(sut.has_value()) << sut.error().reason;
  ASSERT_TRUE(peer.Accept());
  peer.stream->Close();
  const DeviceResult<FlangeSample> read = (*sut)->ReadFlange(milliseconds(1000));
  ASSERT_FALSE(read.has_value());
  EXPECT_EQ(read.error().kind, DeviceErrorKind::kDisconnected);
  EXPECT_NE(read.error().reason.find("closed by the other end"), std::string::npos) << read.error().reason;
  const DeviceResult<void> moved = (*sut)->MoveTo(Pose::Identity(), milliseconds(1000));
  ASSERT_FALSE(moved.has_value());
  EXPECT_EQ(moved.error().kind, DeviceErrorKind::kDisconnected);
  EXPECT_NE(moved.error().reason.find("(TargetFlangeToBase)"), std::string::npos) << moved.error().reason;
  EXPECT_NE(moved.error().reason.find("link closed"), std::string::npos) << moved.error().reason;
}

// [utest->req~igtl.arm~1]
TEST(IgtlArmTest, GivenBadOptionsOrNoBridge_WhenConnecting_ThenRefusedNamingWhatIsWrong) {
  Trace("req~igtl.arm~1");
  const std::uint16_t port = ClosedPort();
  const IgtlArmOptions good = ArmOptionsFor(port);
  std::vector<IgtlArmOptions> bad(6U, good);
  bad[0].host.clear();
  bad[1].flange = std::string(21U, 'f');
  bad[2].target = "Target\x07";
  bad[3].arrive_deg = std::numeric_limits<double>::infinity();
  bad[4].arrive_mm = 0.0;
  bad[5].arrive_deg = -0.1;
  for (const IgtlArmOptions& o : bad) {
    const auto sut = IgtlArm::Connect(o);
    ASSERT_FALSE(sut.has_value());
    EXPECT_EQ(sut.error().kind, DeviceErrorKind::kDevice) << sut.error().reason;
  }
  const auto refused = IgtlArm::Connect(good);
  ASSERT_FALSE(refused.has_value());
  EXPECT_EQ(refused.error().kind, DeviceErrorKind::kDisconnected);
  EXPECT_NE(refused.error().reason.find("(FlangeToBase) 127.0.0.1:" + std::to_string(port)), std::string::npos)
      << refused.error().reason;
}

// [utest->req~igtl.tracker~1]
TEST(IgtlTrackerTest, GivenNoHostAHostThatDoesNotResolveOrAnAddressRefusedAtOnce_WhenConnecting_ThenRefused) {
  Trace("req~igtl.tracker~1");
  IgtlTrackerOptions o;
  o.connect_timeout = milliseconds(2000);
  EXPECT_EQ(IgtlTracker::Connect(o).error().kind, DeviceErrorKind::kDevice);
  // .invalid is reserved never to resolve (RFC 6761, section 6.4).
  o.host = "name.invalid";
  o.port = 18944U;
  const auto unknown = IgtlTracker::Connect(o);
  ASSERT_FALSE(unknown.has_value());
  EXPECT_EQ(unknown.error().kind, DeviceErrorKind::kDisconnected);
  EXPECT_NE(unknown.error().reason.find("name.invalid:18944: cannot connect"), std::string::npos)
      << unknown.error().reason;
  EXPECT_NE(unknown.error().reason.find("cannot resolve the host name"), std::string::npos) << unknown.error().reason;
  // A multicast address: the kernel refuses a TCP connect to it at once (ENETUNREACH), no packet is sent.
  o.host = "224.0.0.1";
  const auto t0 = steady_clock::now();
  const auto multicast = IgtlTracker::Connect(o);
  ASSERT_FALSE(multicast.has_value());
  EXPECT_EQ(multicast.error().kind, DeviceErrorKind::kDisconnected);
  EXPECT_NE(multicast.error().reason.find("224.0.0.1:18944: cannot connect"), std::string::npos)
      << multicast.error().reason;
  EXPECT_LT(steady_clock::now() - t0, milliseconds(1000));
}

// [utest->req~igtl.tracker~1]
TEST(IgtlTrackerTest, GivenAListenerWhoseQueueIsFull_WhenConnecting_ThenTimeoutAfterTheConnectTimeout) {
  Trace("req~igtl.tracker~1");
  const test::LoopbackListener peer(0);  // never accepts: its backlog of 0 holds one, then the kernel drops SYNs
  IgtlTrackerOptions o;
  o.host = "127.0.0.1";
  o.port = peer.Port();
  o.connect_timeout = milliseconds(200);
  std::vector<std::unique_ptr<IgtlTracker>> queued;
  DeviceResult<std::unique_ptr<IgtlTracker>> r;
  steady_clock::duration took{};
  for (int k = 0; (k < 8) && r.has_value(); ++k) {
    const auto t0 = steady_clock::now();
    r = IgtlTracker::Connect(o);
    took = steady_clock::now() - t0;
    if (r) {
      queued.push_back(std::move(*r));
    }
  }
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(r.error().kind, DeviceErrorKind::kTimeout) << r.error().reason;
  EXPECT_NE(r.error().reason.find("no connection within 200 ms"), std::string::npos) << r.error().reason;
  EXPECT_GE(took, milliseconds(200));
  EXPECT_LT(took, milliseconds(1000));
  EXPECT_GE(queued.size(), 1U);
}

// [utest->req~igtl.tracker~1]
TEST(IgtlTrackerTest, GivenOneToolConfiguredOfTwoServed_WhenReadingFrames_ThenTheOtherIsIgnoredInBothModes) {
  Trace("req~igtl.tracker~1");
  TrackerWorld world;
  for (const bool tdata : {false, true}) {
    IgtlTrackerOptions o = world.Options(tdata);
    o.tools = {{"marker", "MarkerToTracker"}};
    auto sut = IgtlTracker::Connect(o);
    ASSERT_TRUE(sut.has_value()) << sut.error().reason;
    for (int k = 0; k < 3; ++k) {
      const DeviceResult<TrackerFrame> f = (*sut)->ReadFrame(milliseconds(1000));
      ASSERT_TRUE(f.has_value()) << f.error().reason;
      ASSERT_EQ(f->tools.size(), 1U);
      EXPECT_TRUE(f->tools[0].visible);
      EXPECT_TRUE(PosesNear(kMarker, f->tools[0].tracker_T_tool, 1.0, ToRadians(1.0)));
    }
  }
}

// [utest->req~igtl.tracker~1]
TEST(IgtlTrackerTest, GivenAMessageSplitAcrossReads_WhenReading_ThenTimeoutKeepsThePartAndTheFrameFollows) {
  Trace("req~igtl.tracker~1");
  Peer peer;
  IgtlTrackerOptions o;
  o.host = "127.0.0.1";
  o.port = peer.Port();
  o.tools = {{"probe", "ProbeToTracker"}};
  auto sut = IgtlTracker::Connect(o);
  ASSERT_TRUE(sut.has_value()) << sut.error().reason;
  ASSERT_TRUE(peer.Accept());
  const std::vector<std::uint8_t> whole = RawMessage("TRANSFORM", "ProbeToTracker", PoseBody(kRows), 5U);
  const std::size_t cut = kIgtlHeaderBytes + 10U;
  ASSERT_TRUE(peer.Send(std::vector<std::uint8_t>(whole.begin(), whole.begin() + cut)));
  std::this_thread::sleep_for(milliseconds(50));
  const DeviceResult<TrackerFrame> part = (*sut)->ReadFrame(milliseconds(100));
  ASSERT_FALSE(part.has_value());
  EXPECT_EQ(part.error().kind, DeviceErrorKind::kTimeout);
  EXPECT_NE(part.error().reason.find("(68 bytes pending)"), std::string::npos) << part.error().reason;
  ASSERT_TRUE(peer.Send(std::vector<std::uint8_t>(whole.begin() + cut, whole.end())));
  const DeviceResult<TrackerFrame> f = (*sut)->ReadFrame(milliseconds(1000));
  ASSERT_TRUE(f.has_value()) << f.error().reason;
  ASSERT_TRUE(f->tools[0].visible);
  EXPECT_TRUE(PosesNear(MakePose(RotationFromTenthsOfDegree(0, 0, 300), Vec3(10.0, -20.0, 1500.0)),
                        f->tools[0].tracker_T_tool, 1e-4, 1e-6));
  EXPECT_EQ((*sut)->LastHeaderTimestamp(), 5U);
  // The peer closes: kDisconnected, and so for every later read.
  peer.stream->Close();
  EXPECT_EQ((*sut)->ReadFrame(milliseconds(1000)).error().kind, DeviceErrorKind::kDisconnected);
  EXPECT_EQ((*sut)->ReadFrame(milliseconds(10)).error().kind, DeviceErrorKind::kDisconnected);
}

// [utest->req~igtl.tracker~1]
TEST(IgtlStreamTest, GivenAMessageOfMoreThanAMebibyteAndOneBehindIt_WhenReading_ThenBothComeWholeInOrder) {
  Trace("req~igtl.tracker~1");
  Peer peer;
  auto sut = igtl_detail::IgtlStream::Connect("127.0.0.1", peer.Port(), milliseconds(2000));
  ASSERT_TRUE(sut.has_value()) << sut.error().reason;
  ASSERT_TRUE(peer.Accept());
  // 1.5 MiB of zeros (its CRC-64 is 0), then a TRANSFORM: its last 10 bytes and the TRANSFORM arrive
  // together after a pause, so that the read which completes the big message holds the next one too.
  const std::vector<std::uint8_t> big = RawMessage("BLOB", "Big", std::vector<std::uint8_t>(1536U * 1024U, 0U), 1U);
  std::vector<std::uint8_t> tail(big.end() - 10, big.end());
  const std::vector<std::uint8_t> next = RawMessage("TRANSFORM", "ProbeToTracker", PoseBody(kRows), 2U);
  tail.insert(tail.end(), next.begin(), next.end());
  std::atomic<bool> sent{false};
  std::thread sender([&]() {
    const bool head =
        peer.stream
            ->Send(std::vector<std::uint8_t>(big.begin(), big.end() - 10), steady_clock::now() + milliseconds(5000))
            .has_value();
    std::this_thread::sleep_for(milliseconds(200));
    sent = head && peer.Send(tail);
  });
  const DeviceResult<igtl_detail::ReceivedMessage> first = (*sut)->Read(steady_clock::now() + milliseconds(5000));
  const DeviceResult<igtl_detail::ReceivedMessage> second = (*sut)->Read(steady_clock::now() + milliseconds(5000));
  sender.join();
  EXPECT_TRUE(sent.load());
  ASSERT_TRUE(first.has_value()) << first.error().reason;
  EXPECT_EQ(first->message.type, "BLOB");
  EXPECT_EQ(first->message.device_name, "Big");
  EXPECT_EQ(first->message.timestamp, 1U);
  ASSERT_TRUE(second.has_value()) << second.error().reason;
  EXPECT_EQ(second->message.kind, IgtlMessageKind::kTransform);
  EXPECT_EQ(second->message.timestamp, 2U);
  EXPECT_DOUBLE_EQ(second->message.base_T_x.translation().z(), 1500.0);
}

// [utest->req~igtl.arm~1]
TEST(IgtlStreamTest, GivenAPeerThatDoesNotRead_WhenSendingMoreThanTheBuffersHold_ThenTimeoutOrSentOnceItReads) {
  Trace("req~igtl.arm~1");
  Peer peer;
  auto sut = igtl_detail::IgtlStream::Connect("127.0.0.1", peer.Port(), milliseconds(2000));
  ASSERT_TRUE(sut.has_value()) << sut.error().reason;
  ASSERT_TRUE(peer.Accept());
  // 12 MiB (within the 16 MiB a message may have), far more than the socket buffers hold.
  const std::vector<std::uint8_t> big = RawMessage("BLOB", "Big", std::vector<std::uint8_t>(12U * 1024U * 1024U, 0U));
  // The peer reads after 200 ms: the send waits for it and finishes.
  DeviceResult<igtl_detail::ReceivedMessage> received;
  std::thread reader([&]() {
    std::this_thread::sleep_for(milliseconds(200));
    received = peer.stream->Read(steady_clock::now() + milliseconds(10000));
  });
  const DeviceResult<void> sent = (*sut)->Send(big, steady_clock::now() + milliseconds(10000));
  reader.join();
  ASSERT_TRUE(sent.has_value()) << sent.error().reason;
  ASSERT_TRUE(received.has_value()) << received.error().reason;
  EXPECT_EQ(received->message.type, "BLOB");
  // Now it does not read: the send ends at its deadline, saying how far it got.
  const auto t0 = steady_clock::now();
  const DeviceResult<void> stuck = (*sut)->Send(big, steady_clock::now() + milliseconds(300));
  const auto took = steady_clock::now() - t0;
  ASSERT_FALSE(stuck.has_value());
  EXPECT_EQ(stuck.error().kind, DeviceErrorKind::kTimeout);
  EXPECT_NE(stuck.error().reason.find("send not finished by the deadline"), std::string::npos) << stuck.error().reason;
  EXPECT_GE(took, milliseconds(300));
  EXPECT_LT(took, milliseconds(1500));
  // poll() failing (no descriptor allowed, EINVAL): the send and the receive fail at once, not spin.
  DeviceResult<void> unsent;
  DeviceResult<igtl_detail::ReceivedMessage> unreceived;
  steady_clock::duration failed_after{};
  {
    const DescriptorLimit none(true);
    ASSERT_TRUE(none.Ok());
    const auto t1 = steady_clock::now();
    unsent = (*sut)->Send(big, steady_clock::now() + milliseconds(2000));  // more than the buffers take
    unreceived = peer.stream->Read(steady_clock::now() + milliseconds(2000));
    failed_after = steady_clock::now() - t1;
  }
  ASSERT_FALSE(unsent.has_value());
  EXPECT_EQ(unsent.error().kind, DeviceErrorKind::kDisconnected);
  EXPECT_NE(unsent.error().reason.find("send failed"), std::string::npos) << unsent.error().reason;
  EXPECT_NE(unsent.error().reason.find("poll: "), std::string::npos) << unsent.error().reason;
  ASSERT_FALSE(unreceived.has_value());
  EXPECT_EQ(unreceived.error().kind, DeviceErrorKind::kDisconnected);
  EXPECT_NE(unreceived.error().reason.find("link lost"), std::string::npos) << unreceived.error().reason;
  EXPECT_NE(unreceived.error().reason.find("poll: "), std::string::npos) << unreceived.error().reason;
  EXPECT_LT(failed_after, milliseconds(1000));
  // A link that failed is dropped: both ends are closed, and say so on every later call.
  EXPECT_TRUE((*sut)->Closed());
  EXPECT_TRUE(peer.stream->Closed());
  EXPECT_EQ(peer.stream->Read(steady_clock::now()).error().kind, DeviceErrorKind::kDisconnected);
}

// [utest->req~igtl.tracker~1]
// [utest->req~sim.igtl-server~1]
TEST(IgtlStreamTest, GivenNoDescriptorLeft_WhenConnectingListeningOrAccepting_ThenEachFailsSayingWhy) {
  Trace("req~igtl.tracker~1,req~sim.igtl-server~1");
  Peer peer;
  auto client = igtl_detail::IgtlStream::Connect("127.0.0.1", peer.Port(), milliseconds(2000));
  ASSERT_TRUE(client.has_value()) << client.error().reason;
  DeviceResult<std::unique_ptr<igtl_detail::IgtlStream>> connected;
  DeviceResult<std::unique_ptr<sim::DeviceLink>> accepted;
  DeviceResult<std::unique_ptr<sim::IgtlWorldServer>> server;
  DeviceResult<std::unique_ptr<sim::DeviceLink>> polled;
  steady_clock::duration poll_took{};
  sim::SimulatedTracker tracker{sim::SimTrackerOptions{}};
  sim::IgtlServerOptions s;
  s.tracker = &tracker;
  {
    const DescriptorLimit full(false);
    ASSERT_TRUE(full.Ok());
    connected = igtl_detail::IgtlStream::Connect("127.0.0.1", peer.Port(), milliseconds(1000));
    accepted = peer.listener->Accept(milliseconds(1000));
    server = sim::IgtlWorldServer::Start(s);
  }
  {
    const DescriptorLimit none(true);
    ASSERT_TRUE(none.Ok());
    const auto t0 = steady_clock::now();
    polled = peer.listener->Accept(milliseconds(2000));
    poll_took = steady_clock::now() - t0;
  }
  ASSERT_FALSE(connected.has_value());
  EXPECT_EQ(connected.error().kind, DeviceErrorKind::kDisconnected);
  EXPECT_NE(connected.error().reason.find("127.0.0.1:" + std::to_string(peer.Port()) + ": cannot connect ("),
            std::string::npos)
      << connected.error().reason;
  EXPECT_NE(connected.error().reason.find("Too many open files"), std::string::npos) << connected.error().reason;
  ASSERT_FALSE(accepted.has_value());
  EXPECT_NE(accepted.error().reason.find("accept: Too many open files"), std::string::npos) << accepted.error().reason;
  ASSERT_FALSE(server.has_value());
  EXPECT_EQ(server.error().kind, DeviceErrorKind::kDevice);
  EXPECT_NE(server.error().reason.find("OpenIGTLink server: "), std::string::npos) << server.error().reason;
  EXPECT_NE(server.error().reason.find("socket: Too many open files"), std::string::npos) << server.error().reason;
  // poll() itself failing: no client, at once rather than after the timeout.
  ASSERT_FALSE(polled.has_value());
  EXPECT_NE(polled.error().reason.find("poll: "), std::string::npos) << polled.error().reason;
  EXPECT_LT(poll_took, milliseconds(1000));
  // With descriptors again, the client that waited is accepted.
  EXPECT_TRUE(peer.Accept());
}

/// An arm whose reads time out or give a pose 20 m away, which OpenIGTLink does not carry here.
class UnsendableArm final : public Arm {
 public:
  DeviceResult<FlangeSample> ReadFlange(Timeout /*timeout*/) override {
    const int n = reads.fetch_add(1) + 1;
    if ((n % 2) == 1) {
      return tl::make_unexpected(DeviceError{DeviceErrorKind::kTimeout, "no flange yet"});
    }
    FlangeSample s;
    s.base_T_flange = MakePose(Mat3::Identity(), Vec3(0.0, 0.0, 20000.0));
    return s;
  }
  DeviceResult<void> MoveTo(const Pose& /*base_T_flange*/, Timeout /*timeout*/) override { return {}; }
  DeviceResult<ArmStatus> Status(Timeout /*timeout*/) override { return ArmStatus{}; }
  [[nodiscard]] DeviceIdentity Identity() const override { return {"unsendable", "0"}; }
  std::atomic<int> reads{0};
};

// [utest->req~sim.igtl-server~1]
TEST(IgtlServerTest, GivenAnArmWhoseReadsFailOrCannotBeSent_WhenServing_ThenNothingIsSent) {
  Trace("req~sim.igtl-server~1");
  UnsendableArm arm;
  sim::IgtlServerOptions s;
  s.role = sim::IgtlServerRole::kArm;
  s.arm = &arm;
  s.period = milliseconds(4);
  auto server = sim::IgtlWorldServer::Start(s);
  ASSERT_TRUE(server.has_value()) << server.error().reason;
  auto sut = IgtlArm::Connect(ArmOptionsFor((*server)->Port()));
  ASSERT_TRUE(sut.has_value()) << sut.error().reason;
  EXPECT_EQ((*sut)->ReadFlange(milliseconds(300)).error().kind, DeviceErrorKind::kTimeout);
  EXPECT_GE(arm.reads.load(), 4);
  EXPECT_EQ((*server)->MessagesSent(), 0U);
}

// [utest->req~sim.igtl-server~1]
TEST(IgtlServerTest, GivenClientMessagesTheArmServerDoesNotServe_WhenSent_ThenOnlyTheTargetMovesTheArm) {
  Trace("req~sim.igtl-server~1");
  ArmWorld world;
  auto client = igtl_detail::IgtlStream::Connect("127.0.0.1", world.server->Port(), milliseconds(2000));
  ASSERT_TRUE(client.has_value()) << client.error().reason;
  const Pose target = *sim::ForwardKinematics(sim::AuboI5(), sim::JointVector{{0.4, 0.2, -1.0, 0.3, 1.2, -0.5}});
  std::vector<std::uint8_t> burst;
  const auto add = [&burst](const std::vector<std::uint8_t>& m) { burst.insert(burst.end(), m.begin(), m.end()); };
  std::vector<std::uint8_t> corrupt = FlangeMessage(target, "TargetFlangeToBase");
  corrupt[kIgtlHeaderBytes] ^= 0xFFU;
  add(corrupt);                                                              // a bad CRC: ignored
  add(FlangeMessage(target, "OtherToBase"));                                 // another device's TRANSFORM
  add(RawMessage("STATUS", "TargetFlangeToBase", StatusBody(1U, "", "x")));  // not a TRANSFORM
  for (int k = 0; k < 70; ++k) {                                             // more than one tick serves
    add(RawMessage("GET_STATUS", "Client", {}));
  }
  add(FlangeMessage(target, "TargetFlangeToBase"));  // the one move
  ASSERT_TRUE((*client)->Send(burst, steady_clock::now() + milliseconds(2000)).has_value());
  const auto end = steady_clock::now() + milliseconds(5000);
  while ((world.server->MovesReceived() == 0U) && (steady_clock::now() < end)) {
    std::this_thread::sleep_for(milliseconds(10));
  }
  std::this_thread::sleep_for(milliseconds(100));
  EXPECT_EQ(world.server->MovesReceived(), 1U);
  // The flange stream reaches the target.
  Pose last = Pose::Identity();
  for (int k = 0; k < 2000; ++k) {
    const DeviceResult<igtl_detail::ReceivedMessage> r = (*client)->Read(steady_clock::now() + milliseconds(1000));
    ASSERT_TRUE(r.has_value()) << r.error().reason;
    last = r->message.base_T_x;
    if (PosesNear(target, last, 1e-3, 1e-6)) {
      break;
    }
  }
  EXPECT_TRUE(PosesNear(target, last, 1e-3, 1e-6));
  // A tracker server takes no target: it goes on streaming its tools.
  TrackerWorld tracker_world;
  auto tracker_client = igtl_detail::IgtlStream::Connect("127.0.0.1", tracker_world.server->Port(), milliseconds(2000));
  ASSERT_TRUE(tracker_client.has_value()) << tracker_client.error().reason;
  ASSERT_TRUE((*tracker_client)
                  ->Send(FlangeMessage(target, "TargetFlangeToBase"), steady_clock::now() + milliseconds(2000))
                  .has_value());
  std::this_thread::sleep_for(milliseconds(50));
  int tools = 0;
  for (int k = 0; k < 10; ++k) {
    const DeviceResult<igtl_detail::ReceivedMessage> r =
        (*tracker_client)->Read(steady_clock::now() + milliseconds(1000));
    ASSERT_TRUE(r.has_value()) << r.error().reason;
    tools += (r->message.kind == IgtlMessageKind::kTransform) ? 1 : 0;
  }
  EXPECT_GE(tools, 5);
}

// [utest->req~sim.igtl-server~1]
TEST(IgtlServerTest, GivenTrackerFaults_WhenServing_ThenDroppedFramesSendNothingNaNIsSkippedAndADisconnectDrops) {
  Trace("req~sim.igtl-server~1");
  // Frames 0 to 19 dropped, the probe NaN throughout, the marker not served: nothing is sent for a
  // while, then empty frames only (status_every 2 keeps its keep-alives).
  {
    TrackerWorld world({sim::TrackerFault{sim::TrackerFault::Kind::kDrop, "", 0U, 19U},
                        sim::TrackerFault{sim::TrackerFault::Kind::kNaN, "probe", 0U, 1000000U}});
    IgtlTrackerOptions o = world.Options(true);
    auto sut = IgtlTracker::Connect(o);
    ASSERT_TRUE(sut.has_value()) << sut.error().reason;
    for (int k = 0; k < 3; ++k) {
      const DeviceResult<TrackerFrame> f = (*sut)->ReadFrame(milliseconds(1000));
      ASSERT_TRUE(f.has_value()) << f.error().reason;
      EXPECT_TRUE(f->tools[0].visible);
      EXPECT_FALSE(f->tools[1].visible);  // NaN: not sent
    }
  }
  {
    TrackerWorld world({sim::TrackerFault{sim::TrackerFault::Kind::kDisconnect, "", 5U, 5U}});
    auto sut = IgtlTracker::Connect(world.Options());
    ASSERT_TRUE(sut.has_value()) << sut.error().reason;
    DeviceResult<TrackerFrame> r;
    for (int k = 0; (k < 20) && r.has_value(); ++k) {
      r = (*sut)->ReadFrame(milliseconds(1000));
    }
    ASSERT_FALSE(r.has_value());
    EXPECT_EQ(r.error().kind, DeviceErrorKind::kDisconnected) << r.error().reason;
  }
}

// [utest->req~sim.igtl-server~1]
TEST(IgtlServerTest, GivenTdataModeWithFaults_WhenServing_ThenEmptyFramesAreNotCorruptedAndADropEndsTheLink) {
  Trace("req~sim.igtl-server~1");
  // Both tools hidden: each TDATA is a header only, which the corruption fault leaves alone.
  {
    sim::IgtlServerFaults f;
    f.corrupt_message = 0U;
    TrackerWorld world({sim::TrackerFault{sim::TrackerFault::Kind::kHide, "", 0U, 1000000U}}, f);
    auto sut = IgtlTracker::Connect(world.Options(true));
    ASSERT_TRUE(sut.has_value()) << sut.error().reason;
    for (int k = 0; k < 3; ++k) {
      const DeviceResult<TrackerFrame> frame = (*sut)->ReadFrame(milliseconds(1000));
      ASSERT_TRUE(frame.has_value()) << frame.error().reason;
      EXPECT_FALSE(frame->tools[0].visible || frame->tools[1].visible);
    }
  }
  // The link dropped after the first TRANSFORM: no TDATA, kDisconnected.
  {
    sim::IgtlServerFaults f;
    f.drop_after = 1U;
    TrackerWorld world({}, f);
    auto sut = IgtlTracker::Connect(world.Options(true));
    ASSERT_TRUE(sut.has_value()) << sut.error().reason;
    const DeviceResult<TrackerFrame> frame = (*sut)->ReadFrame(milliseconds(1000));
    ASSERT_FALSE(frame.has_value());
    EXPECT_EQ(frame.error().kind, DeviceErrorKind::kDisconnected) << frame.error().reason;
  }
  // A tool the server has no device name for is not sent.
  {
    sim::SimTrackerOptions t;
    sim::SimulatedTracker tracker(t);
    tracker.SetTruePose("marker", kMarker);
    tracker.SetTruePose("probe", kProbe);
    sim::IgtlServerOptions s;
    s.tracker = &tracker;
    s.period = milliseconds(4);
    s.tool_devices = {{"probe", "ProbeToTracker"}};
    auto server = sim::IgtlWorldServer::Start(s);
    ASSERT_TRUE(server.has_value()) << server.error().reason;
    IgtlTrackerOptions o;
    o.host = "127.0.0.1";
    o.port = (*server)->Port();
    o.tdata = true;
    auto sut = IgtlTracker::Connect(o);
    ASSERT_TRUE(sut.has_value()) << sut.error().reason;
    const DeviceResult<TrackerFrame> frame = (*sut)->ReadFrame(milliseconds(1000));
    ASSERT_TRUE(frame.has_value()) << frame.error().reason;
    EXPECT_FALSE(frame->tools[0].visible);
    EXPECT_TRUE(frame->tools[1].visible);
  }
}

// [utest->req~sim.igtl-server~1]
TEST(IgtlServerTest, GivenBadOptions_WhenStarting_ThenRefusedAndAStoppedOrExpiredServerSendsNothing) {
  Trace("req~sim.igtl-server~1");
  sim::SimulatedTracker tracker{sim::SimTrackerOptions{}};
  sim::IgtlServerOptions good;
  good.tracker = &tracker;
  good.period = milliseconds(4);
  std::vector<sim::IgtlServerOptions> bad(5U, good);
  bad[0].role = sim::IgtlServerRole::kArm;  // no arm
  bad[1].flange = std::string(21U, 'f');
  bad[2].target = "";
  bad[3].tool_devices["probe"] = "Probe\x07";
  bad[4].period = milliseconds(0);
  for (const sim::IgtlServerOptions& o : bad) {
    const auto server = sim::IgtlWorldServer::Start(o);
    ASSERT_FALSE(server.has_value());
    EXPECT_EQ(server.error().kind, DeviceErrorKind::kDevice);
  }
  // No tool device names at all is a valid server (it sends keep-alives only).
  sim::IgtlServerOptions no_tools = good;
  no_tools.tool_devices.clear();
  EXPECT_TRUE(sim::IgtlWorldServer::Start(no_tools).has_value());
  // Its run time over at once: the thread has ended, the port still listens, nothing comes.
  sim::IgtlServerOptions expired = good;
  expired.max_run = std::chrono::seconds(0);
  auto server = sim::IgtlWorldServer::Start(expired);
  ASSERT_TRUE(server.has_value()) << server.error().reason;
  IgtlTrackerOptions o;
  o.host = "127.0.0.1";
  o.port = (*server)->Port();
  auto sut = IgtlTracker::Connect(o);
  ASSERT_TRUE(sut.has_value()) << sut.error().reason;
  EXPECT_EQ((*sut)->ReadFrame(milliseconds(200)).error().kind, DeviceErrorKind::kTimeout);
  EXPECT_EQ((*server)->MessagesSent(), 0U);
  // Stopped, then stopped again by the destructor.
  auto stopped = sim::IgtlWorldServer::Start(good);
  ASSERT_TRUE(stopped.has_value()) << stopped.error().reason;
  (*stopped)->Stop();
  const std::size_t sent = (*stopped)->MessagesSent();
  std::this_thread::sleep_for(milliseconds(50));
  EXPECT_EQ((*stopped)->MessagesSent(), sent);
}

// [utest->req~sim.igtl-server~1]
TEST(IgtlServerTest, GivenAClientGoneDuringThePause_WhenTheNextClientComes_ThenThePauseIsNotRepeated) {
  Trace("req~sim.igtl-server~1");
  sim::IgtlServerFaults f;
  f.pause_at = 2U;  // frame 2's first TRANSFORM
  f.pause = milliseconds(1500);
  TrackerWorld world({}, f);
  auto first = igtl_detail::IgtlStream::Connect("127.0.0.1", world.server->Port(), milliseconds(2000));
  ASSERT_TRUE(first.has_value()) << first.error().reason;
  std::this_thread::sleep_for(milliseconds(200));  // messages 0 and 1 arrive unread; then the pause
  (*first)->Close();                               // unread bytes: the kernel resets the link
  const auto t0 = steady_clock::now();
  auto second = igtl_detail::IgtlStream::Connect("127.0.0.1", world.server->Port(), milliseconds(2000));
  ASSERT_TRUE(second.has_value()) << second.error().reason;
  // Message 2 fails on the reset link after the pause; the next client gets it without a second pause.
  const DeviceResult<igtl_detail::ReceivedMessage> r = (*second)->Read(steady_clock::now() + milliseconds(5000));
  const auto took = steady_clock::now() - t0;
  ASSERT_TRUE(r.has_value()) << r.error().reason;
  EXPECT_LT(took, milliseconds(2500));  // one pause of 1.5 s (less the 0.2 s before it), not two
  // Every message counted went to a client: the two the first one left unread and those the second got.
  world.server->Stop();
  std::size_t received = 1U;
  for (int k = 0; (k < 10000) && (*second)->Read(steady_clock::now() + milliseconds(100)).has_value(); ++k) {
    ++received;
  }
  EXPECT_EQ(world.server->MessagesSent(), 2U + received);
}

}  // namespace
}  // namespace sawcal::hw
