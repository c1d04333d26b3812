// The stepwise estimator's first-order uncertainty (propagation.hpp): each
// step's analytic propagation checked against numeric derivatives of the step's
// own solver, the exact degrees of freedom where they are known, the refusals,
// and the pipeline's chaining. Coverage over many sessions is the Release-only
// StepwiseCoverageTest.
#include <cmath>
#include <limits>
#include <vector>

#include <Eigen/Eigenvalues>

#include "sawcal/calibration.hpp"
#include "sawcal/propagation.hpp"
#include "sawcal/sim/session_generator.hpp"
#include "support/test_support.hpp"

namespace sawcal {
namespace {

using test::Trace;
using Vec6 = Eigen::Matrix<double, 6, 1>;

constexpr double kSigmaMm = 0.1;
const double kSigmaRad = ToRadians(0.1);
const PoseNoise kNoise{kSigmaRad, kSigmaMm};

sim::GeneratedSession Noisy(std::uint64_t seed, std::size_t stations = 30U) {
  sim::GeneratorOptions o;
  o.seed = seed;
  o.hand_eye_stations = stations;
  o.noise.tracker_sigma_mm = kSigmaMm;
  o.noise.tracker_sigma_rad = kSigmaRad;
  return sim::GenerateSession(o);
}

/// A measured pose moved by noise component u (0..2 rotation, 3..5 translation), as the model perturbs it.
Pose Perturbed(const Pose& m, int u, double h) {
  Vec6 d = Vec6::Zero();
  d(u) = h;
  Pose out = m;
  out.linear() = m.linear() * RotationExp(d.head<3>());
  out.translation() = m.translation() + m.linear() * d.tail<3>();
  return out;
}

double Sigma(int u) { return (u < 3) ? kSigmaRad : kSigmaMm; }

/// Recorded probe-pose tooth samples as tips in the tracker, for probe tip `tip`.
std::vector<ToothSample> TipSamples(const std::vector<RecordedToothSample>& recorded, const Vec3& tip) {
  std::vector<ToothSample> out;
  for (const RecordedToothSample& r : recorded) {
    ToothSample s;
    s.base_T_flange = r.base_T_flange;
    s.tracker_p_tip = *r.tracker_T_probe * tip;
    out.push_back(s);
  }
  return out;
}

/// Relative Frobenius distance.
template <typename M>
double Relative(const M& a, const M& b) {
  return (a - b).norm() / b.norm();
}

// [utest->req~stepwise.uncertainty~1]
TEST(StepwiseUncertaintyTest, GivenANoisyPivot_WhenPropagating_ThenTheTipCovarianceIsTheSolversOwnFirstOrderSpread) {
  Trace("req~stepwise.uncertainty~1");
  const sim::GeneratedSession g = Noisy(11U);
  const std::vector<Pose>& samples = *g.session.pivot;
  const Result<PivotResult> pivot = CalibratePivot(samples);
  ASSERT_TRUE(pivot.has_value());
  const Result<PointPropagation> p = PropagatePivot(samples, *pivot, kNoise);
  ASSERT_TRUE(p.has_value());
  // Numeric: perturb every measured component of every sample, re-solve.
  constexpr double kH = 1e-5;
  Mat3 numeric = Mat3::Zero();
  for (std::size_t i = 0U; i < samples.size(); ++i) {
    for (int u = 0; u < 6; ++u) {
      std::vector<Pose> plus = samples;
      std::vector<Pose> minus = samples;
      plus[i] = Perturbed(samples[i], u, kH);
      minus[i] = Perturbed(samples[i], u, -kH);
      const Vec3 d = (CalibratePivot(plus)->probe_p_tip - CalibratePivot(minus)->probe_p_tip) / (2.0 * kH);
      numeric += (Sigma(u) * Sigma(u)) * d * d.transpose();
    }
  }
  EXPECT_LT(Relative(p->covariance, numeric), 0.02);
  EXPECT_EQ(p->dof, 3.0 * static_cast<double>(samples.size()) - 6.0);
  EXPECT_GT(p->chi2, 0.5 * p->dof);
  EXPECT_LT(p->chi2, 1.5 * p->dof);
  const Eigen::SelfAdjointEigenSolver<Mat3> eig(p->covariance);
  EXPECT_GT(eig.eigenvalues()(0), 0.0);
}

// [utest->req~stepwise.uncertainty~1]
TEST(StepwiseUncertaintyTest,
     GivenNoisyToothSamples_WhenPropagatingEachMethod_ThenCovarianceAndDerivativesMatchTheSolver) {
  Trace("req~stepwise.uncertainty~1");
  const sim::GeneratedSession g = Noisy(12U);
  const std::vector<RecordedToothSample>& recorded = (*g.session.teeth)[0];
  const Vec3 tip = g.truth.probe_p_tip;
  const Pose x = g.truth.base_T_tracker;
  std::vector<Mat3> cov;
  std::vector<Mat3> gain;
  for (const RecordedToothSample& r : recorded) {
    cov.push_back(TipCovariance(*r.tracker_T_probe, tip, kNoise));
    gain.push_back(r.tracker_T_probe->linear());
  }
  constexpr double kH = 1e-5;
  for (const ToothMethod method : {ToothMethod::kDirect, ToothMethod::kElimination}) {
    const auto solve = [&](const std::vector<RecordedToothSample>& rec, const Vec3& t, const Pose& bt) {
      return CalibrateToothPoint(TipSamples(rec, t), bt, method)->flange_p;
    };
    const std::vector<ToothSample> samples = TipSamples(recorded, tip);
    const Result<ToothResult> tooth = CalibrateToothPoint(samples, x, method);
    ASSERT_TRUE(tooth.has_value());
    const Result<PointPropagation> p =
        PropagateTooth(samples, cov, gain, x, *tooth, Mat3::Zero(), Eigen::Matrix<double, 6, 6>::Zero());
    ASSERT_TRUE(p.has_value());
    Mat3 numeric = Mat3::Zero();
    for (std::size_t i = 0U; i < recorded.size(); ++i) {
      for (int u = 0; u < 6; ++u) {
        std::vector<RecordedToothSample> plus = recorded;
        std::vector<RecordedToothSample> minus = recorded;
        plus[i].tracker_T_probe = Perturbed(*recorded[i].tracker_T_probe, u, kH);
        minus[i].tracker_T_probe = Perturbed(*recorded[i].tracker_T_probe, u, -kH);
        const Vec3 d = (solve(plus, tip, x) - solve(minus, tip, x)) / (2.0 * kH);
        numeric += (Sigma(u) * Sigma(u)) * d * d.transpose();
      }
    }
    EXPECT_LT(Relative(p->covariance, numeric), 0.02) << ToothMethodName(method);
    Mat3 d_tip;
    for (int a = 0; a < 3; ++a) {
      Vec3 h = Vec3::Zero();
      h(a) = kH;
      d_tip.col(a) = (solve(recorded, tip + h, x) - solve(recorded, tip - h, x)) / (2.0 * kH);
    }
    EXPECT_LT(Relative(p->d_probe_tip, d_tip), 1e-4) << ToothMethodName(method);
    Eigen::Matrix<double, 3, 6> d_x;
    for (int u = 0; u < 6; ++u) {
      Vec6 d = Vec6::Zero();
      d(u) = kH;
      const auto moved = [&](double sign) {
        Pose m = x;
        m.linear() = x.linear() * RotationExp(sign * d.head<3>());
        m.translation() = x.translation() + sign * d.tail<3>();
        return m;
      };
      d_x.col(u) = (solve(recorded, tip, moved(1.0)) - solve(recorded, tip, moved(-1.0))) / (2.0 * kH);
    }
    EXPECT_LT((p->d_base_T_tracker - d_x).norm(), 1e-4 * d_x.norm()) << ToothMethodName(method);
  }
}

// [utest->req~stepwise.uncertainty~1]
TEST(StepwiseUncertaintyTest,
     GivenIsotropicTipsAndExactEarlierSteps_WhenCountingDegreesOfFreedom_ThenTheMeanMatchedCountIsExact) {
  Trace("req~stepwise.uncertainty~1");
  // With isotropic tip noise the unweighted fit is the weighted one, so the
  // mean of χ² is exactly residuals − unknowns: 3n − 3 (direct), 3n − 6 (elimination).
  const sim::GeneratedSession g = Noisy(13U);
  const std::vector<ToothSample> samples = TipSamples((*g.session.teeth)[1], g.truth.probe_p_tip);
  const std::vector<Mat3> cov(samples.size(), 0.04 * Mat3::Identity());
  const std::vector<Mat3> gain(samples.size(), Mat3::Zero());
  const double n = static_cast<double>(samples.size());
  for (const ToothMethod method : {ToothMethod::kDirect, ToothMethod::kElimination}) {
    const Result<ToothResult> tooth = CalibrateToothPoint(samples, g.truth.base_T_tracker, method);
    ASSERT_TRUE(tooth.has_value());
    const Result<PointPropagation> p = PropagateTooth(samples, cov, gain, g.truth.base_T_tracker, *tooth, Mat3::Zero(),
                                                      Eigen::Matrix<double, 6, 6>::Zero());
    ASSERT_TRUE(p.has_value());
    EXPECT_NEAR(p->dof, 3.0 * n - ((method == ToothMethod::kDirect) ? 3.0 : 6.0), 1e-9) << ToothMethodName(method);
    EXPECT_EQ(p->d_probe_tip, Mat3::Zero());
    // Uncertainty in the earlier steps leaves part of itself in the residuals: more degrees of freedom.
    const Result<PointPropagation> q =
        PropagateTooth(samples, cov, gain, g.truth.base_T_tracker, *tooth, 0.01 * Mat3::Identity(),
                       1e-6 * Eigen::Matrix<double, 6, 6>::Identity());
    ASSERT_TRUE(q.has_value());
    EXPECT_GT(q->dof, p->dof + 0.1) << ToothMethodName(method);
    EXPECT_EQ(q->covariance, p->covariance);
  }
}

// [utest->req~stepwise.uncertainty~1]
TEST(StepwiseUncertaintyTest,
     GivenHandEyeStations_WhenInvertingTheirInformation_ThenItIsTheRefinementsFirstOrderSpread) {
  Trace("req~stepwise.uncertainty~1");
  const sim::GeneratedSession g = Noisy(14U, 12U);
  const std::vector<HandEyeStation>& stations = *g.session.hand_eye;
  const Result<HandEyeResult> closed = SolveHandEye(stations, HandEyeSolver::kParkMartin, HandEyeSetup::kEyeToHand);
  ASSERT_TRUE(closed.has_value());
  RefineOptions options;
  const Result<HandEyeResult> refined = RefineHandEye(stations, *closed, options, nullptr);
  ASSERT_TRUE(refined.has_value());
  const Result<HandEyePropagation> info = HandEyeInformation(stations, *refined, kNoise);
  ASSERT_TRUE(info.has_value());
  EXPECT_EQ(info->dof, 6U * stations.size() - 12U);
  const Eigen::Matrix<double, 12, 12> predicted = info->information.inverse();
  // Numeric: perturb each marker measurement, re-refine, differentiate the solution.
  constexpr double kH = 1e-4;
  const auto unknowns = [&](const HandEyeResult& r) {
    Eigen::Matrix<double, 12, 1> v;
    v.segment<3>(0) = RotationLog(refined->base_T_fixed.linear().transpose() * r.base_T_fixed.linear());
    v.segment<3>(3) = r.base_T_fixed.translation() - refined->base_T_fixed.translation();
    v.segment<3>(6) = RotationLog(refined->flange_T_mounted.linear().transpose() * r.flange_T_mounted.linear());
    v.segment<3>(9) = r.flange_T_mounted.translation() - refined->flange_T_mounted.translation();
    return v;
  };
  Eigen::Matrix<double, 12, 12> numeric = Eigen::Matrix<double, 12, 12>::Zero();
  for (std::size_t i = 0U; i < stations.size(); ++i) {
    for (int u = 0; u < 6; ++u) {
      std::vector<HandEyeStation> plus = stations;
      std::vector<HandEyeStation> minus = stations;
      plus[i].tracker_T_marker = Perturbed(stations[i].tracker_T_marker, u, kH);
      minus[i].tracker_T_marker = Perturbed(stations[i].tracker_T_marker, u, -kH);
      const Result<HandEyeResult> rp = RefineHandEye(plus, *refined, options, nullptr);
      const Result<HandEyeResult> rm = RefineHandEye(minus, *refined, options, nullptr);
      ASSERT_TRUE(rp.has_value() && rm.has_value());
      const Eigen::Matrix<double, 12, 1> d = (unknowns(*rp) - unknowns(*rm)) / (2.0 * kH);
      numeric += (Sigma(u) * Sigma(u)) * d * d.transpose();
    }
  }
  EXPECT_LT(Relative(predicted, numeric), 0.02);
  EXPECT_GT(info->chi2, 0.5 * static_cast<double>(info->dof));  // data at the model's noise
  EXPECT_LT(info->chi2, 1.5 * static_cast<double>(info->dof));
}

// [utest->req~stepwise.uncertainty~1]
TEST(StepwiseUncertaintyTest, GivenBadArguments_WhenPropagating_ThenEachIsRefused) {
  Trace("req~stepwise.uncertainty~1");
  const sim::GeneratedSession g = Noisy(15U);
  const std::vector<Pose>& pivot = *g.session.pivot;
  const PivotResult pr = *CalibratePivot(pivot);
  EXPECT_EQ(PropagatePivot(pivot, pr, PoseNoise{0.0, 0.1}).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(PropagatePivot(pivot, pr, PoseNoise{0.01, std::nan("")}).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(PropagatePivot(pivot, pr, PoseNoise{std::nan(""), 0.1}).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(PropagatePivot(pivot, pr, PoseNoise{std::numeric_limits<double>::infinity(), 0.1}).error().code,
            ErrorCode::kInvalidArgument);
  EXPECT_EQ(PropagatePivot(Span<const Pose>(pivot.data(), 3U), pr, kNoise).error().code, ErrorCode::kTooFewSamples);
  const std::vector<Pose> still(5U, pivot[0]);
  EXPECT_EQ(PropagatePivot(still, pr, kNoise).error().code, ErrorCode::kDegenerateAxes);

  const std::vector<ToothSample> samples = TipSamples((*g.session.teeth)[2], g.truth.probe_p_tip);
  const ToothResult tr = *CalibrateToothPoint(samples, g.truth.base_T_tracker, ToothMethod::kElimination);
  std::vector<Mat3> cov(samples.size(), 0.04 * Mat3::Identity());
  const std::vector<Mat3> gain(samples.size(), Mat3::Zero());
  const Mat3 z3 = Mat3::Zero();
  const Eigen::Matrix<double, 6, 6> z6 = Eigen::Matrix<double, 6, 6>::Zero();
  const Pose& x = g.truth.base_T_tracker;
  EXPECT_EQ(PropagateTooth(samples, Span<const Mat3>(cov.data(), 2U), gain, x, tr, z3, z6).error().code,
            ErrorCode::kInvalidArgument);
  EXPECT_EQ(PropagateTooth(Span<const ToothSample>(samples.data(), 2U), Span<const Mat3>(cov.data(), 2U),
                           Span<const Mat3>(gain.data(), 2U), x, tr, z3, z6)
                .error()
                .code,
            ErrorCode::kTooFewSamples);
  std::vector<ToothSample> unmoved(4U, samples[0]);
  EXPECT_EQ(PropagateTooth(unmoved, Span<const Mat3>(cov.data(), 4U), Span<const Mat3>(gain.data(), 4U), x, tr, z3, z6)
                .error()
                .code,
            ErrorCode::kDegenerateAxes);
  cov[5] = Mat3::Zero();
  const Result<PointPropagation> singular = PropagateTooth(samples, cov, gain, x, tr, z3, z6);
  ASSERT_FALSE(singular.has_value());
  EXPECT_EQ(singular.error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(singular.error().index, 5U);

  const std::vector<HandEyeStation>& stations = *g.session.hand_eye;
  HandEyeResult he;
  he.base_T_fixed = g.truth.base_T_tracker;
  he.flange_T_mounted = g.truth.flange_T_marker;
  EXPECT_EQ(HandEyeInformation(stations, he, PoseNoise{0.01, -1.0}).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(HandEyeInformation(Span<const HandEyeStation>(stations.data(), 2U), he, kNoise).error().code,
            ErrorCode::kTooFewSamples);
}

// [utest->req~stepwise.uncertainty~1]
TEST(StepwiseUncertaintyTest, GivenAProbeAtAKnownPose_WhenModellingItsTip_ThenTheLeverArmWidensOnlyTheCrossDirections) {
  Trace("req~stepwise.uncertainty~1");
  const Pose identity = Pose::Identity();
  const Mat3 c = TipCovariance(identity, Vec3(0.0, 0.0, 150.0), kNoise);
  const double across = kSigmaMm * kSigmaMm + kSigmaRad * kSigmaRad * 150.0 * 150.0;
  EXPECT_NEAR(c(0, 0), across, 1e-12);
  EXPECT_NEAR(c(1, 1), across, 1e-12);
  EXPECT_NEAR(c(2, 2), kSigmaMm * kSigmaMm, 1e-12);
  Pose turned = Pose::Identity();
  turned.linear() = RotationExp(Vec3(0.0, 0.5 * kPi, 0.0));
  const Mat3 t = TipCovariance(turned, Vec3(0.0, 0.0, 150.0), kNoise);
  EXPECT_NEAR(t(0, 0), kSigmaMm * kSigmaMm, 1e-9);  // the probe now points along the tracker's x
  EXPECT_NEAR(t(2, 2), across, 1e-9);
}

// [utest->req~stepwise.uncertainty~1]
TEST(StepwiseUncertaintyTest,
     GivenSessionsWithAKnownTipOrTipSamples_WhenCalibratingStepwise_ThenTheTipTermIsChainedOrAbsent) {
  Trace("req~stepwise.uncertainty~1");
  CalibrationOptions options;
  options.estimator = Estimator::kStepwise;
  sim::GeneratorOptions o;
  o.seed = 16U;
  o.noise.tracker_sigma_mm = kSigmaMm;
  o.noise.tracker_sigma_rad = kSigmaRad;
  const sim::GeneratedSession with_pivot = sim::GenerateSession(o);
  const InputResult<CalibrationReport> a = Calibrate(with_pivot.session, options);
  ASSERT_TRUE(a.has_value()) << a.error().reason;
  ASSERT_TRUE(a->stepwise_uncertainty.has_value());
  const StepwiseUncertainty& ua = *a->stepwise_uncertainty;
  EXPECT_GT(ua.covariance.probe_p_tip.trace(), 0.0);
  EXPECT_GT(ua.pivot_chi2, 0.0);
  // The shared tip and hand–eye correlate the points.
  const Mat3 cross = ua.covariance.teeth.block<3, 3>(0, 3);
  EXPECT_GT(cross.norm(), 0.0);
  // The same session with the true tip given: no tip term, smaller tooth covariances.
  Session known = with_pivot.session;
  known.probe_tip = with_pivot.truth.probe_p_tip;
  const InputResult<CalibrationReport> b = Calibrate(known, options);
  ASSERT_TRUE(b.has_value()) << b.error().reason;
  const StepwiseUncertainty& ub = *b->stepwise_uncertainty;
  EXPECT_EQ(ub.covariance.probe_p_tip, Mat3::Zero());
  const Mat3 cross_known = ub.covariance.teeth.block<3, 3>(0, 3);
  EXPECT_LT(cross_known.norm(), cross.norm());
  for (std::size_t k = 0U; k < 3U; ++k) {
    EXPECT_LT(ub.covariance.flange_p[k].trace(), ua.covariance.flange_p[k].trace()) << k;
  }
  // Tooth samples given as tips: the tip σ is the samples' noise.
  o.tooth_tip_in_tracker = true;
  const sim::GeneratedSession tips = sim::GenerateSession(o);
  CalibrationOptions wide = options;
  wide.tip_sigma_mm = 2.0 * kDefaultTipSigmaMm;
  const InputResult<CalibrationReport> c = Calibrate(tips.session, options);
  const InputResult<CalibrationReport> d = Calibrate(tips.session, wide);
  ASSERT_TRUE(c.has_value() && d.has_value());
  EXPECT_GT(d->stepwise_uncertainty->covariance.flange_p[0].trace(),
            2.0 * c->stepwise_uncertainty->covariance.flange_p[0].trace());
  // Not refined: no propagated uncertainty.
  CalibrationOptions closed = options;
  closed.refine = false;
  const InputResult<CalibrationReport> e = Calibrate(with_pivot.session, closed);
  ASSERT_TRUE(e.has_value());
  EXPECT_FALSE(e->stepwise_uncertainty.has_value());
  EXPECT_FALSE(e->joint.has_value());
}

}  // namespace
}  // namespace sawcal
