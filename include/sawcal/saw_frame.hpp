// sawcal — the saw frame from three tooth points (method.md, Step 3).
//
//   x  = normalise(p2 − p3)
//   p4 = p3 + ((p1 − p3)·x)·x          (foot of the perpendicular from p1 on line p2–p3)
//   z  = normalise(p1 − p4)
//   y  = z × x                          (the blade-plane normal)
//   flange_T_saw = [x y z p1; 0 0 0 1]
//
// x and z lie in the blade plane; p1 is the tool centre point.
#ifndef SAWCAL_SAW_FRAME_HPP
#define SAWCAL_SAW_FRAME_HPP

#include <array>

#include <Eigen/Core>

#include "sawcal/geometry.hpp"

// Exported from a shared library build (DEV-007); everything else is hidden.
#pragma GCC visibility push(default)

namespace sawcal {

/// Smallest distance between any two of the three points, mm.
constexpr double kMinSawPointSeparationMm = 0.5;
/// Smallest distance of p1 from the line p2–p3 (|p1 − p4|), mm.
constexpr double kMinSawTriangleHeightMm = 0.5;

/// Builds flange_T_saw from three points given in the flange frame. Refuses
/// non-finite or out-of-range points (index 0..2), points closer than
/// kMinSawPointSeparationMm (kCoincidentPoints, figure = smallest distance) and
/// p1 within kMinSawTriangleHeightMm of the line p2–p3 (kCollinearPoints,
/// figure = that distance).
// [impl->req~saw-frame.construction~1] [impl->req~saw-frame.degenerate~1]
[[nodiscard]] Result<Pose> SawFrameFromPoints(const Vec3& p1, const Vec3& p2, const Vec3& p3) noexcept;

/// Covariance of flange_T_saw (rotation vector of the saw frame, rad; translation
/// in the flange, mm) from the 9 × 9 covariance of p1, p2, p3 (mm²), to first
/// order: G C Gᵀ with G the frame construction's derivative by central
/// differences. `frame` is SawFrameFromPoints(p).
// [impl->req~joint.covariance~1]
[[nodiscard]] Eigen::Matrix<double, 6, 6> SawFrameCovariance(const std::array<Vec3, 3>& p, const Pose& frame,
                                                             const Eigen::Matrix<double, 9, 9>& points) noexcept;

/// The blade normal's (the saw y axis's) tilt covariance, rad²: the block of a
/// flange_T_saw covariance for rotations about the saw's x and z axes.
[[nodiscard]] Eigen::Matrix2d BladeNormalCovariance(const Eigen::Matrix<double, 6, 6>& flange_T_saw) noexcept;

}  // namespace sawcal

#pragma GCC visibility pop

#endif  // SAWCAL_SAW_FRAME_HPP
