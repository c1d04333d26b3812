#include "sawcal/pivot.hpp"

#include <algorithm>
#include <cmath>

#include "fixed_point.hpp"

namespace sawcal {

Result<PivotResult> CalibratePivot(Span<const Pose> tracker_T_probe) noexcept {
  // [impl->req~pivot.min-samples~1]
  const std::size_t n = tracker_T_probe.size();
  if (n < kMinPivotSamples) {
    return make_unexpected(MakeError(ErrorCode::kTooFewSamples, "too few pivot samples", static_cast<double>(n),
                                     static_cast<double>(kMinPivotSamples)));
  }
  for (std::size_t i = 0U; i < n; ++i) {
    const Result<Pose> valid = ValidatePose(tracker_T_probe[i].matrix());
    if (!valid) {
      Error e = valid.error();
      e.index = i;
      return make_unexpected(e);
    }
  }
  // [impl->req~pivot.solve~1]  R_i·tip − pivot = −t_i
  const detail::FixedPointSolution sol = detail::SolveFixedPoint(
      n, [&](std::size_t i) -> Mat3 { return tracker_T_probe[i].linear(); },
      [&](std::size_t i) -> Vec3 { return -tracker_T_probe[i].translation(); });
  // [impl->req~pivot.rank-check~1]
  const Result<void> spread = detail::CheckSpread(sol, "pivot samples barely tilt: rotation spread (deg)",
                                                  "pivot tilts do not span two axes: smallest rotation spread (deg)");
  if (!spread) {
    return make_unexpected(spread.error());
  }
  PivotResult out;
  out.probe_p_tip = sol.x;
  out.tracker_p_pivot = sol.c;
  out.samples = n;
  out.rotation_spread_rad = detail::SpreadToRad(sol.min_spread);
  // [impl->req~pivot.residuals~1] c̄ equals tracker_p_pivot (least-squares identity).
  double sum = 0.0;
  double sum_sq = 0.0;
  double worst = 0.0;
  for (std::size_t i = 0U; i < n; ++i) {
    const double e = PivotResidual(tracker_T_probe[i], out);
    sum += e;
    sum_sq += e * e;
    worst = std::max(worst, e);
  }
  out.mean_error_mm = sum / static_cast<double>(n);
  out.rms_error_mm = std::sqrt(sum_sq / static_cast<double>(n));
  out.max_error_mm = worst;
  return out;
}

double PivotResidual(const Pose& tracker_T_probe, const PivotResult& result) noexcept {
  return (tracker_T_probe * result.probe_p_tip - result.tracker_p_pivot).norm();
}

}  // namespace sawcal
