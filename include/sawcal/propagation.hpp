// sawcal — first-order propagation of tracker noise through the stepwise
// method's steps (the stepwise estimator's uncertainty; the joint estimate's is
// in joint.hpp). Pure math: no I/O, throws nothing, no heap.
//
// Noise model (refine.hpp, joint.hpp): a measured tracker pose is the true one
// times [Exp(ω) ε; 0 1], ω and ε independent with per-axis σ_rot (rad) and
// σ_mm. A tip held at probe_p_tip = t then moves in the tracker by
//   dq = R (ε − [t]× ω),   Cov(q) = R (σ_mm² I + σ_rot² [t]×[t]×ᵀ) Rᵀ
// (TipCovariance). Robot poses are exact.
//
// Both fixed-point steps (pivot: R_i x − c = −t_i; tooth elimination:
// F_i x − c = base_R_tracker q_i − f_i) are linear least squares whose x is
// S⁻¹ Σ (A_i − Ā)ᵀ (b_i − b̄) (fixed_point.hpp), so to first order a change db_i
// of one right-hand side moves x by K_i db_i with K_i = S⁻¹ (A_i − Ā)ᵀ (the
// terms that multiply a residual are second order and dropped). The direct
// tooth method x = (1/n) Σ F_i⁻¹ (X q_i) has K_i = R_Fiᵀ / n. Summed over the
// independent samples: Cov(x) = Σ K_i Cov(db_i) K_iᵀ. The derivatives of x with
// respect to the probe tip and to base_T_tracker (its rotation perturbed on the
// right, in the tracker frame; its translation in the base frame) carry the
// earlier steps' uncertainty into the tooth points.
//
// The hand–eye step's information is Σ J_mᵀ J_m over its stations, J_m the
// derivative of the refinement's whitened residual (refine.hpp) with respect to
// the 12 unknowns, by central differences; its inverse is the first-order
// covariance of the refined (least-squares) hand–eye.
//
// Each step also gives the χ² of its own residuals against the noise model
// (each residual whitened by its measurement's covariance) and its degrees of
// freedom: residual components − unknowns for the hand–eye and the pivot; for
// a tooth point, whose unweighted fit of anisotropic noise sits on the earlier
// steps' outputs, the statistic's first-order mean (a count would read 8–15 %
// high on the simulated sessions).
#ifndef SAWCAL_PROPAGATION_HPP
#define SAWCAL_PROPAGATION_HPP

#include <cstddef>

#include <Eigen/Core>

#include "sawcal/geometry.hpp"
#include "sawcal/hand_eye.hpp"
#include "sawcal/pivot.hpp"
#include "sawcal/result.hpp"
#include "sawcal/tooth_point.hpp"

// Exported from a shared library build (DEV-007); everything else is hidden.
#pragma GCC visibility push(default)

