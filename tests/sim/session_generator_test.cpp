// Tests of the synthetic session generator and its noise model.
#include <array>
#include <cmath>
#include <cstddef>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "sawcal/saw_frame.hpp"
#include "sawcal/sim/session_generator.hpp"
#include "support/test_support.hpp"

namespace sawcal {
namespace {

using test::PointsNear;
using test::PosesNear;
using test::Trace;

// The touched point of a station in the flange frame, through the true
// base_T_tracker and probe tip: base_T_flange⁻¹ · base_T_tracker · tracker_p_tip.
Vec3 StationFlangePoint(const RecordedToothSample& s, const sim::WorldTruth& truth) {
  const Vec3 tracker_p = s.tracker_T_probe ? Vec3(*s.tracker_T_probe * truth.probe_p_tip) : *s.tracker_p_tip;
  return s.base_T_flange.inverse(Eigen::Isometry) * (truth.base_T_tracker * tracker_p);
}

bool SameSamples(const std::vector<RecordedToothSample>& a, const std::vector<RecordedToothSample>& b) {
  if (a.size() != b.size()) {
    return false;
  }
  for (std::size_t i = 0U; i < a.size(); ++i) {
    if (!(a[i].base_T_flange.matrix() == b[i].base_T_flange.matrix()) ||
        a[i].tracker_T_probe.has_value() != b[i].tracker_T_probe.has_value() ||
        a[i].tracker_p_tip.has_value() != b[i].tracker_p_tip.has_value()) {
      return false;
    }
    if (a[i].tracker_T_probe && !(a[i].tracker_T_probe->matrix() == b[i].tracker_T_probe->matrix())) {
      return false;
    }
    if (a[i].tracker_p_tip && !(*a[i].tracker_p_tip == *b[i].tracker_p_tip)) {
      return false;
    }
  }
  return true;
}

// Hand–eye, pivot, probe tip, p1–p3 and the truth of the world and p1–p3, bit for bit.
::testing::AssertionResult SameBaseSession(const sim::GeneratedSession& a, const sim::GeneratedSession& b) {
  const std::vector<HandEyeStation>& ha = *a.session.hand_eye;
  const std::vector<HandEyeStation>& hb = *b.session.hand_eye;
  if (ha.size() != hb.size()) {
    return ::testing::AssertionFailure() << "hand_eye sizes differ";
  }
  for (std::size_t i = 0U; i < ha.size(); ++i) {
    if (!(ha[i].base_T_flange.matrix() == hb[i].base_T_flange.matrix()) ||
        !(ha[i].tracker_T_marker.matrix() == hb[i].tracker_T_marker.matrix())) {
      return ::testing::AssertionFailure() << "hand_eye[" << i << "] differs";
    }
  }
  if (a.session.pivot.has_value() != b.session.pivot.has_value() ||
      a.session.probe_tip.has_value() != b.session.probe_tip.has_value()) {
    return ::testing::AssertionFailure() << "pivot or probe_tip present in one only";
  }
  if (a.session.pivot) {
    if (a.session.pivot->size() != b.session.pivot->size()) {
      return ::testing::AssertionFailure() << "pivot sizes differ";
    }
    for (std::size_t i = 0U; i < a.session.pivot->size(); ++i) {
      if (!((*a.session.pivot)[i].matrix() == (*b.session.pivot)[i].matrix())) {
        return ::testing::AssertionFailure() << "pivot[" << i << "] differs";
      }
    }
  }
  for (std::size_t k = 0U; k < 3U; ++k) {
    if (!SameSamples((*a.session.teeth)[k], (*b.session.teeth)[k])) {
      return ::testing::AssertionFailure() << "teeth p" << (k + 1U) << " differ";
    }
    if (!(a.truth.flange_p[k] == b.truth.flange_p[k])) {
      return ::testing::AssertionFailure() << "truth p" << (k + 1U) << " differs";
    }
  }
  if (!(a.truth.base_T_tracker.matrix() == b.truth.base_T_tracker.matrix()) ||
      !(a.truth.flange_T_marker.matrix() == b.truth.flange_T_marker.matrix()) ||
      !(a.truth.flange_T_saw.matrix() == b.truth.flange_T_saw.matrix()) ||
      !(a.truth.probe_p_tip == b.truth.probe_p_tip) || !(a.truth.tracker_p_pivot == b.truth.tracker_p_pivot)) {
    return ::testing::AssertionFailure() << "world truth differs";
  }
  return ::testing::AssertionSuccess();
}

// The first three rows of a pose equal `rows` (row-major 3×4) within 1e-9.
void ExpectRows(const Pose& pose, const std::array<double, 12>& rows) {
  for (Eigen::Index i = 0; i < 3; ++i) {
    for (Eigen::Index j = 0; j < 4; ++j) {
      EXPECT_NEAR(pose.matrix()(i, j), rows[static_cast<std::size_t>(i * 4 + j)], 1e-9) << "(" << i << ", " << j << ")";
    }
  }
}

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

// [utest->req~sim.session-generator~1]
TEST(SessionGeneratorTest, GivenExtraTeethAndFacePoints_WhenGenerating_ThenSessionHoldsThemWithTheirStationCounts) {
  Trace("req~sim.session-generator~1");
  sim::GeneratorOptions o;
  o.seed = 11U;
  o.tooth_stations = 7U;
  o.extra_teeth = 2U;
  o.face_points = 3U;
  o.face_stations = 4U;
  const sim::GeneratedSession g = sim::GenerateSession(o);
  ASSERT_EQ(g.session.extra_teeth.size(), 2U);
  for (const PointStations& t : g.session.extra_teeth) {
    EXPECT_EQ(t.size(), 7U);
  }
  ASSERT_TRUE(g.session.blade_face.has_value());
  ASSERT_EQ(g.session.blade_face->points.size(), 3U);
  for (const PointStations& p : g.session.blade_face->points) {
    EXPECT_EQ(p.size(), 4U);
  }
  ASSERT_TRUE(g.session.blade_face->offset_mm.has_value());
  EXPECT_EQ(*g.session.blade_face->offset_mm, 0.6);
  EXPECT_EQ(g.truth.extra_teeth_p.size(), 2U);
  EXPECT_EQ(g.truth.face_p.size(), 3U);
  EXPECT_EQ(g.truth.face_offset_mm, 0.6);
  for (std::size_t k = 0U; k < 3U; ++k) {
    EXPECT_EQ((*g.session.teeth)[k].size(), 7U);
  }
  // Single touches: one station per face point, each point its own.
  o.face_stations = 1U;
  const sim::GeneratedSession touches = sim::GenerateSession(o);
  ASSERT_TRUE(touches.session.blade_face.has_value());
  ASSERT_EQ(touches.session.blade_face->points.size(), 3U);
  for (const PointStations& p : touches.session.blade_face->points) {
    EXPECT_EQ(p.size(), 1U);
  }
  EXPECT_GT((touches.truth.face_p[0] - touches.truth.face_p[1]).norm(), 1e-3);
  EXPECT_GT((touches.truth.face_p[1] - touches.truth.face_p[2]).norm(), 1e-3);
}

// [utest->req~sim.session-generator~1]
TEST(SessionGeneratorTest, GivenNoiseFreeWorld_WhenGeneratingExtraPoints_ThenTheyLieOnTheBladeAndStationsGiveThem) {
  Trace("req~sim.session-generator~1");
  for (const bool tip_in_tracker : {false, true}) {
    SCOPED_TRACE(tip_in_tracker ? "tracker_p_tip" : "tracker_T_probe");
    sim::GeneratorOptions o;
    o.seed = 21U;
    o.tooth_stations = 6U;
    o.extra_teeth = 5U;
    o.face_points = 6U;
    o.face_stations = tip_in_tracker ? 1U : 5U;
    o.face_offset_mm = -0.75;
    o.tooth_tip_in_tracker = tip_in_tracker;
    const sim::GeneratedSession g = sim::GenerateSession(o);
    const Pose saw_T_flange = g.truth.flange_T_saw.inverse(Eigen::Isometry);
    const Vec3 saw_p2 = saw_T_flange * g.truth.flange_p[1];
    const Vec3 saw_p3 = saw_T_flange * g.truth.flange_p[2];
    ASSERT_EQ(g.truth.extra_teeth_p.size(), 5U);
    ASSERT_EQ(g.session.extra_teeth.size(), 5U);
    for (std::size_t i = 0U; i < g.truth.extra_teeth_p.size(); ++i) {
      // On the mid-plane, within the cutting edge's box.
      const Vec3 saw_p = saw_T_flange * g.truth.extra_teeth_p[i];
      EXPECT_LT(std::abs(saw_p.y()), 1e-9);
      EXPECT_GE(saw_p.x(), saw_p3.x() - 3.0 - 1e-9);
      EXPECT_LE(saw_p.x(), saw_p2.x() + 3.0 + 1e-9);
      EXPECT_GE(saw_p.z(), saw_p2.z() - 1.0 - 1e-9);
      EXPECT_LE(saw_p.z(), 1e-9);
      ASSERT_EQ(g.session.extra_teeth[i].size(), 6U);
      for (const RecordedToothSample& s : g.session.extra_teeth[i]) {
        EXPECT_EQ(s.tracker_p_tip.has_value(), tip_in_tracker);
        EXPECT_EQ(s.tracker_T_probe.has_value(), !tip_in_tracker);
        EXPECT_TRUE(PointsNear(g.truth.extra_teeth_p[i], StationFlangePoint(s, g.truth), 1e-9));
      }
    }
    EXPECT_EQ(g.truth.face_offset_mm, -0.75);
    ASSERT_EQ(g.truth.face_p.size(), 6U);
    ASSERT_TRUE(g.session.blade_face.has_value());
    ASSERT_EQ(g.session.blade_face->points.size(), 6U);
    for (std::size_t i = 0U; i < g.truth.face_p.size(); ++i) {
      // On the touched face, behind the teeth.
      const Vec3 saw_p = saw_T_flange * g.truth.face_p[i];
      EXPECT_NEAR(saw_p.y(), -0.75, 1e-9);
      EXPECT_GE(saw_p.x(), -12.0 - 1e-9);
      EXPECT_LE(saw_p.x(), 12.0 + 1e-9);
      EXPECT_GE(saw_p.z(), 20.0 - 1e-9);
      EXPECT_LE(saw_p.z(), 45.0 + 1e-9);
      ASSERT_EQ(g.session.blade_face->points[i].size(), o.face_stations);
      for (const RecordedToothSample& s : g.session.blade_face->points[i]) {
        EXPECT_EQ(s.tracker_p_tip.has_value(), tip_in_tracker);
        EXPECT_EQ(s.tracker_T_probe.has_value(), !tip_in_tracker);
        EXPECT_TRUE(PointsNear(g.truth.face_p[i], StationFlangePoint(s, g.truth), 1e-9));
      }
    }
  }
}

// [utest->req~sim.session-generator~1]
TEST(SessionGeneratorTest, GivenWriteFaceOffsetFalse_WhenGenerating_ThenOffsetIsAbsentAndTruthKeepsIt) {
  Trace("req~sim.session-generator~1");
  sim::GeneratorOptions o;
  o.seed = 31U;
  o.face_points = 2U;
  o.face_offset_mm = 0.45;
  o.write_face_offset = false;
  const sim::GeneratedSession g = sim::GenerateSession(o);
  ASSERT_TRUE(g.session.blade_face.has_value());
  EXPECT_FALSE(g.session.blade_face->offset_mm.has_value());
  EXPECT_EQ(g.session.blade_face->points.size(), 2U);
  EXPECT_EQ(g.truth.face_offset_mm, 0.45);
  EXPECT_NEAR((g.truth.flange_T_saw.inverse(Eigen::Isometry) * g.truth.face_p[0]).y(), 0.45, 1e-9);
  // Whether the offset is written changes nothing else.
  o.write_face_offset = true;
  const sim::GeneratedSession written = sim::GenerateSession(o);
  ASSERT_TRUE(written.session.blade_face.has_value());
  ASSERT_TRUE(written.session.blade_face->offset_mm.has_value());
  EXPECT_EQ(*written.session.blade_face->offset_mm, 0.45);
  for (std::size_t i = 0U; i < 2U; ++i) {
    EXPECT_TRUE(SameSamples(g.session.blade_face->points[i], written.session.blade_face->points[i]));
    EXPECT_TRUE(g.truth.face_p[i] == written.truth.face_p[i]);
  }
}

// [utest->req~sim.session-generator~1]
TEST(SessionGeneratorTest, GivenDefaultOptions_WhenGenerating_ThenSessionIsTheOneGeneratedBeforeExtraPoints) {
  Trace("req~sim.session-generator~1");
  sim::GeneratorOptions o;
  o.seed = 2024U;
  o.noise.tracker_sigma_mm = 0.1;
  o.noise.tracker_sigma_rad = 0.001;
  o.noise.robot_sigma_mm = 0.05;
  o.noise.robot_sigma_rad = 0.0005;
  const sim::GeneratedSession g = sim::GenerateSession(o);
  EXPECT_TRUE(g.session.extra_teeth.empty());
  EXPECT_FALSE(g.session.blade_face.has_value());
  EXPECT_TRUE(g.truth.extra_teeth_p.empty());
  EXPECT_TRUE(g.truth.face_p.empty());
  // Values written by the generator before extra teeth and face points existed
  // (same seed and noise): any change to the earlier draws changes them.
  ASSERT_EQ(g.session.hand_eye->size(), 30U);
  ASSERT_EQ(g.session.pivot->size(), 60U);
  for (std::size_t k = 0U; k < 3U; ++k) {
    ASSERT_EQ((*g.session.teeth)[k].size(), 15U);
  }
  ExpectRows((*g.session.hand_eye)[0].base_T_flange,
             {0.89971876470729373, 0.044022647519739791, 0.43424434474030171, 639.48743781484507,   //
              0.12422585495720756, -0.97958114011908104, -0.1580782302632214, -149.13309811494611,  //
              0.41841854809954587, 0.19617032504523707, -0.88681628434412163, 350.22423632766396});
  ExpectRows((*g.session.hand_eye)[0].tracker_T_marker,
             {0.74269170529135609, -0.024080132003371845, -0.66920040207259135, 966.42034567166638,     //
              -0.076016571595751328, -0.99592496017714616, -0.048527873835332754, -651.54560842734782,  //
              -0.66530482617687792, 0.086911569648983819, -0.74149569609466004, -287.36944214828071});
  ExpectRows((*g.session.teeth)[0][0].base_T_flange,
             {0.99400518037071839, 0.090604603241970033, -0.061192379162286634, 595.86167894758842,   //
              0.086480660795763054, -0.99399935431971842, -0.066980436847717817, 32.636629339667117,  //
              -0.066893921282161553, 0.061286943824505856, -0.99587605343845276, 308.16274280689515});
  ASSERT_TRUE((*g.session.teeth)[0][0].tracker_T_probe.has_value());
  ExpectRows(*(*g.session.teeth)[0][0].tracker_T_probe,
             {0.38286327951517818, -0.52296956621063417, 0.76152382892221016, 926.60104892635047,  //
              -0.815175724107288, -0.57908616980318317, 0.012155112868140121, -696.0286834705098,  //
              0.43463116320052475, -0.62542948504219065, -0.64802292491455782, 121.12898579141213});
  ASSERT_TRUE((*g.session.teeth)[2].back().tracker_T_probe.has_value());
  ExpectRows(*(*g.session.teeth)[2].back().tracker_T_probe,
             {0.13734501446560446, -0.88801485841726568, 0.43882337931291454, 1073.9913734467011,     //
              -0.96390712842873427, -0.22183272949454935, -0.14721850389563598, -595.14186029531663,  //
              0.22807760689229084, -0.40276525589375411, -0.88643147162040892, 0.019106347618386227});
  EXPECT_TRUE(PointsNear(Vec3(-1.926007896514133, 3.5648555482034263, 217.99315555112128), g.truth.flange_p[2], 1e-9));
  // Explicit zeros give the very same session.
  sim::GeneratorOptions zeros = o;
  zeros.extra_teeth = 0U;
  zeros.face_points = 0U;
  const sim::GeneratedSession z = sim::GenerateSession(zeros);
  EXPECT_TRUE(SameBaseSession(g, z));
  EXPECT_TRUE(z.session.extra_teeth.empty());
  EXPECT_FALSE(z.session.blade_face.has_value());
}

// [utest->req~sim.session-generator~1]
TEST(SessionGeneratorTest, GivenExtraPoints_WhenGenerating_ThenTheRestOfTheSessionIsUnchanged) {
  Trace("req~sim.session-generator~1");
  for (const bool tip_in_tracker : {false, true}) {
    sim::GeneratorOptions o;
    o.seed = 41U;
    o.noise.tracker_sigma_mm = 0.1;
    o.noise.robot_sigma_rad = 0.001;
    o.tooth_tip_in_tracker = tip_in_tracker;
    const sim::GeneratedSession plain = sim::GenerateSession(o);
    o.extra_teeth = 3U;
    o.face_points = 4U;
    o.face_stations = 1U;
    const sim::GeneratedSession extra = sim::GenerateSession(o);
    EXPECT_TRUE(SameBaseSession(plain, extra)) << "tip_in_tracker " << tip_in_tracker;
    EXPECT_EQ(extra.session.extra_teeth.size(), 3U);
  }
}

// [utest->req~sim.session-generator~1]
TEST(SessionGeneratorTest, GivenExtraPoints_WhenWritingTruth_ThenTheyAreWrittenOnlyWhenPresent) {
  Trace("req~sim.session-generator~1");
  sim::GeneratorOptions o;
  o.seed = 51U;
  const sim::GeneratedSession plain = sim::GenerateSession(o);
  const nlohmann::json plain_doc = nlohmann::json::parse(sim::TruthToJson(plain.truth, o));
  EXPECT_FALSE(plain_doc.contains("extra_teeth"));
  EXPECT_FALSE(plain_doc.contains("blade_face"));
  o.extra_teeth = 2U;
  o.face_points = 3U;
  o.face_offset_mm = -0.5;
  o.write_face_offset = false;  // the truth holds the offset all the same
  const sim::GeneratedSession g = sim::GenerateSession(o);
  const nlohmann::json doc = nlohmann::json::parse(sim::TruthToJson(g.truth, o));
  ASSERT_TRUE(doc.contains("extra_teeth"));
  ASSERT_EQ(doc["extra_teeth"].size(), 2U);
  for (std::size_t i = 0U; i < 2U; ++i) {
    const std::array<double, 3> p = doc["extra_teeth"][i].get<std::array<double, 3>>();
    EXPECT_TRUE(PointsNear(g.truth.extra_teeth_p[i], Vec3(p[0], p[1], p[2]), 1e-12));
  }
  ASSERT_TRUE(doc.contains("blade_face"));
  EXPECT_EQ(doc["blade_face"]["offset_mm"].get<double>(), -0.5);
  ASSERT_EQ(doc["blade_face"]["points"].size(), 3U);
  for (std::size_t i = 0U; i < 3U; ++i) {
    const std::array<double, 3> p = doc["blade_face"]["points"][i].get<std::array<double, 3>>();
    EXPECT_TRUE(PointsNear(g.truth.face_p[i], Vec3(p[0], p[1], p[2]), 1e-12));
  }
  // The rest of the document is the plain one's.
  nlohmann::json rest = doc;
  rest.erase("extra_teeth");
  rest.erase("blade_face");
  EXPECT_EQ(rest, plain_doc);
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
