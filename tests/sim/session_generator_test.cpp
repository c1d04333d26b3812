// Tests of the synthetic session generator and its noise model.
#include <cmath>

#include "sawcal/sim/session_generator.hpp"
#include "sawcal/saw_frame.hpp"
#include "support/test_support.hpp"

namespace sawcal {
namespace {

using test::PosesNear;
using test::Trace;

// [utest->req~sim.session-generator~1]
TEST(SessionGeneratorTest, GivenSameSeed_WhenGenerating_ThenIdenticalAndOtherSeedDiffers) {
  Trace("req~sim.session-generator~1");
  sim::GeneratorOptions o;
  o.seed = 77U;
  o.noise.tracker_sigma_mm = 0.1;
  const sim::GeneratedSession a = sim::GenerateSession(o);
  const sim::GeneratedSession b = sim::GenerateSession(o);
  o.seed = 78U;
  const sim::GeneratedSession c = sim::GenerateSession(o);
  EXPECT_TRUE(a.truth.base_T_tracker.matrix() == b.truth.base_T_tracker.matrix());
  EXPECT_TRUE((*a.session.hand_eye)[5].tracker_T_marker.matrix() == (*b.session.hand_eye)[5].tracker_T_marker.matrix());
  EXPECT_FALSE(a.truth.base_T_tracker.matrix() == c.truth.base_T_tracker.matrix());
}

// [utest->req~sim.session-generator~1]
TEST(SessionGeneratorTest, GivenNoiseFreeWorld_WhenGenerating_ThenMeasurementsObeyTheModel) {
  Trace("req~sim.session-generator~1");
  sim::GeneratorOptions o;
  o.seed = 5U;
  const sim::GeneratedSession g = sim::GenerateSession(o);
  const Pose tracker_T_base = g.truth.base_T_tracker.inverse(Eigen::Isometry);
  ASSERT_EQ(g.session.hand_eye->size(), o.hand_eye_stations);
  for (const HandEyeStation& s : *g.session.hand_eye) {
    EXPECT_TRUE(PosesNear(tracker_T_base * s.base_T_flange * g.truth.flange_T_marker, s.tracker_T_marker, 1e-9, 1e-12));
    EXPECT_TRUE(ValidatePose(s.tracker_T_marker.matrix()).has_value());
  }
  for (const Pose& p : *g.session.pivot) {
    EXPECT_LT((p * g.truth.probe_p_tip - g.truth.tracker_p_pivot).norm(), 1e-9);
  }
  for (std::size_t k = 0; k < 3; ++k) {
    for (const RecordedToothSample& s : (*g.session.teeth)[k]) {
      const Vec3 tip = *s.tracker_T_probe * g.truth.probe_p_tip;
      EXPECT_LT((g.truth.base_T_tracker * tip - s.base_T_flange * g.truth.flange_p[k]).norm(), 1e-9);
    }
  }
  // Saw points 4–10 mm apart, and the method's frame rebuilds the true saw frame.
  const Result<Pose> frame = SawFrameFromPoints(g.truth.flange_p[0], g.truth.flange_p[1], g.truth.flange_p[2]);
  ASSERT_TRUE(frame.has_value());
  EXPECT_TRUE(PosesNear(g.truth.flange_T_saw, *frame, 1e-9, 1e-9));
  const double span = (g.truth.flange_p[1] - g.truth.flange_p[2]).norm();
  EXPECT_GE(span, 4.0);
  EXPECT_LE(span, 10.0);
}

// [utest->req~sim.noise-model~1]
TEST(SessionGeneratorTest, GivenSigmas_WhenPerturbing_ThenSampleStatisticsMatch) {
  Trace("req~sim.noise-model~1");
  sim::Random rng(123U);
  const Pose base = test::MakePose(test::RotationFromTenthsOfDegree(100, 200, 300), Vec3(1.0, 2.0, 3.0));
  const int n = 20000;
  const double sigma_rad = 0.002;
  const double sigma_mm = 0.3;
  Vec3 mean = Vec3::Zero();
  double sum_sq_t = 0.0;
  double sum_sq_r = 0.0;
  for (int i = 0; i < n; ++i) {
    const Pose p = sim::Perturb(base, sigma_rad, sigma_mm, rng);
    const Vec3 local_t = base.linear().transpose() * (p.translation() - base.translation());
    mean += local_t;
    sum_sq_t += local_t.squaredNorm();
    sum_sq_r += RotationLog(base.linear().transpose() * p.linear()).squaredNorm();
  }
  mean /= n;
  // Per-axis σ: E|ε|² = 3σ². Standard error of the variance estimate at n = 20000 is under 1 %.
  EXPECT_LT(mean.norm(), 4.0 * sigma_mm / std::sqrt(static_cast<double>(n)) * std::sqrt(3.0));
  EXPECT_NEAR(std::sqrt(sum_sq_t / (3.0 * n)), sigma_mm, 0.03 * sigma_mm);
  EXPECT_NEAR(std::sqrt(sum_sq_r / (3.0 * n)), sigma_rad, 0.03 * sigma_rad);
  // Uniform numbers stay in range.
  for (int i = 0; i < 1000; ++i) {
    const double u = rng.Uniform(-2.0, 3.0);
    EXPECT_GE(u, -2.0);
    EXPECT_LT(u, 3.0);
  }
}

}  // namespace
}  // namespace sawcal
