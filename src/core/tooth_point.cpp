#include "sawcal/tooth_point.hpp"

#include <algorithm>
#include <cmath>

#include "fixed_point.hpp"

namespace sawcal {

const char* ToothMethodName(ToothMethod method) noexcept {
  switch (method) {
    case ToothMethod::kDirect:
      return "direct";
    case ToothMethod::kElimination:
      return "elimination";
  }
  return "unknown";  // LCOV_EXCL_LINE unreachable: the switch covers every enumerator (-Wswitch)
}

double ToothMetric(Span<const ToothSample> samples, const Mat3& base_R_tracker, const Vec3& flange_p) noexcept {
  // [impl->req~tooth.metric~1]
  const std::size_t t = samples.size();
  if (t < 2U) {
    return 0.0;
  }
  double sum = 0.0;
  for (std::size_t i = 0U; i < t; ++i) {
    for (std::size_t j = i + 1U; j < t; ++j) {
      const Pose& fi = samples[i].base_T_flange;
      const Pose& fj = samples[j].base_T_flange;
      const Vec3 e = (fi.linear() - fj.linear()) * flange_p + fi.translation() - fj.translation() -
                     base_R_tracker * (samples[i].tracker_p_tip - samples[j].tracker_p_tip);
      sum += e.norm();
    }
  }
  return sum / (static_cast<double>(t) * static_cast<double>(t - 1U) / 2.0);
}

Result<ToothResult> CalibrateToothPoint(Span<const ToothSample> samples, const Pose& base_T_tracker,
                                        ToothMethod method) noexcept {
  const std::size_t n = samples.size();
  if (n < kMinToothStations) {
    return make_unexpected(MakeError(ErrorCode::kTooFewSamples, "too few tooth-point stations", static_cast<double>(n),
                                     static_cast<double>(kMinToothStations)));
  }
  const Result<Pose> valid_he = ValidatePose(base_T_tracker.matrix());
  if (!valid_he) {
    return make_unexpected(valid_he.error());
  }
  for (std::size_t i = 0U; i < n; ++i) {
    const Result<Pose> pose = ValidatePose(samples[i].base_T_flange.matrix());
    if (!pose) {
      Error e = pose.error();
      e.index = i;
      return make_unexpected(e);
    }
    const Result<Vec3> point = ValidatePoint(samples[i].tracker_p_tip);
    if (!point) {
      Error e = point.error();
      e.index = i;
      return make_unexpected(e);
    }
  }
  const Mat3 r_bt = base_T_tracker.linear();
  // [impl->req~tooth.elimination~1]  R_n f − c = R_bt·tp_n − bp_n, c = base_p_tracker
  const detail::FixedPointSolution sol = detail::SolveFixedPoint(
      n, [&](std::size_t i) -> Mat3 { return samples[i].base_T_flange.linear(); },
      [&](std::size_t i) -> Vec3 { return r_bt * samples[i].tracker_p_tip - samples[i].base_T_flange.translation(); });
  // [impl->req~tooth.observability~1]
  const Result<void> spread =
      detail::CheckSpread(sol, "tooth stations barely rotate: rotation spread (deg)",
                          "tooth stations rotate about one axis only: smallest rotation spread (deg)");
  if (!spread) {
    return make_unexpected(spread.error());
  }
  ToothResult out;
  out.method = method;
  out.stations = n;
  out.rotation_spread_rad = detail::SpreadToRad(sol.min_spread);
  Vec3 offset = sol.c;  // base_p_tracker as the elimination sees it
  if (method == ToothMethod::kDirect) {
    // [impl->req~tooth.direct~1]
    Vec3 sum = Vec3::Zero();
    for (std::size_t i = 0U; i < n; ++i) {
      sum += samples[i].base_T_flange.inverse(Eigen::Isometry) * (base_T_tracker * samples[i].tracker_p_tip);
    }
    out.flange_p = sum / static_cast<double>(n);
    offset = base_T_tracker.translation();
  } else {
    out.flange_p = sol.x;
  }
  SummariseTooth(samples, r_bt, offset, out);
  return out;
}

void SummariseTooth(Span<const ToothSample> samples, const Mat3& base_R_tracker, const Vec3& offset,
                    ToothResult& result) noexcept {
  const std::size_t n = samples.size();
  double sum_sq = 0.0;
  result.residual_max_mm = 0.0;
  for (std::size_t i = 0U; i < n; ++i) {
    const Vec3 e = samples[i].base_T_flange * result.flange_p - (base_R_tracker * samples[i].tracker_p_tip + offset);
    sum_sq += e.squaredNorm();
    result.residual_max_mm = std::max(result.residual_max_mm, e.norm());
  }
  result.residual_rms_mm = std::sqrt(sum_sq / static_cast<double>(n));
  result.metric_mm = ToothMetric(samples, base_R_tracker, result.flange_p);
  const double pairs = static_cast<double>(n) * static_cast<double>(n - 1U) / 2.0;
  const double printed = static_cast<double>(n) * static_cast<double>(n + 1U) / 2.0;
  result.metric_eq17_printed_mm = result.metric_mm * pairs / printed;
}

}  // namespace sawcal
