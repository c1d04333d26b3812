// RapidCheck properties of the core math. Rotations come from integer-scaled
// angles (tenths of a degree), never from Eigen::Random.
#include <cmath>
#include <vector>

#include "support/test_support.hpp"  // GoogleTest first: rapidcheck/gtest.h needs it

#include <rapidcheck.h>
#include <rapidcheck/gtest.h>

#include "sawcal/saw_frame.hpp"
#include "sawcal/tooth_point.hpp"

namespace sawcal {
namespace {

using test::MakePose;
using test::RotationFromTenthsOfDegree;

/// A point with coordinates in [−100, 100] mm on a 0.01 mm grid.
rc::Gen<Vec3> GenPoint() {
  return rc::gen::map(rc::gen::tuple(rc::gen::inRange(-10000, 10001), rc::gen::inRange(-10000, 10001),
                                     rc::gen::inRange(-10000, 10001)),
                      [](const std::tuple<int, int, int>& t) {
                        return Vec3(0.01 * std::get<0>(t), 0.01 * std::get<1>(t), 0.01 * std::get<2>(t));
                      });
}

Mat3 GenRotation() {
  const int rx = *rc::gen::inRange(-1800, 1801);
  const int ry = *rc::gen::inRange(-900, 901);
  const int rz = *rc::gen::inRange(-1800, 1801);
  return RotationFromTenthsOfDegree(rx, ry, rz);
}

// [utest->req~saw-frame.construction~1]
RC_GTEST_PROP(SawFrameProperty, AnyNonDegeneratePointsGiveARightHandedFrameAtP1, ()) {
  ::testing::Test::RecordProperty("requirements", "req~saw-frame.construction~1");
  const Vec3 p1 = *GenPoint();
  const Vec3 p2 = *GenPoint();
  const Vec3 p3 = *GenPoint();
  const Result<Pose> sut = SawFrameFromPoints(p1, p2, p3);
  const double d23 = (p2 - p3).norm();
  const double separation = std::min({(p1 - p2).norm(), (p1 - p3).norm(), d23});
  RC_PRE(separation > 1.0);
  RC_PRE((p2 - p3).cross(p1 - p3).norm() / d23 > 1.0);
  RC_ASSERT(sut.has_value());
  const Mat3 r = sut->linear();
  RC_ASSERT((r.transpose() * r - Mat3::Identity()).cwiseAbs().maxCoeff() < 1e-12);
  RC_ASSERT(std::abs(r.determinant() - 1.0) < 1e-12);
  RC_ASSERT((sut->translation() - p1).norm() < 1e-12);
  // p2 and p3 lie in the blade plane (x–z), so their y coordinate in the saw frame is zero,
  // and p2 − p3 points along +x.
  const Pose saw_T_flange = sut->inverse(Eigen::Isometry);
  RC_ASSERT(std::abs((saw_T_flange * p2).y()) < 1e-9);
  RC_ASSERT(std::abs((saw_T_flange * p3).y()) < 1e-9);
  RC_ASSERT((saw_T_flange * p2).x() > (saw_T_flange * p3).x());
}

// [utest->req~tooth.elimination~1]
RC_GTEST_PROP(ToothPointProperty, EliminationDoesNotDependOnTheHandEyeTranslation, ()) {
  ::testing::Test::RecordProperty("requirements", "req~tooth.elimination~1");
  const Pose base_T_tracker = MakePose(GenRotation(), Vec3(1500.0, 200.0, 600.0));
  const Vec3 flange_p = *GenPoint() + Vec3(0.0, 0.0, 200.0);
  const std::size_t n = static_cast<std::size_t>(*rc::gen::inRange(3, 20));
  std::vector<ToothSample> samples;
  const Pose tracker_T_base = base_T_tracker.inverse(Eigen::Isometry);
  for (std::size_t i = 0; i < n; ++i) {
    ToothSample s;
    s.base_T_flange = MakePose(GenRotation(), *GenPoint() + Vec3(500.0, 0.0, 400.0));
    // Measurement noise up to ±0.5 mm, from integers.
    const Vec3 noise = 0.005 * Vec3(*rc::gen::inRange(-100, 101), *rc::gen::inRange(-100, 101),
                                    *rc::gen::inRange(-100, 101));
    s.tracker_p_tip = tracker_T_base * (s.base_T_flange * flange_p) + noise;
    samples.push_back(s);
  }
  const Result<ToothResult> reference = CalibrateToothPoint(samples, base_T_tracker, ToothMethod::kElimination);
  RC_PRE(reference.has_value());
  Pose shifted = base_T_tracker;
  shifted.translation() += *GenPoint();
  const Result<ToothResult> sut = CalibrateToothPoint(samples, shifted, ToothMethod::kElimination);
  RC_ASSERT(sut.has_value());
  RC_ASSERT((sut->flange_p - reference->flange_p).norm() < 1e-6);
  RC_ASSERT(std::abs(sut->metric_mm - reference->metric_mm) < 1e-6);
}

}  // namespace
}  // namespace sawcal
