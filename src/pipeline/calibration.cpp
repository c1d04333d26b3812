#include "sawcal/calibration.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Eigenvalues>

#include "sawcal/saw_frame.hpp"
#include "sawcal/statistics.hpp"

namespace sawcal {

InputError ToInputError(const Error& error, const std::string& section_path) {
  std::string path = section_path;
  if (error.index != kNoIndex) {
    path += "[" + std::to_string(error.index) + "]";
  }
  return InputError{path, Describe(error)};
}

const char* EstimatorName(Estimator estimator) noexcept {
  return (estimator == Estimator::kJoint) ? "joint" : "stepwise";
}

JointSamples JointSamplesOf(const Session& session) {
  JointSamples out;
  for (std::size_t k = 0U; k < 3U; ++k) {
    for (const RecordedToothSample& r : (*session.teeth)[k]) {
      JointToothSample s;
      s.base_T_flange = r.base_T_flange;
      s.tracker_T_probe = r.tracker_T_probe;
      s.tracker_p_tip = r.tracker_p_tip.value_or(Vec3::Zero());
      out.teeth[k].push_back(s);
    }
  }
  out.data.hand_eye = Span<const HandEyeStation>(*session.hand_eye);
  if (session.pivot) {
    out.data.pivot = Span<const Pose>(*session.pivot);
  }
  for (std::size_t k = 0U; k < 3U; ++k) {
    out.data.teeth[k] = Span<const JointToothSample>(out.teeth[k]);
  }
  out.data.known_probe_tip = session.probe_tip;
  return out;
}

namespace {

/// A tooth's recorded samples as tips in the tracker: tracker_T_probe · probe_p_tip,
/// or the tracker_p_tip given.
std::vector<ToothSample> ToothSamplesOf(const std::vector<RecordedToothSample>& recorded, const Vec3& probe_p_tip) {
  std::vector<ToothSample> samples;
  samples.reserve(recorded.size());
  for (const RecordedToothSample& r : recorded) {
    ToothSample s;
    s.base_T_flange = r.base_T_flange;
    s.tracker_p_tip = r.tracker_T_probe ? static_cast<Vec3>(*r.tracker_T_probe * probe_p_tip) : *r.tracker_p_tip;
    samples.push_back(s);
  }
  return samples;
}

/// The joint estimate over the session, from the stepwise report's values; on
/// success the report takes its values (the stepwise tooth diagnostics are
/// recomputed about the joint points).
std::optional<InputError> RunJoint(const Session& session, const CalibrationOptions& options,
                                   CalibrationReport& report) {
  // [impl->req~joint.pipeline~1]
  const JointSamples input = JointSamplesOf(session);
  const JointData& data = input.data;
  JointInitial initial;
  initial.base_T_tracker = report.hand_eye.result.base_T_fixed;
  initial.flange_T_marker = report.hand_eye.result.flange_T_mounted;
  initial.probe_p_tip = report.probe_tip;
  if (report.pivot) {
    initial.tracker_p_pivot = report.pivot->result.tracker_p_pivot;
  }
  for (std::size_t k = 0U; k < 3U; ++k) {
    initial.flange_p[k] = report.teeth[k].result.flange_p;
  }
  JointOptions joint_options;
  joint_options.tracker_sigma_mm = options.refine_options.tracker_sigma_mm;
  joint_options.tracker_sigma_rad = options.refine_options.tracker_sigma_rad;
  joint_options.tip_sigma_mm = options.tip_sigma_mm;
  joint_options.robot_sigma_rad = options.robot_sigma_rad;
  joint_options.robot_sigma_mm = options.robot_sigma_mm;
  const Result<JointResult> joint = EstimateJoint(data, initial, joint_options);
  if (!joint) {
    return ToInputError(joint.error(), "$");
  }
  HandEyeResult& he = report.hand_eye.result;
  he.base_T_fixed = joint->base_T_tracker;
  he.flange_T_mounted = joint->flange_T_marker;
  SummariseResiduals(*session.hand_eye, he);
  report.hand_eye.residuals.clear();
  for (const HandEyeStation& s : *session.hand_eye) {
    report.hand_eye.residuals.push_back(HandEyeResidual(s, he));
  }
  if (!session.probe_tip && (report.probe_tip_source != "unused")) {
    report.probe_tip = joint->probe_p_tip;
    report.probe_tip_source = "joint";
  }
  for (std::size_t k = 0U; k < 3U; ++k) {
    ToothResult& t = report.teeth[k].result;
    t.flange_p = joint->flange_p[k];
    SummariseTooth(ToothSamplesOf((*session.teeth)[k], report.probe_tip), joint->base_T_tracker.linear(),
                   joint->base_T_tracker.translation(), t);
  }
  report.flange_T_saw = joint->flange_T_saw;
  report.joint = *joint;
  return std::nullopt;
}

using Mat12 = Eigen::Matrix<double, 12, 12>;

/// Inverse of a positive-definite information matrix, scaled to unit diagonal
/// first; false when its smallest scaled eigenvalue is below kMinScaledInformation.
bool InvertInformation(const Mat12& information, Mat12& covariance) {
  const Eigen::Matrix<double, 12, 1> scale = information.diagonal().cwiseMax(1e-300).cwiseSqrt().cwiseInverse();
  const Mat12 unit = scale.asDiagonal() * information * scale.asDiagonal();
  const Eigen::SelfAdjointEigenSolver<Mat12> eig(unit);
  if (!(eig.eigenvalues()(0) >= kMinScaledInformation)) {
    return false;  // LCOV_EXCL_LINE reached only through StepwiseUncertaintyOf's excluded refusal (full-rank stations)
  }
  const Mat12 unit_inverse =
      eig.eigenvectors() * eig.eigenvalues().cwiseInverse().asDiagonal() * eig.eigenvectors().transpose();
  covariance = scale.asDiagonal() * unit_inverse * scale.asDiagonal();
  return true;
}

}  // namespace

InputResult<StepwiseUncertainty> StepwiseUncertaintyOf(const Session& session, const CalibrationOptions& options,
                                                       const CalibrationReport& report) {
  // [impl->req~stepwise.uncertainty~1] [impl->req~stepwise.coverage~1]
  StepwiseUncertainty out;
  out.noise = PoseNoise{options.refine_options.tracker_sigma_rad, options.refine_options.tracker_sigma_mm};
  out.tip_sigma_mm = options.tip_sigma_mm;
  const Pose& x = report.hand_eye.result.base_T_fixed;

  const Result<HandEyePropagation> he = HandEyeInformation(*session.hand_eye, report.hand_eye.result, out.noise);
  Mat12 c_he = Mat12::Zero();
  if (!he || !InvertInformation(he->information, c_he)) {
    // LCOV_EXCL_START the hand–eye step accepted these stations (two rotation axes), so their information has full rank
    return tl::make_unexpected(InputError{
        "hand_eye", "the stepwise uncertainty cannot be computed: the stations' information matrix is singular"});
    // LCOV_EXCL_STOP
  }
  out.hand_eye_chi2 = he->chi2;
  out.dof = static_cast<double>(he->dof);
  out.covariance.base_T_tracker = c_he.topLeftCorner<6, 6>();
  out.covariance.flange_T_marker = c_he.bottomRightCorner<6, 6>();
  const Mat6 c_x = out.covariance.base_T_tracker;

  if (report.pivot) {
    const Result<PointPropagation> pivot = PropagatePivot(*session.pivot, report.pivot->result, out.noise);
    if (!pivot) {
      return tl::make_unexpected(ToInputError(pivot.error(), "pivot"));  // LCOV_EXCL_LINE the pivot step accepted these samples
    }
    out.pivot_chi2 = pivot->chi2;
    out.dof += pivot->dof;
    if (report.probe_tip_source == "pivot") {
      out.covariance.probe_p_tip = pivot->covariance;
    }
  }
  const Mat3& c_tip = out.covariance.probe_p_tip;

  const char* const names[3] = {"teeth.p1", "teeth.p2", "teeth.p3"};
  std::array<PointPropagation, 3> tooth;
  for (std::size_t k = 0U; k < 3U; ++k) {
    const std::vector<RecordedToothSample>& recorded = (*session.teeth)[k];
    std::vector<Mat3> tip_cov;
    std::vector<Mat3> tip_gain;
    for (const RecordedToothSample& r : recorded) {
      if (r.tracker_T_probe) {
        tip_cov.push_back(TipCovariance(*r.tracker_T_probe, report.probe_tip, out.noise));
        tip_gain.push_back(r.tracker_T_probe->linear());
      } else {
        tip_cov.push_back((options.tip_sigma_mm * options.tip_sigma_mm) * Mat3::Identity());
        tip_gain.push_back(Mat3::Zero());
      }
    }
    const Result<PointPropagation> t =
        PropagateTooth(ToothSamplesOf(recorded, report.probe_tip), tip_cov, tip_gain, x, report.teeth[k].result,
                       c_tip, c_x);
    if (!t) {
      return tl::make_unexpected(ToInputError(t.error(), names[k]));  // LCOV_EXCL_LINE the tooth step accepted these samples
    }
    tooth[k] = *t;
    out.tooth_chi2[k] = t->chi2;
    out.dof += t->dof;
  }
  Eigen::Matrix<double, 9, 9> c_pp = Eigen::Matrix<double, 9, 9>::Zero();
  for (std::size_t k = 0U; k < 3U; ++k) {
    for (std::size_t l = 0U; l < 3U; ++l) {
      Mat3 block = tooth[k].d_probe_tip * c_tip * tooth[l].d_probe_tip.transpose() +
                   tooth[k].d_base_T_tracker * c_x * tooth[l].d_base_T_tracker.transpose();
      if (k == l) {
        block += tooth[k].covariance;
      }
      c_pp.block<3, 3>(static_cast<Eigen::Index>(3U * k), static_cast<Eigen::Index>(3U * l)) = block;
    }
  }
  out.chi2 = out.hand_eye_chi2 + out.pivot_chi2 + out.tooth_chi2[0] + out.tooth_chi2[1] + out.tooth_chi2[2];
  out.variance_factor = out.chi2 / out.dof;
  out.chi2_p = ChiSquareUpperTail(out.chi2, out.dof);
  out.scaled = out.chi2_p < kChiSquareTestLevel;
  const double factor = out.scaled ? out.variance_factor : 1.0;
  out.covariance.base_T_tracker *= factor;
  out.covariance.flange_T_marker *= factor;
  out.covariance.probe_p_tip *= factor;
  out.covariance.teeth = factor * c_pp;
  std::array<Vec3, 3> points;
  for (std::size_t k = 0U; k < 3U; ++k) {
    const Eigen::Index at = static_cast<Eigen::Index>(3U * k);
    out.covariance.flange_p[k] = out.covariance.teeth.block<3, 3>(at, at);
    points[k] = report.teeth[k].result.flange_p;
  }
  out.covariance.flange_T_saw = SawFrameCovariance(points, report.flange_T_saw, out.covariance.teeth);
  out.covariance.blade_normal = BladeNormalCovariance(out.covariance.flange_T_saw);
  return out;
}

InputResult<PivotReport> RunPivot(const Session& session) {
  // [impl->req~pipeline.sections~1]
  if (!session.pivot) {
    return tl::make_unexpected(InputError{"pivot", "missing: pivot samples are required"});
  }
  const std::vector<Pose>& samples = *session.pivot;
  const Result<PivotResult> r = CalibratePivot(samples);
  if (!r) {
    return tl::make_unexpected(ToInputError(r.error(), "pivot"));
  }
  PivotReport report;
  report.result = *r;
  report.residuals_mm.reserve(samples.size());
  for (const Pose& p : samples) {
    report.residuals_mm.push_back(PivotResidual(p, *r));
  }
  return report;
}

InputResult<HandEyeReport> RunHandEye(const Session& session, const CalibrationOptions& options) {
  if (!session.hand_eye) {
    return tl::make_unexpected(InputError{"hand_eye", "missing: hand-eye stations are required"});
  }
  const std::vector<HandEyeStation>& stations = *session.hand_eye;
  const Result<HandEyeResult> r = SolveHandEye(stations, options.solver, session.setup);
  if (!r) {
    return tl::make_unexpected(ToInputError(r.error(), "hand_eye"));
  }
  HandEyeReport report;
  report.closed_form = *r;
  report.result = *r;
  if (options.refine) {
    // [impl->req~refine.pipeline~1]
    RefineSummary summary;
    const Result<HandEyeResult> refined = RefineHandEye(stations, *r, options.refine_options, &summary);
    if (!refined) {
      return tl::make_unexpected(ToInputError(refined.error(), "hand_eye"));
    }
    report.result = *refined;
    report.refinement = summary;
  }
  // [impl->req~pipeline.hand-eye-range~1]
  const std::array<std::pair<const Pose*, const char*>, 2> computed = {
      std::pair<const Pose*, const char*>{&report.result.base_T_fixed, FixedFrameName(session.setup)},
      std::pair<const Pose*, const char*>{&report.result.flange_T_mounted, MountedFrameName(session.setup)}};
  for (const auto& [pose, name] : computed) {
    const Result<Pose> valid = ValidatePose(pose->matrix());
    if (!valid) {
      return tl::make_unexpected(InputError{
          "hand_eye", std::string("the computed ") + name + " is not a pose sawcal accepts (" +
                          Describe(valid.error()) + "): the stations do not fit one rigid set-up (units, pairing or setup?)"});
    }
  }
  report.residuals.reserve(stations.size());
  for (const HandEyeStation& s : stations) {
    report.residuals.push_back(HandEyeResidual(s, report.result));
  }
  return report;
}

InputResult<CalibrationReport> Calibrate(const Session& session, const CalibrationOptions& options) {
  // [impl->req~pipeline.calibrate~1]
  // [impl->req~hand-eye.eye-in-hand~1]
  if (session.setup != HandEyeSetup::kEyeToHand) {
    return tl::make_unexpected(InputError{
        "setup", "the saw calibration needs the tracker fixed in the room ('eye-to-hand'); an "
                 "'eye-in-hand' session can be used with 'sawcal hand-eye' only"});
  }
  if (!session.teeth) {
    return tl::make_unexpected(InputError{"teeth", "missing: tooth-point samples are required"});
  }
  CalibrationReport report;
  InputResult<HandEyeReport> he = RunHandEye(session, options);
  if (!he) {
    return tl::make_unexpected(he.error());
  }
  report.hand_eye = std::move(*he);

  // [impl->req~pipeline.probe-tip~1]
  bool needs_tip = false;
  for (const std::vector<RecordedToothSample>& point : *session.teeth) {
    for (const RecordedToothSample& s : point) {
      needs_tip = needs_tip || s.tracker_T_probe.has_value();
    }
  }
  if (session.pivot) {
    InputResult<PivotReport> pivot = RunPivot(session);
    if (!pivot) {
      return tl::make_unexpected(pivot.error());
    }
    report.pivot = std::move(*pivot);
  }
  if (session.probe_tip) {
    report.probe_tip = *session.probe_tip;
    report.probe_tip_source = "session";
  } else if (report.pivot) {
    report.probe_tip = report.pivot->result.probe_p_tip;
    report.probe_tip_source = "pivot";
  } else if (needs_tip) {
    return tl::make_unexpected(InputError{
        "probe_tip", "no way to get the probe tip: tooth samples give tracker_T_probe, so the "
                     "session needs 'pivot' samples or 'probe_tip'"});
  } else {
    report.probe_tip_source = "unused";
  }

  const char* const names[3] = {"teeth.p1", "teeth.p2", "teeth.p3"};
  std::array<Vec3, 3> flange_p;
  for (std::size_t k = 0U; k < 3U; ++k) {
    const Result<ToothResult> t = CalibrateToothPoint(ToothSamplesOf((*session.teeth)[k], report.probe_tip),
                                                      report.hand_eye.result.base_T_fixed, options.tspp);
    if (!t) {
      return tl::make_unexpected(ToInputError(t.error(), names[k]));
    }
    report.teeth[k].result = *t;
    flange_p[k] = t->flange_p;
  }
  const Result<Pose> frame = SawFrameFromPoints(flange_p[0], flange_p[1], flange_p[2]);
  if (!frame) {
    Error e = frame.error();
    e.index = kNoIndex;  // the offence is the set of points, not one sample
    return tl::make_unexpected(ToInputError(e, "teeth"));
  }
  report.flange_T_saw = *frame;
  report.estimator = options.estimator;
  if ((options.estimator == Estimator::kStepwise) && options.refine) {
    InputResult<StepwiseUncertainty> u = StepwiseUncertaintyOf(session, options, report);
    if (!u) {
      return tl::make_unexpected(u.error());  // LCOV_EXCL_LINE StepwiseUncertaintyOf refuses nothing the steps accepted
    }
    report.stepwise_uncertainty = std::move(*u);
  }
  if (options.estimator == Estimator::kJoint) {
    const std::optional<InputError> refused = RunJoint(session, options, report);
    if (refused) {
      return tl::make_unexpected(*refused);
    }
  }
  // Each station's distance between the point the flange carries and the tip the tracker saw, with the
  // result's own values (the report's per-sample residual plots).
  const Pose& base_T_tracker = report.hand_eye.result.base_T_fixed;
  for (std::size_t k = 0U; k < 3U; ++k) {
    for (const ToothSample& s : ToothSamplesOf((*session.teeth)[k], report.probe_tip)) {
      report.teeth[k].residuals_mm.push_back(
          (s.base_T_flange * report.teeth[k].result.flange_p - base_T_tracker * s.tracker_p_tip).norm());
    }
  }
  return report;
}

}  // namespace sawcal
