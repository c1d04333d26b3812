// Tests of the joint maximum-likelihood estimate and its covariance (joint.hpp),
// and of the χ² tail it tests the fit with (statistics.hpp).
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
#include "sawcal/statistics.hpp"
#include "support/test_support.hpp"

namespace sawcal {
namespace {

using test::PointsNear;
using test::PosesNear;
using test::Trace;

sim::GeneratedSession Generate(std::uint64_t seed, double sigma_mm, double sigma_deg, bool tip_in_tracker = false) {
  sim::GeneratorOptions o;
  o.seed = seed;
  o.noise.tracker_sigma_mm = sigma_mm;
  o.noise.tracker_sigma_rad = ToRadians(sigma_deg);
  o.tooth_tip_in_tracker = tip_in_tracker;
  return sim::GenerateSession(o);
}

InputResult<CalibrationReport> Joint(const Session& session) {
  CalibrationOptions options;
  options.estimator = Estimator::kJoint;
  return Calibrate(session, options);
}

/// Mahalanobis square of an error against a covariance.
template <int N>
double Mahalanobis(const Eigen::Matrix<double, N, 1>& e, const Eigen::Matrix<double, N, N>& c) {
  return e.dot(c.ldlt().solve(e));
}

/// Relative difference of two covariance matrices (Frobenius).
double Relative(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) { return (a - b).norm() / b.norm(); }

// [utest->req~joint.estimate~1]
TEST(JointEstimateTest, GivenNoiseFreeSessions_WhenEstimatingJointly_ThenTruthExactlyAndAZeroVarianceFactor) {
  Trace("req~joint.estimate~1");
  for (const std::uint64_t seed : {1U, 2U, 3U}) {
    for (const bool tip_in_tracker : {false, true}) {
      const sim::GeneratedSession g = Generate(seed, 0.0, 0.0, tip_in_tracker);
      const InputResult<CalibrationReport> sut = Joint(g.session);
      ASSERT_TRUE(sut.has_value()) << sut.error().path << ": " << sut.error().reason;
      ASSERT_TRUE(sut->joint.has_value());
      const JointResult& j = *sut->joint;
      EXPECT_TRUE(PosesNear(g.truth.base_T_tracker, j.base_T_tracker, 1e-7, 1e-9));
      EXPECT_TRUE(PosesNear(g.truth.flange_T_marker, j.flange_T_marker, 1e-7, 1e-9));
      EXPECT_TRUE(PointsNear(g.truth.probe_p_tip, j.probe_p_tip, 1e-7));
      ASSERT_TRUE(j.tracker_p_pivot.has_value());
      EXPECT_TRUE(PointsNear(g.truth.tracker_p_pivot, *j.tracker_p_pivot, 1e-7));
      for (std::size_t k = 0U; k < 3U; ++k) {
        EXPECT_TRUE(PointsNear(g.truth.flange_p[k], j.flange_p[k], 1e-7)) << k;
      }
      EXPECT_TRUE(PosesNear(g.truth.flange_T_saw, j.flange_T_saw, 1e-7, 1e-9));
      EXPECT_LT(j.chi2, 1e-12);
      EXPECT_LT(j.variance_factor, 1e-14);
      EXPECT_DOUBLE_EQ(j.chi2_p, 1.0);
      // Far quieter than the model, but a quiet fit never shrinks the stated
      // uncertainty: the covariance stays the model's.
      EXPECT_FALSE(j.scaled);
      EXPECT_GT(j.covariance.flange_p[0].trace(), 1e-4);
      // 30 stations × 6, 60 pivot and 45 tooth samples × 6 (or × 3), less the unknowns.
      const std::size_t residuals = 30U * 6U + 60U * 6U + 45U * (tip_in_tracker ? 3U : 6U);
      const std::size_t unknowns = 12U + 3U + 3U + 9U + 3U * (60U + (tip_in_tracker ? 0U : 45U));
      EXPECT_EQ(j.dof, residuals - unknowns);
    }
  }
}

// [utest->req~joint.covariance~1]
TEST(JointEstimateTest, GivenTrackerNoise_WhenEstimatingJointly_ThenTheErrorsAreThoseTheCovarianceStates) {
  Trace("req~joint.covariance~1");
  // Ten sessions at the model's noise (small, so that every build runs it; the
  // 95 % coverage over hundreds is the Release-only JointCoverageTest): the
  // mean Mahalanobis square of a tooth point's error is 3 in expectation, with
  // a standard deviation of 0.45 over 30 points; of the normal's tilt, 2 (0.63).
  double points = 0.0;
  double normals = 0.0;
  double factor = 0.0;
  const int sessions = 10;
  for (int s = 0; s < sessions; ++s) {
    const sim::GeneratedSession g = Generate(500U + static_cast<std::uint64_t>(s), 0.1, 0.1);
    const InputResult<CalibrationReport> sut = Joint(g.session);
    ASSERT_TRUE(sut.has_value()) << sut.error().reason;
    const JointResult& j = *sut->joint;
    for (std::size_t k = 0U; k < 3U; ++k) {
      points += Mahalanobis<3>(j.flange_p[k] - g.truth.flange_p[k], j.covariance.flange_p[k]);
    }
    const Vec3 tilt = RotationLog(g.truth.flange_T_saw.linear().transpose() * j.flange_T_saw.linear());
    normals += Mahalanobis<2>(Eigen::Vector2d(tilt.x(), tilt.z()), j.covariance.blade_normal);
    factor += j.variance_factor;
    // The normal's tilt block, checked independently: propagate the points'
    // 9 × 9 covariance to the normal vector n(p1, p2, p3) by central
    // differences; a saw-frame rotation δ moves n by R (δ × e_y) = R (−δz, 0, δx).
    for (std::size_t k = 0U; k < 3U; ++k) {
      const Mat3 block =
          j.covariance.teeth.block<3, 3>(static_cast<Eigen::Index>(3U * k), static_cast<Eigen::Index>(3U * k));
      EXPECT_EQ(block, j.covariance.flange_p[k]);
    }
    Eigen::Matrix<double, 3, 9> dn = Eigen::Matrix<double, 3, 9>::Zero();
    for (int i = 0; i < 9; ++i) {
      std::array<Vec3, 3> plus = j.flange_p;
      std::array<Vec3, 3> minus = j.flange_p;
      plus[static_cast<std::size_t>(i / 3)][i % 3] += 1e-5;
      minus[static_cast<std::size_t>(i / 3)][i % 3] -= 1e-5;
      dn.col(i) = (SawFrameFromPoints(plus[0], plus[1], plus[2])->linear().col(1) -
                   SawFrameFromPoints(minus[0], minus[1], minus[2])->linear().col(1)) /
                  2e-5;
    }
    Eigen::Matrix<double, 3, 2> m;
    m << 0.0, -1.0, 0.0, 0.0, 1.0, 0.0;
    const Mat3 r = j.flange_T_saw.linear();
    const Mat3 reported = r * m * j.covariance.blade_normal * m.transpose() * r.transpose();
    EXPECT_LT(Relative(dn * j.covariance.teeth * dn.transpose(), reported), 1e-5);
    // The saw frame's origin is p1.
    EXPECT_LT(Relative(j.covariance.flange_T_saw.bottomRightCorner<3, 3>(), j.covariance.flange_p[0]), 1e-6);
    EXPECT_GT(j.covariance.probe_p_tip.trace(), 0.0);
    EXPECT_GT(j.covariance.base_T_tracker.trace(), 0.0);
    EXPECT_GT(j.covariance.flange_T_marker.trace(), 0.0);
    EXPECT_GT(j.min_scaled_information, kMinScaledInformation);
    EXPECT_GT(j.chi2_p, 0.0);
    EXPECT_LT(j.chi2_p, 1.0);
  }
  EXPECT_GT(points / (3.0 * sessions), 1.5);
  EXPECT_LT(points / (3.0 * sessions), 4.8);
  EXPECT_GT(normals / sessions, 0.6);
  EXPECT_LT(normals / sessions, 4.0);
  EXPECT_NEAR(factor / sessions, 1.0, 0.1);
}

/// The session with every section's samples in reverse order.
Session Reversed(Session s) {
  std::reverse(s.hand_eye->begin(), s.hand_eye->end());
  std::reverse(s.pivot->begin(), s.pivot->end());
  for (std::vector<RecordedToothSample>& t : *s.teeth) {
    std::rotate(t.begin(), t.begin() + 4, t.end());
  }
  return s;
}

// [utest->req~joint.estimate~1] [utest->req~joint.covariance~1]
TEST(JointEstimateTest, GivenTheSamplesInAnotherOrder_WhenEstimatingJointly_ThenTheSameEstimateAndCovariance) {
  Trace("req~joint.estimate~1,req~joint.covariance~1");
  const sim::GeneratedSession g = Generate(41U, 0.1, 0.1);
  const InputResult<CalibrationReport> a = Joint(g.session);
  const InputResult<CalibrationReport> b = Joint(Reversed(g.session));
  ASSERT_TRUE(a.has_value() && b.has_value());
  const JointResult& x = *a->joint;
  const JointResult& y = *b->joint;
  EXPECT_TRUE(PosesNear(x.base_T_tracker, y.base_T_tracker, 1e-6, 1e-8));
  EXPECT_TRUE(PosesNear(x.flange_T_saw, y.flange_T_saw, 1e-6, 1e-8));
  for (std::size_t k = 0U; k < 3U; ++k) {
    EXPECT_TRUE(PointsNear(x.flange_p[k], y.flange_p[k], 1e-6));
    EXPECT_LT(Relative(x.covariance.flange_p[k], y.covariance.flange_p[k]), 1e-6);
  }
  EXPECT_NEAR(x.chi2, y.chi2, 1e-8 * x.chi2);
  EXPECT_LT(Relative(x.covariance.base_T_tracker, y.covariance.base_T_tracker), 1e-6);
  EXPECT_LT(Relative(x.covariance.flange_T_saw, y.covariance.flange_T_saw), 1e-6);
}

/// The session seen from a base frame moved by G and a tracker frame moved by H:
/// base_T_flange' = G · base_T_flange, tracker measurements' = H · measurement.
Session Moved(Session s, const Pose& g, const Pose& h) {
  for (HandEyeStation& st : *s.hand_eye) {
    st.base_T_flange = g * st.base_T_flange;
    st.tracker_T_marker = h * st.tracker_T_marker;
  }
  for (Pose& p : *s.pivot) {
    p = h * p;
  }
  for (std::vector<RecordedToothSample>& t : *s.teeth) {
    for (RecordedToothSample& r : t) {
      r.base_T_flange = g * r.base_T_flange;
      r.tracker_T_probe = h * *r.tracker_T_probe;
    }
  }
  return s;
}

Mat3 Hat(const Vec3& v) {
  Mat3 m;
  m << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return m;
}

// [utest->req~joint.covariance~1]
TEST(JointEstimateTest, GivenAnotherBaseAndTrackerFrame_WhenEstimatingJointly_ThenTheEstimateAndCovarianceFollow) {
  Trace("req~joint.covariance~1");
  const sim::GeneratedSession gen = Generate(43U, 0.1, 0.1);
  const Pose g = test::MakePose(test::RotationFromTenthsOfDegree(300, -450, 1200), Vec3(250.0, -80.0, 40.0));
  const Pose h = test::MakePose(test::RotationFromTenthsOfDegree(-700, 200, 150), Vec3(-30.0, 120.0, 600.0));
  const InputResult<CalibrationReport> a = Joint(gen.session);
  const InputResult<CalibrationReport> b = Joint(Moved(gen.session, g, h));
  ASSERT_TRUE(a.has_value()) << a.error().reason;
  ASSERT_TRUE(b.has_value()) << b.error().reason;
  const JointResult& x = *a->joint;
  const JointResult& y = *b->joint;
  const Pose h_inv = h.inverse(Eigen::Isometry);
  EXPECT_TRUE(PosesNear(g * x.base_T_tracker * h_inv, y.base_T_tracker, 1e-5, 1e-8));
  EXPECT_TRUE(PosesNear(x.flange_T_marker, y.flange_T_marker, 1e-5, 1e-8));
  EXPECT_TRUE(PosesNear(x.flange_T_saw, y.flange_T_saw, 1e-5, 1e-8));
  EXPECT_TRUE(PointsNear(x.probe_p_tip, y.probe_p_tip, 1e-5));
  EXPECT_TRUE(PointsNear(h * *x.tracker_p_pivot, *y.tracker_p_pivot, 1e-5));
  for (std::size_t k = 0U; k < 3U; ++k) {
    EXPECT_TRUE(PointsNear(x.flange_p[k], y.flange_p[k], 1e-5));
    EXPECT_LT(Relative(y.covariance.flange_p[k], x.covariance.flange_p[k]), 1e-4);
  }
  EXPECT_LT(Relative(y.covariance.flange_T_marker, x.covariance.flange_T_marker), 1e-4);
  EXPECT_LT(Relative(y.covariance.flange_T_saw, x.covariance.flange_T_saw), 1e-4);
  EXPECT_LT(Relative(y.covariance.probe_p_tip, x.covariance.probe_p_tip), 1e-4);
  // base_T_tracker' = G X H⁻¹: with X' Exp(δ') = G X Exp(δ) H⁻¹, δ' = R_H δ, and
  // its origin t' = R_G (R_X v + t_X) + t_G with v = −R_Hᵀ t_H moves by
  // R_G (dt − R_X [v]× δ).
  const Vec3 v = h_inv.translation();
  Mat6 map = Mat6::Zero();
  map.topLeftCorner<3, 3>() = h.linear();
  map.bottomLeftCorner<3, 3>() = -g.linear() * x.base_T_tracker.linear() * Hat(v);
  map.bottomRightCorner<3, 3>() = g.linear();
  const Mat6 expected = map * x.covariance.base_T_tracker * map.transpose();
  EXPECT_LT(Relative(y.covariance.base_T_tracker, expected), 1e-4);
}

/// The data of a session for EstimateJoint directly, and the stepwise start.
struct Direct {
  std::vector<HandEyeStation> hand_eye;
  std::vector<Pose> pivot;
  std::array<std::vector<JointToothSample>, 3> teeth;
  JointInitial initial;
  JointData Data() const {
    JointData d;
    d.hand_eye = Span<const HandEyeStation>(hand_eye);
    d.pivot = Span<const Pose>(pivot);
    for (std::size_t k = 0U; k < 3U; ++k) {
      d.teeth[k] = Span<const JointToothSample>(teeth[k]);
    }
    return d;
  }
};

Direct FromSession(const sim::GeneratedSession& g) {
  Direct d;
  d.hand_eye = *g.session.hand_eye;
  d.pivot = *g.session.pivot;
  for (std::size_t k = 0U; k < 3U; ++k) {
    for (const RecordedToothSample& r : (*g.session.teeth)[k]) {
      JointToothSample s;
      s.base_T_flange = r.base_T_flange;
      s.tracker_T_probe = r.tracker_T_probe;
      s.tracker_p_tip = r.tracker_p_tip.value_or(Vec3::Zero());
      d.teeth[k].push_back(s);
    }
  }
  d.initial.base_T_tracker = g.truth.base_T_tracker;
  d.initial.flange_T_marker = g.truth.flange_T_marker;
  d.initial.probe_p_tip = g.truth.probe_p_tip;
  d.initial.tracker_p_pivot = g.truth.tracker_p_pivot;
  d.initial.flange_p = g.truth.flange_p;
  return d;
}

// [utest->req~joint.robot-noise~1]
TEST(JointEstimateTest,
     GivenTheRobotPoseManifolds_WhenPerturbingAndTakingTheDifference_ThenRotationOnTheRightAndTranslationAdded) {
  Trace("req~joint.robot-noise~1");
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.4, Eigen::Vector3d(0.3, -1.0, 0.2).normalized()));
  const Eigen::Quaterniond r(Eigen::AngleAxisd(1.1, Eigen::Vector3d(1.0, 0.5, 0.5).normalized()));
  const std::array<double, 11> x = {q.x(), q.y(), q.z(), q.w(), 10.0, -20.0, 300.0, r.x(), r.y(), r.z(), r.w()};
  Eigen::Matrix<double, 9, 1> delta;
  delta << 0.01, -0.02, 0.03, 0.5, -0.25, 1.0, -0.04, 0.02, 0.06;
  std::array<double, 11> moved{};
  ASSERT_TRUE(refine::RobotProbePlus().Plus(x.data(), delta.data(), moved.data()));
  const Eigen::Quaterniond qf(moved[3], moved[0], moved[1], moved[2]);
  EXPECT_LT(qf.angularDistance(q * Eigen::Quaterniond(RotationExp(delta.head<3>()))), 1e-12);
  EXPECT_LT((Vec3(moved[4], moved[5], moved[6]) - Vec3(10.5, -20.25, 301.0)).norm(), 1e-12);
  const Eigen::Quaterniond qj(moved[10], moved[7], moved[8], moved[9]);
  EXPECT_LT(qj.angularDistance(r * Eigen::Quaterniond(RotationExp(delta.tail<3>()))), 1e-12);
  Eigen::Matrix<double, 9, 1> back;
  ASSERT_TRUE(refine::RobotProbePlus().Minus(moved.data(), x.data(), back.data()));
  EXPECT_LT((back - delta).norm(), 1e-12);
  // The 7-value robot pose alone (the first 7 values, the first 6 of δ).
  std::array<double, 7> pose{};
  ASSERT_TRUE(refine::RobotPosePlus().Plus(x.data(), delta.data(), pose.data()));
  Eigen::Matrix<double, 6, 1> pose_back;
  ASSERT_TRUE(refine::RobotPosePlus().Minus(pose.data(), x.data(), pose_back.data()));
  EXPECT_LT((pose_back - delta.head<6>()).norm(), 1e-12);
  // As Ceres uses them: each Minus Jacobian inverts its Plus Jacobian at x.
  const ceres::AutoDiffManifold<refine::RobotProbePlus, 11, 9> probe;
  Eigen::Matrix<double, 11, 9, Eigen::RowMajor> plus11;
  Eigen::Matrix<double, 9, 11, Eigen::RowMajor> minus11;
  ASSERT_TRUE(probe.PlusJacobian(x.data(), plus11.data()));
  ASSERT_TRUE(probe.MinusJacobian(x.data(), minus11.data()));
  EXPECT_LT((minus11 * plus11 - Eigen::Matrix<double, 9, 9>::Identity()).norm(), 1e-12);
  const ceres::AutoDiffManifold<refine::RobotPosePlus, 7, 6> robot;
  Eigen::Matrix<double, 7, 6, Eigen::RowMajor> plus7;
  Eigen::Matrix<double, 6, 7, Eigen::RowMajor> minus7;
  ASSERT_TRUE(robot.PlusJacobian(x.data(), plus7.data()));
  ASSERT_TRUE(robot.MinusJacobian(x.data(), minus7.data()));
  EXPECT_LT((minus7 * plus7 - Eigen::Matrix<double, 6, 6>::Identity()).norm(), 1e-12);
}

