// Internal: the "rotating point, fixed point" least-squares kernel shared by pivot
// calibration and position-elimination tooth-point calibration.
//
// Model, for samples i = 1..n with rotations R_i and right-hand sides b_i:
//     R_i · x − c = b_i
// Unknowns: x (the point fixed to the moving body) and c (the point fixed in the
// room). With R̄ = mean R_i and b̄ = mean b_i, eliminating c = R̄·x − b̄ leaves
//     S · x = g,   S = Σ (R_i − R̄)ᵀ(R_i − R̄),   g = Σ (R_i − R̄)ᵀ(b_i − b̄),
// which is exactly the least-squares solution of the stacked 3n × 6 system and
// also equals least squares over all pairwise differences (Σ_{p<q} (R_p − R_q)ᵀ(R_p − R_q)
// = n·S). Two passes, fixed-size Eigen types only: no heap, O(n).
#ifndef SAWCAL_SRC_CORE_FIXED_POINT_HPP
#define SAWCAL_SRC_CORE_FIXED_POINT_HPP

#include <cmath>
#include <cstddef>

#include <Eigen/Eigenvalues>

#include "sawcal/geometry.hpp"

namespace sawcal {
namespace detail {

struct FixedPointSolution {
  Vec3 x{Vec3::Zero()};
  Vec3 c{Vec3::Zero()};
  double min_spread{0.0};  ///< smallest eigenvalue of S / n (rad²)
  double max_spread{0.0};  ///< largest eigenvalue of S / n (rad²)
};

/// `rotation(i)` returns R_i, `rhs(i)` returns b_i. Requires n ≥ 1. The caller
/// checks min_spread / max_spread against its thresholds before using x.
template <typename RotationFn, typename RhsFn>
[[nodiscard]] FixedPointSolution SolveFixedPoint(std::size_t n, const RotationFn& rotation, const RhsFn& rhs) noexcept {
  const double inv_n = 1.0 / static_cast<double>(n);
  Mat3 r_mean = Mat3::Zero();
  Vec3 b_mean = Vec3::Zero();
  for (std::size_t i = 0U; i < n; ++i) {
    r_mean += rotation(i);
    b_mean += rhs(i);
  }
  r_mean *= inv_n;
  b_mean *= inv_n;
  Mat3 s = Mat3::Zero();
  Vec3 g = Vec3::Zero();
  for (std::size_t i = 0U; i < n; ++i) {
    const Mat3 dr = rotation(i) - r_mean;
    s.noalias() += dr.transpose() * dr;
    g.noalias() += dr.transpose() * (rhs(i) - b_mean);
  }
  const Eigen::SelfAdjointEigenSolver<Mat3> eig(s * inv_n);
  FixedPointSolution out;
  out.min_spread = eig.eigenvalues()(0);
  out.max_spread = eig.eigenvalues()(2);
  if (out.min_spread > 0.0) {
    // Solve in the eigenbasis: x = V Λ⁻¹ Vᵀ g / n.
    const Vec3 coeffs = (eig.eigenvectors().transpose() * (g * inv_n)).cwiseQuotient(eig.eigenvalues());
    out.x = eig.eigenvectors() * coeffs;
    out.c = r_mean * out.x - b_mean;
  }
  return out;
}

/// Square root of a non-negative spread (clamps round-off below zero).
[[nodiscard]] inline double SpreadToRad(double spread) noexcept { return spread > 0.0 ? std::sqrt(spread) : 0.0; }

/// The observability check of a solution: kStaticMotion when even the largest
/// eigenvalue of S/n is below kMinRotationSpreadRad², kDegenerateAxes when the
/// smallest is (rotations about one axis leave x undetermined along it). The
/// reasons name the step; the figures are the spread found and the limit, in degrees.
[[nodiscard]] inline Result<void> CheckSpread(const FixedPointSolution& sol, const char* static_reason,
                                              const char* axes_reason) noexcept {
  const double threshold = kMinRotationSpreadRad * kMinRotationSpreadRad;
  if (sol.max_spread < threshold) {
    return make_unexpected(MakeError(ErrorCode::kStaticMotion, static_reason, ToDegrees(SpreadToRad(sol.max_spread)),
                                     ToDegrees(kMinRotationSpreadRad)));
  }
  if (sol.min_spread < threshold) {
    return make_unexpected(MakeError(ErrorCode::kDegenerateAxes, axes_reason, ToDegrees(SpreadToRad(sol.min_spread)),
                                     ToDegrees(kMinRotationSpreadRad)));
  }
  return {};
}

}  // namespace detail
}  // namespace sawcal

#endif  // SAWCAL_SRC_CORE_FIXED_POINT_HPP
