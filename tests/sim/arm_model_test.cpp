// Tests of the kinematic arm model (sim/arm_model.hpp).
#include <cmath>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "sawcal/hand_eye.hpp"
#include "sawcal/sim/arm_model.hpp"
#include "support/test_support.hpp"

namespace sawcal::sim {
namespace {

using nlohmann::json;
using test::MakePose;
using test::PosesNear;
using test::RotationFromTenthsOfDegree;
using test::Trace;

// Source: aubo_i5_kinematics.json — AuboRobot/aubo_robot aubo_kinematics/src/kinematics.cpp
// @06ebf9a. Expected: the file's 8 FK test vectors, computed with AUBO's own closed-form
// aubo_forward() (metres; compared here in mm).
// [utest->req~sim.arm-model~1]
TEST(ArmModelTest, GivenAuboFkTestVectors_WhenRunningForwardKinematics_ThenAubosOwnFlangePoses) {
  Trace("req~sim.arm-model~1");
  std::ifstream in(std::string(SAWCAL_EXTERNAL_DATA_DIR) + "/aubo_i5_kinematics.json");
  ASSERT_TRUE(in.good());
  const json d = json::parse(in);
  const ArmModel arm = AuboI5();
  EXPECT_EQ(arm.name, "AUBO-i5");
  const json& vectors = d["fk_test_vectors"]["vectors"];
  ASSERT_EQ(vectors.size(), 8U);
  for (const json& v : vectors) {
    JointVector q{};
    for (std::size_t i = 0; i < kArmJoints; ++i) {
      q[i] = v["q_rad"][i].get<double>();
    }
    Mat4 expected;
    for (int r = 0; r < 4; ++r) {
      for (int c = 0; c < 4; ++c) {
        expected(r, c) = v["T_aubo_forward"][static_cast<std::size_t>(r)][static_cast<std::size_t>(c)].get<double>();
      }
    }
    expected.topRightCorner<3, 1>() *= 1000.0;
    const Result<Pose> sut = ForwardKinematics(arm, q);
    ASSERT_TRUE(sut.has_value());
    const Mat4 diff = sut->matrix() - expected;
    EXPECT_LT(diff.col(3).norm(), 1e-9);
    EXPECT_LT(diff.block(0, 0, 3, 3).norm(), 1e-12);
  }
}

// [utest->req~sim.arm-model~1]
TEST(ArmModelTest, GivenAngleOutsideLimitOrNotFinite_WhenRunningForwardKinematics_ThenRefusedWithJoint) {
  Trace("req~sim.arm-model~1");
  const ArmModel arm = AuboI5();
  JointVector q{};
  q[2] = ToRadians(176.0);
  const Result<Pose> far = ForwardKinematics(arm, q);
  ASSERT_FALSE(far.has_value());
  EXPECT_EQ(far.error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(far.error().index, 2U);
  EXPECT_NEAR(far.error().figure, 176.0, 1e-9);
  EXPECT_NEAR(far.error().threshold, 175.0, 1e-9);
  q[2] = ToRadians(-175.5);
  ASSERT_FALSE(ForwardKinematics(arm, q).has_value());
  EXPECT_NEAR(ForwardKinematics(arm, q).error().threshold, -175.0, 1e-9);
  q[2] = ToRadians(175.0);
  EXPECT_TRUE(ForwardKinematics(arm, q).has_value());
  q[4] = std::nan("");
  const Result<Pose> nan = ForwardKinematics(arm, q);
  ASSERT_FALSE(nan.has_value());
  EXPECT_EQ(nan.error().code, ErrorCode::kNotFinite);
  EXPECT_EQ(nan.error().index, 4U);
}

// [utest->req~sim.arm-model~1]
TEST(ArmModelTest, GivenMarkerPoses_WhenCheckingVisibility_ThenConeAndDistanceDecide) {
  Trace("req~sim.arm-model~1");
  const VisibilityCone cone;  // 60°, 950–2400 mm
  // A marker 1500 mm down the tracker's z axis, its own z axis pointing back at the tracker.
  const Pose facing = MakePose(RotationFromTenthsOfDegree(1800, 0, 0), Vec3(0.0, 0.0, 1500.0));
  EXPECT_TRUE(MarkerVisible(facing, cone));
  Pose tilted = facing;
  tilted.linear() = facing.linear() * Eigen::AngleAxisd(ToRadians(59.0), Vec3::UnitX()).toRotationMatrix();
  EXPECT_TRUE(MarkerVisible(tilted, cone));
  tilted.linear() = facing.linear() * Eigen::AngleAxisd(ToRadians(61.0), Vec3::UnitX()).toRotationMatrix();
  EXPECT_FALSE(MarkerVisible(tilted, cone));
  Pose away = facing;
  away.linear() = Mat3::Identity();  // facing away from the tracker
  EXPECT_FALSE(MarkerVisible(away, cone));
  Pose near = facing;
  near.translation() = Vec3(0.0, 0.0, 900.0);
  EXPECT_FALSE(MarkerVisible(near, cone));
  Pose far = facing;
  far.translation() = Vec3(0.0, 0.0, 2500.0);
  EXPECT_FALSE(MarkerVisible(far, cone));
}

/// A tracker 1.8 m in front of the robot at 0.9 m height, looking back at it
/// (its z axis towards the base), and a marker on the flange whose z axis is the flange's.
const Pose kBaseTTracker =
    MakePose((Eigen::AngleAxisd(ToRadians(-90.0), Vec3::UnitZ()) * Eigen::AngleAxisd(ToRadians(-90.0), Vec3::UnitY()))
                 .toRotationMatrix(),
             Vec3(1800.0, 0.0, 900.0));
const Pose kFlangeTMarker = MakePose(RotationFromTenthsOfDegree(0, 0, 300), Vec3(0.0, 40.0, 60.0));

// [utest->req~sim.arm-model~1]
TEST(ArmModelTest, GivenASeed_WhenDrawingReachableVisibleStations_ThenEachIsReachableVisibleAndTheSetCalibrates) {
  Trace("req~sim.arm-model~1");
  const ArmModel arm = AuboI5();
  const VisibilityCone cone;
  Random rng(7U);
  const Result<std::vector<ReachableStation>> sut =
      ReachableVisibleStations(arm, kBaseTTracker, kFlangeTMarker, cone, 30U, 100.0, 200000U, rng);
  ASSERT_TRUE(sut.has_value()) << Describe(sut.error());
  ASSERT_EQ(sut->size(), 30U);
  std::vector<HandEyeStation> stations;
  for (const ReachableStation& s : *sut) {
    const Result<Pose> fk = ForwardKinematics(arm, s.q);
    ASSERT_TRUE(fk.has_value());
    EXPECT_TRUE(PosesNear(*fk, s.base_T_flange, 1e-12, 1e-15));
    EXPECT_GT(s.base_T_flange.translation().z(), 100.0);
    const Pose tracker_T_marker = kBaseTTracker.inverse(Eigen::Isometry) * s.base_T_flange * kFlangeTMarker;
    EXPECT_TRUE(MarkerVisible(tracker_T_marker, cone));
    stations.push_back({s.base_T_flange, tracker_T_marker});
  }
  // Deterministic for a seed.
  Random again(7U);
  const Result<std::vector<ReachableStation>> repeat =
      ReachableVisibleStations(arm, kBaseTTracker, kFlangeTMarker, cone, 30U, 100.0, 200000U, again);
  ASSERT_TRUE(repeat.has_value());
  EXPECT_EQ(repeat->front().q, sut->front().q);
  EXPECT_EQ(repeat->back().q, sut->back().q);
  // The stations are diverse enough to calibrate: exact recovery, noise-free.
  const Result<HandEyeResult> he = SolveHandEye(stations, HandEyeSolver::kParkMartin);
  ASSERT_TRUE(he.has_value()) << Describe(he.error());
  EXPECT_TRUE(PosesNear(kBaseTTracker, he->base_T_fixed, 1e-6, 1e-9));
  EXPECT_TRUE(PosesNear(kFlangeTMarker, he->flange_T_mounted, 1e-6, 1e-9));
}

// [utest->req~sim.arm-model~1]
TEST(ArmModelTest, GivenAConeNoStationFits_WhenDrawingStations_ThenTooFewWithTheCount) {
  Trace("req~sim.arm-model~1");
  VisibilityCone cone;
  cone.min_distance_mm = 5000.0;  // beyond the arm's reach
  cone.max_distance_mm = 6000.0;
  Random rng(3U);
  const Result<std::vector<ReachableStation>> sut =
      ReachableVisibleStations(AuboI5(), kBaseTTracker, kFlangeTMarker, cone, 5U, 0.0, 2000U, rng);
  ASSERT_FALSE(sut.has_value());
  EXPECT_EQ(sut.error().code, ErrorCode::kTooFewSamples);
  EXPECT_DOUBLE_EQ(sut.error().figure, 0.0);
  EXPECT_DOUBLE_EQ(sut.error().threshold, 5.0);
}

}  // namespace
}  // namespace sawcal::sim