// [utest->req~joint.robot-noise~1]
TEST(JointEstimateTest, GivenRobotNoiseInTheModel_WhenEstimatingJointly_ThenExactDataStayExactAndTheUncertaintyGrows) {
  Trace("req~joint.robot-noise~1");
  for (const bool tip_in_tracker : {false, true}) {
    // Noise-free data: the robot poses stay where they were recorded, the estimate is the truth.
    const sim::GeneratedSession exact = Generate(61U, 0.0, 0.0, tip_in_tracker);
    CalibrationOptions options;
    options.robot_sigma_mm = 0.1;
    options.robot_sigma_rad = ToRadians(0.05);
    const InputResult<CalibrationReport> r = Calibrate(exact.session, options);
    ASSERT_TRUE(r.has_value()) << r.error().reason;
    const JointResult& j = *r->joint;
    EXPECT_TRUE(PosesNear(exact.truth.base_T_tracker, j.base_T_tracker, 1e-7, 1e-9));
    for (std::size_t k = 0U; k < 3U; ++k) {
      EXPECT_TRUE(PointsNear(exact.truth.flange_p[k], j.flange_p[k], 1e-6)) << k;
    }
    EXPECT_LT(j.chi2, 1e-12);
    EXPECT_DOUBLE_EQ(j.options.robot_sigma_mm, 0.1);
    // The same residual count and unknowns in pairs: the dof does not change.
    const InputResult<CalibrationReport> rigid = Calibrate(exact.session, CalibrationOptions{});
    ASSERT_TRUE(rigid.has_value());
    EXPECT_EQ(j.dof, rigid->joint->dof);
    // A robot that may be off leaves every output less certain.
    for (std::size_t k = 0U; k < 3U; ++k) {
      EXPECT_GT(j.covariance.flange_p[k].trace(), 1.1 * rigid->joint->covariance.flange_p[k].trace()) << k;
    }
    EXPECT_GT(j.covariance.base_T_tracker.trace(), rigid->joint->covariance.base_T_tracker.trace());
  }
  // Noisy robot, modelled: the errors are those the covariance states (Mahalanobis over a few sessions).
  double m2 = 0.0;
  int points = 0;
  for (std::uint64_t seed = 62U; seed < 68U; ++seed) {
    sim::GeneratorOptions o;
    o.seed = seed;
    o.noise.tracker_sigma_mm = 0.1;
    o.noise.tracker_sigma_rad = ToRadians(0.1);
    o.noise.robot_sigma_mm = 0.1;
    o.noise.robot_sigma_rad = ToRadians(0.05);
    const sim::GeneratedSession g = sim::GenerateSession(o);
    CalibrationOptions options;
    options.robot_sigma_mm = 0.1;
    options.robot_sigma_rad = ToRadians(0.05);
    const InputResult<CalibrationReport> r = Calibrate(g.session, options);
    ASSERT_TRUE(r.has_value()) << r.error().reason;
    for (std::size_t k = 0U; k < 3U; ++k) {
      m2 += Mahalanobis<3>(r->joint->flange_p[k] - g.truth.flange_p[k], r->joint->covariance.flange_p[k]);
      ++points;
    }
  }
  EXPECT_GT(m2 / points, 1.0);  // 3 expected; 18 points: a loose check, the Release-only test is the tight one
  EXPECT_LT(m2 / points, 6.0);
}

