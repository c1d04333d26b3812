// Unit tests of tooth-point calibration, direct and position elimination (method.md, Step 2).
#include <cmath>
#include <vector>

#include "sawcal/sim/session_generator.hpp"
#include "sawcal/tooth_point.hpp"
#include "support/test_support.hpp"

namespace sawcal {
namespace {

using test::MakePose;
using test::PointsNear;
using test::RotationFromTenthsOfDegree;
using test::Trace;

const Pose kBaseTTracker = MakePose(RotationFromTenthsOfDegree(200, -900, 300), Vec3(1700.0, -300.0, 700.0));
const Vec3 kFlangeP(12.0, -7.0, 210.0);

std::vector<ToothSample> Samples(std::size_t n, std::uint64_t seed, double sigma_mm = 0.0) {
  sim::Random rng(seed);
  std::vector<ToothSample> out;
  const Pose tracker_T_base = kBaseTTracker.inverse(Eigen::Isometry);
  for (std::size_t i = 0; i < n; ++i) {
    ToothSample s;
    const Mat3 r = rng.RandomTilt(0.6);  // one draw per statement: argument order is unspecified
    s.base_T_flange = MakePose(r, rng.UniformVec(Vec3(300, -200, 200), Vec3(700, 200, 600)));
    s.tracker_p_tip = tracker_T_base * (s.base_T_flange * kFlangeP) + rng.NormalVec(sigma_mm);
    out.push_back(s);
  }
  return out;
}

// [utest->req~tooth.direct~1] [utest->req~tooth.elimination~1] [utest->req~tooth.metric~1]
TEST(ToothPointTest, GivenNoiseFreeStations_WhenCalibratingBothMethods_ThenPointExactAndMetricZero) {
  Trace("req~tooth.direct~1,req~tooth.elimination~1,req~tooth.metric~1");
  const std::vector<ToothSample> samples = Samples(15U, 8U);
  for (const ToothMethod method : {ToothMethod::kDirect, ToothMethod::kElimination}) {
    const Result<ToothResult> sut = CalibrateToothPoint(samples, kBaseTTracker, method);
    ASSERT_TRUE(sut.has_value()) << Describe(sut.error());
    EXPECT_TRUE(PointsNear(kFlangeP, sut->flange_p, 1e-8)) << ToothMethodName(method);
    EXPECT_LT(sut->metric_mm, 1e-8);
    EXPECT_LT(sut->residual_rms_mm, 1e-8);
    EXPECT_EQ(sut->method, method);
    EXPECT_EQ(sut->stations, 15U);
  }
}

// [utest->req~tooth.elimination~1]
TEST(ToothPointTest, GivenWrongHandEyeTranslation_WhenEliminating_ThenResultUnchangedButDirectMoves) {
  Trace("req~tooth.elimination~1");
  const std::vector<ToothSample> samples = Samples(20U, 9U, 0.1);
  Pose shifted = kBaseTTracker;
  shifted.translation() += Vec3(5.0, -3.0, 2.0);
  const Result<ToothResult> ref = CalibrateToothPoint(samples, kBaseTTracker, ToothMethod::kElimination);
  const Result<ToothResult> sut = CalibrateToothPoint(samples, shifted, ToothMethod::kElimination);
  ASSERT_TRUE(ref.has_value());
  ASSERT_TRUE(sut.has_value());
  EXPECT_TRUE(PointsNear(ref->flange_p, sut->flange_p, 1e-9));
  EXPECT_NEAR(ref->metric_mm, sut->metric_mm, 1e-9);
  const Result<ToothResult> direct = CalibrateToothPoint(samples, shifted, ToothMethod::kDirect);
  ASSERT_TRUE(direct.has_value());
  EXPECT_GT((direct->flange_p - ref->flange_p).norm(), 3.0);
}

// [utest->req~tooth.direct~1] [utest->req~tooth.elimination~1]
TEST(ToothPointTest, GivenTrackerNoise_WhenCalibrating_ThenWithinStatisticalBound) {
  Trace("req~tooth.direct~1,req~tooth.elimination~1");
  double sum_sq[2] = {0.0, 0.0};
  const int trials = 50;
  for (int trial = 0; trial < trials; ++trial) {
    const std::vector<ToothSample> samples = Samples(15U, 100U + static_cast<std::uint64_t>(trial), 0.1);
    int m = 0;
    for (const ToothMethod method : {ToothMethod::kDirect, ToothMethod::kElimination}) {
      const Result<ToothResult> sut = CalibrateToothPoint(samples, kBaseTTracker, method);
      ASSERT_TRUE(sut.has_value());
      sum_sq[m++] += (sut->flange_p - kFlangeP).squaredNorm();
    }
  }
  // Direct: mean of 15 points with 0.1 mm per-axis noise → RMS error 0.1·√3/√15 ≈ 0.045 mm.
  EXPECT_NEAR(std::sqrt(sum_sq[0] / trials), 0.045, 0.015);
  // Elimination also estimates base_p_tracker, so it is noisier, but well under 1 mm.
  EXPECT_LT(std::sqrt(sum_sq[1] / trials), 0.5);
}

// [utest->req~tooth.metric~1]
TEST(ToothPointTest, GivenKnownPairErrors_WhenComputingMetric_ThenMeanOverPairsAndPrintedVariant) {
  Trace("req~tooth.metric~1");
  std::vector<ToothSample> samples = Samples(4U, 12U);
  samples[2].tracker_p_tip += Vec3(0.3, 0.0, 0.0);  // pairs touching sample 2 are 0.3 mm off
  // 3 of the 6 pairs contain sample 2 → mean 0.15 mm.
  EXPECT_NEAR(ToothMetric(samples, kBaseTTracker.linear(), kFlangeP), 0.15, 1e-9);
  EXPECT_DOUBLE_EQ(ToothMetric(Span<const ToothSample>(samples.data(), 1U), kBaseTTracker.linear(), kFlangeP), 0.0);
  const Result<ToothResult> sut = CalibrateToothPoint(Samples(4U, 12U), kBaseTTracker, ToothMethod::kDirect);
  ASSERT_TRUE(sut.has_value());
  EXPECT_NEAR(sut->metric_eq17_printed_mm, sut->metric_mm * 6.0 / 10.0, 1e-15);
}

// [utest->req~tooth.observability~1]
TEST(ToothPointTest, GivenTwoStations_WhenCalibrating_ThenTooFewSamples) {
  Trace("req~tooth.observability~1");
  const Result<ToothResult> sut = CalibrateToothPoint(Samples(2U, 1U), kBaseTTracker, ToothMethod::kElimination);
  ASSERT_FALSE(sut.has_value());
  EXPECT_EQ(sut.error().code, ErrorCode::kTooFewSamples);
}

// [utest->req~tooth.observability~1]
TEST(ToothPointTest, GivenStationsWithoutRotationSpread_WhenCalibrating_ThenRefusedForBothMethods) {
  Trace("req~tooth.observability~1");
  std::vector<ToothSample> still = Samples(10U, 2U);
  std::vector<ToothSample> one_axis = Samples(10U, 2U);
  const Pose tracker_T_base = kBaseTTracker.inverse(Eigen::Isometry);
  for (std::size_t i = 0; i < still.size(); ++i) {
    still[i].base_T_flange.linear() = RotationFromTenthsOfDegree(50, 60, 70);
    one_axis[i].base_T_flange.linear() = RotationFromTenthsOfDegree(0, 0, 100 * static_cast<int>(i));
    still[i].tracker_p_tip = tracker_T_base * (still[i].base_T_flange * kFlangeP);
    one_axis[i].tracker_p_tip = tracker_T_base * (one_axis[i].base_T_flange * kFlangeP);
  }
  for (const ToothMethod method : {ToothMethod::kDirect, ToothMethod::kElimination}) {
    const Result<ToothResult> a = CalibrateToothPoint(still, kBaseTTracker, method);
    ASSERT_FALSE(a.has_value());
    EXPECT_EQ(a.error().code, ErrorCode::kStaticMotion);
    const Result<ToothResult> b = CalibrateToothPoint(one_axis, kBaseTTracker, method);
    ASSERT_FALSE(b.has_value());
    EXPECT_EQ(b.error().code, ErrorCode::kDegenerateAxes);
    EXPECT_LT(b.error().figure, 1e-6);
  }
}

// [utest->req~tooth.observability~1]
TEST(ToothPointTest, GivenInvalidInputs_WhenCalibrating_ThenValidationErrorWithIndex) {
  Trace("req~tooth.observability~1");
  std::vector<ToothSample> samples = Samples(6U, 3U);
  samples[3].tracker_p_tip.y() = std::nan("");
  Result<ToothResult> sut = CalibrateToothPoint(samples, kBaseTTracker, ToothMethod::kDirect);
  ASSERT_FALSE(sut.has_value());
  EXPECT_EQ(sut.error().code, ErrorCode::kNotFinite);
  EXPECT_EQ(sut.error().index, 3U);
  samples = Samples(6U, 3U);
  samples[1].base_T_flange.matrix()(3, 1) = 1.0;
  sut = CalibrateToothPoint(samples, kBaseTTracker, ToothMethod::kDirect);
  ASSERT_FALSE(sut.has_value());
  EXPECT_EQ(sut.error().index, 1U);
  Pose bad = kBaseTTracker;
  bad.translation().x() = 1e6;
  sut = CalibrateToothPoint(Samples(6U, 3U), bad, ToothMethod::kElimination);
  ASSERT_FALSE(sut.has_value());
  EXPECT_EQ(sut.error().code, ErrorCode::kOutOfRange);
}

}  // namespace
}  // namespace sawcal
