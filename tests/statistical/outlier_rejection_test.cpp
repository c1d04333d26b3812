// The outlier rejection's claim over hundreds of seeded sessions (README,
// "Outlier rejection"): at 1, 2 and 5 % gross errors of each kind, at least 95 %
// of the planted samples found, at most 1 % of sound samples rejected, and the
// tooth points' RMS error within 1.2x that of the same sessions without the
// gross errors. Release-only: about a minute optimised.
#include <vector>

#include <gtest/gtest.h>

#include "sawcal/sim/outlier_experiment.hpp"
#include "sawcal/sim/session_generator.hpp"
#include "support/test_support.hpp"

namespace sawcal {
namespace {

void ExpectClaim(Estimator estimator, std::size_t sessions) {
  sim::OutlierExperimentOptions o;
  o.sessions = sessions;
  o.seed = 2026U;
  o.estimator = estimator;
  const std::vector<sim::OutlierRow> rows = sim::RunOutlierExperiment(o);
  ASSERT_EQ(rows.size(), 13U);
  for (const sim::OutlierRow& r : rows) {
    const std::string what = r.kind + " at " + std::to_string(r.fraction) + " (" + EstimatorName(estimator) + ")";
    EXPECT_GE(r.sessions, sessions - 2U) << what;  // refusals: teeth already near-collinear in a sound session
    EXPECT_LE(static_cast<double>(r.false_rejections), 0.01 * static_cast<double>(r.sound)) << what;
    EXPECT_LE(r.tooth_error_ratio, 1.2) << what;
    if (r.planted > 0U) {
      EXPECT_GE(static_cast<double>(r.found), 0.95 * static_cast<double>(r.planted)) << what;
    }
  }
}

TEST(OutlierRejectionStatisticalTest,
     GivenHundredsOfSessionsWithPlantedGrossErrors_WhenTheJointEstimateRejects_ThenTheClaimHolds) {
  // [utest->req~outlier.reject~1] [utest->req~outlier.experiment~1]
  test::Trace("req~outlier.reject~1,req~outlier.experiment~1");
  ExpectClaim(Estimator::kJoint, 200U);
}

TEST(OutlierRejectionStatisticalTest,
     GivenHundredsOfSessionsWithPlantedGrossErrors_WhenTheStepwiseEstimateRejects_ThenTheClaimHolds) {
  // [utest->req~outlier.reject~1] [utest->req~outlier.experiment~1]
  test::Trace("req~outlier.reject~1,req~outlier.experiment~1");
  ExpectClaim(Estimator::kStepwise, 200U);
}

}  // namespace
}  // namespace sawcal
