// sawcal — internal: the rotation manifold of the joint estimate (Ceres's
// AutoDiffManifold functor), in a header of its own so that its tests can reach it.
#ifndef SAWCAL_SRC_REFINE_RIGHT_QUATERNION_HPP
#define SAWCAL_SRC_REFINE_RIGHT_QUATERNION_HPP

#include <ceres/rotation.h>
#include <Eigen/Geometry>

namespace sawcal {
namespace refine {

/// A unit quaternion (Eigen storage x, y, z, w) perturbed on the right by a
/// rotation vector: q ⊞ δ = q · Exp(δ), so δ is a rotation of the child frame.
struct RightQuaternionPlus {
  template <typename T>
  bool Plus(const T* x, const T* delta, T* x_plus_delta) const {
    T wxyz[4];
    ceres::AngleAxisToQuaternion(delta, wxyz);
    const Eigen::Map<const Eigen::Quaternion<T>> q(x);
    Eigen::Map<Eigen::Quaternion<T>> out(x_plus_delta);
    out = q * Eigen::Quaternion<T>(wxyz[0], wxyz[1], wxyz[2], wxyz[3]);
    return true;
  }
  template <typename T>
  bool Minus(const T* y, const T* x, T* y_minus_x) const {
    const Eigen::Map<const Eigen::Quaternion<T>> qy(y);
    const Eigen::Map<const Eigen::Quaternion<T>> qx(x);
    Eigen::Quaternion<T> d = qx.conjugate() * qy;
    if (d.w() < static_cast<T>(0.0)) {
      d.coeffs() = -d.coeffs();
    }
    const T wxyz[4] = {d.w(), d.x(), d.y(), d.z()};
    ceres::QuaternionToAngleAxis(wxyz, y_minus_x);
    return true;
  }
};

}  // namespace refine
}  // namespace sawcal

#endif  // SAWCAL_SRC_REFINE_RIGHT_QUATERNION_HPP
