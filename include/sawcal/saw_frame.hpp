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

#include "sawcal/geometry.hpp"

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

}  // namespace sawcal

#endif  // SAWCAL_SAW_FRAME_HPP
