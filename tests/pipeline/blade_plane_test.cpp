// Tests of the blade plane from more than three points (joint.hpp, "The blade
// plane"): extra teeth and points on the blade's face as unknowns of the joint
// estimate, the saw frame and its covariance from them, and their refusals.
#include <algorithm>
#include <cmath>
#include <vector>

#include <ceres/autodiff_manifold.h>

#include "refine/right_quaternion.hpp"
#include "sawcal/calibration.hpp"
#include "sawcal/joint.hpp"
#include "sawcal/saw_frame.hpp"
#include "sawcal/sim/efficiency.hpp"
#include "sawcal/sim/session_generator.hpp"
#include "support/planted_face.hpp"
#include "support/test_support.hpp"

namespace sawcal {
namespace {

using test::PointsNear;
using test::PosesNear;
using test::Trace;
using test::WithFacePointOff;

struct Layout {
  std::size_t extra_teeth{0U};
  std::size_t face_points{0U};
  std::size_t face_stations{15U};
  bool offset_given{true};
  bool tip_in_tracker{false};
};

sim::GeneratedSession Generate(std::uint64_t seed, double sigma, const Layout& layout) {
  sim::GeneratorOptions o;
  o.seed = seed;
  o.noise.tracker_sigma_mm = sigma;
  o.noise.tracker_sigma_rad = ToRadians(sigma);
  o.extra_teeth = layout.extra_teeth;
  o.face_points = layout.face_points;
  o.face_stations = layout.face_stations;
  o.write_face_offset = layout.offset_given;
  o.tooth_tip_in_tracker = layout.tip_in_tracker;
  return sim::GenerateSession(o);
}

InputResult<CalibrationReport> Joint(const Session& session, double robot_sigma = 0.0) {
  CalibrationOptions options;
  options.estimator = Estimator::kJoint;
  options.robot_sigma_mm = robot_sigma;
  options.robot_sigma_rad = ToRadians(robot_sigma);
  return Calibrate(session, options);
}

/// The blade normal's tilt error (rotation of the saw frame about its x and z axes, rad).
Eigen::Vector2d Tilt(const Pose& truth, const Pose& estimate) {
  const Vec3 r = RotationLog(truth.linear().transpose() * estimate.linear());
  return Eigen::Vector2d(r.x(), r.z());
}

// [utest->req~blade-plane.estimate~1]
TEST(BladePlaneTest, GivenNoiseFreeSessionsWithPointsBeyondP3_WhenEstimatingJointly_ThenTheTruthExactly) {
  Trace("req~blade-plane.estimate~1");
  const std::vector<Layout> layouts = {
      {2U, 0U, 15U, true, false},  // five teeth, no face
      {0U, 3U, 15U, true, false},  // three fixed face points, offset given
      {1U, 4U, 15U, false, true},  // the offset estimated, tips in the tracker
      {0U, 12U, 1U, false, false}  // single touches
  };
  for (const Layout& layout : layouts) {
    const sim::GeneratedSession g = Generate(7U, 0.0, layout);
    const InputResult<CalibrationReport> sut = Joint(g.session);
    ASSERT_TRUE(sut.has_value()) << sut.error().path << ": " << sut.error().reason;
    ASSERT_TRUE(sut->joint.has_value());
    const JointResult& j = *sut->joint;
    ASSERT_TRUE(j.blade_plane.has_value());
    const BladePlane& plane = *j.blade_plane;
    EXPECT_TRUE(PosesNear(g.truth.flange_T_saw, j.flange_T_saw, 1e-7, 1e-9));
    EXPECT_TRUE(PosesNear(g.truth.flange_T_saw, sut->flange_T_saw, 1e-7, 1e-9));
    for (std::size_t k = 0U; k < 3U; ++k) {
      EXPECT_TRUE(PointsNear(g.truth.flange_p[k], j.flange_p[k], 1e-7)) << k;
    }
    ASSERT_EQ(plane.extra_teeth_p.size(), layout.extra_teeth);
    for (std::size_t k = 0U; k < layout.extra_teeth; ++k) {
      EXPECT_TRUE(PointsNear(g.truth.extra_teeth_p[k], plane.extra_teeth_p[k], 1e-7)) << k;
    }
    ASSERT_EQ(plane.face_p.size(), layout.face_points);
    for (std::size_t m = 0U; m < layout.face_points; ++m) {
      EXPECT_TRUE(PointsNear(g.truth.face_p[m], plane.face_p[m], 1e-7)) << m;
      EXPECT_NEAR(plane.face_first_distance_mm[m], 0.0, 1e-7) << m;
    }
    EXPECT_NEAR(plane.normal.dot(g.truth.flange_T_saw.linear().col(1)), 1.0, 1e-12);
    EXPECT_NEAR(plane.distance_mm, plane.normal.dot(g.truth.flange_p[0]), 1e-7);
    if (layout.face_points > 0U) {
      EXPECT_NEAR(plane.face_offset_mm, g.truth.face_offset_mm, 1e-7);
    }
    EXPECT_EQ(plane.face_offset_estimated, (layout.face_points > 0U) && !layout.offset_given);
    EXPECT_EQ(plane.face_offset_sd_mm > 0.0, plane.face_offset_estimated);
    EXPECT_LT(j.chi2, 1e-12);
    EXPECT_GT(j.covariance.blade_normal.trace(), 0.0);
  }
}

// [utest->req~blade-plane.estimate~1]
TEST(BladePlaneTest, GivenOnlyThreeTeeth_WhenEstimatingJointly_ThenNoPlaneUnknownAndTheThreePointFrame) {
  Trace("req~blade-plane.estimate~1");
  const sim::GeneratedSession g = Generate(8U, 0.1, Layout{});
  const InputResult<CalibrationReport> sut = Joint(g.session);
  ASSERT_TRUE(sut.has_value()) << sut.error().reason;
  const JointResult& j = *sut->joint;
  EXPECT_FALSE(j.blade_plane.has_value());
  const Result<Pose> three = SawFrameFromPoints(j.flange_p[0], j.flange_p[1], j.flange_p[2]);
  ASSERT_TRUE(three.has_value());
  EXPECT_EQ(three->matrix(), j.flange_T_saw.matrix());  // bit for bit
}

// [utest->req~blade-plane.estimate~1] [utest->req~joint.covariance~1]
TEST(BladePlaneTest, GivenFacePoints_WhenTakingTheBoundAndEstimating_ThenTheNormalFarBetterAndItsCovarianceHonest) {
  Trace("req~blade-plane.estimate~1");
  // Six sessions at 0.1 mm / 0.1° (small, so that every build runs it): the
  // bound of the normal with three face points 20–45 mm behind the teeth must
  // fall well below the three-teeth bound (issue 14: 0.18–0.26° against ~1°),
  // and the estimate's tilt errors must be those its covariance states (the
  // mean Mahalanobis square is 2 in expectation: 0.58 standard deviation over 6).
  double normals = 0.0;
  double ratio = 0.0;
  const int sessions = 6;
  for (int s = 0; s < sessions; ++s) {
    const std::uint64_t seed = 900U + static_cast<std::uint64_t>(s);
    const sim::GeneratedSession three = Generate(seed, 0.1, Layout{});
    const sim::GeneratedSession face = Generate(seed, 0.1, Layout{0U, 3U, 15U, true, false});
    const JointSamples three_samples = JointSamplesOf(three.session);
    const JointSamples face_samples = JointSamplesOf(face.session);
    const Result<JointResult> bound3 = JointBoundAt(three_samples.data, sim::JointTruth(three.truth), JointOptions{});
    const Result<JointResult> bound_face = JointBoundAt(face_samples.data, sim::JointTruth(face.truth), JointOptions{});
    ASSERT_TRUE(bound3.has_value()) << Describe(bound3.error());
    ASSERT_TRUE(bound_face.has_value()) << Describe(bound_face.error());
    const double sd3 = std::sqrt(bound3->covariance.blade_normal.trace());
    const double sd_face = std::sqrt(bound_face->covariance.blade_normal.trace());
    EXPECT_LT(sd_face, ToRadians(0.35)) << seed;
    EXPECT_LT(sd_face, 0.5 * sd3) << seed;
    ratio += sd_face / sd3;
    const InputResult<CalibrationReport> sut = Joint(face.session);
    ASSERT_TRUE(sut.has_value()) << sut.error().reason;
    const JointResult& j = *sut->joint;
    const Eigen::Vector2d e = Tilt(face.truth.flange_T_saw, j.flange_T_saw);
    normals += e.dot(j.covariance.blade_normal.ldlt().solve(e));
    // The estimate's covariance is the bound's to first order.
    EXPECT_NEAR(std::sqrt(j.covariance.blade_normal.trace()) / sd_face, 1.0, 0.1) << seed;
    // The saw frame's origin is p1: its translation block is p1's covariance.
    EXPECT_LT((j.covariance.flange_T_saw.bottomRightCorner<3, 3>() - j.covariance.flange_p[0]).norm(),
              1e-6 * j.covariance.flange_p[0].norm());
  }
  EXPECT_LT(ratio / sessions, 0.4);
  EXPECT_GT(normals / sessions, 0.4);
  EXPECT_LT(normals / sessions, 4.5);
}

// [utest->req~blade-plane.estimate~1] [utest->req~joint.robot-noise~1]
TEST(BladePlaneTest, GivenRobotNoiseInTheModel_WhenEstimatingWithFacePoints_ThenExactDataStayExact) {
  Trace("req~blade-plane.estimate~1");
  for (const bool tip_in_tracker : {false, true}) {
    const sim::GeneratedSession g = Generate(9U, 0.0, Layout{1U, 3U, 10U, false, tip_in_tracker});
    const InputResult<CalibrationReport> sut = Joint(g.session, 0.05);
    ASSERT_TRUE(sut.has_value()) << sut.error().reason;
    const JointResult& j = *sut->joint;
    ASSERT_TRUE(j.blade_plane.has_value());
    EXPECT_TRUE(PosesNear(g.truth.flange_T_saw, j.flange_T_saw, 1e-6, 1e-8));
    EXPECT_NEAR(j.blade_plane->face_offset_mm, g.truth.face_offset_mm, 1e-6);
  }
}

// [utest->req~blade-plane.estimate~1]
TEST(BladePlaneTest, GivenAnotherFlangeFrame_WhenEstimatingWithFacePoints_ThenThePlaneFollows) {
  Trace("req~blade-plane.estimate~1");
  // flange' = flange · M: every base_T_flange' = base_T_flange · M, and the
  // plane, the points and the saw frame seen from flange' are M⁻¹ of them.
  const sim::GeneratedSession g = Generate(10U, 0.1, Layout{1U, 3U, 15U, false, false});
  Pose m = Pose::Identity();
  m.linear() = RotationExp(Vec3(0.3, -0.2, 0.5));
  m.translation() = Vec3(12.0, -7.0, 30.0);
  Session moved = g.session;
  const auto move = [&m](PointStations& stations) {
    for (RecordedToothSample& s : stations) {
      s.base_T_flange = s.base_T_flange * m;
    }
  };
  for (HandEyeStation& s : *moved.hand_eye) {
    s.base_T_flange = s.base_T_flange * m;
  }
  for (PointStations& t : *moved.teeth) {
    move(t);
  }
  for (PointStations& t : moved.extra_teeth) {
    move(t);
  }
  for (PointStations& p : moved.blade_face->points) {
    move(p);
  }
  const InputResult<CalibrationReport> a = Joint(g.session);
  const InputResult<CalibrationReport> b = Joint(moved);
  ASSERT_TRUE(a.has_value() && b.has_value());
  const BladePlane& pa = *a->joint->blade_plane;
  const BladePlane& pb = *b->joint->blade_plane;
  EXPECT_TRUE(PosesNear(m.inverse() * a->joint->flange_T_saw, b->joint->flange_T_saw, 1e-5, 1e-7));
  EXPECT_TRUE(PointsNear(m.linear().transpose() * pa.normal, pb.normal, 1e-7));
  EXPECT_NEAR(pa.face_offset_mm, pb.face_offset_mm, 1e-5);  // the solver stops within ~1e-6 mm
  EXPECT_TRUE(PointsNear(m.inverse() * pa.face_p[2], pb.face_p[2], 1e-5));
  EXPECT_TRUE(PointsNear(m.inverse() * pa.extra_teeth_p[0], pb.extra_teeth_p[0], 1e-5));
  // The tilt covariance is in the saw frame: the same in both.
  EXPECT_LT((a->joint->covariance.blade_normal - b->joint->covariance.blade_normal).norm(),
            1e-4 * a->joint->covariance.blade_normal.norm());
}

// [utest->req~blade-plane.refusals~1]
TEST(BladePlaneTest, GivenFacePointsThatDoNotSpanThePlane_WhenCalibrating_ThenRefusedWithTheSpread) {
  Trace("req~blade-plane.refusals~1");
  sim::GeneratedSession g = Generate(11U, 0.0, Layout{0U, 3U, 5U, true, false});
  // All three points touched at the first one's place: no spread.
  g.session.blade_face->points[1] = g.session.blade_face->points[0];
  g.session.blade_face->points[2] = g.session.blade_face->points[0];
  const InputResult<CalibrationReport> sut = Joint(g.session);
  ASSERT_FALSE(sut.has_value());
  EXPECT_EQ(sut.error().path, "blade_face.points");
  EXPECT_NE(sut.error().reason.find("do not span the blade plane"), std::string::npos) << sut.error().reason;
  EXPECT_NE(sut.error().reason.find("limit 1)"), std::string::npos) << sut.error().reason;
  // Directly: the spread is the figure, kMinFaceSpreadMm the threshold.
  const JointSamples samples = JointSamplesOf(g.session);
  JointInitial at = sim::JointTruth(g.truth);
  at.face_p = {g.truth.face_p[0], g.truth.face_p[0] + Vec3(0.1, 0.0, 0.0), g.truth.face_p[0]};
  const Result<JointResult> direct = EstimateJoint(samples.data, at, JointOptions{});
  ASSERT_FALSE(direct.has_value());
  EXPECT_EQ(direct.error().code, ErrorCode::kCollinearPoints);
  EXPECT_TRUE(direct.error().has_figure);
  EXPECT_LT(direct.error().figure, 0.1);
  EXPECT_EQ(direct.error().threshold, kMinFaceSpreadMm);
  // Teeth the three-point frame refuses (p1 on the line p2-p3) are refused before the plane is set up.
  JointInitial on_line = sim::JointTruth(g.truth);
  on_line.flange_p[0] = 0.5 * (on_line.flange_p[1] + on_line.flange_p[2]);
  const Result<JointResult> collinear_teeth = EstimateJoint(samples.data, on_line, JointOptions{});
  ASSERT_FALSE(collinear_teeth.has_value());
  EXPECT_EQ(collinear_teeth.error().code, ErrorCode::kCollinearPoints);
  // A single face point has no spread.
  sim::GeneratedSession one = Generate(11U, 0.0, Layout{0U, 3U, 5U, true, false});
  one.session.blade_face->points.resize(1U);
  const InputResult<CalibrationReport> single = Joint(one.session);
  ASSERT_FALSE(single.has_value());
  EXPECT_EQ(single.error().path, "blade_face.points");
  EXPECT_NE(single.error().reason.find("found 0,"), std::string::npos) << single.error().reason;
  // One initial value per point, or refused.
  at.face_p.pop_back();
  const Result<JointResult> short_initial = EstimateJoint(samples.data, at, JointOptions{});
  ASSERT_FALSE(short_initial.has_value());
  EXPECT_EQ(short_initial.error().code, ErrorCode::kInvalidArgument);
}

// [utest->req~blade-plane.estimate~1] [utest->req~blade-plane.refusals~1]
TEST(BladePlaneTest, GivenAnUndeterminedPointOrTheManifold_WhenEstimating_ThenTheRefusalNamesItAndMinusUndoesPlus) {
  Trace("req~blade-plane.estimate~1,req~blade-plane.refusals~1");
  // A point without samples has no information on its place in the plane.
  const sim::GeneratedSession g = Generate(13U, 0.0, Layout{1U, 3U, 5U, true, false});
  for (const bool face : {false, true}) {
    JointSamples samples = JointSamplesOf(g.session);
    std::vector<Span<const JointToothSample>>& views = face ? samples.face_views : samples.extra_views;
    views.back() = Span<const JointToothSample>();
    samples.data.extra_teeth = Span<const Span<const JointToothSample>>(samples.extra_views);
    samples.data.face_points = Span<const Span<const JointToothSample>>(samples.face_views);
    const Result<JointResult> sut = JointBoundAt(samples.data, sim::JointTruth(g.truth), JointOptions{});
    ASSERT_FALSE(sut.has_value()) << face;
    EXPECT_EQ(sut.error().code, ErrorCode::kUnobservable);
    const std::string reason = sut.error().reason;
    EXPECT_NE(reason.find(face ? "blade_face point's place" : "tooth point's place"), std::string::npos) << reason;
  }
  // The plane's manifold: a turn about the rotation's own x and z axes, and back.
  const ceres::AutoDiffManifold<refine::BladePlanePlus, 4, 2> manifold;
  const Eigen::Quaterniond q(RotationExp(Vec3(0.4, -0.3, 1.1)));
  const std::array<double, 4> x = {q.x(), q.y(), q.z(), q.w()};
  const std::array<double, 2> delta = {0.02, -0.05};
  std::array<double, 4> moved{};
  ASSERT_TRUE(manifold.Plus(x.data(), delta.data(), moved.data()));
  const Mat3 expected = q.toRotationMatrix() * RotationExp(Vec3(0.02, 0.0, -0.05));
  const Eigen::Quaterniond got(moved[3], moved[0], moved[1], moved[2]);
  EXPECT_LT((got.toRotationMatrix() - expected).norm(), 1e-12);
  std::array<double, 2> back{};
  ASSERT_TRUE(manifold.Minus(moved.data(), x.data(), back.data()));
  EXPECT_NEAR(back[0], delta[0], 1e-12);
  EXPECT_NEAR(back[1], delta[1], 1e-12);
  // Minus's Jacobian at x undoes Plus's: (∂ Minus / ∂ y)(∂ Plus / ∂ δ) = I₂.
  Eigen::Matrix<double, 4, 2, Eigen::RowMajor> plus_jacobian;
  Eigen::Matrix<double, 2, 4, Eigen::RowMajor> minus_jacobian;
  ASSERT_TRUE(manifold.PlusJacobian(x.data(), plus_jacobian.data()));
  ASSERT_TRUE(manifold.MinusJacobian(x.data(), minus_jacobian.data()));
  EXPECT_LT(((minus_jacobian * plus_jacobian) - Eigen::Matrix2d::Identity()).norm(), 1e-12);
}

// [utest->req~blade-plane.refusals~1]
TEST(BladePlaneTest, GivenPointsBeyondP3_WhenCalibratingStepwise_ThenRefusedRatherThanIgnored) {
  Trace("req~blade-plane.refusals~1");
  for (const Layout& layout : {Layout{1U, 0U, 5U, true, false}, Layout{0U, 3U, 5U, true, false}}) {
    const sim::GeneratedSession g = Generate(12U, 0.0, layout);
    CalibrationOptions options;
    options.estimator = Estimator::kStepwise;
    const InputResult<CalibrationReport> sut = Calibrate(g.session, options);
    ASSERT_FALSE(sut.has_value());
    EXPECT_EQ(sut.error().path, (layout.face_points > 0U) ? "blade_face" : "teeth.p4");
    EXPECT_NE(sut.error().reason.find("joint estimate only"), std::string::npos);
  }
}

// [utest->req~blade-plane.outliers~1]
TEST(BladePlaneOutlierTest, GivenSoundSessionsWithAFace_WhenCalibrating_ThenTheFaceIsTestedAndNoPointRejected) {
  Trace("req~blade-plane.outliers~1");
  for (const std::uint64_t seed : {31U, 32U}) {
    const sim::GeneratedSession g = Generate(seed, 0.1, Layout{0U, 6U, 10U, true, seed == 32U});
    const InputResult<CalibrationReport> sut = Joint(g.session);
    ASSERT_TRUE(sut.has_value()) << sut.error().path << ": " << sut.error().reason;
    const OutlierScreening& o = sut->outliers;
    const std::size_t face = static_cast<std::size_t>(SampleSection::kBladeFace);
    EXPECT_TRUE(o.tested[face]) << seed;
    EXPECT_EQ(o.samples[face], 6U);
    EXPECT_EQ(o.RejectedIn(SampleSection::kBladeFace), 0U) << seed;
    ASSERT_TRUE(sut->joint && sut->joint->blade_plane);
    EXPECT_EQ(sut->joint->blade_plane->face_p.size(), 6U);
    EXPECT_STREQ(SectionPath(SampleSection::kBladeFace), "blade_face.points");
  }
}

// [utest->req~blade-plane.outliers~1]
TEST(BladePlaneOutlierTest, GivenAFacePointTouchedAMillimetreOffTheFace_WhenCalibrating_ThenItIsRejectedByName) {
  Trace("req~blade-plane.outliers~1");
  const sim::GeneratedSession g = Generate(33U, 0.1, Layout{0U, 6U, 10U, true, false});
  const Session bad = WithFacePointOff(g, 2U, 1.0);
  const InputResult<CalibrationReport> sut = Joint(bad);
  ASSERT_TRUE(sut.has_value()) << sut.error().path << ": " << sut.error().reason;
  const OutlierScreening& o = sut->outliers;
  ASSERT_EQ(o.RejectedIn(SampleSection::kBladeFace), 1U);
  const auto r = std::find_if(o.rejected.begin(), o.rejected.end(),
                              [](const Rejection& x) { return x.section == SampleSection::kBladeFace; });
  ASSERT_NE(r, o.rejected.end());
  EXPECT_EQ(r->Path(), "blade_face.points[2]");
  EXPECT_DOUBLE_EQ(r->test.dof, 1.0);
  EXPECT_LT(r->test.p, o.options.alpha / static_cast<double>(r->tested));
  ASSERT_TRUE(sut->joint && sut->joint->blade_plane);
  EXPECT_EQ(sut->joint->blade_plane->face_p.size(), 5U);
  // Without the rejection the bad point tilts the normal; with it the normal is
  // as good as from the sound session's six points (within its 95 % cone).
  CalibrationOptions kept;
  kept.estimator = Estimator::kJoint;
  kept.outliers.enabled = false;
  const InputResult<CalibrationReport> pulled = Calibrate(bad, kept);
  ASSERT_TRUE(pulled.has_value());
  const double tilt_rejected = Tilt(g.truth.flange_T_saw, sut->flange_T_saw).norm();
  const double tilt_kept = Tilt(g.truth.flange_T_saw, pulled->flange_T_saw).norm();
  EXPECT_LT(tilt_rejected, 0.5 * tilt_kept) << tilt_rejected << " " << tilt_kept;
  const Eigen::Matrix2d c = sut->joint->covariance.blade_normal;
  const Eigen::Vector2d t = Tilt(g.truth.flange_T_saw, sut->flange_T_saw);
  EXPECT_LT(t.dot(c.inverse() * t), 5.99);  // χ²₂ 95 %
}

// [utest->req~blade-plane.outliers~1]
TEST(BladePlaneOutlierTest, GivenAFaceOfThreePointsOneOff_WhenCalibrating_ThenThePointIsKeptAsTheFaceNeedsIt) {
  Trace("req~blade-plane.outliers~1");
  const sim::GeneratedSession g = Generate(34U, 0.1, Layout{0U, 3U, 10U, true, false});
  const InputResult<CalibrationReport> sut = Joint(WithFacePointOff(g, 1U, 1.0));
  ASSERT_TRUE(sut.has_value()) << sut.error().path << ": " << sut.error().reason;
  EXPECT_TRUE(sut->outliers.tested[static_cast<std::size_t>(SampleSection::kBladeFace)]);
  EXPECT_EQ(sut->outliers.RejectedIn(SampleSection::kBladeFace), 0U);
  EXPECT_EQ(sut->joint->blade_plane->face_p.size(), 3U);
}

}  // namespace
}  // namespace sawcal
