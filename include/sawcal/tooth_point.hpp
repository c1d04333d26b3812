// sawcal — tooth-point (TSPP) calibration (method.md, Step 2, and the paper's eq. 17).
//
// For one tooth point the robot visits stations n = 1..N; at each, the probe tip
// on the tooth gives tracker_p_n. Unknown: flange_p, the tooth in the flange frame.
//
// Direct method:   flange_p = mean_n base_T_flange_n⁻¹ · base_T_tracker · tracker_p_n.
//
// Position elimination: the tooth in base coordinates is the same from both chains,
//   base_R_flange_n · flange_p + base_p_flange_n = base_R_tracker · tracker_p_n + base_p_tracker,
// and differencing stations cancels base_p_tracker:
//   (base_R_flange_p − base_R_flange_q) · flange_p
//       = base_R_tracker · (tracker_p_p − tracker_p_q) − (base_p_flange_p − base_p_flange_q).
// Least squares over all pairs equals least squares on the mean-centred equations
// (O(N), no heap); the result does not depend on base_p_tracker at all.
//
// Accuracy metric (paper eq. 17), with t stations:
//   e_ij = |(base_R_flange_i − base_R_flange_j)·flange_p + base_p_flange_i − base_p_flange_j
//           − base_R_tracker·(tracker_p_i − tracker_p_j)|
// reported two ways: the mean over the t(t−1)/2 pairs (metric_mm) and the sum
// divided by t(t+1)/2 as printed in the paper (metric_eq17_printed_mm).
#ifndef SAWCAL_TOOTH_POINT_HPP
#define SAWCAL_TOOTH_POINT_HPP

#include <cstddef>
#include <cstdint>

#include "sawcal/geometry.hpp"

// Exported from a shared library build (DEV-007); everything else is hidden.
#pragma GCC visibility push(default)

namespace sawcal {

/// Fewest stations per tooth point accepted.
constexpr std::size_t kMinToothStations = 3U;

struct ToothSample {
  Pose base_T_flange{Pose::Identity()};
  Vec3 tracker_p_tip{Vec3::Zero()};  ///< probe tip on the tooth, tracker frame, mm
};

enum class ToothMethod : std::uint8_t {
  kDirect,
  kElimination,
};

/// "direct" or "elimination".
[[nodiscard]] const char* ToothMethodName(ToothMethod method) noexcept;

struct ToothResult {
  Vec3 flange_p{Vec3::Zero()};
  ToothMethod method{ToothMethod::kElimination};
  std::size_t stations{0U};
  double metric_mm{0.0};               ///< eq. 17, mean over t(t−1)/2 pairs
  double metric_eq17_printed_mm{0.0};  ///< eq. 17 sum / (t(t+1)/2), as printed
  /// RMS over stations of |base_T_flange_n·flange_p − (base_R_tracker·tracker_p_n + c)|,
  /// with c the hand–eye translation (direct) or its jointly estimated value
  /// (elimination): how far each station's tooth lies from the common point.
  double residual_rms_mm{0.0};
  double residual_max_mm{0.0};
  double rotation_spread_rad{0.0};  ///< sqrt of the smallest eigenvalue of the spread matrix
};

/// Calibrates one tooth point. Refuses fewer than kMinToothStations, invalid
/// poses or points (with the station index), and stations whose rotations do not
/// determine the point (kStaticMotion / kDegenerateAxes: the spread matrix
/// (1/N)Σ(R_n − R̄)ᵀ(R_n − R̄) has an eigenvalue below kMinRotationSpreadRad²).
/// The check applies to both methods, so that the metric is meaningful and the
/// two methods accept the same data.
// [impl->req~tooth.direct~1] [impl->req~tooth.elimination~1] [impl->req~tooth.observability~1]
[[nodiscard]] Result<ToothResult> CalibrateToothPoint(Span<const ToothSample> samples, const Pose& base_T_tracker,
                                                      ToothMethod method) noexcept;

/// The paper's eq. 17 metric for a given point (mean over pairs; see ToothResult).
// [impl->req~tooth.metric~1]
/// Fills result's residual_rms_mm, residual_max_mm, metric_mm and
/// metric_eq17_printed_mm for the point result.flange_p, the residual of station
/// n being |base_T_flange_n·flange_p − (base_R_tracker·tracker_p_n + offset)|
/// (offset: base_p_tracker, or the elimination's estimate of it). At least two
/// samples.
void SummariseTooth(Span<const ToothSample> samples, const Mat3& base_R_tracker, const Vec3& offset,
                    ToothResult& result) noexcept;

[[nodiscard]] double ToothMetric(Span<const ToothSample> samples, const Mat3& base_R_tracker,
                                 const Vec3& flange_p) noexcept;

}  // namespace sawcal

#pragma GCC visibility pop

#endif  // SAWCAL_TOOTH_POINT_HPP