// [utest->req~joint.refusals~1]
TEST(JointEstimateTest, GivenUnusableProblems_WhenEstimatingJointly_ThenEachIsRefusedWithItsFigure) {
  Trace("req~joint.refusals~1");
  const sim::GeneratedSession g = Generate(47U, 0.1, 0.1, true);
  const Direct d = FromSession(g);
  ASSERT_TRUE(EstimateJoint(d.Data(), d.initial, JointOptions{}).has_value());
  for (const auto& set : std::vector<void (*)(JointOptions&)>{
           [](JointOptions& o) { o.tracker_sigma_mm = 0.0; }, [](JointOptions& o) { o.tracker_sigma_rad = -1.0; },
           [](JointOptions& o) { o.tip_sigma_mm = std::nan(""); }, [](JointOptions& o) { o.max_iterations = 0; },
           [](JointOptions& o) { o.robot_sigma_mm = 0.1; },  // the robot's rotation σ left at zero
           [](JointOptions& o) { o.robot_sigma_rad = -0.001; },
           [](JointOptions& o) {
             o.robot_sigma_mm = std::nan("");
             o.robot_sigma_rad = 0.001;
           }}) {
    JointOptions bad;
    set(bad);
    const Result<JointResult> r = EstimateJoint(d.Data(), d.initial, bad);
    ASSERT_FALSE(r.has_value());
    EXPECT_EQ(r.error().code, ErrorCode::kInvalidArgument);
  }
  // One iteration from a start 5° and 20 mm off does not converge.
  Direct far = d;
  far.initial.base_T_tracker =
      far.initial.base_T_tracker * test::MakePose(test::RotationFromTenthsOfDegree(50, 0, 0), Vec3(20.0, 0.0, 0.0));
  JointOptions once;
  once.max_iterations = 1;
  const Result<JointResult> stopped = EstimateJoint(far.Data(), far.initial, once);
  ASSERT_FALSE(stopped.has_value());
  EXPECT_EQ(stopped.error().code, ErrorCode::kNotConverged);
  // The pivot held at one orientation: c − R t is known, c and t apart are not
  // (the teeth are given as tips, so they say nothing of the tip either).
  Direct fixed = d;
  for (Pose& p : fixed.pivot) {
    p = fixed.pivot.front();
  }
  const Result<JointResult> unobservable = EstimateJoint(fixed.Data(), fixed.initial, JointOptions{});
  ASSERT_FALSE(unobservable.has_value());
  EXPECT_EQ(unobservable.error().code, ErrorCode::kUnobservable);
  const std::string text = Describe(unobservable.error());
  EXPECT_TRUE(text.find("do not determine probe_p_tip") != std::string::npos ||
              text.find("do not determine tracker_p_pivot") != std::string::npos)
      << text;
  EXPECT_LT(unobservable.error().figure, kMinScaledInformation);
  EXPECT_DOUBLE_EQ(unobservable.error().threshold, kMinScaledInformation);
  // Two teeth touched at one point: the estimate is sound, the saw frame is not.
  Direct twins = d;
  twins.teeth[2] = twins.teeth[1];
  twins.initial.flange_p[2] = twins.initial.flange_p[1];
  const Result<JointResult> coincident = EstimateJoint(twins.Data(), twins.initial, JointOptions{});
  ASSERT_FALSE(coincident.has_value());
  EXPECT_EQ(coincident.error().code, ErrorCode::kCoincidentPoints);
  EXPECT_EQ(coincident.error().index, kNoIndex);
  // Values at which a residual is not finite: refused as such, not as unobservable.
  JointInitial nan_at = d.initial;
  nan_at.flange_p[0].x() = std::nan("");
  const Result<JointResult> not_finite = JointBoundAt(d.Data(), nan_at, JointOptions{});
  ASSERT_FALSE(not_finite.has_value());
  EXPECT_EQ(not_finite.error().code, ErrorCode::kNotFinite);
  EXPECT_NE(Describe(not_finite.error()).find("not finite"), std::string::npos);
  // One station, one tip per tooth and no pivot: fewer residuals than unknowns.
  Direct tiny = d;
  tiny.hand_eye.resize(1U);
  tiny.pivot.clear();
  for (std::vector<JointToothSample>& t : tiny.teeth) {
    t.resize(1U);
  }
  const Result<JointResult> few = EstimateJoint(tiny.Data(), tiny.initial, JointOptions{});
  ASSERT_FALSE(few.has_value());
  EXPECT_EQ(few.error().code, ErrorCode::kTooFewSamples);
  // Every hand-eye station at one pose, and each tooth touched from one flange
  // pose: the tooth tips alone would fix base_T_tracker, from one pose they do not.
  Direct still = d;
  for (HandEyeStation& s : still.hand_eye) {
    s = still.hand_eye.front();
  }
  for (std::vector<JointToothSample>& t : still.teeth) {
    for (JointToothSample& s : t) {
      s = t.front();
    }
  }
  const Result<JointResult> he = EstimateJoint(still.Data(), still.initial, JointOptions{});
  ASSERT_FALSE(he.has_value());
  EXPECT_EQ(he.error().code, ErrorCode::kUnobservable);
  EXPECT_NE(Describe(he.error()).find("joint estimate: the data do not determine"), std::string::npos);
}

