// The blade-normal target of the recommended layout (issue 14), over hundreds of
// seeded sessions (Release-only: the layout experiment's code, at its scale).
#include <cstddef>
#include <cstdio>
#include <vector>

#include "sawcal/calibration.hpp"
#include "sawcal/sim/layout_experiment.hpp"
#include "sawcal/sim/session_generator.hpp"
#include "support/planted_face.hpp"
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

// [utest->req~blade-plane.outliers~1]
TEST(BladePlaneOutlierStatisticalTest,
     GivenTwoHundredSessionsOfTheRecommendedLayout_WhenOnePointIsOffTheFace_ThenItIsFoundAndSoundOnesKept) {
  Trace("req~blade-plane.outliers~1");
  constexpr std::size_t kSessions = 200U;
  CalibrationOptions options;
  options.estimator = Estimator::kJoint;
  std::size_t sound_rejected = 0U;  // face points rejected from sound sessions
  std::size_t found = 0U;           // planted points rejected
  std::size_t wrong = 0U;           // other face points rejected from planted sessions
  for (std::size_t i = 0U; i < kSessions; ++i) {
    sim::GeneratorOptions o;
    o.seed = 41000U + i;
    o.noise.tracker_sigma_mm = 0.1;
    o.noise.tracker_sigma_rad = ToRadians(0.1);
    o.face_points = 6U;
    o.face_stations = 15U;
    const sim::GeneratedSession g = sim::GenerateSession(o);
    const InputResult<CalibrationReport> sound = Calibrate(g.session, options);
    ASSERT_TRUE(sound.has_value()) << i << ": " << sound.error().reason;
    sound_rejected += sound->outliers.RejectedIn(SampleSection::kBladeFace);
    const std::size_t m = i % 6U;
    const InputResult<CalibrationReport> planted = Calibrate(test::WithFacePointOff(g, m, 1.0), options);
    ASSERT_TRUE(planted.has_value()) << i << ": " << planted.error().reason;
    for (const Rejection& r : planted->outliers.rejected) {
      if (r.section == SampleSection::kBladeFace) {
        ++((r.index == m) ? found : wrong);
      }
    }
  }
  std::printf("face points rejected: %zu of %zu sound sessions; planted 1 mm off: %zu of %zu found, %zu others\n",
              sound_rejected, kSessions, found, kSessions, wrong);
  // The family-wise level is 0.01 per session over all its samples: at most
  // about 2 sound sessions in 200 lose any sample, the face's share fewer.
  EXPECT_LE(sound_rejected, 3U);
  EXPECT_GE(found, kSessions - 2U);
  EXPECT_LE(wrong, 3U);
}

}  // namespace
}  // namespace sawcal
