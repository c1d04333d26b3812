// The joint estimate's uncertainty checked by coverage over hundreds of seeded
// sessions with known truth (docs/joint-estimate.md, "How to check an
// uncertainty"). Release-only: a few seconds optimised, minutes instrumented.
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "sawcal/calibration.hpp"
#include "sawcal/sim/efficiency.hpp"
#include "sawcal/sim/experiment.hpp"
#include "sawcal/sim/session_generator.hpp"
#include "sawcal/statistics.hpp"
#include "support/test_support.hpp"

namespace sawcal {
namespace {

using test::Trace;

struct Coverage {
  int points{0};
  int points_inside{0};
  double points_mahalanobis{0.0};
  double points_error2{0.0};
  double points_predicted2{0.0};
  int normals{0};
  int normals_inside{0};
  double normals_mahalanobis{0.0};
  double normals_error2{0.0};
  double normals_predicted2{0.0};
  double variance_factor{0.0};
  int scaled{0};
};

/// `sessions` sessions from `first_seed`, the data's noise `data_scale` × the
/// model's 0.1 mm / 0.1° (the estimate always assumes the model).
Coverage Simulate(int sessions, std::uint64_t first_seed, double data_scale, bool tip_in_tracker = false,
                  const CalibrationOptions& options = CalibrationOptions{}, double robot_sigma_mm = 0.0,
                  double robot_sigma_rad = 0.0) {
  Coverage c;
  for (int s = 0; s < sessions; ++s) {
    sim::GeneratorOptions o;
    o.seed = first_seed + static_cast<std::uint64_t>(s);
    o.noise.tracker_sigma_mm = 0.1 * data_scale;
    o.noise.tracker_sigma_rad = ToRadians(0.1 * data_scale);
    o.tooth_tip_in_tracker = tip_in_tracker;
    o.noise.robot_sigma_mm = robot_sigma_mm;
    o.noise.robot_sigma_rad = robot_sigma_rad;
    const sim::GeneratedSession g = sim::GenerateSession(o);
    const InputResult<CalibrationReport> r = Calibrate(g.session, options);
    EXPECT_TRUE(r.has_value()) << o.seed << ": " << r.error().reason;
    if (!r) {
      continue;
    }
    // The report's values are the estimator's; the covariance is the joint's or the stepwise propagation's.
    const bool joint = (options.estimator == Estimator::kJoint);
    EXPECT_EQ(r->joint.has_value(), joint);
    EXPECT_EQ(r->stepwise_uncertainty.has_value(), !joint);
    const JointCovariance& cov = joint ? r->joint->covariance : r->stepwise_uncertainty->covariance;
    for (std::size_t k = 0U; k < 3U; ++k) {
      const Vec3 e = r->teeth[k].result.flange_p - g.truth.flange_p[k];
      const double m2 = e.dot(cov.flange_p[k].ldlt().solve(e));
      ++c.points;
      c.points_inside += (m2 <= kChiSquare95Dof3) ? 1 : 0;
      c.points_mahalanobis += m2;
      c.points_error2 += e.squaredNorm();
      c.points_predicted2 += cov.flange_p[k].trace();
    }
    const Vec3 tilt = RotationLog(g.truth.flange_T_saw.linear().transpose() * r->flange_T_saw.linear());
    const Eigen::Vector2d t(tilt.x(), tilt.z());
    const double n2 = t.dot(cov.blade_normal.ldlt().solve(t));
    ++c.normals;
    c.normals_inside += (n2 <= kChiSquare95Dof2) ? 1 : 0;
    c.normals_mahalanobis += n2;
    c.normals_error2 += t.squaredNorm();
    c.normals_predicted2 += cov.blade_normal.trace();
    c.variance_factor += joint ? r->joint->variance_factor : r->stepwise_uncertainty->variance_factor;
    c.scaled += (joint ? r->joint->scaled : r->stepwise_uncertainty->scaled) ? 1 : 0;
  }
  return c;
}

void Print(const char* name, const Coverage& c, int sessions) {
  std::printf(
      "%s: points %.3f inside (mean m2 %.3f), RMS error %.4f mm vs predicted %.4f; normal %.3f inside (mean m2 "
      "%.3f), RMS %.3f deg vs predicted %.3f; variance factor %.3f; scaled %d of %d\n",
      name, static_cast<double>(c.points_inside) / c.points, c.points_mahalanobis / c.points,
      std::sqrt(c.points_error2 / c.points), std::sqrt(c.points_predicted2 / c.points),
      static_cast<double>(c.normals_inside) / c.normals, c.normals_mahalanobis / c.normals,
      ToDegrees(std::sqrt(c.normals_error2 / c.normals)), ToDegrees(std::sqrt(c.normals_predicted2 / c.normals)),
      c.variance_factor / sessions, c.scaled, sessions);
}

void ExpectCoverage(const Coverage& c) {
  const double points = static_cast<double>(c.points_inside) / c.points;
  const double normals = static_cast<double>(c.normals_inside) / c.normals;
  EXPECT_GE(points, 0.93);
  EXPECT_LE(points, 0.97);
  EXPECT_GE(normals, 0.93);
  EXPECT_LE(normals, 0.97);
}

// [utest->req~joint.coverage~1]
TEST(JointCoverageTest, GivenFiveHundredSessionsAtTheModelsNoise_WhenEstimatingJointly_ThenTheTruthIsInsideTheRegions) {
  Trace("req~joint.coverage~1");
  const int sessions = 500;
  const Coverage c = Simulate(sessions, 10000U, 1.0);
  Print("noise 1x", c, sessions);
  ExpectCoverage(c);
  EXPECT_NEAR(c.points_mahalanobis / c.points, 3.0, 0.3);
  EXPECT_NEAR(c.normals_mahalanobis / c.normals, 2.0, 0.2);
  EXPECT_NEAR(std::sqrt(c.points_error2 / c.points_predicted2), 1.0, 0.1);
  EXPECT_NEAR(std::sqrt(c.normals_error2 / c.normals_predicted2), 1.0, 0.1);
  EXPECT_NEAR(c.variance_factor / sessions, 1.0, 0.05);
}

// [utest->req~joint.coverage~1]
TEST(JointCoverageTest,
     GivenDataTwiceAndHalfAsNoisyAsTheModel_WhenEstimatingJointly_ThenTheVarianceFactorFindsItAndScales) {
  Trace("req~joint.coverage~1");
  const int sessions = 200;
  const Coverage twice = Simulate(sessions, 20000U, 2.0);
  Print("noise 2x", twice, sessions);
  EXPECT_NEAR(twice.variance_factor / sessions, 4.0, 0.4);
  EXPECT_EQ(twice.scaled, sessions);
  ExpectCoverage(twice);
  // Quieter data are found too, but never shrink the stated uncertainty: the
  // model's covariance stays, conservative (four times the data's).
  const Coverage half = Simulate(sessions, 30000U, 0.5);
  Print("noise 0.5x", half, sessions);
  EXPECT_NEAR(half.variance_factor / sessions, 0.25, 0.025);
  EXPECT_EQ(half.scaled, 0);
  EXPECT_GE(static_cast<double>(half.points_inside) / half.points, 0.99);
  EXPECT_GE(static_cast<double>(half.normals_inside) / half.normals, 0.99);
}

// [utest->req~joint.coverage~1]
TEST(JointCoverageTest, GivenToothSamplesAsTipsInTheTracker_WhenEstimatingJointly_ThenTheIsotropicTipModelStillCovers) {
  Trace("req~joint.coverage~1");
  // The tip's real scatter is anisotropic (0.1 mm along the probe, 0.28 mm
  // across); the model's isotropic 0.25 mm is an approximation, so the check
  // is that the regions are not too small.
  const int sessions = 300;
  const Coverage tips = Simulate(sessions, 40000U, 1.0, true);
  Print("tips in tracker", tips, sessions);
  EXPECT_GE(static_cast<double>(tips.points_inside) / tips.points, 0.93);
  EXPECT_GE(static_cast<double>(tips.normals_inside) / tips.normals, 0.93);
  EXPECT_NEAR(tips.variance_factor / sessions, 1.0, 0.1);
}

// [utest->req~joint.robot-noise~1]
TEST(JointCoverageTest, GivenANoisyRobot_WhenTheJointEstimateModelsIt_ThenTheRegionsCoverAndWithoutItTheyDoNot) {
  Trace("req~joint.robot-noise~1");
  const int sessions = 200;
  const double mm = 0.1;
  const double rad = ToRadians(0.05);
  CalibrationOptions modelled;
  modelled.robot_sigma_mm = mm;
  modelled.robot_sigma_rad = rad;
  const Coverage with = Simulate(sessions, 70000U, 1.0, false, modelled, mm, rad);
  Print("robot noise modelled", with, sessions);
  ExpectCoverage(with);
  EXPECT_NEAR(with.variance_factor / sessions, 1.0, 0.1);
  EXPECT_NEAR(std::sqrt(with.points_error2 / with.points_predicted2), 1.0, 0.1);
  // The same data with the robot taken as exact: the fit sees noise it cannot place.
  const Coverage without = Simulate(sessions, 70000U, 1.0, false, CalibrationOptions{}, mm, rad);
  Print("robot noise ignored", without, sessions);
  EXPECT_GT(without.variance_factor / sessions, 1.15);
}

// [utest->req~stepwise.coverage~1]
TEST(StepwiseCoverageTest, GivenSessionsAtTheModelsNoise_WhenEstimatingStepwise_ThenItsPropagatedRegionsCoverTheTruth) {
  Trace("req~stepwise.coverage~1");
  const int sessions = 300;
  for (const ToothMethod method : {ToothMethod::kDirect, ToothMethod::kElimination}) {
    CalibrationOptions options;
    options.estimator = Estimator::kStepwise;
    options.tspp = method;
    const Coverage c = Simulate(sessions, 50000U, 1.0, false, options);
    Print(method == ToothMethod::kDirect ? "stepwise direct" : "stepwise elimination", c, sessions);
    ExpectCoverage(c);
    EXPECT_NEAR(std::sqrt(c.points_error2 / c.points_predicted2), 1.0, 0.1);
    EXPECT_NEAR(std::sqrt(c.normals_error2 / c.normals_predicted2), 1.0, 0.1);
    EXPECT_NEAR(c.variance_factor / sessions, 1.0, 0.1);
  }
  // Twice the model's noise: the summed χ² finds it and the scaled regions still cover.
  // (Direct: elimination at 2x puts the teeth so far off that some sessions'
  // points are refused as collinear, rightly.)
  CalibrationOptions options;
  options.estimator = Estimator::kStepwise;
  options.tspp = ToothMethod::kDirect;
  const Coverage twice = Simulate(200, 60000U, 2.0, false, options);
  Print("stepwise direct, noise 2x", twice, 200);
  EXPECT_NEAR(twice.variance_factor / 200, 4.0, 0.4);
  ExpectCoverage(twice);
}

// [utest->req~joint.efficiency~1]
TEST(JointEfficiencyTest, GivenFiveHundredSessions_WhenComparingWithTheBound_ThenTheJointEstimateReachesIt) {
  Trace("req~joint.efficiency~1");
  sim::EfficiencyOptions o;
  o.sessions = 500U;
  o.seed = 2026U;
  const std::vector<sim::EfficiencyRow> rows = sim::RunEfficiency(o);
  std::printf("%s", sim::EfficiencyTable(rows).c_str());
  ASSERT_EQ(rows.size(), 4U);
  const sim::EfficiencyRow& joint = rows[1];
  ASSERT_EQ(joint.estimator, "joint");
  EXPECT_EQ(joint.failures, 0U);
  EXPECT_LE(joint.point_rms_mm, 1.05 * joint.point_bound_mm);
  EXPECT_LE(joint.normal_rms_deg, 1.05 * joint.normal_bound_deg);
  // Unbiased estimates cannot beat the bound by much (sampling spread only).
  EXPECT_GE(joint.point_rms_mm, 0.9 * joint.point_bound_mm);
  // The joint estimate is at least as good as either stepwise tooth method.
  for (std::size_t i = 2U; i < 4U; ++i) {
    EXPECT_LE(joint.point_rms_mm, rows[i].point_rms_mm) << rows[i].estimator;
    EXPECT_LE(joint.normal_rms_deg, rows[i].normal_rms_deg) << rows[i].estimator;
  }
}

/// Smallest mean tooth error and blade-normal error of the stepwise rows, and
/// the joint rows' largest.
struct MethodComparison {
  double best_stepwise_mm{1e9};
  double best_stepwise_deg{1e9};
  double joint_mm{0.0};
  double joint_deg{0.0};
  std::size_t joint_rows{0U};
};

MethodComparison Compare(const sim::ExperimentResult& r) {
  MethodComparison c;
  for (const sim::Row& row : r.rows) {
    EXPECT_EQ(row.failures, 0U);
    if (row.config.joint) {
      ++c.joint_rows;
      c.joint_mm = std::max(c.joint_mm, row.tooth_error_mm.mean);
      c.joint_deg = std::max(c.joint_deg, row.normal_error_deg.mean);
    } else {
      c.best_stepwise_mm = std::min(c.best_stepwise_mm, row.tooth_error_mm.mean);
      c.best_stepwise_deg = std::min(c.best_stepwise_deg, row.normal_error_deg.mean);
    }
  }
  std::printf("joint %.4f mm / %.3f deg, best stepwise %.4f mm / %.3f deg\n", c.joint_mm, c.joint_deg,
              c.best_stepwise_mm, c.best_stepwise_deg);
  return c;
}

// [utest->req~sim.experiment-joint~1]
TEST(JointMethodComparisonTest, GivenTheTable2Regimes_WhenComparingOverAHundredTrials_ThenTheJointEstimateWins) {
  Trace("req~sim.experiment-joint~1");
  sim::ExperimentOptions paper;
  paper.trials = 100U;
  const MethodComparison p = Compare(sim::RunExperiment(sim::Experiment::kTable2, paper));
  EXPECT_EQ(p.joint_rows, 6U);
  // The paper's noise is not the joint's pose model (it perturbs rotation
  // vectors), so only parity is claimed there.
  EXPECT_LE(p.joint_mm, 1.02 * p.best_stepwise_mm);
  // The realistic tracker (on-manifold 0.1 mm / 0.1 deg, the joint's model),
  // the stations of a tooth turning freely and within 45 deg.
  for (const double tilt_deg : {180.0, 45.0}) {
    sim::ExperimentOptions realistic;
    realistic.trials = 100U;
    realistic.noise.kind = sim::NoiseKind::kManifold;
    realistic.noise.manifold.tracker_sigma_mm = 0.1;
    realistic.noise.manifold.tracker_sigma_rad = ToRadians(0.1);
    realistic.world.tooth_tilt_max_rad = ToRadians(tilt_deg);
    const MethodComparison m = Compare(sim::RunExperiment(sim::Experiment::kTable2, realistic));
    EXPECT_LT(m.joint_mm, 0.8 * m.best_stepwise_mm) << tilt_deg;
    EXPECT_LT(m.joint_deg, 0.8 * m.best_stepwise_deg) << tilt_deg;
  }
}

}  // namespace
}  // namespace sawcal
