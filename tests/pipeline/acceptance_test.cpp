// The verdict: each check's figure, its pass at the limit and its failure
// beyond it, and the closed forms that must not be passed on.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "sawcal/acceptance.hpp"
#include "sawcal/joint.hpp"
#include "sawcal/sim/session_generator.hpp"
#include "sawcal/statistics.hpp"
#include "support/test_support.hpp"

namespace sawcal {
namespace {

sim::GeneratedSession NoisySession(std::uint64_t seed, std::size_t stations = 30U) {
  sim::GeneratorOptions o;
  o.seed = seed;
  o.hand_eye_stations = stations;
  o.noise.tracker_sigma_mm = 0.1;
  o.noise.tracker_sigma_rad = ToRadians(0.1);
  return sim::GenerateSession(o);
}

const AcceptanceCheck* FindCheck(const Verdict& v, const std::string& name) {
  for (const AcceptanceCheck& c : v.checks) {
    if (c.name == name) {
      return &c;
    }
  }
  return nullptr;
}

std::vector<std::string> Failed(const Verdict& v) {
  std::vector<std::string> names;
  for (const AcceptanceCheck& c : v.checks) {
    if (!c.passed) {
      names.push_back(c.name);
    }
  }
  return names;
}

/// Limits that every figure of a sound result passes.
AcceptanceLimits Lenient() {
  AcceptanceLimits l;
  for (AcceptanceLimit& limit : l.limits) {
    limit.value = (limit.bound == Bound::kAtMost) ? 1e6 : 0.0;
  }
  l.source = "lenient";
  return l;
}

TEST(AcceptanceTest, GivenAJointCalibration_WhenJudged_ThenEveryCheckCarriesTheResultsOwnFigure) {
  // [utest->req~accept.checks~1]
  test::Trace("req~accept.checks~1");
  const sim::GeneratedSession g = NoisySession(11U);
  const CalibrationOptions options;
  const InputResult<CalibrationReport> r = Calibrate(g.session, options);
  ASSERT_TRUE(r) << r.error().reason;
  ASSERT_TRUE(r->joint);
  const Verdict v = JudgeCalibration(g.session, *r, options, AcceptanceLimits{});
  const std::vector<std::string> expected = {
      "tcp_r95",           "tooth_p1_r95",      "tooth_p2_r95",     "tooth_p3_r95",      "blade_normal_r95",
      "fit_chi2_p",        "pivot_rms",         "pivot_samples",    "hand_eye_stations", "tooth_p1_stations",
      "tooth_p2_stations", "tooth_p3_stations", "rejected_fraction"};
  ASSERT_EQ(v.checks.size(), expected.size());
  for (std::size_t i = 0U; i < expected.size(); ++i) {
    EXPECT_EQ(v.checks[i].name, expected[i]);
    ASSERT_TRUE(v.checks[i].value) << expected[i];
  }
  const JointCovariance& c = r->joint->covariance;
  EXPECT_DOUBLE_EQ(*FindCheck(v, "tcp_r95")->value, Radius95(c.flange_p[0]));
  EXPECT_DOUBLE_EQ(*FindCheck(v, "tooth_p3_r95")->value, Radius95(c.flange_p[2]));
  EXPECT_DOUBLE_EQ(*FindCheck(v, "blade_normal_r95")->value, ToDegrees(Radius95(c.blade_normal)));
  EXPECT_DOUBLE_EQ(*FindCheck(v, "fit_chi2_p")->value, r->joint->chi2_p);
  EXPECT_DOUBLE_EQ(*FindCheck(v, "pivot_rms")->value, r->pivot->result.rms_error_mm);
  // The stations used: those the outlier rejection kept (it dropped one sound station here, p < 0.001).
  EXPECT_EQ(*FindCheck(v, "hand_eye_stations")->value,
            30.0 - static_cast<double>(r->outliers.RejectedIn(SampleSection::kHandEye)));
  EXPECT_EQ(*FindCheck(v, "rejected_fraction")->value, *r->outliers.MaxRejectedFraction());
  EXPECT_EQ(*FindCheck(v, "tooth_p2_stations")->value, 15.0);
  EXPECT_EQ(FindCheck(v, "blade_normal_r95")->unit, "deg");
  EXPECT_EQ(FindCheck(v, "fit_chi2_p")->bound, Bound::kAtLeast);
  EXPECT_EQ(v.limits_source, kBuiltInLimits);
  EXPECT_TRUE(v.limits_sha256.empty());
  EXPECT_TRUE(v.limits_changed.empty());
  // Three teeth a few millimetres apart at 0.1 mm / 0.1°: the normal's cone is
  // wider than 1°, and that is the only check this sound session fails.
  EXPECT_GT(*FindCheck(v, "blade_normal_r95")->value, 1.0);
  EXPECT_FALSE(v.accepted);
  EXPECT_EQ(Failed(v), std::vector<std::string>{"blade_normal_r95"});
  const Verdict lenient = JudgeCalibration(g.session, *r, options, Lenient());
  EXPECT_TRUE(lenient.accepted);
  // Every limit of Lenient() differs from its default, and the verdict says which.
  EXPECT_EQ(lenient.limits_changed.size(), AcceptanceLimits::kCount);
  EXPECT_EQ(lenient.limits_changed.front(), "tcp_r95");
  EXPECT_EQ(lenient.limits_source, "lenient");
}

TEST(AcceptanceTest, GivenEachLimitSetToItsFigure_WhenJudged_ThenItPassesThereAndFailsJustBeyond) {
  // [utest->req~accept.checks~1] [utest->req~accept.result~1]
  test::Trace("req~accept.checks~1,req~accept.result~1");
  const sim::GeneratedSession g = NoisySession(12U);
  CalibrationOptions options;
  options.estimator = Estimator::kStepwise;
  const InputResult<CalibrationReport> r = Calibrate(g.session, options);
  ASSERT_TRUE(r) << r.error().reason;
  ASSERT_TRUE(r->stepwise_uncertainty);
  const Verdict figures = JudgeCalibration(g.session, *r, options, Lenient());
  ASSERT_TRUE(figures.accepted);
  EXPECT_DOUBLE_EQ(*FindCheck(figures, "fit_chi2_p")->value, r->stepwise_uncertainty->chi2_p);
  const char* const keys[] = {"tcp_r95",   "tooth_r95",         "blade_normal_r95", "fit_chi2_p",
                              "pivot_rms", "hand_eye_stations", "pivot_samples",    "tooth_stations"};
  const char* named[] = {"tcp_r95",   "tooth_p1_r95",      "blade_normal_r95", "fit_chi2_p",
                         "pivot_rms", "hand_eye_stations", "pivot_samples",    "tooth_p1_stations"};
  for (std::size_t i = 0U; i < 8U; ++i) {
    SCOPED_TRACE(keys[i]);
    AcceptanceLimits limits = Lenient();
    AcceptanceLimit* limit = limits.Find(keys[i]);
    ASSERT_NE(limit, nullptr);
    // The tightest limit a figure passes is the figure itself (the largest of the three teeth's for tooth_r95).
    limit->value = *FindCheck(figures, named[i])->value;
    if (std::string(keys[i]) == "tooth_r95") {
      for (const char* t : {"tooth_p2_r95", "tooth_p3_r95"}) {
        if (*FindCheck(figures, t)->value > limit->value) {
          limit->value = *FindCheck(figures, t)->value;
          named[i] = t;  // the tooth that fails first
        }
      }
    }
    EXPECT_TRUE(JudgeCalibration(g.session, *r, options, limits).accepted);
    const double beyond = (limit->bound == Bound::kAtMost) ? 0.999 : 1.001;
    limit->value *= beyond;
    if (limit->bound == Bound::kAtLeast) {
      limit->value += 1e-9;  // a count limit one above is the next whole number's neighbour
    }
    const Verdict v = JudgeCalibration(g.session, *r, options, limits);
    EXPECT_FALSE(v.accepted);
    const AcceptanceCheck* check = FindCheck(v, named[i]);
    ASSERT_NE(check, nullptr);
    EXPECT_FALSE(check->passed);
    EXPECT_DOUBLE_EQ(check->limit, limit->value);
  }
  EXPECT_EQ(AcceptanceLimits{}.Find("no_such_check"), nullptr);
  const AcceptanceLimits defaults;
  EXPECT_NE(defaults.Find("tcp_r95"), nullptr);
  EXPECT_EQ(defaults.Find("no_such_check"), nullptr);
}

TEST(AcceptanceTest, GivenNoPropagatedUncertainty_WhenJudged_ThenTheRadiiAreNotComputedAndFail) {
  // [utest->req~accept.checks~1]
  test::Trace("req~accept.checks~1");
  const sim::GeneratedSession g = NoisySession(13U);
  CalibrationOptions options;
  options.estimator = Estimator::kStepwise;
  options.refine = false;
  const InputResult<CalibrationReport> r = Calibrate(g.session, options);
  ASSERT_TRUE(r) << r.error().reason;
  ASSERT_FALSE(r->stepwise_uncertainty);
  const Verdict v = JudgeCalibration(g.session, *r, options, Lenient());
  EXPECT_FALSE(v.accepted);
  EXPECT_EQ(Failed(v),
            (std::vector<std::string>{"tcp_r95", "tooth_p1_r95", "tooth_p2_r95", "tooth_p3_r95", "blade_normal_r95"}));
  EXPECT_FALSE(FindCheck(v, "tcp_r95")->value);
  EXPECT_EQ(DescribeFailedCheck(*FindCheck(v, "tcp_r95")), "tcp_r95: not computed (limit 1e+06)");
  // The fit is the closed-form hand–eye's gross-error check: residuals a few times the noise.
  EXPECT_EQ(FindCheck(v, "fit_chi2_p"), nullptr);
  const AcceptanceCheck* closed = FindCheck(v, "closed_form_variance_factor");
  ASSERT_NE(closed, nullptr);
  ASSERT_TRUE(closed->value);
  EXPECT_GT(*closed->value, 1.0);
  EXPECT_LT(*closed->value, AcceptanceLimits{}.Find("closed_form_variance_factor")->value);
}

/// A session's hand–eye section rewritten by `edit` on each tracker pose.
template <typename Edit>
Session EditedTracker(Session s, Edit edit) {
  for (HandEyeStation& st : *s.hand_eye) {
    edit(st.tracker_T_marker);
  }
  return s;
}

TEST(AcceptanceTest, GivenClosedFormsOfWrongData_WhenJudged_ThenTheFitTestRefusesToPassThemOn) {
  // [utest->req~accept.checks~1]
  test::Trace("req~accept.checks~1");
  const sim::GeneratedSession g = NoisySession(14U, 50U);
  CalibrationOptions options;
  options.refine = false;
  const InputResult<HandEyeReport> sound = RunHandEye(g.session, options);
  ASSERT_TRUE(sound) << sound.error().reason;
  const Verdict ok = JudgeHandEye(g.session, *sound, options, AcceptanceLimits{});
  EXPECT_TRUE(ok.accepted) << DescribeFailedCheck(ok.checks[0]);
  ASSERT_EQ(ok.checks.size(), 2U);
  EXPECT_EQ(ok.checks[0].name, "closed_form_variance_factor");
  EXPECT_EQ(ok.checks[1].name, "hand_eye_stations");
  EXPECT_EQ(*ok.checks[1].value, 50.0);

  // Tracker translations in metres in a file labelled mm.
  const Session metres = EditedTracker(g.session, [](Pose& p) { p.translation() /= 1000.0; });
  const InputResult<HandEyeReport> m = RunHandEye(metres, options);
  ASSERT_TRUE(m) << m.error().reason;
  const Verdict vm = JudgeHandEye(metres, *m, options, AcceptanceLimits{});
  EXPECT_FALSE(vm.accepted);
  EXPECT_EQ(Failed(vm), std::vector<std::string>{"closed_form_variance_factor"});
  EXPECT_GT(*FindCheck(vm, "closed_form_variance_factor")->value, 1e4);

  // An eye-to-hand session labelled eye-in-hand.
  Session mislabelled = g.session;
  mislabelled.setup = HandEyeSetup::kEyeInHand;
  const InputResult<HandEyeReport> e = RunHandEye(mislabelled, options);
  ASSERT_TRUE(e) << e.error().reason;
  const Verdict ve = JudgeHandEye(mislabelled, *e, options, AcceptanceLimits{});
  EXPECT_FALSE(ve.accepted);
  EXPECT_EQ(Failed(ve), std::vector<std::string>{"closed_form_variance_factor"});

  // Refined, the fit is a χ² test: a sound session passes it, metres do not.
  CalibrationOptions refined;
  const InputResult<HandEyeReport> rs = RunHandEye(g.session, refined);
  ASSERT_TRUE(rs);
  const Verdict vr = JudgeHandEye(g.session, *rs, refined, AcceptanceLimits{});
  EXPECT_TRUE(vr.accepted) << DescribeFailedCheck(vr.checks[0]);
  EXPECT_EQ(vr.checks[0].name, "fit_chi2_p");
  // Refining metres either is refused (exit 2) or fails the test: never accepted.
  const InputResult<HandEyeReport> rm = RunHandEye(metres, refined);
  EXPECT_TRUE(!rm || !JudgeHandEye(metres, *rm, refined, AcceptanceLimits{}).accepted);

  // The same through the whole pipeline: the closed-form fit fails there too.
  CalibrationOptions stepwise = options;
  stepwise.estimator = Estimator::kStepwise;
  const InputResult<CalibrationReport> c = Calibrate(metres, stepwise);
  ASSERT_TRUE(c) << c.error().path << ": " << c.error().reason;
  const Verdict vc = JudgeCalibration(metres, *c, stepwise, AcceptanceLimits{});
  EXPECT_FALSE(FindCheck(vc, "closed_form_variance_factor")->passed);
}

TEST(AcceptanceTest, GivenPivotSamples_WhenJudged_ThenTheRmsAndTheCountAreChecked) {
  // [utest->req~accept.checks~1]
  test::Trace("req~accept.checks~1");
  const sim::GeneratedSession g = NoisySession(15U);
  const InputResult<PivotReport> clean = RunPivot(g.session);
  ASSERT_TRUE(clean);
  const Verdict v = JudgePivot(*clean, AcceptanceLimits{});
  EXPECT_TRUE(v.accepted);
  ASSERT_EQ(v.checks.size(), 3U);
  EXPECT_EQ(v.checks[2].name, "rejected_fraction");
  EXPECT_EQ(v.checks[0].name, "pivot_rms");
  EXPECT_DOUBLE_EQ(*v.checks[0].value, clean->result.rms_error_mm);

  // The probe slid 3 mm off the dimple in a third of the samples.
  Session slipped = g.session;
  for (std::size_t i = 0U; i < slipped.pivot->size(); i += 3U) {
    (*slipped.pivot)[i].translation() += Vec3(3.0, 0.0, 0.0);
  }
  const InputResult<PivotReport> bad = RunPivot(slipped);
  ASSERT_TRUE(bad);
  const Verdict vb = JudgePivot(*bad, AcceptanceLimits{});
  EXPECT_FALSE(vb.accepted);
  // A third of the samples slipped: the rejection stops at 10 % + 1 and says so, and the rest still spoil the fit.
  EXPECT_EQ(Failed(vb), (std::vector<std::string>{"pivot_rms", "rejected_fraction"}));
  EXPECT_EQ(bad->outliers.RejectedIn(SampleSection::kPivot), 7U);  // floor(0.1 * 60) + 1

  Session few = g.session;
  few.pivot->resize(12U);
  const InputResult<PivotReport> short_run = RunPivot(few);
  ASSERT_TRUE(short_run);
  EXPECT_EQ(Failed(JudgePivot(*short_run, AcceptanceLimits{})), std::vector<std::string>{"pivot_samples"});
}

TEST(AcceptanceTest, GivenThreePointsAndTheirSigma_WhenJudged_ThenTheirSpacingDecidesTheNormalsCone) {
  // [utest->req~accept.checks~1]
  test::Trace("req~accept.checks~1");
  const std::array<Vec3, 3> close = {Vec3(0, 0, 100), Vec3(-4, 0, 92), Vec3(4, 0, 92)};
  const std::array<Vec3, 3> wide = {Vec3(0, 0, 100), Vec3(-60, 0, 20), Vec3(60, 0, 20)};
  for (const auto& [points, accepted] : {std::pair<std::array<Vec3, 3>, bool>{close, false}, {wide, true}}) {
    const Result<Pose> frame = SawFrameFromPoints(points[0], points[1], points[2]);
    ASSERT_TRUE(frame);
    const Verdict v = JudgeFrame(points, *frame, 0.1, AcceptanceLimits{});
    EXPECT_EQ(v.accepted, accepted);
    ASSERT_EQ(v.checks.size(), 5U);
    EXPECT_NEAR(*FindCheck(v, "tcp_r95")->value, 0.1 * std::sqrt(kChiSquare95Dof3), 1e-12);
    EXPECT_EQ(FindCheck(v, "blade_normal_r95")->passed, accepted);
  }
  // A larger σ fails the radii as well.
  const Result<Pose> frame = SawFrameFromPoints(wide[0], wide[1], wide[2]);
  const Verdict loose = JudgeFrame(wide, *frame, 0.5, AcceptanceLimits{});
  EXPECT_EQ(Failed(loose),
            (std::vector<std::string>{"tcp_r95", "tooth_p1_r95", "tooth_p2_r95", "tooth_p3_r95", "blade_normal_r95"}));
}

TEST(AcceptanceTest, GivenAFailedCheck_WhenDescribed_ThenItNamesValueUnitAndLimit) {
  // [utest->req~accept.exit~1]
  test::Trace("req~accept.exit~1");
  AcceptanceCheck c;
  c.name = "blade_normal_r95";
  c.value = 2.8912345678;
  c.limit = 1.0;
  c.unit = "deg";
  EXPECT_EQ(DescribeFailedCheck(c), "blade_normal_r95: 2.89123 deg (limit 1)");
  c.name = "fit_chi2_p";
  c.value = 1e-7;
  c.limit = 0.001;
  c.unit = "p";
  c.bound = Bound::kAtLeast;
  EXPECT_EQ(DescribeFailedCheck(c), "fit_chi2_p: 1e-07 p (limit 0.001)");
  // A value that six digits would show equal to its limit gets seventeen.
  c.name = "pivot_rms";
  c.value = 0.43532401;
  c.limit = 0.435324;
  c.unit = "mm";
  c.bound = Bound::kAtMost;
  EXPECT_EQ(DescribeFailedCheck(c), "pivot_rms: 0.43532400999999998 mm (limit 0.43532399999999999)");
}

TEST(AcceptanceTest, GivenAFigureThatIsNotFinite_WhenJudged_ThenItCountsAsNotComputed) {
  // [utest->req~accept.checks~1]
  test::Trace("req~accept.checks~1");
  const sim::GeneratedSession g = NoisySession(16U);
  const CalibrationOptions options;
  InputResult<CalibrationReport> r = Calibrate(g.session, options);
  ASSERT_TRUE(r && r->joint);
  r->joint->covariance.flange_p[1](0, 0) = std::nan("");
  r->joint->chi2_p = std::numeric_limits<double>::infinity();
  const Verdict v = JudgeCalibration(g.session, *r, options, Lenient());
  EXPECT_FALSE(v.accepted);
  EXPECT_EQ(Failed(v), (std::vector<std::string>{"tooth_p2_r95", "fit_chi2_p"}));
  EXPECT_FALSE(FindCheck(v, "fit_chi2_p")->value);
  EXPECT_FALSE(FindCheck(v, "tooth_p2_r95")->value);
  // A covariance that is not finite has no radius (not the 0 an eigenvalue clamp would give).
  EXPECT_TRUE(std::isnan(Radius95(r->joint->covariance.flange_p[1])));
  Eigen::Matrix2d normal = Eigen::Matrix2d::Identity();
  normal(1, 0) = std::numeric_limits<double>::infinity();
  EXPECT_TRUE(std::isnan(Radius95(normal)));
}

}  // namespace
}  // namespace sawcal