// [utest->req~joint.pipeline~1]
TEST(JointEstimateTest, GivenACalibration_WhenChoosingTheEstimator_ThenJointByDefaultAndItsRefusalNamesTheSession) {
  Trace("req~joint.pipeline~1");
  EXPECT_EQ(CalibrationOptions{}.estimator, Estimator::kJoint);
  EXPECT_STREQ(EstimatorName(Estimator::kJoint), "joint");
  EXPECT_STREQ(EstimatorName(Estimator::kStepwise), "stepwise");
  const sim::GeneratedSession g = Generate(53U, 0.1, 0.1);
  CalibrationOptions stepwise;
  stepwise.estimator = Estimator::kStepwise;
  const InputResult<CalibrationReport> s = Calibrate(g.session, stepwise);
  ASSERT_TRUE(s.has_value());
  EXPECT_FALSE(s->joint.has_value());
  const InputResult<CalibrationReport> j = Joint(g.session);
  ASSERT_TRUE(j.has_value());
  // The report carries the joint values throughout.
  EXPECT_TRUE(PosesNear(j->joint->base_T_tracker, j->hand_eye.result.base_T_fixed, 1e-12, 1e-12));
  EXPECT_TRUE(PointsNear(j->joint->flange_p[1], j->teeth[1].result.flange_p, 1e-12));
  EXPECT_TRUE(PosesNear(j->joint->flange_T_saw, j->flange_T_saw, 1e-12, 1e-12));
  EXPECT_EQ(j->probe_tip_source, "joint");
  EXPECT_LT(j->teeth[0].result.residual_rms_mm, 1.0);
  EXPECT_GT(j->teeth[0].result.metric_mm, j->teeth[0].result.metric_eq17_printed_mm);
  // A given probe tip is held fixed (its covariance zero) and reported as given.
  Session given = g.session;
  given.probe_tip = g.truth.probe_p_tip;
  const InputResult<CalibrationReport> fixed = Joint(given);
  ASSERT_TRUE(fixed.has_value());
  EXPECT_EQ(fixed->probe_tip_source, "session");
  EXPECT_EQ(fixed->joint->covariance.probe_p_tip, Mat3::Zero());
  EXPECT_TRUE(PointsNear(g.truth.probe_p_tip, fixed->probe_tip, 0.0));
  // A refusal of the joint step names the whole session.
  CalibrationOptions bad;
  bad.refine = false;
  bad.refine_options.tracker_sigma_mm = 0.0;  // not refined, so only the joint sees it
  const InputResult<CalibrationReport> refused = Calibrate(g.session, bad);
  ASSERT_FALSE(refused.has_value());
  EXPECT_EQ(refused.error().path, "$");
  EXPECT_NE(refused.error().reason.find("joint estimate options"), std::string::npos);
}

