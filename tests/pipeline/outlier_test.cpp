// Outlier rejection: the per-sample normalised-residual test (propagation.hpp),
// the one-at-a-time rejection in every estimator (calibration.hpp) and the
// planted-outlier experiment's scoring (sim/outlier_experiment.hpp), on small
// seeded sessions. The statistical claim over hundreds of sessions is in
// tests/statistical/outlier_rejection_test.cpp (optimised builds only).
#include <algorithm>
#include <array>
#include <cmath>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "sawcal/calibration.hpp"
#include "sawcal/propagation.hpp"
#include "sawcal/sim/outlier_experiment.hpp"
#include "sawcal/sim/session_generator.hpp"
#include "support/test_support.hpp"

namespace sawcal {
namespace {

using test::Trace;

sim::GeneratedSession Noisy(std::uint64_t seed) {
  sim::GeneratorOptions g;
  g.seed = seed;
  g.hand_eye_stations = 40U;
  g.pivot_samples = 40U;
  g.tooth_stations = 12U;
  g.noise.tracker_sigma_mm = 0.1;
  g.noise.tracker_sigma_rad = ToRadians(0.1);
  return sim::GenerateSession(g);
}

const PoseNoise kNoise{ToRadians(0.1), 0.1};

/// The pivot samples as PointFitTests takes them.
struct PivotRows {
  std::vector<Mat3> rotation;
  std::vector<Vec3> y;
  std::vector<Mat3> covariance;
};

PivotRows RowsOf(const std::vector<Pose>& pivot, const Vec3& tip) {
  PivotRows rows;
  for (const Pose& p : pivot) {
    rows.rotation.push_back(p.linear());
    rows.y.push_back(-p.translation());
    rows.covariance.push_back(TipCovariance(p, tip, kNoise));
  }
  return rows;
}

std::size_t LargestStatistic(const std::vector<SampleTest>& tests) {
  return static_cast<std::size_t>(
      std::max_element(tests.begin(), tests.end(),
                       [](const SampleTest& a, const SampleTest& b) { return a.statistic < b.statistic; }) -
      tests.begin());
}

TEST(OutlierTestTest, GivenSoundPivotSamples_WhenTested_ThenTheStatisticFollowsItsChiSquareLaw) {
  // [utest->req~outlier.test~1]
  Trace("req~outlier.test~1");
  double sum = 0.0;
  std::size_t n = 0U;
  std::size_t below = 0U;
  for (std::uint64_t seed = 1U; seed <= 10U; ++seed) {
    const sim::GeneratedSession g = Noisy(seed);
    const PivotRows rows = RowsOf(*g.session.pivot, g.truth.probe_p_tip);
    std::vector<SampleTest> tests(rows.rotation.size());
    ASSERT_TRUE(PointFitTests(rows.rotation, rows.y, rows.covariance, tests));
    for (const SampleTest& t : tests) {
      EXPECT_EQ(t.dof, 3.0);
      sum += t.statistic;
      below += (t.p < 0.05) ? 1U : 0U;
      ++n;
    }
  }
  // χ²₃: mean 3 (sd of the mean of 400 draws ≈ 0.12); 5 % of p below 0.05.
  EXPECT_NEAR(sum / static_cast<double>(n), 3.0, 0.4);
  EXPECT_NEAR(static_cast<double>(below) / static_cast<double>(n), 0.05, 0.03);
}

TEST(OutlierTestTest, GivenOneSlippedPivotSample_WhenTested_ThenItHasTheLargestStatistic) {
  // [utest->req~outlier.test~1]
  Trace("req~outlier.test~1");
  for (std::uint64_t seed = 1U; seed <= 5U; ++seed) {
    const sim::GeneratedSession g = Noisy(seed);
    std::vector<Pose> pivot = *g.session.pivot;
    const std::size_t bad = static_cast<std::size_t>(seed) * 7U;
    pivot[bad].translation() += Vec3(0.0, 2.0, 0.0);
    const PivotRows rows = RowsOf(pivot, g.truth.probe_p_tip);
    std::vector<SampleTest> tests(rows.rotation.size());
    ASSERT_TRUE(PointFitTests(rows.rotation, rows.y, rows.covariance, tests));
    EXPECT_EQ(LargestStatistic(tests), bad) << seed;
    EXPECT_LT(tests[bad].p, 1e-6) << seed;
  }
}

TEST(OutlierTestTest, GivenBadPointFitInput_WhenTested_ThenEachIsRefused) {
  // [utest->req~outlier.test~1]
  Trace("req~outlier.test~1");
  const sim::GeneratedSession g = Noisy(3U);
  PivotRows rows = RowsOf(*g.session.pivot, g.truth.probe_p_tip);
  std::vector<SampleTest> tests(rows.rotation.size());
  std::vector<SampleTest> short_out(2U);
  EXPECT_EQ(PointFitTests(rows.rotation, rows.y, rows.covariance, short_out).error().code, ErrorCode::kInvalidArgument);
  const std::vector<Mat3> two(rows.rotation.begin(), rows.rotation.begin() + 2);
  const std::vector<Vec3> two_y(rows.y.begin(), rows.y.begin() + 2);
  const std::vector<Mat3> two_c(rows.covariance.begin(), rows.covariance.begin() + 2);
  EXPECT_EQ(PointFitTests(two, two_y, two_c, short_out).error().code, ErrorCode::kTooFewSamples);
  PivotRows not_pd = rows;
  not_pd.covariance[4] = -Mat3::Identity();
  const Result<void> refused = PointFitTests(not_pd.rotation, not_pd.y, not_pd.covariance, tests);
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().index, 4U);
  PivotRows one_axis = rows;
  for (Mat3& r : one_axis.rotation) {
    r = Mat3::Identity();  // every sample at one orientation: the point is not fixed
  }
  EXPECT_EQ(PointFitTests(one_axis.rotation, one_axis.y, one_axis.covariance, tests).error().code,
            ErrorCode::kDegenerateAxes);
}

TEST(OutlierTestTest, GivenHandEyeStations_WhenTested_ThenSoundOnesFollowChiSquareAndAFlippedOneStandsOut) {
  // [utest->req~outlier.test~1]
  Trace("req~outlier.test~1");
  double sum = 0.0;
  std::size_t n = 0U;
  for (std::uint64_t seed = 1U; seed <= 5U; ++seed) {
    sim::GeneratedSession g = Noisy(seed);
    CalibrationOptions plain;
    plain.outliers.enabled = false;
    const InputResult<HandEyeReport> sound = RunHandEye(g.session, plain);
    ASSERT_TRUE(sound);
    std::vector<SampleTest> tests(g.session.hand_eye->size());
    ASSERT_TRUE(HandEyeStationTests(*g.session.hand_eye, sound->result, kNoise, tests));
    for (const SampleTest& t : tests) {
      EXPECT_EQ(t.dof, 6.0);
      sum += t.statistic;
      ++n;
    }
    const std::size_t bad = static_cast<std::size_t>(seed) * 5U;
    Pose& flipped = (*g.session.hand_eye)[bad].tracker_T_marker;
    flipped.linear() = flipped.linear() * RotationExp(Vec3(kPi, 0.0, 0.0));
    const InputResult<HandEyeReport> robust = RunHandEye(g.session, plain);
    ASSERT_TRUE(robust);
    ASSERT_TRUE(HandEyeStationTests(*g.session.hand_eye, robust->result, kNoise, tests));
    EXPECT_EQ(LargestStatistic(tests), bad) << seed;
  }
  // χ²₆: mean 6 (sd of the mean of 200 draws ≈ 0.25).
  EXPECT_NEAR(sum / static_cast<double>(n), 6.0, 0.8);
  std::vector<SampleTest> wrong_size(3U);
  const sim::GeneratedSession g = Noisy(1U);
  HandEyeResult r;
  EXPECT_EQ(HandEyeStationTests(*g.session.hand_eye, r, kNoise, wrong_size).error().code, ErrorCode::kInvalidArgument);
  std::vector<SampleTest> tests(g.session.hand_eye->size());
  EXPECT_EQ(HandEyeStationTests(*g.session.hand_eye, r, PoseNoise{0.0, 0.1}, tests).error().code,
            ErrorCode::kInvalidArgument);
  // One station five times: nothing fixes the rotations' axes.
  const std::vector<HandEyeStation> same(5U, (*g.session.hand_eye)[0]);
  std::vector<SampleTest> five(5U);
  EXPECT_EQ(HandEyeStationTests(same, r, kNoise, five).error().code, ErrorCode::kDegenerateAxes);
}

/// The planted samples of `kind`, rejected by `estimator`: exactly those.
void ExpectFound(sim::OutlierKind kind, Estimator estimator, std::uint64_t seed) {
  const sim::GeneratedSession g = Noisy(seed);
  Session bad = g.session;
  sim::Random rng(seed);
  const std::vector<sim::PlantedOutlier> planted = sim::PlantOutliers(bad, kind, 0.05, rng);
  ASSERT_GE(planted.size(), 2U);
  CalibrationOptions options;
  options.estimator = estimator;
  const InputResult<CalibrationReport> r = Calibrate(bad, options);
  ASSERT_TRUE(r) << r.error().reason;
  std::set<std::pair<SampleSection, std::size_t>> want;
  for (const sim::PlantedOutlier& p : planted) {
    want.emplace(p.section, p.index);
  }
  std::set<std::pair<SampleSection, std::size_t>> got;
  for (const Rejection& x : r->outliers.rejected) {
    got.emplace(x.section, x.index);
    EXPECT_LT(x.test.p, kDefaultOutlierAlpha);
  }
  EXPECT_EQ(got, want) << sim::OutlierKindName(kind) << " " << EstimatorName(estimator);
  // The estimate kept only the sound samples: its tooth points are as good as without the outliers.
  const InputResult<CalibrationReport> sound = Calibrate(g.session, options);
  ASSERT_TRUE(sound);
  options.outliers.enabled = false;
  const InputResult<CalibrationReport> kept = Calibrate(bad, options);
  ASSERT_TRUE(kept);
  EXPECT_TRUE(kept->outliers.rejected.empty());
  EXPECT_FALSE(kept->outliers.MaxRejectedFraction());
  for (std::size_t k = 0U; k < 3U; ++k) {
    const double with = (r->teeth[k].result.flange_p - g.truth.flange_p[k]).norm();
    const double without = (sound->teeth[k].result.flange_p - g.truth.flange_p[k]).norm();
    // One sample fewer than the sound session: as good, up to that sample's share.
    EXPECT_LT(with, 1.5 * without + 0.1) << k << " " << sim::OutlierKindName(kind) << " " << EstimatorName(estimator);
  }
}

TEST(OutlierRejectionTest,
     GivenEachKindOfGrossError_WhenCalibratedByEitherEstimator_ThenExactlyThePlantedSamplesAreRejected) {
  // [utest->req~outlier.reject~1] [utest->req~outlier.experiment~1]
  Trace("req~outlier.reject~1,req~outlier.experiment~1");
  for (const sim::OutlierKind kind : sim::kAllOutlierKinds) {
    for (const Estimator e : {Estimator::kJoint, Estimator::kStepwise}) {
      ExpectFound(kind, e, 21U);
    }
  }
}

TEST(OutlierRejectionTest,
     GivenTheHandEyeAndPivotCommands_WhenAGrossSampleIsPresent_ThenEachRejectsItAndReportsEverySample) {
  // [utest->req~outlier.reject~1] [utest->req~outlier.result~1]
  Trace("req~outlier.reject~1,req~outlier.result~1");
  sim::GeneratedSession g = Noisy(8U);
  (*g.session.hand_eye)[6].tracker_T_marker = (*g.session.hand_eye)[7].tracker_T_marker;
  (*g.session.pivot)[9].translation() += Vec3(3.0, 0.0, 0.0);
  const CalibrationOptions options;
  const InputResult<HandEyeReport> he = RunHandEye(g.session, options);
  ASSERT_TRUE(he);
  // The gross station alone: a sound one at p = 3e-4 stays (the level is 0.01 over the 40 stations tested).
  ASSERT_EQ(he->outliers.rejected.size(), 1U);
  EXPECT_EQ(he->outliers.rejected[0].Path(), "hand_eye[6]");
  EXPECT_LT(he->outliers.rejected[0].test.p, 1e-12);
  EXPECT_EQ(he->outliers.rejected[0].tested, 40U);
  EXPECT_EQ(he->result.stations, 39U);
  ASSERT_EQ(he->residuals.size(), 40U);  // every station given, the rejected one too
  EXPECT_GT(he->residuals[6].translation_mm, 10.0);
  const InputResult<PivotReport> pivot = RunPivot(g.session, options);
  ASSERT_TRUE(pivot);
  ASSERT_EQ(pivot->outliers.rejected.size(), 1U);
  EXPECT_EQ(pivot->outliers.rejected[0].Path(), "pivot[9]");
  EXPECT_EQ(pivot->result.samples, 39U);
  ASSERT_EQ(pivot->residuals_mm.size(), 40U);
  EXPECT_GT(pivot->residuals_mm[9], 2.0);
  EXPECT_NEAR(*pivot->outliers.MaxRejectedFraction(), 1.0 / 40.0, 1e-12);
  // Not refined: the closed form's stations are not tested.
  CalibrationOptions closed;
  closed.refine = false;
  const InputResult<HandEyeReport> c = RunHandEye(g.session, closed);
  ASSERT_TRUE(c);
  EXPECT_TRUE(c->outliers.rejected.empty());
  EXPECT_FALSE(c->outliers.tested[static_cast<std::size_t>(SampleSection::kHandEye)]);
  EXPECT_FALSE(c->outliers.MaxRejectedFraction());
  const std::string reason = DescribeRejection(pivot->outliers.rejected[0], kDefaultOutlierAlpha);
  EXPECT_EQ(reason.rfind("normalised residual ", 0U), 0U) << reason;
  EXPECT_NE(reason.find("(chi-square, 3 dof), p = "), std::string::npos) << reason;
  EXPECT_NE(reason.find(" < 0.00025 (0.01 over the 40 samples tested)"), std::string::npos) << reason;
}

TEST(OutlierRejectionTest, GivenASectionFullOfGrossErrors_WhenRejecting_ThenItStopsPastTheShareAndTheMinimum) {
  // [utest->req~outlier.reject~1]
  Trace("req~outlier.reject~1");
  sim::GeneratedSession g = Noisy(5U);
  const std::array<Vec3, 3> slips = {Vec3(4.0, 0.0, 0.0), Vec3(0.0, -4.0, 0.0), Vec3(0.0, 0.0, 4.0)};
  for (std::size_t i = 0U; i < 3U; ++i) {
    (*g.session.teeth)[1][4U * i].tracker_T_probe->translation() += slips[i];
  }
  const InputResult<CalibrationReport> r = Calibrate(g.session, CalibrationOptions{});
  ASSERT_TRUE(r);
  // 12 samples, 3 slipped: floor(0.1 * 12) + 1 = 2 may go, then the share fails.
  EXPECT_EQ(r->outliers.RejectedIn(SampleSection::kToothP2), 2U);
  EXPECT_NEAR(*r->outliers.MaxRejectedFraction(), 2.0 / 12.0, 1e-12);
  // Five pivot samples, one gross, four the least a pivot takes: it goes, and then none may, whatever the share.
  sim::GeneratedSession few = Noisy(5U);
  few.session.pivot->resize(5U);
  (*few.session.pivot)[3].translation() += Vec3(0.0, 10.0, 0.0);
  CalibrationOptions wide;
  wide.outliers.max_fraction = 1.0;
  const InputResult<PivotReport> pivot = RunPivot(few.session, wide);
  ASSERT_TRUE(pivot);
  ASSERT_EQ(pivot->outliers.RejectedIn(SampleSection::kPivot), 1U);  // 5 → 4 = kMinPivotSamples
  EXPECT_EQ(pivot->outliers.rejected[0].Path(), "pivot[3]");
  EXPECT_EQ(pivot->result.samples, kMinPivotSamples);
}

TEST(OutlierRejectionTest,
     GivenDataTwiceAsNoisyAsTheModel_WhenRejecting_ThenTheSectionScaleKeepsSoundSamplesAndStillFindsAGrossOne) {
  // [utest->req~outlier.test~1] [utest->req~outlier.reject~1]
  Trace("req~outlier.test~1,req~outlier.reject~1");
  sim::GeneratorOptions g;
  g.seed = 31U;
  g.hand_eye_stations = 40U;
  g.pivot_samples = 40U;
  g.tooth_stations = 12U;
  g.noise.tracker_sigma_mm = 0.2;  // the model stays 0.1 mm / 0.1°
  g.noise.tracker_sigma_rad = ToRadians(0.2);
  sim::GeneratedSession noisy = sim::GenerateSession(g);
  const InputResult<CalibrationReport> sound = Calibrate(noisy.session, CalibrationOptions{});
  ASSERT_TRUE(sound);
  // Without the scale every section would lose its largest tenth (χ² of 4× the expected size).
  EXPECT_LE(sound->outliers.rejected.size(), 1U);
  for (const Rejection& r : sound->outliers.rejected) {
    EXPECT_GT(r.scale, 2.0);
  }
  ASSERT_TRUE(sound->joint);
  EXPECT_NEAR(sound->joint->variance_factor, 4.0, 1.0);
  (*noisy.session.pivot)[17].translation() += Vec3(0.0, 0.0, 4.0);
  const InputResult<CalibrationReport> slipped = Calibrate(noisy.session, CalibrationOptions{});
  ASSERT_TRUE(slipped);
  ASSERT_FALSE(slipped->outliers.rejected.empty());
  EXPECT_EQ(slipped->outliers.rejected[0].Path(), "pivot[17]");
  EXPECT_GT(slipped->outliers.rejected[0].scale, 2.0);
  const std::string reason = DescribeRejection(slipped->outliers.rejected[0], kDefaultOutlierAlpha);
  EXPECT_NE(reason.find(" (the section's scatter over the noise model)"), std::string::npos) << reason;
}

TEST(OutlierRejectionTest, GivenMoreGrossSamplesThanOneCommandRejects_WhenRejecting_ThenItStopsAtFifty) {
  // [utest->req~outlier.reject~1]
  Trace("req~outlier.reject~1");
  sim::GeneratorOptions g;
  g.seed = 41U;
  g.pivot_samples = 600U;
  g.noise.tracker_sigma_mm = 0.1;
  g.noise.tracker_sigma_rad = ToRadians(0.1);
  sim::GeneratedSession big = sim::GenerateSession(g);
  for (std::size_t i = 0U; i < 600U; i += 10U) {  // 60 gross samples, 10 %: the share would allow 61
    (*big.session.pivot)[i].translation() += Vec3(0.0, (i % 20U == 0U) ? 6.0 : -6.0, 3.0);
  }
  const InputResult<PivotReport> r = RunPivot(big.session, CalibrationOptions{});
  ASSERT_TRUE(r);
  ASSERT_EQ(r->outliers.rejected.size(), 50U);
  for (const Rejection& x : r->outliers.rejected) {
    EXPECT_EQ(x.index % 10U, 0U) << x.Path();  // every one a planted sample
  }
  EXPECT_EQ(r->result.samples, 550U);
}

TEST(OutlierExperimentTest, GivenAFewSeededSessions_WhenRun_ThenEveryRowIsScoredAndWritten) {
  // [utest->req~outlier.experiment~1]
  Trace("req~outlier.experiment~1");
  sim::OutlierExperimentOptions o;
  o.sessions = 2U;
  o.fractions = {0.05};
  o.estimator = Estimator::kStepwise;
  const std::vector<sim::OutlierRow> rows = sim::RunOutlierExperiment(o);
  ASSERT_EQ(rows.size(), 5U);
  EXPECT_EQ(rows[0].kind, "none");
  EXPECT_EQ(rows[0].planted, 0U);
  EXPECT_DOUBLE_EQ(rows[0].tooth_error_ratio, 1.0);
  for (std::size_t i = 1U; i < rows.size(); ++i) {
    EXPECT_EQ(rows[i].sessions, 2U);
    EXPECT_GT(rows[i].planted, 0U);
    EXPECT_EQ(rows[i].found, rows[i].planted) << rows[i].kind;
    EXPECT_LT(rows[i].tooth_error_ratio, rows[i].tooth_error_ratio_unscreened) << rows[i].kind;
  }
  const std::string csv = sim::OutlierCsv(rows);
  EXPECT_EQ(csv.substr(0U, csv.find('\n')),
            "kind,fraction,sessions,failures,planted,found,sound,false_rejections,tooth_error_ratio,"
            "tooth_error_ratio_unscreened,unscreened_failures,accepted");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 6);
  const std::string table = sim::OutlierTable(rows);
  EXPECT_NE(table.find("| swapped pairing | 5 % | 2 (0) |"), std::string::npos) << table;
  EXPECT_NE(table.find("| pivot off the dimple 2-5 mm |"), std::string::npos) << table;

