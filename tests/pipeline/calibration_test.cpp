// Tests of the whole pipeline on synthetic sessions: exact recovery without noise,
// statistical bounds with a realistic tracker, and the probe-tip sources.
#include <cmath>
#include <vector>

#include "sawcal/calibration.hpp"
#include "sawcal/sim/session_generator.hpp"
#include "support/session_fixture.hpp"
#include "support/test_support.hpp"

namespace sawcal {
namespace {

using test::PointsNear;
using test::PosesNear;
using test::Trace;

double NormalAngle(const Pose& a, const Pose& b) {
  return std::acos(std::min(1.0, a.linear().col(1).dot(b.linear().col(1))));
}

// [utest->req~pipeline.calibrate~1] [utest->req~pipeline.accuracy~1]
TEST(CalibrationTest, GivenNoiseFreeSession_WhenCalibrating_ThenEveryOutputEqualsTruth) {
  Trace("req~pipeline.calibrate~1,req~pipeline.accuracy~1");
  for (const std::uint64_t seed : {1U, 2U, 3U, 4U, 5U}) {
    sim::GeneratorOptions o;
    o.seed = seed;
    o.tooth_tip_in_tracker = (seed % 2U) == 0U;
    const sim::GeneratedSession g = sim::GenerateSession(o);
    for (const ToothMethod m : {ToothMethod::kDirect, ToothMethod::kElimination}) {
      for (const Estimator estimator : {Estimator::kStepwise, Estimator::kJoint}) {
        CalibrationOptions options;
        options.tspp = m;
        options.estimator = estimator;
        const InputResult<CalibrationReport> sut = Calibrate(g.session, options);
        ASSERT_TRUE(sut.has_value()) << sut.error().path << ": " << sut.error().reason;
        EXPECT_EQ(sut->estimator, estimator);
        EXPECT_EQ(sut->joint.has_value(), estimator == Estimator::kJoint);
        EXPECT_TRUE(PosesNear(g.truth.base_T_tracker, sut->hand_eye.result.base_T_fixed, 1e-6, 1e-6));
        EXPECT_TRUE(PosesNear(g.truth.flange_T_marker, sut->hand_eye.result.flange_T_mounted, 1e-6, 1e-6));
        EXPECT_TRUE(PointsNear(g.truth.probe_p_tip, sut->probe_tip, 1e-6));
        ASSERT_TRUE(sut->pivot.has_value());
        EXPECT_TRUE(PointsNear(g.truth.tracker_p_pivot, sut->pivot->result.tracker_p_pivot, 1e-6));
        for (std::size_t k = 0; k < 3; ++k) {
          EXPECT_TRUE(PointsNear(g.truth.flange_p[k], sut->teeth[k].result.flange_p, 1e-6)) << k;
          EXPECT_LT(sut->teeth[k].result.metric_mm, 1e-6);
        }
        EXPECT_TRUE(PosesNear(g.truth.flange_T_saw, sut->flange_T_saw, 1e-6, 1e-6));
        EXPECT_EQ(sut->probe_tip_source, (estimator == Estimator::kJoint) ? "joint" : "pivot");
      }
    }
  }
}

// [utest->req~pipeline.accuracy~1]
TEST(CalibrationTest, GivenRealisticTrackerNoise_WhenCalibrating_ThenToothPointsWithinAboutOneMillimetre) {
  Trace("req~pipeline.accuracy~1");
  // 0.1 mm and 0.1° per axis on every tracker pose, robot exact, 30 hand-eye
  // stations, 15 per tooth: the figures the issue asks for.
  const int trials = 20;
  double sum_sq[2] = {0.0, 0.0};
  double worst[2] = {0.0, 0.0};
  double normal_sum_sq[2] = {0.0, 0.0};
  for (int t = 0; t < trials; ++t) {
    sim::GeneratorOptions o;
    o.seed = 1000U + static_cast<std::uint64_t>(t);
    o.noise.tracker_sigma_mm = 0.1;
    o.noise.tracker_sigma_rad = ToRadians(0.1);
    const sim::GeneratedSession g = sim::GenerateSession(o);
    int m = 0;
    for (const ToothMethod method : {ToothMethod::kDirect, ToothMethod::kElimination}) {
      CalibrationOptions options;
      options.tspp = method;
      const InputResult<CalibrationReport> sut = Calibrate(g.session, options);
      ASSERT_TRUE(sut.has_value()) << sut.error().reason;
      for (std::size_t k = 0; k < 3; ++k) {
        const double e = (sut->teeth[k].result.flange_p - g.truth.flange_p[k]).norm();
        sum_sq[m] += e * e;
        worst[m] = std::max(worst[m], e);
      }
      normal_sum_sq[m] += std::pow(NormalAngle(sut->flange_T_saw, g.truth.flange_T_saw), 2);
      // The pivot fit sees the tracker noise directly: RMS about 0.1·√3 mm plus the tilt term.
      EXPECT_LT(sut->pivot->result.rms_error_mm, 0.6);
      ++m;
    }
  }
  const double rms_direct = std::sqrt(sum_sq[0] / (3.0 * trials));
  const double rms_elim = std::sqrt(sum_sq[1] / (3.0 * trials));
  RecordProperty("tooth_rms_direct_mm", std::to_string(rms_direct));
  RecordProperty("tooth_rms_elimination_mm", std::to_string(rms_elim));
  // Reported, not bounded here: the teeth are 4–10 mm apart, so the normal is sensitive.
  RecordProperty("normal_rms_direct_deg", std::to_string(ToDegrees(std::sqrt(normal_sum_sq[0] / trials))));
  RecordProperty("normal_rms_elimination_deg", std::to_string(ToDegrees(std::sqrt(normal_sum_sq[1] / trials))));
  EXPECT_LT(rms_elim, 1.0);
  EXPECT_LT(rms_direct, 1.5);
  EXPECT_LT(worst[1], 2.5);
}

// [utest->req~pipeline.probe-tip~1]
TEST(CalibrationTest, GivenExplicitProbeTip_WhenCalibrating_ThenItIsUsedAndPivotStillReported) {
  Trace("req~pipeline.probe-tip~1");
  sim::GeneratedSession g = test::SmallSession();
  g.session.probe_tip = g.truth.probe_p_tip + Vec3(0.0, 0.0, 2.0);  // a deliberately different tip
  const InputResult<CalibrationReport> sut = Calibrate(g.session, CalibrationOptions{});
  ASSERT_TRUE(sut.has_value());
  EXPECT_EQ(sut->probe_tip_source, "session");
  EXPECT_TRUE(PointsNear(*g.session.probe_tip, sut->probe_tip, 0.0));
  ASSERT_TRUE(sut->pivot.has_value());
  EXPECT_TRUE(PointsNear(g.truth.probe_p_tip, sut->pivot->result.probe_p_tip, 1e-6));
  // The wrong tip shows up in the tooth metric.
  EXPECT_GT(sut->teeth[0].result.metric_mm, 0.1);
  // Tips given in tracker coordinates need no probe tip at all.
  sim::GeneratorOptions o;
  o.seed = 9U;
  o.tooth_tip_in_tracker = true;
  sim::GeneratedSession h = sim::GenerateSession(o);
  h.session.pivot.reset();
  const InputResult<CalibrationReport> bare = Calibrate(h.session, CalibrationOptions{});
  ASSERT_TRUE(bare.has_value()) << bare.error().reason;
  EXPECT_EQ(bare->probe_tip_source, "unused");
  EXPECT_FALSE(bare->pivot.has_value());
  EXPECT_TRUE(PosesNear(h.truth.flange_T_saw, bare->flange_T_saw, 1e-6, 1e-6));
}

// [utest->req~pipeline.sections~1] [utest->req~pipeline.calibrate~1] [utest->req~refine.pipeline~1]
TEST(CalibrationTest, GivenCoreRefusal_WhenFormatting_ThenSectionPathWithSampleIndex) {
  Trace("req~pipeline.sections~1,req~pipeline.calibrate~1,req~refine.pipeline~1");
  const InputError with_index = ToInputError(MakeError(ErrorCode::kNotFinite, "not finite", 4U), "teeth.p2");
  EXPECT_EQ(with_index.path, "teeth.p2[4]");
  EXPECT_EQ(with_index.reason, "not finite");
  const InputError without = ToInputError(MakeError(ErrorCode::kStaticMotion, "static", 0.5, 1.0), "pivot");
  EXPECT_EQ(without.path, "pivot");
  EXPECT_EQ(without.reason, "static (found 0.5, limit 1)");
  // A refinement that cannot converge in its iteration budget is refused at "hand_eye".
  sim::GeneratorOptions o;
  o.seed = 15U;
  o.noise.tracker_sigma_mm = 0.1;
  o.noise.tracker_sigma_rad = ToRadians(0.1);
  CalibrationOptions starved;
  starved.refine_options.max_iterations = 1;
  const InputResult<CalibrationReport> stalled = Calibrate(sim::GenerateSession(o).session, starved);
  ASSERT_FALSE(stalled.has_value());
  EXPECT_EQ(stalled.error().path, "hand_eye");
  EXPECT_NE(stalled.error().reason.find("did not converge"), std::string::npos);
  const Session empty;
  EXPECT_EQ(RunPivot(empty).error().path, "pivot");
  EXPECT_EQ(RunHandEye(empty, CalibrationOptions{}).error().path, "hand_eye");
  EXPECT_EQ(Calibrate(empty, CalibrationOptions{}).error().path, "teeth");
}

}  // namespace
}  // namespace sawcal