// [utest->req~joint.covariance~1]
TEST(JointEstimateTest, GivenTheRotationManifold_WhenPerturbingAndTakingTheDifference_ThenAChildFrameRotationVector) {
  Trace("req~joint.covariance~1");
  // The covariance convention rests on q ⊞ δ = q · Exp(δ) and its inverse.
  const refine::RightQuaternionPlus m;
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1.0, 2.0, -0.5).normalized()));
  const std::array<double, 4> x = {q.x(), q.y(), q.z(), q.w()};
  const Vec3 delta(0.02, -0.3, 0.11);
  std::array<double, 4> moved{};
  ASSERT_TRUE(m.Plus(x.data(), delta.data(), moved.data()));
  const Eigen::Quaterniond expected = q * Eigen::Quaterniond(RotationExp(delta));
  EXPECT_LT(Eigen::Quaterniond(moved[3], moved[0], moved[1], moved[2]).angularDistance(expected), 1e-12);
  Vec3 back;
  ASSERT_TRUE(m.Minus(moved.data(), x.data(), back.data()));
  EXPECT_LT((back - delta).norm(), 1e-12);
  // The same rotation with the other sign of the quaternion: the same difference.
  const std::array<double, 4> flipped = {-moved[0], -moved[1], -moved[2], -moved[3]};
  ASSERT_TRUE(m.Minus(flipped.data(), x.data(), back.data()));
  EXPECT_LT((back - delta).norm(), 1e-12);
  // As Ceres uses it: the Minus Jacobian inverts the Plus Jacobian at x.
  const ceres::AutoDiffManifold<refine::RightQuaternionPlus, 4, 3> manifold;
  Eigen::Matrix<double, 4, 3, Eigen::RowMajor> plus;
  Eigen::Matrix<double, 3, 4, Eigen::RowMajor> minus;
  ASSERT_TRUE(manifold.PlusJacobian(x.data(), plus.data()));
  ASSERT_TRUE(manifold.MinusJacobian(x.data(), minus.data()));
  EXPECT_LT((minus * plus - Mat3::Identity()).norm(), 1e-12);
}