  // Seed 2090: teeth near-collinear when sound, which the 2 % tooth slip pushes under the saw frame's
  // limit before any rejection: refused with and without it, and counted so.
  sim::OutlierExperimentOptions refused;
  refused.sessions = 1U;
  refused.seed = 2090U;
  const std::vector<sim::OutlierRow> r = sim::RunOutlierExperiment(refused);
  ASSERT_EQ(r.size(), 13U);
  EXPECT_EQ(r[5].kind, "tooth slip 2-5 mm");
  EXPECT_EQ(r[5].failures, 1U);
  EXPECT_EQ(r[5].unscreened_failures, 1U);
  EXPECT_EQ(r[5].sessions, 0U);
  EXPECT_EQ(r[4].failures, 0U);
}

TEST(OutlierExperimentTest,
     GivenToothSamplesAsTipsInTheTracker_WhenPlantingSlips_ThenEachTipMovesTwoToFiveMillimetres) {
  // [utest->req~outlier.experiment~1]
  Trace("req~outlier.experiment~1");
  sim::GeneratorOptions g;
  g.seed = 12U;
  g.tooth_tip_in_tracker = true;
  const sim::GeneratedSession sound = sim::GenerateSession(g);
  Session bad = sound.session;
  sim::Random rng(3U);
  const std::vector<sim::PlantedOutlier> planted = sim::PlantOutliers(bad, sim::OutlierKind::kToothSlip, 0.1, rng);
  ASSERT_EQ(planted.size(), 5U);  // round(0.1 × 45), spread p1, p2, p3, p1, p2
  for (const sim::PlantedOutlier& p : planted) {
    const std::size_t k = static_cast<std::size_t>(p.section) - 2U;
    const double moved =
        (*(*bad.teeth)[k][p.index].tracker_p_tip - *(*sound.session.teeth)[k][p.index].tracker_p_tip).norm();
    EXPECT_GE(moved, 2.0);
    EXPECT_LE(moved, 5.0);
  }
}

}  // namespace
}  // namespace sawcal
