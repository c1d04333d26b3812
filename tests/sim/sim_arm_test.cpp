// Tests of the simulated arm (sim/sim_arm.hpp): inverse kinematics, refusals,
// noise and the scripted faults.
#include <cmath>
#include <vector>

#include "sawcal/sim/sim_arm.hpp"
#include "support/test_support.hpp"

namespace sawcal::sim {
namespace {

using test::PosesNear;
using test::Trace;

// [utest->req~sim.arm~1]
TEST(SimArmTest, GivenReachablePoses_WhenSolvingInverseKinematics_ThenTheirFlangePosesWithinLimits) {
  Trace("req~sim.arm~1");
  const ArmModel arm = AuboI5();
  Random rng(21U);
  int solved = 0;
  for (int k = 0; k < 20; ++k) {
    JointVector q{};
    for (std::size_t i = 0; i < kArmJoints; ++i) {
      q[i] = rng.Uniform(-2.5, 2.5);
    }
    const Pose target = *ForwardKinematics(arm, q);
    const JointVector start{{0.0, 0.3, -1.2, 0.2, 1.5, 0.0}};
    const Result<JointVector> sut = InverseKinematics(arm, target, start, 8U, rng);
    ASSERT_TRUE(sut.has_value()) << k;
    const Result<Pose> reached = ForwardKinematics(arm, *sut);  // also checks the limits
    ASSERT_TRUE(reached.has_value());
    EXPECT_TRUE(PosesNear(target, *reached, 1e-6, 1e-9)) << k;
    ++solved;
  }
  EXPECT_EQ(solved, 20);
  // Out of reach (3 m from the base): refused.
  Pose far = Pose::Identity();
  far.translation() = Vec3(3000.0, 0.0, 500.0);
  const Result<JointVector> no = InverseKinematics(arm, far, JointVector{}, 3U, rng);
  ASSERT_FALSE(no.has_value());
  EXPECT_STREQ(no.error().reason, "pose unreachable");
  // Reachable by the geometry but not within a (tightened) joint limit: refused too.
  ArmModel tight = arm;
  tight.links[0].min_rad = -0.1;
  tight.links[0].max_rad = 0.1;
  const Pose needs_base_turn = *ForwardKinematics(arm, JointVector{{1.0, 0.2, -1.0, 0.3, 1.2, -0.5}});
  EXPECT_FALSE(
      InverseKinematics(tight, needs_base_turn, JointVector{{0.0, 0.2, -1.0, 0.3, 1.2, -0.5}}, 2U, rng).has_value());
}

// [utest->req~sim.arm~1]
TEST(SimArmTest, GivenMovesAndReads_WhenUsingTheSimulatedArm_ThenItGoesThereAndReportsWithItsNoise) {
  Trace("req~sim.arm~1");
  const ArmModel arm = AuboI5();
  SimArmOptions o;
  o.sigma_mm = 0.05;
  o.sigma_rad = ToRadians(0.02);
  SimulatedArm sut(arm, o);
  JointVector q{{0.4, 0.2, -1.0, 0.3, 1.2, -0.5}};
  const Pose target = *ForwardKinematics(arm, q);
  ASSERT_TRUE(sut.MoveTo(target, hw::Timeout{1000}).has_value());
  EXPECT_TRUE(PosesNear(target, *ForwardKinematics(arm, sut.Joints()), 1e-6, 1e-9));
  EXPECT_EQ(sut.Status(hw::Timeout{10})->state, hw::ArmState::kIdle);
  Vec3 sum = Vec3::Zero();
  Vec3 sum_sq = Vec3::Zero();
  const int n = 2000;
  std::chrono::steady_clock::time_point last{};
  for (int k = 0; k < n; ++k) {
    const hw::DeviceResult<hw::FlangeSample> s = sut.ReadFlange(hw::Timeout{10});
    ASSERT_TRUE(s.has_value());
    EXPECT_GT(s->stamp, last);
    last = s->stamp;
    const Vec3 e = (target.inverse(Eigen::Isometry) * s->base_T_flange).translation();
    sum += e;
    sum_sq += e.cwiseAbs2();
  }
  for (int i = 0; i < 3; ++i) {
    EXPECT_LT(std::abs(sum(i) / n), 4.0 * 0.05 / std::sqrt(n));
    EXPECT_NEAR(std::sqrt(sum_sq(i) / n), 0.05, 0.05 * 0.06);
  }
  // An unreachable pose is refused and the arm stays put.
  const JointVector before = sut.Joints();
  Pose far = target;
  far.translation() = Vec3(3000.0, 0.0, 500.0);
  const hw::DeviceResult<void> no = sut.MoveTo(far, hw::Timeout{1000});
  ASSERT_FALSE(no.has_value());
  EXPECT_EQ(no.error().kind, hw::DeviceErrorKind::kDevice);
  EXPECT_EQ(sut.Joints(), before);
  EXPECT_EQ(sut.Status(hw::Timeout{10})->message, "pose unreachable");
}

// [utest->req~sim.arm~1]
TEST(SimArmTest, GivenAFaultScript_WhenMoving_ThenTheRefusedMoveAndTheDisconnection) {
  Trace("req~sim.arm~1");
  const ArmModel arm = AuboI5();
  SimArmOptions o;
  o.refuse_moves = {1U};
  o.disconnect_at = 3U;
  SimulatedArm sut(arm, o);
  const Pose a = *ForwardKinematics(arm, JointVector{{0.4, 0.2, -1.0, 0.3, 1.2, -0.5}});
  const Pose b = *ForwardKinematics(arm, JointVector{{-0.3, 0.4, -1.3, 0.1, 1.0, 0.6}});
  EXPECT_TRUE(sut.MoveTo(a, hw::Timeout{1000}).has_value());                // move 0
  const hw::DeviceResult<void> refused = sut.MoveTo(b, hw::Timeout{1000});  // move 1
  ASSERT_FALSE(refused.has_value());
  EXPECT_EQ(refused.error().kind, hw::DeviceErrorKind::kDevice);
  EXPECT_EQ(refused.error().reason, "move 1 refused by the controller");
  EXPECT_TRUE(PosesNear(a, sut.ReadFlange(hw::Timeout{10})->base_T_flange, 1e-6, 1e-9));  // still at a
  EXPECT_TRUE(sut.MoveTo(b, hw::Timeout{1000}).has_value());                              // move 2
  const Pose at_b = sut.ReadFlange(hw::Timeout{10})->base_T_flange;
  EXPECT_TRUE(PosesNear(b, at_b, 1e-6, 1e-9)) << at_b.matrix() << "\n" << b.matrix();
  // From move 3 on the arm is gone: every call fails with kDisconnected.
  EXPECT_EQ(sut.MoveTo(a, hw::Timeout{1000}).error().kind, hw::DeviceErrorKind::kDisconnected);
  EXPECT_EQ(sut.ReadFlange(hw::Timeout{10}).error().kind, hw::DeviceErrorKind::kDisconnected);
  EXPECT_EQ(sut.MoveTo(b, hw::Timeout{10}).error().kind, hw::DeviceErrorKind::kDisconnected);
  EXPECT_EQ(sut.Status(hw::Timeout{10}).error().kind, hw::DeviceErrorKind::kDisconnected);
}

}  // namespace
}  // namespace sawcal::sim