// [utest->req~joint.bound~1]
TEST(JointEstimateTest, GivenTheTruth_WhenTakingTheBound_ThenTheInformationThereUnscaledAndQuadraticInSigma) {
  Trace("req~joint.bound~1");
  const sim::GeneratedSession g = Generate(59U, 0.1, 0.1);
  const JointSamples samples = JointSamplesOf(g.session);
  const JointInitial truth = sim::JointTruth(g.truth);
  const Result<JointResult> bound = JointBoundAt(samples.data, truth, JointOptions{});
  ASSERT_TRUE(bound.has_value()) << Describe(bound.error());
  EXPECT_FALSE(bound->scaled);
  EXPECT_EQ(bound->iterations, 0);
  EXPECT_TRUE(PosesNear(g.truth.base_T_tracker, bound->base_T_tracker, 1e-9, 1e-12));  // its values are the truth
  EXPECT_TRUE(PointsNear(g.truth.flange_p[2], bound->flange_p[2], 1e-12));
  // The estimate minimises χ², so the truth fits worse; near the solution the
  // information hardly changes, so the estimate's unscaled covariance is close.
  const InputResult<CalibrationReport> estimate = Joint(g.session);
  ASSERT_TRUE(estimate.has_value());
  const JointResult& j = *estimate->joint;
  ASSERT_FALSE(j.scaled);
  EXPECT_GT(bound->chi2, j.chi2);
  for (std::size_t k = 0U; k < 3U; ++k) {
    EXPECT_LT(Relative(j.covariance.flange_p[k], bound->covariance.flange_p[k]), 0.02) << k;
  }
  // Twice the σ: four times the covariance, a quarter of the χ².
  JointOptions twice;
  twice.tracker_sigma_mm = 0.2;
  twice.tracker_sigma_rad = ToRadians(0.2);
  twice.tip_sigma_mm = 2.0 * kDefaultTipSigmaMm;
  const Result<JointResult> wide = JointBoundAt(samples.data, truth, twice);
  ASSERT_TRUE(wide.has_value());
  EXPECT_LT(Relative(wide->covariance.flange_p[0], 4.0 * bound->covariance.flange_p[0]), 1e-9);
  EXPECT_LT(Relative(wide->covariance.flange_T_saw, 4.0 * bound->covariance.flange_T_saw), 1e-6);
  EXPECT_NEAR(wide->chi2, 0.25 * bound->chi2, 1e-9 * bound->chi2);
}

