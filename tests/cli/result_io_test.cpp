// Tests of reading a judged result back (ParseResult, ReadResult).
#include <cctype>
#include <functional>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "sawcal/cli.hpp"
#include "sawcal/io.hpp"
#include "support/cli_run.hpp"
#include "support/session_fixture.hpp"
#include "support/test_support.hpp"

namespace sawcal {
namespace {

using nlohmann::json;
using test::Trace;

Pose PoseOf(const json& rows) {
  Pose pose = Pose::Identity();
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) {
      pose.matrix()(r, c) = rows.at(static_cast<std::size_t>(r)).at(static_cast<std::size_t>(c)).get<double>();
    }
  }
  return pose;
}

Vec3 PointOf(const json& xyz) {
  return Vec3(xyz.at(0U).get<double>(), xyz.at(1U).get<double>(), xyz.at(2U).get<double>());
}

struct Written {
  std::string text;
  json doc;
};

/// What the command line writes for `args` (exit 0 under lenient limits, or `expected`).
Written Write(const std::vector<std::string>& args, int expected = kExitOk) {
  const test::CliRun run = (expected == kExitOk) ? test::RunLenient(args) : test::RunSawcal(args);
  EXPECT_EQ(run.exit_code, expected) << run.err;
  return Written{run.out, json::parse(run.out)};
}

// [utest->req~io.read-result~1]
TEST(ResultIoTest, GivenWhatEachCommandWrites_WhenReadBack_ThenItsKindVerdictAndFramesAreTheWrittenOnes) {
  Trace("req~io.read-result~1");
  const test::ScratchDir dir;
  const std::string session = dir.Write("session.json", test::SmallSessionJson().dump());

  const Written calibrate = Write({"calibrate", session});
  const InputResult<ResultDocument> c = ParseResult(calibrate.text);
  ASSERT_TRUE(c.has_value()) << c.error().path << ": " << c.error().reason;
  EXPECT_EQ(c->kind, ResultKind::kCalibration);
  EXPECT_STREQ(ResultKindName(c->kind), "calibrate");
  EXPECT_TRUE(c->accepted);
  EXPECT_EQ(c->sawcal_version, calibrate.doc["provenance"]["sawcal_version"]);
  EXPECT_EQ(c->session_sha256, calibrate.doc["provenance"]["session_sha256"]);
  EXPECT_EQ(c->setup, HandEyeSetup::kEyeToHand);
  ASSERT_TRUE(c->flange_T_saw && c->base_T_fixed && c->flange_T_mounted && c->probe_tip && c->tracker_p_pivot &&
              c->teeth_flange_p);
  EXPECT_TRUE(c->flange_T_saw->isApprox(PoseOf(calibrate.doc["flange_T_saw"]), 1e-15));
  EXPECT_TRUE(c->base_T_fixed->isApprox(PoseOf(calibrate.doc["base_T_tracker"]), 1e-15));
  EXPECT_TRUE(c->flange_T_mounted->isApprox(PoseOf(calibrate.doc["flange_T_marker"]), 1e-15));
  EXPECT_EQ(*c->probe_tip, PointOf(calibrate.doc["probe_tip"]));
  EXPECT_EQ(*c->tracker_p_pivot, PointOf(calibrate.doc["tracker_p_pivot"]));
  const char* const names[3] = {"p1", "p2", "p3"};
  for (std::size_t k = 0U; k < 3U; ++k) {
    EXPECT_EQ((*c->teeth_flange_p)[k], PointOf(calibrate.doc["teeth"][names[k]]["flange_p"])) << names[k];
  }

  // Without pivot samples (the probe tip given by the session) the pivot point is written null
  // and reads back absent.
  json no_pivot = test::SmallSessionJson();
  no_pivot.erase("pivot");
  no_pivot["probe_tip"] = calibrate.doc["probe_tip"];
  const Written tip_given = Write({"calibrate", dir.Write("no-pivot.json", no_pivot.dump())});
  ASSERT_TRUE(tip_given.doc["tracker_p_pivot"].is_null());
  const InputResult<ResultDocument> t = ParseResult(tip_given.text);
  ASSERT_TRUE(t.has_value()) << t.error().path << ": " << t.error().reason;
  EXPECT_FALSE(t->tracker_p_pivot.has_value());
  ASSERT_TRUE(t->probe_tip.has_value());
  EXPECT_EQ(*t->probe_tip, PointOf(calibrate.doc["probe_tip"]));

  const InputResult<ResultDocument> p = ParseResult(Write({"pivot", session}).text);
  ASSERT_TRUE(p.has_value()) << p.error().path << ": " << p.error().reason;
  EXPECT_EQ(p->kind, ResultKind::kPivot);
  EXPECT_STREQ(ResultKindName(p->kind), "pivot");
  EXPECT_TRUE(p->probe_tip && p->tracker_p_pivot);
  EXPECT_FALSE(p->flange_T_saw || p->base_T_fixed || p->teeth_flange_p);

  const Written hand_eye = Write({"hand-eye", session});
  const InputResult<ResultDocument> h = ParseResult(hand_eye.text);
  ASSERT_TRUE(h.has_value()) << h.error().path << ": " << h.error().reason;
  EXPECT_EQ(h->kind, ResultKind::kHandEye);
  EXPECT_STREQ(ResultKindName(h->kind), "hand-eye");
  EXPECT_TRUE(h->base_T_fixed && h->flange_T_mounted);
  EXPECT_FALSE(h->probe_tip || h->flange_T_saw);
  // Eye-in-hand names the frames base_T_marker and flange_T_tracker.
  json in_hand = hand_eye.doc;
  in_hand["setup"] = "eye-in-hand";
  in_hand["base_T_marker"] = in_hand["base_T_tracker"];
  in_hand["flange_T_tracker"] = in_hand["flange_T_marker"];
  in_hand.erase("base_T_tracker");
  in_hand.erase("flange_T_marker");
  const InputResult<ResultDocument> ih = ParseResult(in_hand.dump());
  ASSERT_TRUE(ih.has_value()) << ih.error().path << ": " << ih.error().reason;
  EXPECT_EQ(ih->setup, HandEyeSetup::kEyeInHand);
  EXPECT_TRUE(ih->base_T_fixed->isApprox(PoseOf(hand_eye.doc["base_T_tracker"]), 1e-15));

  const Written frame = Write({"frame", "--p1", "1,3,0", "--p2", "5,0,0", "--p3", "-2,0,0"});
  const InputResult<ResultDocument> f = ParseResult(frame.text);
  ASSERT_TRUE(f.has_value()) << f.error().path << ": " << f.error().reason;
  EXPECT_EQ(f->kind, ResultKind::kFrame);
  EXPECT_STREQ(ResultKindName(f->kind), "frame");
  EXPECT_TRUE(f->session_sha256.empty());
  EXPECT_TRUE(f->flange_T_saw->isApprox(PoseOf(frame.doc["flange_T_saw"]), 1e-15));

  // A result not accepted (the bundled example under the built-in limits) reads back as such, from its file.
  const std::string example = std::string(SAWCAL_EXAMPLES_DIR) + "/session.json";
  const std::string path = dir.Path("example-result.json");
  const test::CliRun not_accepted = test::RunSawcal({"calibrate", example, "-o", path});
  ASSERT_EQ(not_accepted.exit_code, kExitNotAccepted) << not_accepted.err;
  const InputResult<ResultDocument> e = ReadResult(path);
  ASSERT_TRUE(e.has_value()) << e.error().path << ": " << e.error().reason;
  EXPECT_FALSE(e->accepted);
  EXPECT_TRUE(e->flange_T_saw.has_value());
}

