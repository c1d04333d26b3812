// Tests of the Ceres refinement of the hand–eye result (refine.hpp).
#include <cmath>
#include <vector>

#include "sawcal/refine.hpp"
#include "sawcal/sim/session_generator.hpp"
#include "support/test_support.hpp"

namespace sawcal {
namespace {

using test::PosesNear;
using test::Trace;

struct Noisy {
  sim::GeneratedSession g;
  std::vector<HandEyeStation> stations;
};

Noisy MakeNoisy(std::uint64_t seed, double sigma_mm, double sigma_deg) {
  sim::GeneratorOptions o;
  o.seed = seed;
  o.noise.tracker_sigma_mm = sigma_mm;
  o.noise.tracker_sigma_rad = ToRadians(sigma_deg);
  Noisy n{sim::GenerateSession(o), {}};
  n.stations = *n.g.session.hand_eye;
  return n;
}

double PoseError(const Pose& a, const Pose& b) { return (a.translation() - b.translation()).norm(); }

// [utest->req~refine.hand-eye~1]
TEST(HandEyeRefineTest, GivenNoiseFreeStations_WhenRefining_ThenTruthAndZeroCost) {
  Trace("req~refine.hand-eye~1");
  const Noisy n = MakeNoisy(31U, 0.0, 0.0);
  const Result<HandEyeResult> closed = SolveHandEye(n.stations, HandEyeSolver::kParkMartin);
  ASSERT_TRUE(closed.has_value());
  RefineSummary summary;
  const Result<HandEyeResult> sut = RefineHandEye(n.stations, *closed, RefineOptions{}, &summary);
  ASSERT_TRUE(sut.has_value()) << Describe(sut.error());
  EXPECT_TRUE(sut->refined);
  EXPECT_TRUE(PosesNear(n.g.truth.base_T_tracker, sut->base_T_fixed, 1e-6, 1e-6));
  EXPECT_TRUE(PosesNear(n.g.truth.flange_T_marker, sut->flange_T_mounted, 1e-6, 1e-6));
  EXPECT_LT(summary.final_cost, 1e-12);
  EXPECT_LT(sut->residual_rms_mm, 1e-6);
}

// [utest->req~refine.hand-eye~1]
TEST(HandEyeRefineTest, GivenTrackerNoise_WhenRefining_ThenMarkedlyBetterAndNeverWorseOnTheObjective) {
  Trace("req~refine.hand-eye~1");
  double closed_sq = 0.0;
  double refined_sq = 0.0;
  double closed_rot_sq = 0.0;
  double refined_rot_sq = 0.0;
  double cost_sum = 0.0;
  const int trials = 10;
  for (int t = 0; t < trials; ++t) {
    const Noisy n = MakeNoisy(500U + static_cast<std::uint64_t>(t), 0.1, 0.1);
    const Result<HandEyeResult> closed = SolveHandEye(n.stations, HandEyeSolver::kParkMartin);
    ASSERT_TRUE(closed.has_value());
    RefineSummary summary;
    const Result<HandEyeResult> sut = RefineHandEye(n.stations, *closed, RefineOptions{}, &summary);
    ASSERT_TRUE(sut.has_value()) << Describe(sut.error());
    EXPECT_LE(summary.final_cost, summary.initial_cost);
    EXPECT_GT(summary.iterations, 0);
    cost_sum += summary.final_cost;
    closed_sq += std::pow(PoseError(n.g.truth.base_T_tracker, closed->base_T_fixed), 2);
    refined_sq += std::pow(PoseError(n.g.truth.base_T_tracker, sut->base_T_fixed), 2);
    closed_rot_sq +=
        std::pow(RotationAngle(n.g.truth.base_T_tracker.linear().transpose() * closed->base_T_fixed.linear()), 2);
    refined_rot_sq +=
        std::pow(RotationAngle(n.g.truth.base_T_tracker.linear().transpose() * sut->base_T_fixed.linear()), 2);
  }
  const double closed_rms = std::sqrt(closed_sq / trials);
  const double refined_rms = std::sqrt(refined_sq / trials);
  RecordProperty("base_T_tracker_rms_closed_mm", std::to_string(closed_rms));
  RecordProperty("base_T_tracker_rms_refined_mm", std::to_string(refined_rms));
  RecordProperty("base_R_tracker_rms_closed_deg", std::to_string(ToDegrees(std::sqrt(closed_rot_sq / trials))));
  RecordProperty("base_R_tracker_rms_refined_deg", std::to_string(ToDegrees(std::sqrt(refined_rot_sq / trials))));
  EXPECT_LT(refined_rms, 0.5 * closed_rms);
  EXPECT_LT(refined_rot_sq, 0.25 * closed_rot_sq);
  // Whitened correctly, the mean final cost is about (6·30 − 12)/2 = 84.
  EXPECT_NEAR(cost_sum / trials, 84.0, 20.0);
}

/// Eye-in-hand stations over the generator's robot poses: a tracker on the flange at
/// kFlangeTTracker looking at a marker fixed at kBaseTMarker, tracker noise on the marker side.
const Pose kFlangeTTracker = test::MakePose(test::RotationFromTenthsOfDegree(-900, 100, 300), Vec3(60.0, -35.0, 110.0));
const Pose kBaseTMarker = test::MakePose(test::RotationFromTenthsOfDegree(1700, 50, -400), Vec3(1500.0, 40.0, 300.0));
std::vector<HandEyeStation> InHand(std::uint64_t seed, double sigma_mm, double sigma_deg) {
  std::vector<HandEyeStation> out = MakeNoisy(seed, 0.0, 0.0).stations;
  sim::Random rng(seed + 1000U);
  for (HandEyeStation& s : out) {
    const Pose exact = (s.base_T_flange * kFlangeTTracker).inverse(Eigen::Isometry) * kBaseTMarker;
    s.tracker_T_marker = sim::Perturb(exact, ToRadians(sigma_deg), sigma_mm, rng);
  }
  return out;
}

// [utest->req~refine.hand-eye~1] [utest->req~hand-eye.eye-in-hand~1]
TEST(HandEyeRefineTest, GivenEyeInHandStations_WhenRefining_ThenExactWithoutNoiseAndBetterWithIt) {
  Trace("req~refine.hand-eye~1,req~hand-eye.eye-in-hand~1");
  const std::vector<HandEyeStation> exact = InHand(41U, 0.0, 0.0);
  for (const HandEyeSolver solver : kAllHandEyeSolvers) {
    const Result<HandEyeResult> closed = SolveHandEye(exact, solver, HandEyeSetup::kEyeInHand);
    ASSERT_TRUE(closed.has_value());
    RefineSummary summary;
    const Result<HandEyeResult> sut = RefineHandEye(exact, *closed, RefineOptions{}, &summary);
    ASSERT_TRUE(sut.has_value()) << Describe(sut.error());
    EXPECT_EQ(sut->setup, HandEyeSetup::kEyeInHand);
    EXPECT_TRUE(PosesNear(kFlangeTTracker, sut->flange_T_mounted, 1e-6, 1e-6)) << HandEyeSolverName(solver);
    EXPECT_TRUE(PosesNear(kBaseTMarker, sut->base_T_fixed, 1e-6, 1e-6)) << HandEyeSolverName(solver);
    EXPECT_LT(summary.final_cost, 1e-12);
  }
  double closed_sq = 0.0;
  double refined_sq = 0.0;
  double cost_sum = 0.0;
  const int trials = 8;
  for (int t = 0; t < trials; ++t) {
    const std::vector<HandEyeStation> noisy = InHand(700U + static_cast<std::uint64_t>(t), 0.1, 0.1);
    const Result<HandEyeResult> closed = SolveHandEye(noisy, HandEyeSolver::kParkMartin, HandEyeSetup::kEyeInHand);
    ASSERT_TRUE(closed.has_value());
    RefineSummary summary;
    const Result<HandEyeResult> sut = RefineHandEye(noisy, *closed, RefineOptions{}, &summary);
    ASSERT_TRUE(sut.has_value()) << Describe(sut.error());
    EXPECT_LE(summary.final_cost, summary.initial_cost);
    cost_sum += summary.final_cost;
    closed_sq += std::pow(PoseError(kBaseTMarker, closed->base_T_fixed), 2);
    refined_sq += std::pow(PoseError(kBaseTMarker, sut->base_T_fixed), 2);
  }
  RecordProperty("base_T_marker_rms_closed_mm", std::to_string(std::sqrt(closed_sq / trials)));
  RecordProperty("base_T_marker_rms_refined_mm", std::to_string(std::sqrt(refined_sq / trials)));
  EXPECT_LT(refined_sq, closed_sq);
  // The residual sits on the measured tracker_T_marker, where the noise is: the mean final
  // cost is about (6·30 − 12)/2 = 84, as for eye-to-hand.
  EXPECT_NEAR(cost_sum / trials, 84.0, 20.0);
}

// [utest->req~refine.hand-eye~1]
TEST(HandEyeRefineTest, GivenOneBadStation_WhenRefiningRobustly_ThenCloserToTruthThanPlainLeastSquares) {
  Trace("req~refine.hand-eye~1");
  Noisy n = MakeNoisy(77U, 0.1, 0.1);
  n.stations[4].tracker_T_marker.translation() += Vec3(15.0, -10.0, 5.0);  // a mispaired sample
  const Result<HandEyeResult> closed = SolveHandEye(n.stations, HandEyeSolver::kParkMartin);
  ASSERT_TRUE(closed.has_value());
  RefineOptions robust;
  robust.robust = true;
  const Result<HandEyeResult> plain = RefineHandEye(n.stations, *closed, RefineOptions{}, nullptr);
  const Result<HandEyeResult> sut = RefineHandEye(n.stations, *closed, robust, nullptr);
  ASSERT_TRUE(plain.has_value());
  ASSERT_TRUE(sut.has_value());
  EXPECT_LT(PoseError(n.g.truth.base_T_tracker, sut->base_T_fixed),
            0.5 * PoseError(n.g.truth.base_T_tracker, plain->base_T_fixed));
}

// [utest->req~refine.hand-eye~1]
TEST(HandEyeRefineTest, GivenTooFewIterations_WhenRefining_ThenNotConvergedInsteadOfTheStart) {
  Trace("req~refine.hand-eye~1");
  const Noisy n = MakeNoisy(90U, 0.1, 0.1);
  const Result<HandEyeResult> closed = SolveHandEye(n.stations, HandEyeSolver::kParkMartin);
  ASSERT_TRUE(closed.has_value());
  RefineOptions once;
  once.max_iterations = 1;
  const Result<HandEyeResult> sut = RefineHandEye(n.stations, *closed, once, nullptr);
  ASSERT_FALSE(sut.has_value());
  EXPECT_EQ(sut.error().code, ErrorCode::kNotConverged);
}

// [utest->req~refine.hand-eye~1]
TEST(HandEyeRefineTest, GivenBadOptionsOrData_WhenRefining_ThenRefused) {
  Trace("req~refine.hand-eye~1");
  const Noisy n = MakeNoisy(91U, 0.0, 0.0);
  const Result<HandEyeResult> closed = SolveHandEye(n.stations, HandEyeSolver::kParkMartin);
  ASSERT_TRUE(closed.has_value());
  for (int k = 0; k < 4; ++k) {
    RefineOptions bad;
    if (k == 0) bad.tracker_sigma_mm = 0.0;
    if (k == 1) bad.tracker_sigma_rad = std::nan("");
    if (k == 2) bad.huber_scale = -1.0;
    if (k == 3) bad.max_iterations = 0;
    const Result<HandEyeResult> sut = RefineHandEye(n.stations, *closed, bad, nullptr);
    ASSERT_FALSE(sut.has_value()) << k;
    EXPECT_EQ(sut.error().code, ErrorCode::kInvalidArgument);
  }
  const std::vector<HandEyeStation> two(n.stations.begin(), n.stations.begin() + 2);
  const Result<HandEyeResult> few = RefineHandEye(two, *closed, RefineOptions{}, nullptr);
  ASSERT_FALSE(few.has_value());
  EXPECT_EQ(few.error().code, ErrorCode::kTooFewSamples);
}

}  // namespace
}  // namespace sawcal
