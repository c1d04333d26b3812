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

/// A robot pose (x, y, z, w, t) moved as the robot noise model perturbs it:
/// rotation on the right (RightQuaternionPlus), translation added (the parent
/// frame). Ambient 7, tangent 6.
struct RobotPosePlus {
  template <typename T>
  bool Plus(const T* x, const T* delta, T* x_plus_delta) const {
    (void)RightQuaternionPlus().Plus(x, delta, x_plus_delta);
    for (int i = 0; i < 3; ++i) {
      x_plus_delta[4 + i] = x[4 + i] + delta[3 + i];
    }
    return true;
  }
  template <typename T>
  bool Minus(const T* y, const T* x, T* y_minus_x) const {
    (void)RightQuaternionPlus().Minus(y, x, y_minus_x);
    for (int i = 0; i < 3; ++i) {
      y_minus_x[3 + i] = y[4 + i] - x[4 + i];
    }
    return true;
  }
};

/// A robot pose and a probe rotation of one tooth sample in one block (so that
/// the sample's nuisance unknowns form one Schur-eliminated block): ambient
/// 7 + 4, tangent 6 + 3.
struct RobotProbePlus {
  template <typename T>
  bool Plus(const T* x, const T* delta, T* x_plus_delta) const {
    (void)RobotPosePlus().Plus(x, delta, x_plus_delta);
    return RightQuaternionPlus().Plus(x + 7, delta + 6, x_plus_delta + 7);
  }
  template <typename T>
  bool Minus(const T* y, const T* x, T* y_minus_x) const {
    (void)RobotPosePlus().Minus(y, x, y_minus_x);
    return RightQuaternionPlus().Minus(y + 7, x + 7, y_minus_x + 6);
  }
};

/// The blade plane's rotation R_b (x, y, z, w), its y axis the plane's normal,
/// perturbed about its own x and z axes only: q ⊞ δ = q · Exp((δ0, 0, δ1)).
/// A turn about the normal would only re-coordinate the points in the plane, so
/// it is left out (ambient 4, tangent 2).
struct BladePlanePlus {
  template <typename T>
  bool Plus(const T* x, const T* delta, T* x_plus_delta) const {
    const T full[3] = {delta[0], static_cast<T>(0.0), delta[1]};
    return RightQuaternionPlus().Plus(x, full, x_plus_delta);
  }
  template <typename T>
  bool Minus(const T* y, const T* x, T* y_minus_x) const {
    T full[3];
    (void)RightQuaternionPlus().Minus(y, x, full);
    y_minus_x[0] = full[0];
    y_minus_x[1] = full[2];
    return true;
  }
};

}  // namespace refine
}  // namespace sawcal

#endif  // SAWCAL_SRC_REFINE_RIGHT_QUATERNION_HPP
