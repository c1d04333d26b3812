// Unit tests of the session reader: every refusal names the JSON path and the reason.
#include <csignal>
#include <filesystem>
#include <limits>

#include <sys/resource.h>
#include <string>
#include <vector>

#include "io/json_values.hpp"
#include "sawcal/io.hpp"
#include "support/session_fixture.hpp"
#include "support/test_support.hpp"

namespace sawcal {
namespace {

using nlohmann::json;
using test::PosesNear;
using test::SmallSession;
using test::SmallSessionJson;
using test::Trace;

InputError ParseError(const std::string& text) {
  const InputResult<Session> r = ParseSession(text);
  EXPECT_FALSE(r.has_value());
  return r ? InputError{"<accepted>", ""} : r.error();
}

// [utest->req~session.parse~1]
TEST(SessionTest, GivenSerializedSession_WhenParsing_ThenSameSamples) {
  Trace("req~session.parse~1");
  const sim::GeneratedSession g = SmallSession();
  const InputResult<Session> sut = ParseSession(SerializeSession(g.session));
  ASSERT_TRUE(sut.has_value()) << sut.error().path << ": " << sut.error().reason;
  ASSERT_EQ(sut->hand_eye->size(), 8U);
  ASSERT_EQ(sut->pivot->size(), 8U);
  EXPECT_FALSE(sut->probe_tip.has_value());
  for (std::size_t i = 0; i < 8U; ++i) {
    // Full double precision: bit-exact round trip.
    EXPECT_TRUE(PosesNear((*g.session.hand_eye)[i].tracker_T_marker, (*sut->hand_eye)[i].tracker_T_marker, 0.0, 0.0));
    EXPECT_TRUE(PosesNear((*g.session.pivot)[i], (*sut->pivot)[i], 0.0, 0.0));
  }
  for (std::size_t k = 0; k < 3U; ++k) {
    ASSERT_EQ((*sut->teeth)[k].size(), 6U);
    EXPECT_TRUE((*sut->teeth)[k][0].tracker_T_probe.has_value());
  }
}

// [utest->req~session.parse~1]
TEST(SessionTest, GivenOptionalFormsAndExtraKeys_WhenParsing_ThenAccepted) {
  Trace("req~session.parse~1");
  json j = SmallSessionJson();
  j.erase("pivot");
  j.erase("setup");
  j["probe_tip"] = {1.0, 2.0, 150.0};
  j["operator"] = "extra keys are ignored";
  j["teeth"]["p2"][0].erase("tracker_T_probe");
  j["teeth"]["p2"][0]["tracker_p_tip"] = {10.0, 20.0, -1500.0};
  const InputResult<Session> sut = ParseSession(j.dump());
  ASSERT_TRUE(sut.has_value()) << sut.error().path << ": " << sut.error().reason;
  EXPECT_FALSE(sut->pivot.has_value());
  EXPECT_TRUE(sut->probe_tip->isApprox(Vec3(1.0, 2.0, 150.0)));
  EXPECT_TRUE((*sut->teeth)[1][0].tracker_p_tip->isApprox(Vec3(10.0, 20.0, -1500.0)));
  EXPECT_FALSE((*sut->teeth)[1][0].tracker_T_probe.has_value());
}

// [utest->req~session.refusals~1]
TEST(SessionTest, GivenEachKindOfBadInput_WhenParsing_ThenPathAndReasonNamed) {
  Trace("req~session.refusals~1");
  for (const test::BadCase& bad : test::ParserBadCases()) {
    SCOPED_TRACE(bad.name);
    const InputError e = ParseError(bad.text);
    EXPECT_EQ(e.path, bad.path);
    EXPECT_NE(e.reason.find(bad.reason_part), std::string::npos) << e.reason;
  }
}

// [utest->req~session.parse~1] [utest->req~session.refusals~1]
TEST(SessionTest, GivenBracketsAndEscapesInsideStrings_WhenCheckingNesting_ThenOnlyStructureCounts) {
  Trace("req~session.parse~1,req~session.refusals~1");
  json j = SmallSessionJson();
  j["operator"] = std::string(200, '[') + "\\\"{{" + std::string(200, '{');
  const InputResult<Session> sut = ParseSession(j.dump());
  ASSERT_TRUE(sut.has_value()) << sut.error().reason;
  // 33 levels is one too many; 32 is allowed.
  const std::string deep = std::string(33, '[') + std::string(33, ']');
  EXPECT_NE(ParseError(deep).reason.find("nested 33 levels deep"), std::string::npos);
  const std::string ok_depth = "{\"schema\":" + std::string(31, '[') + std::string(31, ']') + "}";
  EXPECT_EQ(ParseError(ok_depth).path, "schema");  // reaches the schema check, past the depth check
}

// [utest->req~session.refusals~1]
TEST(SessionTest, GivenNonFiniteNumberValue_WhenReading_ThenRefusedWithPath) {
  Trace("req~session.refusals~1");
  // The text parser cannot produce one (it refuses 1e999); a document built in
  // memory can, and the reader must still refuse it.
  const InputResult<double> sut = io::ReadNumber(json(std::numeric_limits<double>::infinity()), "probe_tip[0]");
  ASSERT_FALSE(sut.has_value());
  EXPECT_EQ(sut.error().path, "probe_tip[0]");
  EXPECT_EQ(sut.error().reason, "number is not finite");
  EXPECT_EQ(io::TypeName(json::binary({1, 2})), std::string("an unsupported value"));
}

// [utest->req~session.parse~1]
TEST(SessionTest, GivenSessionWithProbeTipAndTipSamples_WhenSerializingAndParsing_ThenRoundTrip) {
  Trace("req~session.parse~1");
  sim::GeneratorOptions o;
  o.include_pivot = false;
  o.tooth_tip_in_tracker = true;
  o.hand_eye_stations = 4U;
  o.tooth_stations = 3U;
  const sim::GeneratedSession g = sim::GenerateSession(o);
  ASSERT_FALSE(g.session.pivot.has_value());
  ASSERT_TRUE(g.session.probe_tip.has_value());
  const InputResult<Session> sut = ParseSession(SerializeSession(g.session));
  ASSERT_TRUE(sut.has_value()) << sut.error().reason;
  EXPECT_TRUE(test::PointsNear(*g.session.probe_tip, *sut->probe_tip, 0.0));
  EXPECT_TRUE(test::PointsNear(*(*g.session.teeth)[2][1].tracker_p_tip, *(*sut->teeth)[2][1].tracker_p_tip, 0.0));
}

// [utest->req~session.parse~1]
TEST(SessionTest, GivenEmptySession_WhenSerializingAndParsing_ThenOnlyTheHeader) {
  Trace("req~session.parse~1");
  const std::string text = SerializeSession(Session{});
  const json j = json::parse(text);
  EXPECT_EQ(j.size(), 3U);  // schema, units, setup
  const InputResult<Session> sut = ParseSession(text);
  ASSERT_TRUE(sut.has_value());
  EXPECT_FALSE(sut->hand_eye.has_value());
  EXPECT_FALSE(sut->teeth.has_value());
  EXPECT_FALSE(sut->pivot.has_value());
}

// [utest->req~session.refusals~1]
TEST(SessionTest, GivenMissingOrOversizedFile_WhenReading_ThenRefused) {
  Trace("req~session.refusals~1");
  const test::ScratchDir dir;
  const InputResult<std::string> missing = ReadTextFile(dir.Path("absent.json"), 100U);
  ASSERT_FALSE(missing.has_value());
  EXPECT_EQ(missing.error().reason.rfind("cannot open", 0), 0U);
  const std::string path = dir.Write("big.json", std::string(200, ' '));
  const InputResult<std::string> big = ReadTextFile(path, 100U);
  ASSERT_FALSE(big.has_value());
  EXPECT_NE(big.error().reason.find("larger than the limit of 100 bytes"), std::string::npos);
  const InputResult<std::string> ok = ReadTextFile(path, 200U);
  ASSERT_TRUE(ok.has_value());
  EXPECT_EQ(ok->size(), 200U);
}

// [utest->req~cli.atomic-output~1]
TEST(SessionTest, GivenUnwritableTarget_WhenWritingAtomically_ThenReasonAndNoFile) {
  Trace("req~cli.atomic-output~1");
  const test::ScratchDir dir;
  const std::string target = dir.Path("out.json");
  EXPECT_FALSE(WriteFileAtomically(target, "{}\n").has_value());
  EXPECT_EQ(test::ReadFile(target), "{}\n");
  // Replacing an existing file leaves no temporary behind.
  EXPECT_FALSE(WriteFileAtomically(target, "{\"a\":1}\n").has_value());
  EXPECT_EQ(test::ReadFile(target), "{\"a\":1}\n");
  EXPECT_EQ(dir.Files().size(), 1U);
  // A folder that does not exist: the reason names the temporary file.
  const std::optional<std::string> failure = WriteFileAtomically(dir.Path("no/such/dir/out.json"), "x");
  ASSERT_TRUE(failure.has_value());
  EXPECT_NE(failure->find("cannot create"), std::string::npos);
  // The target is a folder: rename fails, nothing is left behind.
  const std::string folder = dir.Path("folder");
  std::filesystem::create_directory(folder);
  std::filesystem::create_directory(folder + "/inner");
  const std::optional<std::string> rename = WriteFileAtomically(folder, "x");
  ASSERT_TRUE(rename.has_value());
  EXPECT_NE(rename->find("cannot rename"), std::string::npos);
  EXPECT_EQ(dir.Files().size(), 2U);
}

// [utest->req~cli.atomic-output~1]
TEST(SessionTest, GivenDiskFullDuringWrite_WhenWritingAtomically_ThenReasonAndNothingLeft) {
  Trace("req~cli.atomic-output~1");
  const test::ScratchDir dir;
  // A file-size limit of 16 bytes stands in for a full disk: the write fails
  // with EFBIG (SIGXFSZ ignored) after the temporary file was created.
  struct rlimit saved {};
  ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &saved), 0);
  const auto old_handler = std::signal(SIGXFSZ, SIG_IGN);
  struct rlimit small = saved;
  small.rlim_cur = 16U;
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &small), 0);
  const std::optional<std::string> failure = WriteFileAtomically(dir.Path("out.json"), std::string(100000, 'x'));
  (void)::setrlimit(RLIMIT_FSIZE, &saved);
  (void)std::signal(SIGXFSZ, old_handler);
  ASSERT_TRUE(failure.has_value());
  EXPECT_NE(failure->find("cannot write"), std::string::npos);
  EXPECT_TRUE(dir.Files().empty());
}

}  // namespace
}  // namespace sawcal
