// The verdict on the command line: exit 5 with the result written, exit 0 when
// accepted, the limits printed and read, bad acceptance files refused.
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "sawcal/cli.hpp"
#include "sawcal/io.hpp"
#include "sawcal/sim/session_generator.hpp"
#include "support/cli_run.hpp"
#include "support/test_support.hpp"

namespace sawcal {
namespace {

using nlohmann::json;
using test::CliRun;
using test::RunSawcal;
using test::ScratchDir;
using test::Trace;

std::string NoisySessionText(std::uint64_t seed) {
  sim::GeneratorOptions o;
  o.seed = seed;
  o.noise.tracker_sigma_mm = 0.1;
  o.noise.tracker_sigma_rad = ToRadians(0.1);
  return SerializeSession(sim::GenerateSession(o).session);
}

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> lines;
  std::size_t start = 0U;
  for (std::size_t nl = text.find('\n'); nl != std::string::npos; nl = text.find('\n', start)) {
    lines.push_back(text.substr(start, nl - start));
    start = nl + 1U;
  }
  return lines;
}

TEST(CliAcceptanceTest, GivenASessionFailingOneLimit_WhenCalibrating_ThenExit5TheResultWrittenAndTheCheckNamed) {
  // [utest->req~accept.exit~1] [utest->req~accept.result~1] [utest->req~cli.exit-codes~1]
  Trace("req~accept.exit~1,req~accept.result~1,req~cli.exit-codes~1");
  const ScratchDir dir;
  const std::string session = dir.Write("session.json", NoisySessionText(21U));
  const std::string out = dir.Path("result.json");
  const CliRun run = RunSawcal({"calibrate", session, "-o", out});
  ASSERT_EQ(run.exit_code, kExitNotAccepted) << run.err;
  EXPECT_TRUE(run.out.empty());
  // Three teeth a few mm apart: the blade normal's cone is the one failed check.
  const std::vector<std::string> lines = Lines(run.err);
  ASSERT_EQ(lines.size(), 1U) << run.err;
  EXPECT_EQ(lines[0].rfind("sawcal: not accepted: blade_normal_r95: ", 0), 0U) << lines[0];
  EXPECT_NE(lines[0].find(" deg (limit 1)"), std::string::npos) << lines[0];
  ASSERT_TRUE(test::FileExists(out));
  const std::string text = test::ReadFile(out);
  EXPECT_EQ(text.compare(text.find('"'), 10, "\"accepted\""), 0);
  const json r = json::parse(text);
  EXPECT_EQ(r["accepted"], false);
  EXPECT_EQ(r["acceptance"]["limits_source"], kBuiltInLimits);
  bool normal_seen = false;
  for (const json& c : r["acceptance"]["checks"]) {
    EXPECT_EQ(c["passed"], c["name"] != "blade_normal_r95") << c.dump();
    normal_seen = normal_seen || (c["name"] == "blade_normal_r95");
    if (c["name"] == "blade_normal_r95") {
      EXPECT_DOUBLE_EQ(c["value"].get<double>(), r["uncertainty"]["blade_normal"]["r95_deg"].get<double>());
      EXPECT_EQ(c["limit"], 1.0);
    }
  }
  EXPECT_TRUE(normal_seen);
  EXPECT_TRUE(r.contains("flange_T_saw"));

  // The same result to stdout: written there, exit 5 all the same.
  const CliRun to_stdout = RunSawcal({"calibrate", session});
  EXPECT_EQ(to_stdout.exit_code, kExitNotAccepted);
  EXPECT_EQ(json::parse(to_stdout.out)["accepted"], false);

  // Limits that the result meets: exit 0, nothing on stderr, accepted.
  const std::string limits = dir.Write("limits.json", R"({"schema": "sawcal.acceptance.v1",
      "limits": {"blade_normal_r95": {"limit": 10, "unit": "deg"}}})");
  const CliRun accepted = RunSawcal({"calibrate", session, "--accept", limits});
  ASSERT_EQ(accepted.exit_code, kExitOk) << accepted.err;
  EXPECT_TRUE(accepted.err.empty());
  const json a = json::parse(accepted.out);
  EXPECT_EQ(a["accepted"], true);
  EXPECT_EQ(a["acceptance"]["limits_source"], limits);
  EXPECT_EQ(a["acceptance"]["limits_sha256"], Sha256Hex(test::ReadFile(limits)));
  EXPECT_EQ(a["acceptance"]["limits_changed"], json({"blade_normal_r95"}));
  EXPECT_TRUE(r["acceptance"]["limits_sha256"].is_null());
  EXPECT_EQ(r["acceptance"]["limits_changed"], json::array());
}

