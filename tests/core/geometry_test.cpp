// Unit tests of pose validation and the SO(3) helpers.
#include <cmath>
#include <limits>
#include <set>
#include <string>

#include "sawcal/geometry.hpp"
#include "support/test_support.hpp"

namespace sawcal {
namespace {

using test::MakePose;
using test::RotationFromTenthsOfDegree;
using test::Trace;

Mat4 GoodPose() { return MakePose(RotationFromTenthsOfDegree(300, -450, 1200), Vec3(10.0, -20.0, 30.0)).matrix(); }

// [utest->req~geometry.pose-validation~1]
TEST(GeometryTest, GivenRigidPose_WhenValidating_ThenAcceptedUnchanged) {
  Trace("req~geometry.pose-validation~1");
  const Mat4 m = GoodPose();
  const Result<Pose> sut = ValidatePose(m);
  ASSERT_TRUE(sut.has_value());
  EXPECT_TRUE(sut->matrix().isApprox(m, 0.0));
}

// [utest->req~geometry.pose-validation~1]
TEST(GeometryTest, GivenNonFiniteElement_WhenValidating_ThenNotFinite) {
  Trace("req~geometry.pose-validation~1");
  for (const double bad : {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    Mat4 m = GoodPose();
    m(1, 2) = bad;
    const Result<Pose> sut = ValidatePose(m);
    ASSERT_FALSE(sut.has_value());
    EXPECT_EQ(sut.error().code, ErrorCode::kNotFinite);
  }
}

// [utest->req~geometry.pose-validation~1]
TEST(GeometryTest, GivenWrongLastRow_WhenValidating_ThenBadLastRowWithFigure) {
  Trace("req~geometry.pose-validation~1");
  Mat4 m = GoodPose();
  m(3, 0) = 0.25;
  const Result<Pose> sut = ValidatePose(m);
  ASSERT_FALSE(sut.has_value());
  EXPECT_EQ(sut.error().code, ErrorCode::kBadLastRow);
  EXPECT_DOUBLE_EQ(sut.error().figure, 0.25);
}

// [utest->req~geometry.pose-validation~1]
TEST(GeometryTest, GivenScaledRotation_WhenValidating_ThenNotOrthonormal) {
  Trace("req~geometry.pose-validation~1");
  Mat4 m = GoodPose();
  m.topLeftCorner<3, 3>() *= 1.001;
  const Result<Pose> sut = ValidatePose(m);
  ASSERT_FALSE(sut.has_value());
  EXPECT_EQ(sut.error().code, ErrorCode::kNotOrthonormal);
  EXPECT_NEAR(sut.error().figure, 1.001 * 1.001 - 1.0, 1e-9);
  EXPECT_DOUBLE_EQ(sut.error().threshold, kRotationOrthonormalityTol);
}

// [utest->req~geometry.pose-validation~1]
TEST(GeometryTest, GivenRotationPerturbedWithinTolerance_WhenValidating_ThenAccepted) {
  Trace("req~geometry.pose-validation~1");
  Mat4 m = GoodPose();
  m(0, 0) += 1.0e-7;  // six-significant-digit files land here
  EXPECT_TRUE(ValidatePose(m).has_value());
}

// [utest->req~geometry.pose-validation~1]
TEST(GeometryTest, GivenReflection_WhenValidating_ThenReflection) {
  Trace("req~geometry.pose-validation~1");
  Mat4 m = GoodPose();
  m.col(2).head<3>() *= -1.0;
  const Result<Pose> sut = ValidatePose(m);
  ASSERT_FALSE(sut.has_value());
  EXPECT_EQ(sut.error().code, ErrorCode::kReflection);
  EXPECT_NEAR(sut.error().figure, -1.0, 1e-12);
}

// [utest->req~geometry.pose-validation~1]
TEST(GeometryTest, GivenTranslationBeyondTenMetres_WhenValidating_ThenOutOfRange) {
  Trace("req~geometry.pose-validation~1");
  Mat4 m = GoodPose();
  m(2, 3) = -1.5e4;
  const Result<Pose> sut = ValidatePose(m);
  ASSERT_FALSE(sut.has_value());
  EXPECT_EQ(sut.error().code, ErrorCode::kOutOfRange);
  EXPECT_DOUBLE_EQ(sut.error().figure, 1.5e4);
  m(2, 3) = kMaxCoordinateMm;
  EXPECT_TRUE(ValidatePose(m).has_value());
}

// [utest->req~geometry.point-validation~1]
TEST(GeometryTest, GivenPoints_WhenValidating_ThenFiniteAndInRangeOnly) {
  Trace("req~geometry.point-validation~1");
  EXPECT_TRUE(ValidatePoint(Vec3(1.0, -2.0, 3.0)).has_value());
  const Result<Vec3> nan = ValidatePoint(Vec3(std::nan(""), 0.0, 0.0));
  ASSERT_FALSE(nan.has_value());
  EXPECT_EQ(nan.error().code, ErrorCode::kNotFinite);
  const Result<Vec3> far = ValidatePoint(Vec3(0.0, 2.0e4, 0.0));
  ASSERT_FALSE(far.has_value());
  EXPECT_EQ(far.error().code, ErrorCode::kOutOfRange);
}

// [utest->req~geometry.so3~1]
TEST(GeometryTest, GivenRotationsFromZeroToHalfTurn_WhenTakingLogThenExp_ThenRoundTrip) {
  Trace("req~geometry.so3~1");
  const Vec3 axis = Vec3(1.0, -2.0, 0.5).normalized();
  for (const double angle : {0.0, 1e-14, 1e-9, 1e-3, 0.5, 2.0, 3.0, 3.14159, 3.14159265358979}) {
    const Mat3 r = Eigen::AngleAxisd(angle, axis).toRotationMatrix();
    const Vec3 log = RotationLog(r);
    EXPECT_NEAR(log.norm(), angle, 1e-9) << angle;
    EXPECT_TRUE(RotationExp(log).isApprox(r, 1e-9)) << angle;
    EXPECT_NEAR(RotationAngle(r), angle, 1e-9);
  }
  EXPECT_TRUE(RotationExp(Vec3::Zero()).isIdentity(0.0));
}

// [utest->req~geometry.so3~1]
TEST(GeometryTest, GivenPerturbedMatrix_WhenProjecting_ThenNearestRotation) {
  Trace("req~geometry.so3~1");
  const Mat3 r = RotationFromTenthsOfDegree(100, 200, 300);
  Mat3 noisy = r;
  noisy(0, 1) += 1e-3;
  const Mat3 sut = ProjectToRotation(noisy);
  EXPECT_NEAR(sut.determinant(), 1.0, 1e-12);
  EXPECT_TRUE((sut.transpose() * sut).isIdentity(1e-12));
  EXPECT_LT(RotationAngle(sut.transpose() * r), 1e-3);
  // A reflection projects onto a proper rotation, never onto itself.
  Mat3 reflection = r;
  reflection.col(0) *= -1.0;
  EXPECT_NEAR(ProjectToRotation(reflection).determinant(), 1.0, 1e-12);
}

// [utest->req~geometry.error-text~1]
TEST(GeometryTest, GivenErrors_WhenDescribing_ThenReasonFigureAndLimitAppear) {
  Trace("req~geometry.error-text~1");
  const Error with = MakeError(ErrorCode::kStaticMotion, "barely rotates", 0.25, 1.0, 3U);
  EXPECT_EQ(Describe(with), "barely rotates (found 0.25, limit 1)");
  EXPECT_EQ(with.index, 3U);
  const Error without = MakeError(ErrorCode::kNotFinite, "not finite");
  EXPECT_EQ(Describe(without), "not finite");
  const ErrorCode all[] = {ErrorCode::kNotFinite,       ErrorCode::kNotOrthonormal,  ErrorCode::kReflection,
                           ErrorCode::kBadLastRow,      ErrorCode::kOutOfRange,      ErrorCode::kTooFewSamples,
                           ErrorCode::kStaticMotion,    ErrorCode::kDegenerateAxes,  ErrorCode::kCoincidentPoints,
                           ErrorCode::kCollinearPoints, ErrorCode::kInvalidArgument, ErrorCode::kNotConverged,
                           ErrorCode::kUnobservable};
  std::set<std::string> names;
  for (const ErrorCode c : all) {
    names.insert(ErrorCodeName(c));
  }
  EXPECT_EQ(names.size(), sizeof(all) / sizeof(all[0]));
  EXPECT_EQ(names.count("unknown"), 0U);
}

}  // namespace
}  // namespace sawcal
