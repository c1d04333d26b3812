// Unit tests of pivot calibration (method.md, Step 0).
#include <cmath>
#include <vector>

#include "sawcal/pivot.hpp"
#include "sawcal/sim/session_generator.hpp"
#include "support/test_support.hpp"

namespace sawcal {
namespace {

using test::MakePose;
using test::PointsNear;
using test::RotationFromTenthsOfDegree;
using test::Trace;

const Vec3 kTip(3.0, -4.0, 150.0);
const Vec3 kPivot(120.0, -35.0, -1400.0);

std::vector<Pose> PivotSamples(const std::vector<Mat3>& rotations) {
  std::vector<Pose> out;
  for (const Mat3& r : rotations) {
    out.push_back(MakePose(r, kPivot - r * kTip));
  }
  return out;
}

std::vector<Mat3> TiltGrid() {
  std::vector<Mat3> r;
  for (int a = -200; a <= 200; a += 100) {
    for (int b = -200; b <= 200; b += 100) {
      r.push_back(RotationFromTenthsOfDegree(a, b, 37 * a / 10));
    }
  }
  return r;
}

// [utest->req~pivot.solve~1]
TEST(PivotTest, GivenNoiseFreeTilts_WhenCalibrating_ThenTipAndPivotExact) {
  Trace("req~pivot.solve~1");
  const std::vector<Pose> samples = PivotSamples(TiltGrid());
  const Result<PivotResult> sut = CalibratePivot(samples);
  ASSERT_TRUE(sut.has_value()) << Describe(sut.error());
  EXPECT_TRUE(PointsNear(kTip, sut->probe_p_tip, 1e-9));
  EXPECT_TRUE(PointsNear(kPivot, sut->tracker_p_pivot, 1e-9));
  EXPECT_LT(sut->mean_error_mm, 1e-9);
  EXPECT_LT(sut->rms_error_mm, 1e-9);
  EXPECT_EQ(sut->samples, samples.size());
  EXPECT_GT(sut->rotation_spread_rad, kMinRotationSpreadRad);
}

// [utest->req~pivot.solve~1] [utest->req~pivot.residuals~1]
TEST(PivotTest, GivenNoisyTilts_WhenCalibrating_ThenErrorsWithinStatisticalBounds) {
  Trace("req~pivot.solve~1,req~pivot.residuals~1");
  sim::Random rng(7U);
  double worst_tip = 0.0;
  for (int trial = 0; trial < 20; ++trial) {
    std::vector<Pose> samples;
    for (int i = 0; i < 100; ++i) {
      const Mat3 r = rng.RandomTilt(0.5);
      samples.push_back(sim::Perturb(MakePose(r, kPivot - r * kTip), 0.0, 0.2, rng));
    }
    const Result<PivotResult> sut = CalibratePivot(samples);
    ASSERT_TRUE(sut.has_value());
    worst_tip = std::max(worst_tip, (sut->probe_p_tip - kTip).norm());
    // 0.2 mm per axis: |noise| has RMS 0.2·√3 ≈ 0.35 mm; the fit absorbs 6 of 300 d.o.f.
    EXPECT_GT(sut->rms_error_mm, 0.25);
    EXPECT_LT(sut->rms_error_mm, 0.45);
    EXPECT_LE(sut->mean_error_mm, sut->rms_error_mm);
    EXPECT_GE(sut->max_error_mm, sut->rms_error_mm);
    double sum_sq = 0.0;
    for (const Pose& p : samples) {
      sum_sq += std::pow(PivotResidual(p, *sut), 2);
    }
    EXPECT_NEAR(std::sqrt(sum_sq / 100.0), sut->rms_error_mm, 1e-12);
  }
  EXPECT_LT(worst_tip, 1.0);
}

// [utest->req~pivot.min-samples~1]
TEST(PivotTest, GivenThreeSamples_WhenCalibrating_ThenTooFewSamples) {
  Trace("req~pivot.min-samples~1");
  std::vector<Pose> samples = PivotSamples(TiltGrid());
  samples.resize(3);
  const Result<PivotResult> sut = CalibratePivot(samples);
  ASSERT_FALSE(sut.has_value());
  EXPECT_EQ(sut.error().code, ErrorCode::kTooFewSamples);
  EXPECT_DOUBLE_EQ(sut.error().figure, 3.0);
  EXPECT_DOUBLE_EQ(sut.error().threshold, static_cast<double>(kMinPivotSamples));
  samples.resize(0);
  EXPECT_EQ(CalibratePivot(samples).error().code, ErrorCode::kTooFewSamples);
}

// [utest->req~pivot.rank-check~1]
TEST(PivotTest, GivenStaticProbe_WhenCalibrating_ThenStaticMotionWithFigure) {
  Trace("req~pivot.rank-check~1");
  const std::vector<Mat3> same(10, RotationFromTenthsOfDegree(100, 0, 0));
  const Result<PivotResult> sut = CalibratePivot(PivotSamples(same));
  ASSERT_FALSE(sut.has_value());
  EXPECT_EQ(sut.error().code, ErrorCode::kStaticMotion);
  EXPECT_LT(sut.error().figure, 1e-6);
  EXPECT_NEAR(sut.error().threshold, 1.0, 1e-12);
}

// [utest->req~pivot.rank-check~1]
TEST(PivotTest, GivenTiltsAboutOneAxis_WhenCalibrating_ThenDegenerateAxes) {
  Trace("req~pivot.rank-check~1");
  std::vector<Mat3> rotations;
  for (int a = -300; a <= 300; a += 50) {
    rotations.push_back(RotationFromTenthsOfDegree(a, 0, 0));
  }
  const Result<PivotResult> sut = CalibratePivot(PivotSamples(rotations));
  ASSERT_FALSE(sut.has_value());
  EXPECT_EQ(sut.error().code, ErrorCode::kDegenerateAxes);
  EXPECT_LT(sut.error().figure, 1e-6);
}

// [utest->req~pivot.solve~1]
TEST(PivotTest, GivenInvalidSamplePose_WhenCalibrating_ThenValidationErrorWithIndex) {
  Trace("req~pivot.solve~1");
  std::vector<Pose> samples = PivotSamples(TiltGrid());
  samples[5].matrix()(0, 0) = std::nan("");
  const Result<PivotResult> sut = CalibratePivot(samples);
  ASSERT_FALSE(sut.has_value());
  EXPECT_EQ(sut.error().code, ErrorCode::kNotFinite);
  EXPECT_EQ(sut.error().index, 5U);
}

}  // namespace
}  // namespace sawcal