TEST(CliAcceptanceTest, GivenEverySubcommandThatComputes_WhenRun_ThenItsResultCarriesItsChecks) {
  // [utest->req~accept.checks~1] [utest->req~accept.exit~1]
  Trace("req~accept.checks~1,req~accept.exit~1");
  const ScratchDir dir;
  const std::string session = dir.Write("session.json", NoisySessionText(22U));
  const auto names = [](const std::string& out) {
    std::vector<std::string> n;
    const json doc = json::parse(out);
    for (const json& c : doc.at("acceptance").at("checks")) {
      n.push_back(c["name"].get<std::string>());
    }
    return n;
  };
  const CliRun pivot = RunSawcal({"pivot", session});
  ASSERT_EQ(pivot.exit_code, kExitOk) << pivot.err;
  EXPECT_EQ(names(pivot.out), (std::vector<std::string>{"pivot_rms", "pivot_samples", "rejected_fraction"}));
  // The closed form's stations are not tested for outliers: no rejected_fraction.
  for (const auto& [args, expected] : std::vector<std::pair<std::vector<std::string>, std::vector<std::string>>>{
           {{"hand-eye", session}, {"fit_chi2_p", "hand_eye_stations", "rejected_fraction"}},
           {{"hand-eye", session, "--no-refine"}, {"closed_form_variance_factor", "hand_eye_stations"}}}) {
    const CliRun he = RunSawcal(args);
    ASSERT_EQ(he.exit_code, kExitOk) << he.err;
    EXPECT_EQ(names(he.out), expected);
    EXPECT_EQ(json::parse(he.out)["accepted"], true);
  }
  // A stepwise calibration with a closed-form hand-eye has no uncertainty: not accepted.
  const CliRun closed = RunSawcal(
      {"calibrate", session, "--estimator", "stepwise", "--no-refine", "--accept", test::LenientAcceptance()});
  EXPECT_EQ(closed.exit_code, kExitNotAccepted);
  EXPECT_NE(closed.err.find("sawcal: not accepted: tcp_r95: not computed (limit 1e+06)"), std::string::npos)
      << closed.err;
  EXPECT_EQ(Lines(closed.err).size(), 5U) << closed.err;

  // frame: close teeth fail the normal's cone; far-apart points pass.
  const CliRun close = RunSawcal({"frame", "--p1", "0,0,100", "--p2", "-4,0,92", "--p3", "4,0,92"});
  EXPECT_EQ(close.exit_code, kExitNotAccepted);
  EXPECT_EQ(json::parse(close.out)["point_sigma_mm"], 0.1);
  EXPECT_NE(close.err.find("blade_normal_r95"), std::string::npos);
  const CliRun wide = RunSawcal({"frame", "--p1", "0,0,100", "--p2", "-60,0,20", "--p3", "60,0,20"});
  EXPECT_EQ(wide.exit_code, kExitOk) << wide.err;
  EXPECT_EQ(names(wide.out),
            (std::vector<std::string>{"tcp_r95", "tooth_p1_r95", "tooth_p2_r95", "tooth_p3_r95", "blade_normal_r95"}));
  const CliRun loose =
      RunSawcal({"frame", "--p1", "0,0,100", "--p2", "-60,0,20", "--p3", "60,0,20", "--point-sigma-mm", "0.5"});
  EXPECT_EQ(loose.exit_code, kExitNotAccepted);
  EXPECT_EQ(Lines(loose.err).size(), 5U) << loose.err;
}

TEST(CliAcceptanceTest, GivenMetresInAFileLabelledMm_WhenTheClosedFormHandEyeRuns_ThenExit5NotExit0) {
  // [utest->req~accept.checks~1] [utest->req~accept.exit~1]
  Trace("req~accept.checks~1,req~accept.exit~1");
  const ScratchDir dir;
  json s = json::parse(NoisySessionText(23U));
  for (json& station : s["hand_eye"]) {
    for (std::size_t row = 0U; row < 3U; ++row) {
      station["tracker_T_marker"][row][3] = station["tracker_T_marker"][row][3].get<double>() / 1000.0;
    }
  }
  const std::string session = dir.Write("metres.json", s.dump());
  const CliRun run = RunSawcal({"hand-eye", session, "--no-refine", "-o", dir.Path("r.json")});
  EXPECT_EQ(run.exit_code, kExitNotAccepted) << run.err;
  EXPECT_EQ(run.err.rfind("sawcal: not accepted: closed_form_variance_factor: ", 0), 0U) << run.err;
  EXPECT_EQ(json::parse(test::ReadFile(dir.Path("r.json")))["accepted"], false);
}

