// sawcal — pivot calibration of a tracked probe (method.md, Step 0).
//
// The probe's tip rests in a fixed dimple while the probe is tilted; the tracker
// reports tracker_T_probe_i, i = 1..l. Unknowns: the tip in the probe frame
// probe_p_tip and the dimple in the tracker frame tracker_p_pivot:
//
//   tracker_R_probe_i · probe_p_tip + tracker_p_probe_i = tracker_p_pivot      (all i)
//   ⇔ [R_i  −I] · [probe_p_tip ; tracker_p_pivot] = −t_i        (3l × 6 least squares)
//
// Eliminating tracker_p_pivot gives the mean-centred 3 × 3 normal equations
//   Σ (R_i − R̄)ᵀ(R_i − R̄) · probe_p_tip = −Σ (R_i − R̄)ᵀ(t_i − t̄),
// the exact least-squares solution of the full system, in O(l) and without heap.
// Error figures (method.md, paper eq. 18): with c_i = tracker_T_probe_i · probe_p_tip
// and c̄ = mean c_i (which equals tracker_p_pivot), mean_i |c_i − c̄| and the RMS.
#ifndef SAWCAL_PIVOT_HPP
#define SAWCAL_PIVOT_HPP

#include <cstddef>

#include "sawcal/geometry.hpp"

// Exported from a shared library build (DEV-007); everything else is hidden.
#pragma GCC visibility push(default)

namespace sawcal {

/// Fewest pivot samples accepted.
constexpr std::size_t kMinPivotSamples = 4U;

struct PivotResult {
  Vec3 probe_p_tip{Vec3::Zero()};      ///< tip in the probe's marker frame, mm
  Vec3 tracker_p_pivot{Vec3::Zero()};  ///< dimple in the tracker frame, mm
  double mean_error_mm{0.0};           ///< paper eq. 18: mean_i |c_i − c̄|
  double rms_error_mm{0.0};            ///< sqrt(mean_i |c_i − c̄|²)
  double max_error_mm{0.0};            ///< max_i |c_i − c̄|
  double rotation_spread_rad{0.0};     ///< sqrt of the smallest eigenvalue of the spread matrix
  std::size_t samples{0U};
};

/// Pivot calibration. Refuses (kTooFewSamples) fewer than kMinPivotSamples,
/// invalid poses (validation error with the sample index), and rotation sets that
/// leave the tip undetermined: kStaticMotion when the largest eigenvalue of
/// (1/l)·Σ(R_i − R̄)ᵀ(R_i − R̄) is below kMinRotationSpreadRad², kDegenerateAxes
/// when the smallest is (tilts about a single axis). Figures in degrees.
// [impl->req~pivot.solve~1] [impl->req~pivot.rank-check~1] [impl->req~pivot.min-samples~1]
[[nodiscard]] Result<PivotResult> CalibratePivot(Span<const Pose> tracker_T_probe) noexcept;

/// |tracker_T_probe · probe_p_tip − tracker_p_pivot| for one sample, mm.
// [impl->req~pivot.residuals~1]
[[nodiscard]] double PivotResidual(const Pose& tracker_T_probe, const PivotResult& result) noexcept;

}  // namespace sawcal

#pragma GCC visibility pop

#endif  // SAWCAL_PIVOT_HPP
