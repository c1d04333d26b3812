#include "sawcal/saw_frame.hpp"

#include <algorithm>

namespace sawcal {

Result<Pose> SawFrameFromPoints(const Vec3& p1, const Vec3& p2, const Vec3& p3) noexcept {
  const Vec3* points[3] = {&p1, &p2, &p3};
  for (std::size_t i = 0U; i < 3U; ++i) {
    const Result<Vec3> valid = ValidatePoint(*points[i]);
    if (!valid) {
      Error e = valid.error();
      e.index = i;
      return make_unexpected(e);
    }
  }
  // [impl->req~saw-frame.degenerate~1]
  const double d12 = (p1 - p2).norm();
  const double d13 = (p1 - p3).norm();
  const double d23 = (p2 - p3).norm();
  const double closest = std::min({d12, d13, d23});
  if (closest < kMinSawPointSeparationMm) {
    return make_unexpected(MakeError(ErrorCode::kCoincidentPoints, "saw points coincide: smallest distance (mm)",
                                     closest, kMinSawPointSeparationMm));
  }
  // [impl->req~saw-frame.construction~1]
  const Vec3 x = (p2 - p3) / d23;
  const Vec3 p4 = p3 + ((p1 - p3).dot(x)) * x;
  const Vec3 height = p1 - p4;
  const double h = height.norm();
  if (h < kMinSawTriangleHeightMm) {
    return make_unexpected(MakeError(ErrorCode::kCollinearPoints,
                                     "saw points are collinear: distance of p1 from line p2-p3 (mm)", h,
                                     kMinSawTriangleHeightMm));
  }
  const Vec3 z = height / h;
  const Vec3 y = z.cross(x);
  Pose flange_T_saw = Pose::Identity();
  flange_T_saw.linear().col(0) = x;
  flange_T_saw.linear().col(1) = y;
  flange_T_saw.linear().col(2) = z;
  flange_T_saw.translation() = p1;
  return flange_T_saw;
}

Eigen::Matrix<double, 6, 6> SawFrameCovariance(const std::array<Vec3, 3>& p, const Pose& frame,
                                               const Eigen::Matrix<double, 9, 9>& points) noexcept {
  // [impl->req~joint.covariance~1]
  constexpr double kStepMm = 1e-5;
  Eigen::Matrix<double, 6, 9> g = Eigen::Matrix<double, 6, 9>::Zero();
  for (int i = 0; i < 9; ++i) {
    std::array<Eigen::Matrix<double, 6, 1>, 2> moved;
    for (int s = 0; s < 2; ++s) {
      std::array<Vec3, 3> q = p;
      q[static_cast<std::size_t>(i / 3)][i % 3] += (s == 0) ? kStepMm : -kStepMm;
      const Result<Pose> f = SawFrameFromPoints(q[0], q[1], q[2]);
      const Pose m = f ? *f : frame;  // a frame the construction accepted cannot fail 1e-5 mm away
      moved[static_cast<std::size_t>(s)].head<3>() = RotationLog(frame.linear().transpose() * m.linear());
      moved[static_cast<std::size_t>(s)].tail<3>() = m.translation() - frame.translation();
    }
    g.col(i) = (moved[0] - moved[1]) / (2.0 * kStepMm);
  }
  return g * points * g.transpose();
}

Eigen::Matrix2d BladeNormalCovariance(const Eigen::Matrix<double, 6, 6>& flange_T_saw) noexcept {
  // Rotations about the saw's x and z axes move its y axis (the normal); about y they do not.
  Eigen::Matrix2d out;
  out << flange_T_saw(0, 0), flange_T_saw(0, 2), flange_T_saw(2, 0), flange_T_saw(2, 2);
  return out;
}

}  // namespace sawcal