TEST(CliAcceptanceTest, GivenPrintAcceptance_WhenRun_ThenTheLimitsInForceArePrintedAsAFileThatReadsBack) {
  // [utest->req~accept.file~1]
  Trace("req~accept.file~1");
  const ScratchDir dir;
  const CliRun defaults = RunSawcal({"calibrate", "--print-acceptance"});
  ASSERT_EQ(defaults.exit_code, kExitOk) << defaults.err;
  EXPECT_EQ(defaults.out, AcceptanceToJson(AcceptanceLimits{}));
  const std::string file = dir.Write("printed.json", defaults.out);
  const InputResult<AcceptanceLimits> back = ParseAcceptance(defaults.out, file);
  ASSERT_TRUE(back);
  const std::string site = dir.Write("site.json", R"({"schema": "sawcal.acceptance.v1",
      "limits": {"tcp_r95": {"limit": 0.25, "unit": "mm"}}})");
  const CliRun printed = RunSawcal({"calibrate", "--print-acceptance", "--accept", site});
  ASSERT_EQ(printed.exit_code, kExitOk);
  const json p = json::parse(printed.out);
  EXPECT_EQ(p["limits"]["tcp_r95"]["limit"], 0.25);
  EXPECT_NE(p["comment"].get<std::string>().find(site), std::string::npos);
  // It computes nothing: a session or an output with it is a usage error, nothing written.
  const std::string session = dir.Write("session.json", NoisySessionText(25U));
  for (const std::vector<std::string>& args :
       std::vector<std::vector<std::string>>{{"calibrate", session, "--print-acceptance"},
                                             {"calibrate", "--print-acceptance", "-o", dir.Path("p.json")}}) {
    const CliRun mixed = RunSawcal(args);
    EXPECT_EQ(mixed.exit_code, kExitUsage) << mixed.err;
    EXPECT_TRUE(mixed.out.empty());
    EXPECT_FALSE(test::FileExists(dir.Path("p.json")));
  }
  // Without --print-acceptance the session is required.
  const CliRun none = RunSawcal({"calibrate"});
  EXPECT_EQ(none.exit_code, kExitUsage);
  EXPECT_NE(none.err.find("SESSION"), std::string::npos) << none.err;
}

TEST(CliAcceptanceTest, GivenABadAcceptanceFile_WhenCalibrating_ThenExit2WithItsPathAndNothingWritten) {
  // [utest->req~accept.file~1] [utest->req~cli.exit-codes~1]
  Trace("req~accept.file~1,req~cli.exit-codes~1");
  const ScratchDir dir;
  const std::string session = dir.Write("session.json", NoisySessionText(24U));
  const std::string bad = dir.Write("bad.json", R"({"schema": "sawcal.acceptance.v1",
      "limits": {"tcp_r95": {"limit": -1, "unit": "mm"}}})");
  for (const char* sub : {"calibrate", "hand-eye", "pivot"}) {
    const CliRun run = RunSawcal({sub, session, "--accept", bad, "-o", dir.Path("r.json")});
    EXPECT_EQ(run.exit_code, kExitInvalidInput) << sub;
    EXPECT_EQ(run.err.rfind("sawcal: error: --accept limits.tcp_r95.limit: ", 0), 0U) << run.err;
    EXPECT_TRUE(run.out.empty());
    EXPECT_FALSE(test::FileExists(dir.Path("r.json")));
  }
  const CliRun frame = RunSawcal({"frame", "--p1", "0,0,100", "--p2", "-60,0,20", "--p3", "60,0,20", "--accept", bad});
  EXPECT_EQ(frame.exit_code, kExitInvalidInput);
  const std::string empty = dir.Write("empty.json", "");
  EXPECT_EQ(RunSawcal({"calibrate", session, "--accept", empty}).err, "sawcal: error: --accept $: file is empty\n");
  const CliRun missing = RunSawcal({"calibrate", session, "--accept", dir.Path("absent.json")});
  EXPECT_EQ(missing.exit_code, kExitIoError) << missing.err;
  const CliRun onto = RunSawcal({"calibrate", session, "--accept", bad, "-o", bad});
  EXPECT_EQ(onto.exit_code, kExitUsage) << onto.err;
  EXPECT_NE(onto.err.find("is the input --accept"), std::string::npos) << onto.err;
}

}  // namespace
}  // namespace sawcal

