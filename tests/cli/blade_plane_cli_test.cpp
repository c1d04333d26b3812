// Tests of the blade plane in the command line's result (req~blade-plane.result~1):
// a session with extra teeth and blade face points calibrated by `sawcal calibrate`.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "sawcal/cli.hpp"
#include "sawcal/io.hpp"
#include "sawcal/sim/session_generator.hpp"
#include "support/cli_run.hpp"
#include "support/planted_face.hpp"
#include "support/test_support.hpp"

namespace sawcal {
namespace {

using nlohmann::json;
using test::CliRun;
using test::RunLenient;
using test::ScratchDir;
using test::Trace;

Vec3 PointOf(const json& v) { return Vec3(v[0].get<double>(), v[1].get<double>(), v[2].get<double>()); }

/// A seeded session at 0.1 mm / 0.1° with face points of `stations` stations each.
sim::GeneratorOptions NoisyFace(std::uint64_t seed, std::size_t face_points, std::size_t stations) {
  sim::GeneratorOptions o;
  o.seed = seed;
  o.noise.tracker_sigma_mm = 0.1;
  o.noise.tracker_sigma_rad = ToRadians(0.1);
  o.face_points = face_points;
  o.face_stations = stations;
  return o;
}

// [utest->req~blade-plane.result~1] [utest->req~blade-plane.estimate~1]
TEST(BladePlaneCliTest, GivenASessionWithExtraTeethAndAFace_WhenCalibrating_ThenTheResultHoldsTheBladePlane) {
  Trace("req~blade-plane.result~1,req~blade-plane.estimate~1");
  const ScratchDir dir;
  for (const bool offset_given : {true, false}) {
    sim::GeneratorOptions o = NoisyFace(21U, 3U, 10U);
    o.extra_teeth = 2U;
    o.write_face_offset = offset_given;
    const sim::GeneratedSession g = sim::GenerateSession(o);
    const std::string session = dir.Write("session.json", SerializeSession(g.session));
    const CliRun run = RunLenient({"calibrate", session});
    ASSERT_EQ(run.exit_code, kExitOk) << run.err;
    const json r = json::parse(run.out);
    ASSERT_TRUE(r.contains("blade_plane")) << offset_given;
    const json& plane = r["blade_plane"];
    const Vec3 normal = PointOf(plane["normal"]);
    EXPECT_NEAR(normal.norm(), 1.0, 1e-12);
    const json& frame = r["flange_T_saw"];  // rows: its y axis is the second column
    const Vec3 y(frame[0][1].get<double>(), frame[1][1].get<double>(), frame[2][1].get<double>());
    EXPECT_TRUE(test::PointsNear(normal, y, 1e-12));
    // Within a degree of the truth (the bound here is ~0.2°).
    EXPECT_GT(normal.dot(g.truth.flange_T_saw.linear().col(1)), std::cos(ToRadians(1.0)));
    EXPECT_EQ(plane["face_offset_source"], offset_given ? "given" : "estimated");
    // Given: held; estimated: within four of its standard deviations (one seed).
    const double sd = plane["face_offset_sd_mm"].get<double>();
    EXPECT_NEAR(plane["face_offset_mm"].get<double>(), g.truth.face_offset_mm, offset_given ? 1e-12 : 4.0 * sd) << sd;
    EXPECT_EQ(plane["face_offset_sd_mm"].get<double>() > 0.0, !offset_given);
    ASSERT_EQ(plane["extra_teeth"].size(), 2U);
    for (std::size_t k = 0U; k < 2U; ++k) {
      const json& t = plane["extra_teeth"]["p" + std::to_string(k + 4U)];
      EXPECT_LT((PointOf(t["flange_p"]) - g.truth.extra_teeth_p[k]).norm(), 1.0) << k;
      EXPECT_GT(t["r95_mm"].get<double>(), 0.0);
      EXPECT_EQ(t["cov_mm2"].size(), 3U);
    }
    ASSERT_EQ(plane["face_points"].size(), 3U);
    for (std::size_t m = 0U; m < 3U; ++m) {
      EXPECT_LT((PointOf(plane["face_points"][m]["flange_p"]) - g.truth.face_p[m]).norm(), 1.0) << m;
      EXPECT_LT(std::abs(plane["face_points"][m]["first_distance_mm"].get<double>()), 0.5) << m;
    }
  }
  // Without points beyond p1–p3 the key is absent.
  const sim::GeneratedSession plain = sim::GenerateSession(sim::GeneratorOptions{});
  const std::string session = dir.Write("plain.json", SerializeSession(plain.session));
  const CliRun run = RunLenient({"calibrate", session});
  ASSERT_EQ(run.exit_code, kExitOk) << run.err;
  EXPECT_FALSE(json::parse(run.out).contains("blade_plane"));
}

// [utest->req~blade-plane.refusals~1]
TEST(BladePlaneCliTest, GivenACollinearFaceOrTheStepwiseEstimator_WhenCalibrating_ThenExit2NamingTheField) {
  Trace("req~blade-plane.refusals~1");
  const ScratchDir dir;
  sim::GeneratorOptions o;
  o.seed = 22U;
  o.face_points = 3U;
  o.face_stations = 4U;
  sim::GeneratedSession g = sim::GenerateSession(o);
  const std::string good = dir.Write("good.json", SerializeSession(g.session));
  const CliRun stepwise = RunLenient({"calibrate", good, "--estimator", "stepwise", "-o", dir.Path("r.json")});
  EXPECT_EQ(stepwise.exit_code, kExitInvalidInput);
  EXPECT_NE(stepwise.err.find("blade_face"), std::string::npos) << stepwise.err;
  g.session.blade_face->points[1] = g.session.blade_face->points[0];
  g.session.blade_face->points[2] = g.session.blade_face->points[0];
  const std::string bad = dir.Write("bad.json", SerializeSession(g.session));
  const CliRun collinear = RunLenient({"calibrate", bad, "-o", dir.Path("r.json")});
  EXPECT_EQ(collinear.exit_code, kExitInvalidInput);
  EXPECT_NE(collinear.err.find("blade_face.points"), std::string::npos) << collinear.err;
  EXPECT_FALSE(std::filesystem::exists(dir.Path("r.json")));
}

// [utest->req~blade-plane.outliers~1] [utest->req~blade-plane.result~1]
TEST(BladePlaneCliTest, GivenAFacePointOffTheFace_WhenCalibrating_ThenTheResultNamesItAndKeepsTheOthersByIndex) {
  Trace("req~blade-plane.outliers~1,req~blade-plane.result~1");
  const ScratchDir dir;
  const sim::GeneratedSession g = sim::GenerateSession(NoisyFace(23U, 6U, 8U));
  const std::string session = dir.Write("session.json", SerializeSession(test::WithFacePointOff(g, 4U, 1.0)));
  // One point of six is more than the built-in acceptance's 10 % of a section:
  // the result is written, not accepted, and says why.
  const CliRun run = test::RunSawcal({"calibrate", session, "-o", dir.Path("r.json")});
  ASSERT_EQ(run.exit_code, kExitNotAccepted) << run.err;
  EXPECT_NE(run.err.find("blade_face.points[4]"), std::string::npos) << run.err;
  EXPECT_NE(run.err.find("rejected_fraction"), std::string::npos) << run.err;
  const json r = json::parse(test::ReadFile(dir.Path("r.json")));
  ASSERT_EQ(r["rejected"].size(), 1U) << r["rejected"].dump();
  EXPECT_EQ(r["rejected"][0]["path"], "blade_face.points[4]");
  EXPECT_EQ(r["rejected"][0]["dof"].get<double>(), 1.0);
  const json& section = r["outlier_rejection"]["sections"]["blade_face.points"];
  EXPECT_EQ(section["samples"], 6);
  EXPECT_EQ(section["tested"], true);
  EXPECT_EQ(section["rejected"], 1);
  const json& face = r["blade_plane"]["face_points"];
  ASSERT_EQ(face.size(), 5U);
  const std::size_t expected[] = {0U, 1U, 2U, 3U, 5U};
  for (std::size_t m = 0U; m < 5U; ++m) {
    EXPECT_EQ(face[m]["index"].get<std::size_t>(), expected[m]) << m;
    EXPECT_LT((PointOf(face[m]["flange_p"]) - g.truth.face_p[expected[m]]).norm(), 1.0) << m;
  }
  EXPECT_EQ(r["accepted"], false);
  for (const json& c : r["acceptance"]["checks"]) {
    if (c["name"] == "rejected_fraction") {
      EXPECT_EQ(c["passed"], false) << c.dump();
      EXPECT_EQ(c["limit"], 0.1);
      EXPECT_NEAR(c["value"].get<double>(), 1.0 / 6.0, 1e-12);
    }
  }
}

// [utest->req~acquire.face~1]
TEST(BladePlaneCliTest, GivenFacePointsToAcquire_WhenAcquiringSimulated_ThenTheFaceIsRecordedOrTheCountRefused) {
  Trace("req~acquire.face~1");
  const ScratchDir dir;
  for (const char* count : {"2", "65"}) {
    const CliRun refused =
        RunLenient({"acquire", "--simulated", "--face-touches", count, "--quiet", "-o", dir.Path("refused.json")});
    EXPECT_EQ(refused.exit_code, kExitUsage) << count;
    EXPECT_FALSE(std::filesystem::exists(dir.Path("refused.json"))) << count;
  }
  const CliRun few = RunLenient(
      {"acquire", "--simulated", "--face-points", "1", "--face-touches", "1", "-o", dir.Path("refused.json")});
  EXPECT_EQ(few.exit_code, kExitUsage);
  EXPECT_NE(few.err.find("2 face points in all"), std::string::npos) << few.err;
  const CliRun run = RunLenient({"acquire", "--simulated", "--seed", "5", "--face-points", "3", "--face-touches", "2",
                                 "--face-offset-mm", "0.6", "--tooth-stations", "6", "-o", dir.Path("s.json")});
  ASSERT_EQ(run.exit_code, kExitOk) << run.err;
  EXPECT_NE(run.out.find("5 blade face points"), std::string::npos) << run.out;
  const json session = json::parse(test::ReadFile(dir.Path("s.json")));
  EXPECT_EQ(session["blade_face"]["offset_mm"].get<double>(), 0.6);
  ASSERT_EQ(session["blade_face"]["points"].size(), 5U);
  EXPECT_EQ(session["blade_face"]["points"][0].size(), 6U);
  EXPECT_EQ(session["blade_face"]["points"][4].size(), 1U);
  const CliRun calibrated = RunLenient({"calibrate", dir.Path("s.json")});
  ASSERT_EQ(calibrated.exit_code, kExitOk) << calibrated.err;
  EXPECT_EQ(json::parse(calibrated.out)["blade_plane"]["face_offset_source"], "given");
}

}  // namespace
}  // namespace sawcal