// [utest->req~statistics.chi-square~1]
TEST(StatisticsTest, GivenKnownQuantiles_WhenTakingTheChiSquareTail_ThenTheirLevels) {
  Trace("req~statistics.chi-square~1");
  // Quantiles from the χ² tables: (x, dof) with P(χ² ≥ x) = p.
  struct Case {
    double x;
    double dof;
    double p;
  };
  for (const Case& c :
       {Case{3.841458820694124, 1.0, 0.05}, Case{5.991464547107979, 2.0, 0.05}, Case{kChiSquare95Dof3, 3.0, 0.05},
        Case{kChiSquare95Dof6, 6.0, 0.05}, Case{6.634896601021214, 1.0, 0.01}, Case{23.209251158954356, 10.0, 0.01},
        Case{0.554298076728276, 5.0, 0.99}, Case{124.34211340400407, 100.0, 0.05}, Case{2.0, 2.0, std::exp(-1.0)}}) {
    EXPECT_NEAR(ChiSquareUpperTail(c.x, c.dof), c.p, 1e-6 * std::max(c.p, 1e-3)) << c.x << " " << c.dof;
  }
  EXPECT_NEAR(ChiSquareUpperTail(500.0, 500.0), 0.4916, 1e-3);  // Wilson–Hilferty: 0.4916
  EXPECT_LT(ChiSquareUpperTail(2000.0, 500.0), 1e-100);
  EXPECT_EQ(ChiSquareUpperTail(0.0, 3.0), 1.0);
  EXPECT_EQ(ChiSquareUpperTail(-1.0, 3.0), 1.0);
  EXPECT_TRUE(std::isnan(ChiSquareUpperTail(1.0, 0.0)));
  EXPECT_TRUE(std::isnan(ChiSquareUpperTail(std::nan(""), 3.0)));
  EXPECT_TRUE(std::isnan(ChiSquareUpperTail(1.0, std::numeric_limits<double>::infinity())));
  // Radii of the 95 % regions bound the largest axis.
  EXPECT_NEAR(Radius95(Mat3(Eigen::Vector3d(1.0, 4.0, 0.25).asDiagonal())), 2.0 * std::sqrt(kChiSquare95Dof3), 1e-12);
  EXPECT_NEAR(Radius95(Eigen::Matrix2d(Eigen::Vector2d(0.01, 0.04).asDiagonal())), 0.2 * std::sqrt(kChiSquare95Dof2),
              1e-12);
}

}  // namespace
}  // namespace sawcal