namespace sawcal {
namespace {

TEST(CliOutlierTest, GivenAStationPairedWithTheNextOnesPose_WhenCalibrating_ThenItIsRejectedNamedAndWarned) {
  // [utest->req~outlier.result~1] [utest->req~outlier.reject~1]
  Trace("req~outlier.result~1,req~outlier.reject~1");
  const ScratchDir dir;
  json doc = json::parse(NoisySessionText(21U));
  doc["hand_eye"][4]["tracker_T_marker"] = doc["hand_eye"][5]["tracker_T_marker"];
  const std::string session = dir.Write("session.json", doc.dump());
  const CliRun run = test::RunLenient({"calibrate", session});
  ASSERT_EQ(run.exit_code, kExitOk) << run.err;
  const std::vector<std::string> lines = Lines(run.err);
  ASSERT_FALSE(lines.empty());
  EXPECT_EQ(lines[0].rfind("sawcal: warning: rejected hand_eye[4]: normalised residual ", 0U), 0U) << run.err;
  const json r = json::parse(run.out);
  ASSERT_GE(r["rejected"].size(), 1U);
  EXPECT_EQ(lines.size(), r["rejected"].size());  // one warning per rejection, nothing else
  EXPECT_EQ(r["rejected"][0]["path"], "hand_eye[4]");
  EXPECT_EQ(r["rejected"][0]["dof"], 6.0);
  EXPECT_LT(r["rejected"][0]["p"].get<double>(), r["rejected"][0]["level"].get<double>());
  EXPECT_GT(r["rejected"][0]["statistic"].get<double>(), 100.0);
  EXPECT_EQ(r["outlier_rejection"]["enabled"], true);
  EXPECT_EQ(r["outlier_rejection"]["alpha"], 0.01);
  // Rejected in the robust first pass over the 30 stations alone.
  EXPECT_DOUBLE_EQ(r["rejected"][0]["level"].get<double>(), 0.01 / 30.0);
  EXPECT_EQ(r["outlier_rejection"]["sections"]["hand_eye"]["samples"], 30);
  EXPECT_EQ(r["outlier_rejection"]["sections"]["hand_eye"]["tested"], true);
  EXPECT_EQ(r["outlier_rejection"]["sections"]["teeth.p2"]["samples"], 15);
  // Every station given has its residual; the rejected one's is gross.
  ASSERT_EQ(r["hand_eye"]["station_residuals"].size(), 30U);
  EXPECT_GT(r["hand_eye"]["station_residuals"][4]["translation_mm"].get<double>(), 10.0);
  EXPECT_EQ(r["hand_eye"]["stations"], 30 - r["outlier_rejection"]["sections"]["hand_eye"]["rejected"].get<int>());

  // Off: every sample kept, no share checked, and the gross station spoils the fit.
  const CliRun all = test::RunLenient({"calibrate", session, "--no-outlier-rejection"});
  const json a = json::parse(all.out);
  EXPECT_EQ(a["outlier_rejection"]["enabled"], false);
  EXPECT_TRUE(a["rejected"].empty());
  EXPECT_EQ(a["hand_eye"]["stations"], 30);
  for (const json& c : a["acceptance"]["checks"]) {
    EXPECT_NE(c["name"], "rejected_fraction");
  }
  EXPECT_EQ(all.err.find("warning"), std::string::npos) << all.err;
  const double kept = r["uncertainty"]["chi2_p"].get<double>();
  const double spoiled = a["uncertainty"]["chi2_p"].get<double>();
  EXPECT_GT(kept, 0.001);
  EXPECT_LT(spoiled, 1e-6);
  // The experiment's table cannot be written: exit 3.
  const std::string out_dir = dir.Path("experiment");
  std::filesystem::create_directories(std::filesystem::path(out_dir) / "outliers.csv");
  const CliRun blocked = RunSawcal({"simulate", "--experiment", "outliers", "--trials", "1", "--out", out_dir});
  EXPECT_EQ(blocked.exit_code, kExitIoError) << blocked.err;
  // The pivot and hand-eye commands take the flag too.
  for (const std::string cmd : {"pivot", "hand-eye"}) {
    const CliRun off = RunSawcal({cmd, session, "--no-outlier-rejection"});
    EXPECT_NE(off.exit_code, kExitUsage) << off.err;
    EXPECT_EQ(json::parse(off.out)["outlier_rejection"]["enabled"], false) << cmd;
  }
}

}  // namespace
}  // namespace sawcal