struct Broken {
  const char* what;
  std::function<void(json&)> mutate;
  const char* path;
  const char* reason_part;
};

// [utest->req~io.read-result~1]
TEST(ResultIoTest, GivenAResultThatIsNotWhatItShouldBe_WhenRead_ThenRefusedWithThePathAndTheReason) {
  Trace("req~io.read-result~1");
  const test::ScratchDir dir;
  const std::string session = dir.Write("session.json", test::SmallSessionJson().dump());
  const json calibrate = Write({"calibrate", session}).doc;
  const json frame = Write({"frame", "--p1", "1,3,0", "--p2", "5,0,0", "--p3", "-2,0,0"}).doc;
  const json hand_eye = Write({"hand-eye", session}).doc;
  const json pivot = Write({"pivot", session}).doc;

  const InputResult<ResultDocument> garbage = ParseResult("{\"schema\": ");
  ASSERT_FALSE(garbage.has_value());
  EXPECT_EQ(garbage.error().path, "$");
  const InputResult<ResultDocument> missing = ReadResult(dir.Path("absent.json"));
  ASSERT_FALSE(missing.has_value());
  EXPECT_EQ(missing.error().reason.rfind("cannot open", 0), 0U);

  const std::vector<Broken> cases = {
      {"schema", [](json& j) { j["schema"] = "sawcal.session.v1"; }, "schema", "expected \"sawcal.result.v1\""},
      {"no units", [](json& j) { j.erase("units"); }, "units", "missing"},
      {"units", [](json& j) { j["units"] = "m"; }, "units", "unsupported units 'm'"},
      {"no verdict", [](json& j) { j.erase("accepted"); }, "accepted", "missing"},
      {"verdict type", [](json& j) { j["accepted"] = "yes"; }, "accepted", "expected true or false, found a string"},
      {"no acceptance", [](json& j) { j.erase("acceptance"); }, "acceptance", "missing"},
      {"acceptance type", [](json& j) { j["acceptance"] = 1; }, "acceptance", "expected an object"},
      {"checks type", [](json& j) { j["acceptance"]["checks"] = json::object(); }, "acceptance.checks",
       "expected an array"},
      {"check type", [](json& j) { j["acceptance"]["checks"][0] = 3; }, "acceptance.checks[0]", "expected an object"},
      {"check passed", [](json& j) { j["acceptance"]["checks"][1].erase("passed"); }, "acceptance.checks[1].passed",
       "missing"},
      {"accepted but failed",
       [](json& j) {
         j["acceptance"]["checks"][2]["passed"] = false;
         j["acceptance"]["checks"][2]["name"] = "tooth_rms";
       },
       "accepted", "true, but the check 'tooth_rms' failed"},
      {"accepted but failed, unnamed",
       [](json& j) {
         j["acceptance"]["checks"][0]["passed"] = false;
         j["acceptance"]["checks"][0].erase("name");
       },
       "accepted", "the check 'acceptance.checks[0]' failed"},
      {"refused but passed", [](json& j) { j["accepted"] = false; }, "accepted", "false, but every check passed"},
      {"no provenance", [](json& j) { j.erase("provenance"); }, "provenance", "missing"},
      {"no version", [](json& j) { j["provenance"].erase("sawcal_version"); }, "provenance.sawcal_version", "missing"},
      {"no session hash", [](json& j) { j["provenance"].erase("session_sha256"); }, "provenance.session_sha256",
       "missing"},
      {"a session hash that is a number", [](json& j) { j["provenance"]["session_sha256"] = 5; },
       "provenance.session_sha256", "expected a SHA-256"},
      {"a session hash too short", [](json& j) { j["provenance"]["session_sha256"] = "abc123"; },
       "provenance.session_sha256", "64 lower-case hexadecimal digits"},
      {"a session hash with a 'g'", [](json& j) { j["provenance"]["session_sha256"] = std::string(63, '0') + "g"; },
       "provenance.session_sha256", "64 lower-case hexadecimal digits"},
      {"a session hash with a '-'", [](json& j) { j["provenance"]["session_sha256"] = "-" + std::string(63, 'f'); },
       "provenance.session_sha256", "64 lower-case hexadecimal digits"},
      {"a session hash in capitals",
       [](json& j) {
         std::string upper = j["provenance"]["session_sha256"].get<std::string>();
         for (char& c : upper) {
           c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
         }
         j["provenance"]["session_sha256"] = upper;
       },
       "provenance.session_sha256", "64 lower-case hexadecimal digits"},
      {"no saw", [](json& j) { j.erase("flange_T_saw"); }, "flange_T_saw", "missing"},
      {"saw not rigid", [](json& j) { j["flange_T_saw"][0][0] = 2.0; }, "flange_T_saw", ""},
      {"no setup", [](json& j) { j.erase("setup"); }, "setup", "missing"},
      {"setup", [](json& j) { j["setup"] = "eye-on-elbow"; }, "setup", "unsupported setup 'eye-on-elbow'"},
      {"no fixed frame", [](json& j) { j.erase("base_T_tracker"); }, "base_T_tracker", "missing"},
      {"no mounted frame", [](json& j) { j.erase("flange_T_marker"); }, "flange_T_marker", "missing"},
      {"no tip", [](json& j) { j.erase("probe_tip"); }, "probe_tip", "missing"},
      {"pivot point type", [](json& j) { j["tracker_p_pivot"] = "here"; }, "tracker_p_pivot", ""},
      {"teeth type", [](json& j) { j["teeth"] = json::array(); }, "teeth", "expected an object"},
      {"no tooth", [](json& j) { j["teeth"].erase("p2"); }, "teeth.p2", "missing"},
      {"no tooth point", [](json& j) { j["teeth"]["p3"].erase("flange_p"); }, "teeth.p3.flange_p", "missing"},
  };
  ASSERT_EQ(std::size(cases), 32U);  // the table's size: an emptied or cut table fails
  for (const Broken& b : cases) {
    json j = calibrate;
    b.mutate(j);
    const InputResult<ResultDocument> r = ParseResult(j.dump());
    ASSERT_FALSE(r.has_value()) << b.what;
    EXPECT_EQ(r.error().path, b.path) << b.what << ": " << r.error().reason;
    EXPECT_NE(r.error().reason.find(b.reason_part), std::string::npos) << b.what << ": " << r.error().reason;
  }
  // Each kind needs its own frames.
  json f = frame;
  f.erase("flange_T_saw");
  ASSERT_FALSE(ParseResult(f.dump()).has_value());
  EXPECT_EQ(ParseResult(f.dump()).error().path, "flange_T_saw");
  json h = hand_eye;
  h.erase("flange_T_marker");
  ASSERT_FALSE(ParseResult(h.dump()).has_value());
  EXPECT_EQ(ParseResult(h.dump()).error().path, "flange_T_marker");
  json p = pivot;
  p.erase("tracker_p_pivot");
  ASSERT_FALSE(ParseResult(p.dump()).has_value());
  EXPECT_EQ(ParseResult(p.dump()).error().path, "tracker_p_pivot");
  // Null only in a calibration (no pivot samples); a pivot result always has its point.
  p["tracker_p_pivot"] = nullptr;
  ASSERT_FALSE(ParseResult(p.dump()).has_value());
  EXPECT_EQ(ParseResult(p.dump()).error().path, "tracker_p_pivot");
}

}  // namespace
}  // namespace sawcal
