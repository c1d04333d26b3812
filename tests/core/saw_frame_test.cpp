// Unit tests of the saw frame from three points (method.md, Step 3).
#include <cmath>
#include <limits>

#include "sawcal/saw_frame.hpp"
#include "support/test_support.hpp"

namespace sawcal {
namespace {

using test::MakePose;
using test::PosesNear;
using test::RotationFromTenthsOfDegree;
using test::Trace;

// [utest->req~saw-frame.construction~1]
TEST(SawFrameTest, GivenPointsBuiltFromAKnownFrame_WhenBuildingFrame_ThenThatFrame) {
  Trace("req~saw-frame.construction~1");
  const Pose truth = MakePose(RotationFromTenthsOfDegree(123, -456, 789), Vec3(10.0, -5.0, 200.0));
  const Vec3 p1 = truth * Vec3(0.0, 0.0, 0.0);
  const Vec3 p2 = truth * Vec3(4.0, 0.0, -2.0);
  const Vec3 p3 = truth * Vec3(-3.0, 0.0, -2.0);
  const Result<Pose> sut = SawFrameFromPoints(p1, p2, p3);
  ASSERT_TRUE(sut.has_value()) << Describe(sut.error());
  EXPECT_TRUE(PosesNear(truth, *sut, 1e-12, 1e-12));
}

// [utest->req~saw-frame.construction~1]
TEST(SawFrameTest, GivenAxisAlignedPoints_WhenBuildingFrame_ThenAxesAsInTheMethod) {
  Trace("req~saw-frame.construction~1");
  const Result<Pose> sut = SawFrameFromPoints(Vec3(1.0, 3.0, 0.0), Vec3(5.0, 0.0, 0.0), Vec3(-2.0, 0.0, 0.0));
  ASSERT_TRUE(sut.has_value());
  // x = (p2 − p3)/|·| = +x; p4 = (1,0,0); z = (p1 − p4)/|·| = +y; y = z × x = −z.
  EXPECT_TRUE(sut->linear().col(0).isApprox(Vec3::UnitX()));
  EXPECT_TRUE(sut->linear().col(2).isApprox(Vec3::UnitY()));
  EXPECT_TRUE(sut->linear().col(1).isApprox(-Vec3::UnitZ()));
  EXPECT_TRUE(sut->translation().isApprox(Vec3(1.0, 3.0, 0.0)));
  EXPECT_NEAR(sut->linear().determinant(), 1.0, 1e-15);
}

// [utest->req~saw-frame.degenerate~1]
TEST(SawFrameTest, GivenCoincidentPoints_WhenBuildingFrame_ThenCoincidentWithDistance) {
  Trace("req~saw-frame.degenerate~1");
  const Result<Pose> sut = SawFrameFromPoints(Vec3(0, 0, 0), Vec3(5, 0, 0), Vec3(5.1, 0.2, 0));
  ASSERT_FALSE(sut.has_value());
  EXPECT_EQ(sut.error().code, ErrorCode::kCoincidentPoints);
  EXPECT_NEAR(sut.error().figure, std::hypot(0.1, 0.2), 1e-12);
  EXPECT_DOUBLE_EQ(sut.error().threshold, kMinSawPointSeparationMm);
}

// [utest->req~saw-frame.degenerate~1]
TEST(SawFrameTest, GivenCollinearPoints_WhenBuildingFrame_ThenCollinearWithHeight) {
  Trace("req~saw-frame.degenerate~1");
  const Result<Pose> sut = SawFrameFromPoints(Vec3(1, 0.3, 0), Vec3(5, 0, 0), Vec3(-4, 0, 0));
  ASSERT_FALSE(sut.has_value());
  EXPECT_EQ(sut.error().code, ErrorCode::kCollinearPoints);
  EXPECT_NEAR(sut.error().figure, 0.3, 1e-12);
}

// [utest->req~saw-frame.degenerate~1]
TEST(SawFrameTest, GivenNonFinitePoint_WhenBuildingFrame_ThenNotFiniteWithIndex) {
  Trace("req~saw-frame.degenerate~1");
  const Result<Pose> sut =
      SawFrameFromPoints(Vec3(0, 0, 0), Vec3(5, 0, 0), Vec3(0, std::numeric_limits<double>::infinity(), 0));
  ASSERT_FALSE(sut.has_value());
  EXPECT_EQ(sut.error().code, ErrorCode::kNotFinite);
  EXPECT_EQ(sut.error().index, 2U);
}

}  // namespace
}  // namespace sawcal
