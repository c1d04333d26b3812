// sawcal — the calibration pipeline over a recorded session: pivot → hand–eye →
// tooth points → saw frame (method.md, Steps 0–3).
//
// This layer picks the data each step needs from a Session, runs the core
// solvers, and turns a core refusal into an InputError that names the JSON path
// of the offending section or sample. It does no I/O.
#ifndef SAWCAL_CALIBRATION_HPP
#define SAWCAL_CALIBRATION_HPP

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "sawcal/hand_eye.hpp"
#include "sawcal/joint.hpp"
#include "sawcal/pivot.hpp"
#include "sawcal/propagation.hpp"
#include "sawcal/refine.hpp"
#include "sawcal/saw_frame.hpp"
#include "sawcal/session.hpp"
#include "sawcal/tooth_point.hpp"

namespace sawcal {

/// How `Calibrate` estimates: one joint maximum-likelihood estimate over all
/// the data (joint.hpp), started from the stepwise results; or the method's
/// steps one after another (pivot, hand–eye, each tooth point).
enum class Estimator : std::uint8_t {
  kJoint,
  kStepwise,
};

[[nodiscard]] const char* EstimatorName(Estimator estimator) noexcept;

struct CalibrationOptions {
  HandEyeSolver solver{HandEyeSolver::kParkMartin};
  bool refine{true};  ///< refine the closed form over all stations (refine.hpp)
  RefineOptions refine_options;
  ToothMethod tspp{ToothMethod::kElimination};  ///< the stepwise tooth method (the joint's initial value)
  Estimator estimator{Estimator::kJoint};
  /// The joint estimate's noise model; its tracker σ are taken from
  /// refine_options, so one noise model serves both.
  double tip_sigma_mm{kDefaultTipSigmaMm};
  /// The joint estimate's robot noise model (JointOptions); zero: exact. The
  /// stepwise estimate assumes an exact robot.
  double robot_sigma_rad{0.0};
  double robot_sigma_mm{0.0};
};

struct PivotReport {
  PivotResult result;
  std::vector<double> residuals_mm;  ///< per sample, |c_i − tracker_p_pivot|
};

struct HandEyeReport {
  HandEyeResult result;                    ///< the result used downstream (refined unless disabled)
  HandEyeResult closed_form;               ///< the closed-form initial value
  std::optional<RefineSummary> refinement; ///< present when refined
  std::vector<StationResidual> residuals;  ///< per station, of `result`
};

struct ToothReport {
  ToothResult result;
  /// Per station, |base_T_flange·flange_p − base_T_tracker·tracker_p_tip| with
  /// the report's base_T_tracker and flange_p (the joint's values with the joint).
  std::vector<double> residuals_mm;
};

/// The stepwise estimate's uncertainty: each step's first-order propagation
/// (propagation.hpp) chained through the steps: the hand–eye covariance is the
/// inverse of its information; the probe tip's comes from the pivot samples
/// (zero when the session gives probe_tip); a tooth point's is its own samples'
/// part plus the tip's and base_T_tracker's carried by its derivatives, which
/// also correlate the three points. χ² and dof add over the steps (hand–eye,
/// pivot when run, each tooth); when the sum fails the χ² test (p <
/// kChiSquareTestLevel) every covariance is multiplied by the variance factor,
/// one-sided as in the joint estimate.
struct StepwiseUncertainty {
  JointCovariance covariance;
  double chi2{0.0};
  double dof{0.0};  ///< summed over the steps (a tooth's is mean-matched: propagation.hpp)
  double variance_factor{0.0};
  double chi2_p{1.0};
  bool scaled{false};
  double hand_eye_chi2{0.0};  ///< the hand–eye step's share of chi2
  double pivot_chi2{0.0};     ///< the pivot's share (zero without pivot samples)
  std::array<double, 3> tooth_chi2{{0.0, 0.0, 0.0}};
  PoseNoise noise;
  double tip_sigma_mm{kDefaultTipSigmaMm};
  /// The joint estimate's robot noise model (JointOptions); zero: exact. The
  /// stepwise estimate assumes an exact robot.
  double robot_sigma_rad{0.0};
  double robot_sigma_mm{0.0};
};

struct CalibrationReport {
  HandEyeReport hand_eye;
  std::optional<PivotReport> pivot;  ///< present when the session had pivot samples
  Vec3 probe_tip{Vec3::Zero()};      ///< the probe_p_tip used for the teeth
  std::string probe_tip_source;      ///< "pivot", "session" or "unused"
  std::array<ToothReport, 3> teeth;
  Pose flange_T_saw{Pose::Identity()};
  Estimator estimator{Estimator::kStepwise};
  /// The joint estimate (estimator kJoint): its values are the report's, and
  /// its covariance and fit statistics the result's uncertainty.
  std::optional<JointResult> joint;
  /// The stepwise estimate's uncertainty (estimator kStepwise with the refined
  /// hand–eye; a closed-form hand–eye has no propagated uncertainty).
  std::optional<StepwiseUncertainty> stepwise_uncertainty;
};

/// Pivot calibration of session.pivot (required).
// [impl->req~pipeline.sections~1]
[[nodiscard]] InputResult<PivotReport> RunPivot(const Session& session);

/// Hand–eye calibration of session.hand_eye (required): the closed form, then,
/// unless options.refine is false, the refinement over all stations.
// [impl->req~refine.pipeline~1]
[[nodiscard]] InputResult<HandEyeReport> RunHandEye(const Session& session,
                                                    const CalibrationOptions& options);

/// The whole pipeline. Needs hand_eye and teeth; needs pivot or probe_tip when
/// any tooth sample gives tracker_T_probe. When both are present the explicit
/// probe_tip is used for the teeth and the pivot result is still reported.
// [impl->req~pipeline.calibrate~1] [impl->req~pipeline.probe-tip~1] [impl->req~pipeline.accuracy~1]
[[nodiscard]] InputResult<CalibrationReport> Calibrate(const Session& session,
                                                       const CalibrationOptions& options);

/// The stepwise uncertainty of `report` (Calibrate's stepwise values for this
/// session and these options; its hand–eye refined).
// [impl->req~stepwise.uncertainty~1]
[[nodiscard]] InputResult<StepwiseUncertainty> StepwiseUncertaintyOf(const Session& session,
                                                                     const CalibrationOptions& options,
                                                                     const CalibrationReport& report);

/// A session's tooth samples as the joint estimate takes them, and the views of
/// JointData into the session and into `teeth` (the session must outlive them).
/// Movable (a vector's move keeps its buffer, so the views stay valid), not
/// copyable (a copy's views would name the original).
struct JointSamples {
  JointSamples() = default;
  JointSamples(const JointSamples&) = delete;
  JointSamples& operator=(const JointSamples&) = delete;
  JointSamples(JointSamples&&) noexcept = default;
  JointSamples& operator=(JointSamples&&) noexcept = default;
  ~JointSamples() = default;
  std::array<std::vector<JointToothSample>, 3> teeth;
  JointData data;
};
/// The session's data for EstimateJoint / JointBoundAt (hand_eye and teeth required).
[[nodiscard]] JointSamples JointSamplesOf(const Session& session);
/// A temporary session would leave the views dangling.
JointSamples JointSamplesOf(Session&& session) = delete;

/// Formats a core refusal for the user: the section path plus "[index]" when the
/// error names a sample, and the reason with its figure.
[[nodiscard]] InputError ToInputError(const Error& error, const std::string& section_path);

}  // namespace sawcal

#endif  // SAWCAL_CALIBRATION_HPP
