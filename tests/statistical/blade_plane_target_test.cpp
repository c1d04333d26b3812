// The blade-normal target of the recommended layout (issue 14), over hundreds of
// seeded sessions (Release-only: the layout experiment's code, at its scale).
#include <cstdio>
#include <vector>

#include "sawcal/sim/layout_experiment.hpp"
#include "support/test_support.hpp"

namespace sawcal {
namespace {

using test::Trace;

/// The layout the README recommends: 3 teeth and 6 fixed face points, 15 stations each.
constexpr const char* kRecommended = "3 teeth + 6 face";

// [utest->req~blade-plane.target~1]
TEST(BladePlaneTargetTest, GivenTheRecommendedLayout_WhenEstimatingJointly_ThenTheNormalUnderAThirdOfADegreeAndHonest) {
  Trace("req~blade-plane.target~1");
  sim::LayoutOptions options;
  options.sessions = 1000U;
  options.sigmas = {0.1};
  options.seed = 40400U;
  options.layouts = {"3 teeth", kRecommended};
  const std::vector<sim::LayoutRow> rows = sim::RunLayout(options);
  ASSERT_EQ(rows.size(), 2U);
  const sim::LayoutRow& three = rows[0];
  const sim::LayoutRow& recommended = rows[1];
  ASSERT_EQ(recommended.layout, kRecommended);
  std::printf("%s", sim::LayoutTable(rows).c_str());
  EXPECT_EQ(recommended.failures, 0U);
  EXPECT_LE(recommended.normal_rms_deg, 0.30);
  EXPECT_LE(recommended.normal_rms_deg, 1.05 * recommended.normal_bound_deg);
  // 95 % ± 1.4 % (two binomial standard deviations at 1000 sessions), inside 93–97 %.
  EXPECT_GE(recommended.normal_inside_95, 0.93);
  EXPECT_LE(recommended.normal_inside_95, 0.97);
  // The TCP no worse than with three teeth alone (the same seeds and hand-eye, pivot and tooth data).
  EXPECT_LE(recommended.tcp_rms_mm, 1.05 * three.tcp_rms_mm);
}

}  // namespace
}  // namespace sawcal