namespace sawcal {

/// Per-axis σ of a tracker pose.
struct PoseNoise {
  double sigma_rad{0.0};
  double sigma_mm{0.0};
};

/// Covariance (tracker frame, mm²) of the tip of a probe at tracker_T_probe
/// under pose noise: R (σ_mm² I + σ_rot² [t]×[t]×ᵀ) Rᵀ with t = probe_p_tip.
[[nodiscard]] Mat3 TipCovariance(const Pose& tracker_T_probe, const Vec3& probe_p_tip, const PoseNoise& noise) noexcept;

/// One point step's first-order propagation.
struct PointPropagation {
  Mat3 covariance{Mat3::Zero()};   ///< from the step's own samples, mm²
  Mat3 d_probe_tip{Mat3::Zero()};  ///< ∂x/∂probe_p_tip (tooth steps)
  /// ∂x/∂base_T_tracker, columns (rotation in the tracker frame, rad; translation in the base, mm)
  Eigen::Matrix<double, 3, 6> d_base_T_tracker{Eigen::Matrix<double, 3, 6>::Zero()};
  double chi2{0.0};
  /// Degrees of freedom of its χ² test: 3n − 6 for the pivot; for a tooth
  /// point the statistic's first-order mean (PropagateTooth).
  double dof{0.0};
};

/// The pivot's probe_p_tip. `result` is CalibratePivot's on these samples.
/// Refuses invalid noise (kInvalidArgument: σ not positive and finite).
// [impl->req~stepwise.uncertainty~1]
[[nodiscard]] Result<PointPropagation> PropagatePivot(Span<const Pose> tracker_T_probe, const PivotResult& result,
                                                      const PoseNoise& noise) noexcept;

/// A tooth point. `tip_covariance[i]` is Cov(tracker_p_tip of sample i) and
/// `tip_gain[i]` its derivative with respect to probe_p_tip (tracker_R_probe
/// for a pose sample, zero for a tip given in the tracker); `result` is
/// CalibrateToothPoint's on these samples with this base_T_tracker, whose
/// covariance and the probe tip's (from the earlier steps) enter the χ² only:
/// each residual is whitened by its own noise plus what those errors leave in
/// it after the point absorbed their common part. Refuses
/// spans of different lengths, fewer than kMinToothStations samples and a
/// sample covariance that is not positive definite (kInvalidArgument, index set).
// [impl->req~stepwise.uncertainty~1]
[[nodiscard]] Result<PointPropagation> PropagateTooth(
    Span<const ToothSample> samples, Span<const Mat3> tip_covariance, Span<const Mat3> tip_gain,
    const Pose& base_T_tracker, const ToothResult& result, const Mat3& probe_tip_covariance,
    const Eigen::Matrix<double, 6, 6>& base_T_tracker_covariance) noexcept;

/// The hand–eye step's information and fit.
struct HandEyePropagation {
  /// Σ J_mᵀ J_m, unknowns (base_T_fixed: rotation in the fixed frame, translation
  /// in the base; flange_T_mounted: rotation in the mounted frame, translation in the flange).
  Eigen::Matrix<double, 12, 12> information{Eigen::Matrix<double, 12, 12>::Zero()};
  double chi2{0.0};
  std::size_t dof{0U};
};

/// The information of `result` over the stations. Refuses invalid noise and
/// fewer than three stations (kInvalidArgument / kTooFewSamples).
// [impl->req~stepwise.uncertainty~1]
[[nodiscard]] Result<HandEyePropagation> HandEyeInformation(Span<const HandEyeStation> stations,
                                                            const HandEyeResult& result,
                                                            const PoseNoise& noise) noexcept;

/// One sample's normalised-residual (outlier) test: T = eᵀ Cov(e)⁻¹ e of its
/// residual e in its section's own least-squares fit, Cov(e) = C − A N⁻¹ Aᵀ the
/// residual's covariance (its measurement covariance C less the part the fit
/// absorbs; A its rows of the fit's design, N the fit's information). Under the
/// noise model and without gross errors T is χ² with `dof` degrees of freedom
/// (the rank of Cov(e)): the multivariate form of Baarda's w-test. A sample the
/// fit cannot check (Cov(e) ≈ 0: it alone fixes an unknown) gets dof 0 and p 1.
struct SampleTest {
  double statistic{0.0};
  double dof{0.0};
  double p{1.0};  ///< P(χ²_dof ≥ statistic)
};

/// Tests of point-fit samples (pivot; tooth point): the weighted least-squares
/// fit of x (3) and c (3) to R_i x − c = y_i, y_i with covariance C_i (positive
/// definite). Pivot: R_i = tracker_R_probe, y_i = −tracker_t_probe, C_i =
/// TipCovariance. Tooth: R_i = base_R_flange, y_i = base_R_tracker q_i −
/// base_t_flange, C_i = base_R_tracker Cov(q_i) base_R_trackerᵀ (c absorbs
/// base_t_tracker, so a small hand–eye error does not read as outliers).
/// `out` must have one entry per sample. Refuses mismatched sizes, fewer than
/// three samples, a C_i that is not positive definite (its index) and rotations
/// that do not fix x (kDegenerateAxes).
// [impl->req~outlier.test~1]
[[nodiscard]] Result<void> PointFitTests(Span<const Mat3> rotation, Span<const Vec3> y, Span<const Mat3> covariance,
                                         Span<SampleTest> out) noexcept;

/// Tests of hand–eye stations about `result` (the refinement's least-squares
/// solution): each station's whitened residual r_m (refine.hpp) with Cov(r_m) =
/// I − J_m N⁻¹ J_mᵀ, N = Σ J_mᵀ J_m as in HandEyeInformation. `out` must have one
/// entry per station. Refuses what HandEyeInformation refuses and a singular N.
// [impl->req~outlier.test~1]
[[nodiscard]] Result<void> HandEyeStationTests(Span<const HandEyeStation> stations, const HandEyeResult& result,
                                               const PoseNoise& noise, Span<SampleTest> out) noexcept;

}  // namespace sawcal

#pragma GCC visibility pop

#endif  // SAWCAL_PROPAGATION_HPP
