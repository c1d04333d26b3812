// Tests of the simulated tracker (sim/sim_tracker.hpp): its noise model, its
// visibility and each scripted fault.
#include <cmath>
#include <string>
#include <vector>

#include "sawcal/sim/sim_tracker.hpp"
#include "support/test_support.hpp"

namespace sawcal::sim {
namespace {

using test::MakePose;
using test::RotationFromTenthsOfDegree;
using test::Trace;

/// A marker 1500 mm down the tracker's z axis, facing it.
const Pose kFacing = MakePose(RotationFromTenthsOfDegree(1800, 0, 0), Vec3(100.0, -50.0, 1500.0));

// [utest->req~sim.tracker~1]
TEST(SimTrackerTest, GivenManyFrames_WhenReading_ThenNoiseHasTheModelsMeanAndSigma) {
  Trace("req~sim.tracker~1");
  SimTrackerOptions o;
  o.seed = 5U;
  o.sigma_mm = 0.2;
  o.sigma_rad = ToRadians(0.1);
  SimulatedTracker tracker(o);
  tracker.SetTruePose("marker", kFacing);
  const int n = 4000;
  Vec3 sum = Vec3::Zero();
  Vec3 sum_sq = Vec3::Zero();
  double rot_sq = 0.0;
  for (int k = 0; k < n; ++k) {
    const hw::DeviceResult<hw::TrackerFrame> f = tracker.ReadFrame(hw::Timeout{10});
    ASSERT_TRUE(f.has_value());
    ASSERT_EQ(f->frame_number, static_cast<std::uint32_t>(k));
    ASSERT_TRUE(f->tools[0].visible);
    // Tool-side noise: the error is kFacing⁻¹ · measured.
    const Pose e = kFacing.inverse(Eigen::Isometry) * f->tools[0].tracker_T_tool;
    sum += e.translation();
    sum_sq += e.translation().cwiseAbs2();
    rot_sq += std::pow(RotationAngle(e.linear()), 2);
    EXPECT_NEAR(f->tools[0].quality_mm, e.translation().norm(), 1e-9);
  }
  const Vec3 mean = sum / n;
  const Vec3 sigma = (sum_sq / n - mean.cwiseAbs2()).cwiseSqrt();
  for (int i = 0; i < 3; ++i) {
    EXPECT_LT(std::abs(mean(i)), 4.0 * 0.2 / std::sqrt(n));  // 4 standard errors
    EXPECT_NEAR(sigma(i), 0.2, 0.2 * 0.05);
  }
  // Rotation angle² has mean 3σ² for per-axis σ.
  EXPECT_NEAR(std::sqrt(rot_sq / n), std::sqrt(3.0) * ToRadians(0.1), 0.05 * std::sqrt(3.0) * ToRadians(0.1));
  // Seeded: the same seed gives the same frames.
  SimulatedTracker a(o);
  SimulatedTracker b(o);
  a.SetTruePose("marker", kFacing);
  b.SetTruePose("marker", kFacing);
  EXPECT_TRUE(a.ReadFrame(hw::Timeout{10})
                  ->tools[0]
                  .tracker_T_tool.isApprox(b.ReadFrame(hw::Timeout{10})->tools[0].tracker_T_tool, 0.0));
}

// [utest->req~sim.tracker~1]
TEST(SimTrackerTest, GivenToolsInAndOutOfTheCone_WhenReading_ThenOnlyVisibleOnesHavePoses) {
  Trace("req~sim.tracker~1");
  SimTrackerOptions o;
  SimulatedTracker tracker(o);
  tracker.SetTruePose("marker", kFacing);
  Pose away = kFacing;
  away.linear() = Mat3::Identity();
  tracker.SetTruePose("probe", away);
  const hw::DeviceResult<hw::TrackerFrame> f = tracker.ReadFrame(hw::Timeout{10});
  ASSERT_TRUE(f.has_value());
  ASSERT_EQ(f->tools.size(), 2U);
  EXPECT_EQ(f->tools[0].name, "marker");
  EXPECT_TRUE(f->tools[0].visible);
  EXPECT_EQ(f->tools[1].name, "probe");
  EXPECT_FALSE(f->tools[1].visible);
  EXPECT_TRUE(f->tools[1].tracker_T_tool.isApprox(Pose::Identity()));  // no pose for an unseen tool
}

// [utest->req~sim.tracker~1]
TEST(SimTrackerTest, GivenAFaultScript_WhenReading_ThenEachFaultInItsFramesOnly) {
  Trace("req~sim.tracker~1");
  SimTrackerOptions o;
  o.period = std::chrono::microseconds(10000);
  o.latency = std::chrono::microseconds(3000);
  o.faults = {{TrackerFault::Kind::kHide, "marker", 2U, 3U},
              {TrackerFault::Kind::kDrop, "", 5U, 5U},
              {TrackerFault::Kind::kStale, "", 7U, 7U},
              {TrackerFault::Kind::kNaN, "marker", 9U, 9U},
              {TrackerFault::Kind::kDisconnect, "", 11U, 11U}};
  SimulatedTracker tracker(o);
  tracker.SetTruePose("marker", kFacing);
  std::vector<hw::DeviceResult<hw::TrackerFrame>> frames;
  for (int k = 0; k < 14; ++k) {
    frames.push_back(tracker.ReadFrame(hw::Timeout{10}));
  }
  for (const std::size_t k : {0U, 1U, 4U, 6U, 8U, 10U}) {
    ASSERT_TRUE(frames[k].has_value()) << k;
    EXPECT_TRUE(frames[k]->tools[0].visible) << k;
    EXPECT_EQ(frames[k]->frame_number, static_cast<std::uint32_t>(k));
    EXPECT_TRUE(frames[k]->tools[0].tracker_T_tool.matrix().allFinite()) << k;
  }
  EXPECT_EQ(frames[1]->received - frames[0]->received, std::chrono::microseconds(10000));
  EXPECT_FALSE(frames[2]->tools[0].visible);  // hidden
  EXPECT_FALSE(frames[3]->tools[0].visible);
  ASSERT_FALSE(frames[5].has_value());  // dropped
  EXPECT_EQ(frames[5].error().kind, hw::DeviceErrorKind::kTimeout);
  ASSERT_TRUE(frames[7].has_value());  // stale: frame 6 again
  EXPECT_EQ(frames[7]->frame_number, 6U);
  EXPECT_TRUE(frames[7]->tools[0].tracker_T_tool.isApprox(frames[6]->tools[0].tracker_T_tool, 0.0));
  ASSERT_TRUE(frames[9].has_value());  // the driver's NaN
  EXPECT_TRUE(frames[9]->tools[0].visible);
  EXPECT_FALSE(frames[9]->tools[0].tracker_T_tool.matrix().allFinite());
  for (const std::size_t k : {11U, 12U, 13U}) {  // disconnected for good
    ASSERT_FALSE(frames[k].has_value());
    EXPECT_EQ(frames[k].error().kind, hw::DeviceErrorKind::kDisconnected);
  }
}

// [utest->req~sim.tracker~1]
TEST(SimTrackerTest, GivenAStaleFaultFromTheFirstFrame_WhenReading_ThenTheFirstFrameIsFreshAndTheNextRepeatsIt) {
  Trace("req~sim.tracker~1");
  SimTrackerOptions o;
  o.faults = {{TrackerFault::Kind::kStale, "", 0U, 1U}};
  SimulatedTracker tracker(o);
  tracker.SetTruePose("marker", kFacing);
  const hw::DeviceResult<hw::TrackerFrame> first = tracker.ReadFrame(hw::Timeout{10});
  const hw::DeviceResult<hw::TrackerFrame> second = tracker.ReadFrame(hw::Timeout{10});
  const hw::DeviceResult<hw::TrackerFrame> third = tracker.ReadFrame(hw::Timeout{10});
  // Nothing to repeat yet: frame 0 is measured.
  ASSERT_TRUE(first.has_value());
  EXPECT_EQ(first->frame_number, 0U);
  ASSERT_EQ(first->tools.size(), 1U);
  EXPECT_TRUE(first->tools[0].visible);
  EXPECT_TRUE(first->tools[0].tracker_T_tool.matrix().allFinite());
  // Frame 1 is stale: frame 0 again; frame 2 is measured anew.
  ASSERT_TRUE(second.has_value());
  EXPECT_EQ(second->frame_number, 0U);
  EXPECT_TRUE(second->tools[0].tracker_T_tool.isApprox(first->tools[0].tracker_T_tool, 0.0));
  ASSERT_TRUE(third.has_value());
  EXPECT_EQ(third->frame_number, 2U);
}

}  // namespace
}  // namespace sawcal::sim
