// Unit tests of the session reader: every refusal names the JSON path and the reason.
#include <csignal>
#include <filesystem>
#include <limits>

#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <sstream>
#include <string>
#include <vector>

#include "io/json_values.hpp"
#include "sawcal/io.hpp"
#include "sawcal/sim/session_generator.hpp"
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

// [utest->req~session.refusals~1]
TEST(SessionTest, GivenPointsAndPosesOfTheWrongShape_WhenReading_ThenTheReasonSaysWhatWasFound) {
  Trace("req~session.refusals~1");
  struct Case {
    json value;
    bool pose;          ///< read as a pose (else as a point)
    const char* path;   ///< where the refusal is reported
    const char* found;  ///< the end of its reason
  };
  const json row = json::array({1.0, 0.0, 0.0, 0.0});
  const std::vector<Case> cases = {
      {json(5.0), false, "p", "expected an array of 3 numbers, found a number"},
      {json::array({1.0, 2.0}), false, "p", "expected an array of 3 numbers, found an array of 2"},
      {json::array({1.0, 2.0, 3.0, 4.0}), false, "p", "expected an array of 3 numbers, found an array of 4"},
      {json("x"), true, "T", "expected a 4x4 array of numbers, found a string"},
      {json::array({row, row, row}), true, "T", "expected a 4x4 array of numbers, found an array of 3 rows"},
      {json::array({row, row, row, row, row}), true, "T", "expected a 4x4 array of numbers, found an array of 5 rows"},
      {json::array({row, json(true), row, row}), true, "T[1]", "expected a row of 4 numbers, found a boolean"},
      {json::array({row, row, json::array({1.0, 2.0, 3.0}), row}), true, "T[2]",
       "expected a row of 4 numbers, found an array of 3"},
      {json::array({row, row, row, json::array({1.0, 2.0, 3.0, 4.0, 5.0})}), true, "T[3]",
       "expected a row of 4 numbers, found an array of 5"},
  };
  ASSERT_EQ(cases.size(), 9U);
  const auto error_of = [](const auto& read) { return read ? InputError{"", "read, not refused"} : read.error(); };
  for (const Case& c : cases) {
    const InputError e = c.pose ? error_of(io::ReadPose(c.value, "T")) : error_of(io::ReadPoint(c.value, "p"));
    EXPECT_EQ(e.path, c.path) << c.value.dump();
    EXPECT_EQ(e.reason, c.found) << c.value.dump();
  }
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
  EXPECT_EQ(missing.error().kind, InputErrorKind::kUnreadable);  // the exit code follows the kind (exit 3)
  const std::string path = dir.Write("big.json", std::string(200, ' '));
  const InputResult<std::string> big = ReadTextFile(path, 100U);
  ASSERT_FALSE(big.has_value());
  EXPECT_NE(big.error().reason.find("larger than the limit of 100 bytes"), std::string::npos);
  EXPECT_EQ(big.error().kind, InputErrorKind::kInvalid);  // too large is bad content (exit 2)
  const InputResult<std::string> ok = ReadTextFile(path, 200U);
  ASSERT_TRUE(ok.has_value());
  EXPECT_EQ(ok->size(), 200U);
  // A stream (standard input for "-"): the same limit, its bytes exactly, and a failed stream refused by name.
  std::istringstream exact(std::string(100, 'x') + std::string(1, '\0') + "y");
  const InputResult<std::string> read = ReadTextStream(exact, "standard input", 102U);
  ASSERT_TRUE(read.has_value());
  EXPECT_EQ(*read, std::string(100, 'x') + std::string(1, '\0') + "y");
  std::istringstream over(std::string(103, 'x'));
  const InputResult<std::string> too_long = ReadTextStream(over, "standard input", 102U);
  ASSERT_FALSE(too_long.has_value());
  EXPECT_EQ(too_long.error().reason, "standard input is larger than the limit of 102 bytes");
  std::istringstream failed("{}");
  failed.setstate(std::ios::badbit);
  const InputResult<std::string> bad = ReadTextStream(failed, "standard input", 102U);
  ASSERT_FALSE(bad.has_value());
  EXPECT_EQ(bad.error().reason, "cannot read standard input");
  EXPECT_EQ(bad.error().kind, InputErrorKind::kUnreadable);
  EXPECT_EQ(too_long.error().kind, InputErrorKind::kInvalid);
}

// [utest->req~cli.atomic-output~2]
TEST(SessionTest, GivenUnwritableTarget_WhenWritingAtomically_ThenReasonAndNoFile) {
  Trace("req~cli.atomic-output~2");
  const test::ScratchDir dir;
  const std::string target = dir.Path("out.json");
  EXPECT_TRUE(WriteFileAtomically(target, "{}\n").has_value());
  EXPECT_EQ(test::ReadFile(target), "{}\n");
  // Replacing an existing file leaves no temporary behind.
  EXPECT_TRUE(WriteFileAtomically(target, "{\"a\":1}\n").has_value());
  EXPECT_EQ(test::ReadFile(target), "{\"a\":1}\n");
  EXPECT_EQ(dir.Files().size(), 1U);
  // A folder that does not exist: the reason names the temporary file.
  const InputResult<void> failure = WriteFileAtomically(dir.Path("no/such/dir/out.json"), "x");
  ASSERT_FALSE(failure.has_value());
  EXPECT_EQ(failure.error().kind, InputErrorKind::kUnwritable);
  EXPECT_EQ(failure.error().path, "$");
  EXPECT_NE(failure.error().reason.find("cannot create"), std::string::npos);
  // The target is a folder: rename fails, nothing is left behind.
  const std::string folder = dir.Path("folder");
  std::filesystem::create_directory(folder);
  std::filesystem::create_directory(folder + "/inner");
  const InputResult<void> rename = WriteFileAtomically(folder, "x");
  ASSERT_FALSE(rename.has_value());
  EXPECT_EQ(rename.error().kind, InputErrorKind::kUnwritable);
  EXPECT_NE(rename.error().reason.find("cannot rename"), std::string::npos);
  EXPECT_EQ(dir.Files().size(), 2U);
}

// [utest->req~acquire.session-sink~1]
TEST(SessionTest, GivenASessionFile_WhenStoringSessions_ThenTheFileHoldsTheLastAndARefusalNamesTheFile) {
  Trace("req~acquire.session-sink~1");
  const test::ScratchDir dir;
  Session session;
  session.hand_eye = std::vector<HandEyeStation>{
      HandEyeStation{MakePose(RotationExp(Vec3(0.1, 0.2, 0.3)), Vec3(1.0, 2.0, 3.0)), Pose::Identity()}};
  SessionFile file(dir.Path("s.json"));
  EXPECT_EQ(file.Path(), dir.Path("s.json"));
  SessionSink& sink = file;  // used through the interface, as the acquisition does
  ASSERT_TRUE(sink.Store(session).has_value());
  EXPECT_EQ(test::ReadFile(dir.Path("s.json")), SerializeSession(session));
  session.hand_eye->push_back(session.hand_eye->front());
  ASSERT_TRUE(sink.Store(session).has_value());
  const InputResult<Session> back = ParseSession(test::ReadFile(dir.Path("s.json")));
  ASSERT_TRUE(back.has_value()) << back.error().path << ": " << back.error().reason;
  EXPECT_EQ(back->hand_eye->size(), 2U);
  EXPECT_EQ(dir.Files(), std::vector<std::string>{"s.json"});
  // A file that cannot be written: refused as unwritable, naming it.
  SessionFile nowhere(dir.Path("no/such/dir/s.json"));
  const InputResult<void> refused = nowhere.Store(session);
  ASSERT_FALSE(refused.has_value());
  EXPECT_EQ(refused.error().kind, InputErrorKind::kUnwritable);
  EXPECT_NE(refused.error().reason.find("no/such/dir/s.json"), std::string::npos) << refused.error().reason;
}

// [utest->req~cli.atomic-output~2]
TEST(SessionTest, GivenABareFileName_WhenWritingAtomically_ThenTheTemporaryIsInTheCurrentFolderAndNothingIsLeft) {
  Trace("req~cli.atomic-output~2");
  const test::ScratchDir dir;
  const std::filesystem::path before = std::filesystem::current_path();
  std::filesystem::current_path(dir.Path(""));
  const InputResult<void> written = WriteFileAtomically("plain.json", "{\"b\":2}\n");
  std::filesystem::current_path(before);
  EXPECT_TRUE(written.has_value()) << (written ? std::string() : written.error().reason);
  EXPECT_EQ(test::ReadFile(dir.Path("plain.json")), "{\"b\":2}\n");
  EXPECT_EQ(dir.Files(), std::vector<std::string>{"plain.json"});
}

// [utest->req~cli.atomic-output~2]
TEST(SessionTest, GivenDiskFullDuringWrite_WhenWritingAtomically_ThenReasonAndNothingLeft) {
  Trace("req~cli.atomic-output~2");
  const test::ScratchDir dir;
  // A file-size limit of 16 bytes stands in for a full disk: the write fails
  // with EFBIG (SIGXFSZ ignored) after the temporary file was created.
  struct rlimit saved {};
  ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &saved), 0);
  const auto old_handler = std::signal(SIGXFSZ, SIG_IGN);
  struct rlimit small = saved;
  small.rlim_cur = 16U;
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &small), 0);
  const InputResult<void> failure = WriteFileAtomically(dir.Path("out.json"), std::string(100000, 'x'));
  (void)::setrlimit(RLIMIT_FSIZE, &saved);
  (void)std::signal(SIGXFSZ, old_handler);
  ASSERT_FALSE(failure.has_value());
  EXPECT_EQ(failure.error().kind, InputErrorKind::kUnwritable);
  EXPECT_NE(failure.error().reason.find("cannot write"), std::string::npos);
  EXPECT_TRUE(dir.Files().empty());
}

// [utest->req~session.strict-json~1]
TEST(SessionTest, GivenDuplicateKeysOrANulByte_WhenParsing_ThenRefusedWithThePathOrTheOffset) {
  Trace("req~session.strict-json~1");
  const json j = SmallSessionJson();
  const std::string full = j.dump();
  ASSERT_TRUE(ParseSession(full).has_value());
  ASSERT_EQ(full.front(), '{');
  const auto after_brace = [&full](const std::string& member) { return "{" + member + "," + full.substr(1U); };
  // The fourth station with its base_T_flange twice (the first copy a different pose).
  const std::string station = j["hand_eye"][3].dump();
  ASSERT_EQ(full.find(station), full.rfind(station));
  const std::string twice = "{\"base_T_flange\":" + j["hand_eye"][0]["base_T_flange"].dump() + "," + station.substr(1U);
  std::string dup_station = full;
  dup_station.replace(full.find(station), station.size(), twice);
  // The second sample of p1 with tracker_T_probe twice: a path through an object in an array in an object.
  const std::string sample = j["teeth"]["p1"][1].dump();
  const std::string sample_twice =
      "{\"tracker_T_probe\":" + j["teeth"]["p1"][1]["tracker_T_probe"].dump() + "," + sample.substr(1U);
  std::string dup_sample = full;
  dup_sample.replace(full.find(sample), sample.size(), sample_twice);
  struct Case {
    const char* name;
    std::string text;
    std::string path;
    std::string reason;
  };
  const std::vector<Case> cases = {
      {"two schema keys", after_brace("\"schema\":\"sawcal.session.v1\""), "schema", "key appears more than once"},
      {"two hand_eye arrays", after_brace("\"hand_eye\":[]"), "hand_eye", "key appears more than once"},
      {"a station's pose twice", dup_station, "hand_eye[3].base_T_flange", "key appears more than once"},
      {"a tooth sample's pose twice", dup_sample, "teeth.p1[1].tracker_T_probe", "key appears more than once"},
      {"a NUL and more after a valid document", full + std::string(1U, '\0') + "{not json", "$",
       "NUL byte at offset " + std::to_string(full.size())},
      // Keys that are not plain names are bracketed, so the path is never empty
      // (the fuzzer's find: two empty keys at the top once gave path "").
      {"two empty keys at the top", R"({"":"mm","":[0e999,0,5]})", R"($[""])", "key appears more than once"},
      {"an empty key twice in a station", after_brace(R"("hand_eye":[{"":1,"":2}])"), R"(hand_eye[0][""])",
       "key appears more than once"},
      {"a dotted key twice", R"({"a.b":1,"a.b":2})", R"($["a.b"])", "key appears more than once"},
      {"a quote, a backslash and a control byte", "{\"q\\\"b\\\\\\u0001\":1,\"q\\\"b\\\\\\u0001\":2}",
       R"($["q\"b\\\x01"])", "key appears more than once"},
      {"a long key, cut", "{\"" + std::string(60U, 'k') + ".\":1,\"" + std::string(60U, 'k') + ".\":2}",
       "$[\"" + std::string(40U, 'k') + "...\"]", "key appears more than once"},
  };
  ASSERT_EQ(std::size(cases), 10U);  // the table's size: an emptied or cut table fails
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const InputError e = ParseError(c.text);
    EXPECT_EQ(e.path, c.path);
    EXPECT_NE(e.reason.find(c.reason), std::string::npos) << e.reason;
  }
  // Equal keys in different objects are fine (every station has base_T_flange).
  EXPECT_TRUE(ParseSession(full).has_value());
}

// [utest->req~cli.atomic-output~2]
TEST(SessionTest, GivenAPlantedLinkALongNameAndAFileMode_WhenWritingAtomically_ThenLinkTargetSafeNameWorksModeKept) {
  Trace("req~cli.atomic-output~2");
  const test::ScratchDir dir;
  // The old predictable temporary name, planted as a link to a file of someone else's.
  const std::string victim = dir.Write("victim.txt", "precious");
  const std::string target = dir.Path("out.json");
  const std::string planted = target + ".tmp." + std::to_string(::getpid());
  ASSERT_EQ(::symlink(victim.c_str(), planted.c_str()), 0);
  ASSERT_TRUE(WriteFileAtomically(target, "{}\n").has_value());
  EXPECT_EQ(test::ReadFile(victim), "precious");
  EXPECT_EQ(test::ReadFile(target), "{}\n");
  // A new file gets 0666 less the umask; a replaced file keeps its mode.
  const mode_t mask = ::umask(022);
  struct stat st {};
  ASSERT_EQ(::stat(target.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777U, 0666U & ~static_cast<unsigned>(mask));
  ASSERT_EQ(::chmod(target.c_str(), 0640), 0);
  ASSERT_TRUE(WriteFileAtomically(target, "{\"b\":2}\n").has_value());
  ASSERT_EQ(::stat(target.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777U, 0640U);
  (void)::umask(mask);
  // A name of NAME_MAX (255) bytes.
  const std::string long_name = dir.Path(std::string(250U, 'n') + ".json");
  const InputResult<void> long_written = WriteFileAtomically(long_name, "long\n");
  EXPECT_TRUE(long_written.has_value()) << (long_written ? std::string() : long_written.error().reason);
  EXPECT_EQ(test::ReadFile(long_name), "long\n");
  // Nothing else was left in the folder: victim, link, target, long name.
  EXPECT_EQ(dir.Files().size(), 4U);
  // A folder path too long for the temporary name is refused before anything is made.
  const InputResult<void> too_long = WriteFileAtomically(std::string(5000U, 'd') + "/x.json", "x");
  ASSERT_FALSE(too_long.has_value());
  EXPECT_EQ(too_long.error().kind, InputErrorKind::kUnwritable);
  EXPECT_NE(too_long.error().reason.find("longer than 4095 bytes"), std::string::npos) << too_long.error().reason;
}

// [utest->req~cli.atomic-output~2]
TEST(SessionTest, GivenSigtermDuringAnAtomicWrite_WhenTheProcessEnds_ThenNoTemporaryFileIsLeft) {
  Trace("req~cli.atomic-output~2");
  const test::ScratchDir dir;
  const std::string target = dir.Path("out.json");
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    // In the child: a file-size limit makes the write raise SIGXFSZ while the
    // temporary file exists; its handler sends SIGTERM, as an operator would.
    InstallTempFileCleanup();
    (void)std::signal(SIGXFSZ, [](int) { (void)std::raise(SIGTERM); });
    struct rlimit small {};
    (void)::getrlimit(RLIMIT_FSIZE, &small);
    small.rlim_cur = 1024U;
    (void)::setrlimit(RLIMIT_FSIZE, &small);
    (void)WriteFileAtomically(target, std::string(100000U, 'x'));
    _exit(0);  // not reached: SIGTERM ends the child
  }
  int status = 0;
  ASSERT_EQ(waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFSIGNALED(status)) << "exit status " << status;
  EXPECT_EQ(WTERMSIG(status), SIGTERM);
  EXPECT_TRUE(dir.Files().empty()) << dir.Files().front();
}

// [utest->req~session.cost-bound~1]
TEST(SessionTest, GivenASectionOverTheLimitOrTooManyValues_WhenParsing_ThenRefusedWithTheCount) {
  Trace("req~session.cost-bound~1");
  json j = SmallSessionJson();
  const json station = j["hand_eye"][0];
  const json sample = j["teeth"]["p2"][0];
  const json pivot = j["pivot"][0];
  // Exactly at the limit is accepted by the reader…
  json at = j;
  at["hand_eye"] = json::array();
  for (std::size_t i = 0U; i < kMaxSectionEntries; ++i) {
    at["hand_eye"].push_back(station);
  }
  const InputResult<Session> accepted = ParseSession(at.dump());
  ASSERT_TRUE(accepted.has_value()) << accepted.error().path << ": " << accepted.error().reason;
  EXPECT_EQ(accepted->hand_eye->size(), kMaxSectionEntries);
  // …one more is not, in every section.
  struct Case {
    const char* section;
    const json* entry;
  };
  for (const Case& c : {Case{"hand_eye", &station}, Case{"pivot", &pivot}, Case{"teeth.p2", &sample}}) {
    SCOPED_TRACE(c.section);
    json over = j;
    json& arr = (std::string(c.section) == "teeth.p2") ? over["teeth"]["p2"] : over[c.section];
    arr = json::array();
    for (std::size_t i = 0U; i <= kMaxSectionEntries; ++i) {
      arr.push_back(*c.entry);
    }
    const InputError e = ParseError(over.dump());
    EXPECT_EQ(e.path, c.section);
    EXPECT_EQ(e.reason, "5001 entries, more than the limit of 5000 per section");
  }
  // A document of more values than any session needs (here ignored ones) is
  // refused, whether a number or a container's start crosses the limit.
  const auto ignored = [](const std::string& item) {
    std::string text = R"({"schema": "sawcal.session.v1", "units": "mm", "ignored": [)";
    text.reserve(text.size() + (item.size() + 1U) * (kMaxJsonValues + 1U) + 16U);
    for (std::size_t i = 0U; i < kMaxJsonValues; ++i) {
      text += item + ",";
    }
    return text + item + "]}";
  };
  for (const char* item : {"0", "[]"}) {
    const InputError e = ParseError(ignored(item));
    EXPECT_EQ(e.path, "$") << item;
    EXPECT_NE(e.reason.find("more than 2000000 JSON values"), std::string::npos) << e.reason;
  }
}

/// A change to a valid document, and the refusal it must cause.
struct Mutation {
  void (*mutate)(json&);
  const char* path;
  const char* reason;
};

void ExpectRefusals(const json& valid, const std::vector<Mutation>& cases) {
  ASSERT_FALSE(cases.empty());  // each caller's table size is asserted where it is built
  for (const Mutation& c : cases) {
    json bad = valid;
    c.mutate(bad);
    const InputError e = ParseError(bad.dump());
    EXPECT_EQ(e.path, c.path);
    EXPECT_NE(e.reason.find(c.reason), std::string::npos) << e.reason;
  }
}

// [utest->req~acquire.recording~1]
TEST(SessionTest, GivenARecording_WhenSerializingAndParsing_ThenRoundTripAndEveryFieldTyped) {
  Trace("req~acquire.recording~1");
  Session s = SmallSession().session;
  s.recording = Recording{"NDI Vega", "P9-01234", "AUBO-i5", "A5-777", "marker", "probe", ""};
  const InputResult<Session> back = ParseSession(SerializeSession(s));
  ASSERT_TRUE(back.has_value()) << back.error().path << ": " << back.error().reason;
  ASSERT_TRUE(back->recording.has_value());
  EXPECT_EQ(back->recording->tracker_model, "NDI Vega");
  EXPECT_EQ(back->recording->tracker_serial, "P9-01234");
  EXPECT_EQ(back->recording->arm_model, "AUBO-i5");
  EXPECT_EQ(back->recording->arm_serial, "A5-777");
  EXPECT_EQ(back->recording->marker_tool, "marker");
  EXPECT_EQ(back->recording->probe_tool, "probe");
  EXPECT_FALSE(ParseSession(SerializeSession(SmallSession().session))->recording.has_value());
  json j = json::parse(SerializeSession(s));
  const std::vector<Mutation> cases = {
      {[](json& d) { d["recording"] = 3; }, "recording", "expected an object"},
      {[](json& d) { d["recording"].erase("arm"); }, "recording.arm", "missing"},
      {[](json& d) { d["recording"]["tracker"] = "vega"; }, "recording.tracker", "expected an object"},
      {[](json& d) { d["recording"]["tracker"]["serial"] = 1234; }, "recording.tracker.serial", "expected a string"},
      {[](json& d) { d["recording"]["arm"].erase("model"); }, "recording.arm.model", "missing"},
      {[](json& d) { d["recording"]["probe_tool"] = nullptr; }, "recording.probe_tool", "expected a string"},
  };
  ASSERT_EQ(cases.size(), 6U);  // the table's size: an emptied or cut table fails
  ExpectRefusals(j, cases);
}

// [utest->req~session.one-recording~1]
TEST(SessionTest, GivenARecordingId_WhenSerializing_ThenEverySampleIsTaggedAndAMixedSessionIsRefused) {
  Trace("req~session.one-recording~1");
  Session s = SmallSession().session;
  s.recording = Recording{"NDI Vega", "P9-01234", "AUBO-i5", "A5-777", "marker", "probe", "0123456789abcdef"};
  const std::string text = SerializeSession(s);
  const InputResult<Session> back = ParseSession(text);
  ASSERT_TRUE(back.has_value()) << back.error().path << ": " << back.error().reason;
  EXPECT_EQ(back->recording->id, "0123456789abcdef");
  const json j = json::parse(text);
  EXPECT_EQ(j["recording"]["id"], "0123456789abcdef");
  std::size_t tagged = 0U;
  for (const json& station : j["hand_eye"]) {
    EXPECT_EQ(station.at("recording"), "0123456789abcdef");
    ++tagged;
  }
  for (const json& sample : j["pivot"]) {
    EXPECT_EQ(sample.at("recording"), "0123456789abcdef");
    ++tagged;
  }
  for (const char* name : {"p1", "p2", "p3"}) {
    for (const json& sample : j["teeth"][name]) {
      EXPECT_EQ(sample.at("recording"), "0123456789abcdef");
      ++tagged;
    }
  }
  EXPECT_EQ(tagged,
            s.hand_eye->size() + s.pivot->size() + (*s.teeth)[0].size() + (*s.teeth)[1].size() + (*s.teeth)[2].size());
  // Without an id nothing is tagged (files written before the id existed).
  const json untagged = json::parse(SerializeSession(SmallSession().session));
  EXPECT_FALSE(untagged["hand_eye"][0].contains("recording"));
  const std::vector<Mutation> cases = {
      {[](json& d) { d["hand_eye"][2]["recording"] = "fedcba9876543210"; }, "hand_eye[2].recording",
       "a sample of recording 'fedcba9876543210' in the session of recording '0123456789abcdef'"},
      {[](json& d) { d["pivot"][0].erase("recording"); }, "pivot[0].recording",
       "missing: every sample of recording '0123456789abcdef' carries its id"},
      {[](json& d) { d["teeth"]["p3"][1]["recording"] = 7; }, "teeth.p3[1].recording", "expected a string"},
      {[](json& d) { d["recording"].erase("id"); }, "hand_eye[0].recording",
       "in a session that names no recording (recording.id)"},
      {[](json& d) {
         d.erase("recording");
         d["teeth"]["p2"] = json::array({d["teeth"]["p2"][0]});
       },
       "hand_eye[0].recording", "in a session that names no recording"},
      {[](json& d) { d["recording"]["id"] = "0123456789ABCDEF"; }, "recording.id",
       "'0123456789ABCDEF' is not a recording id (16 hexadecimal digits)"},
      {[](json& d) { d["recording"]["id"] = "0123456789abcde"; }, "recording.id", "is not a recording id"},
      {[](json& d) { d["recording"]["id"] = "0123456789abcdeg"; }, "recording.id", "is not a recording id"},
      {[](json& d) { d["recording"]["id"] = 12; }, "recording.id", "expected a string"},
  };
  ASSERT_EQ(cases.size(), 9U);  // the table's size: an emptied or cut table fails
  ExpectRefusals(j, cases);
  EXPECT_TRUE(IsRecordingId("0123456789abcdef"));
  EXPECT_TRUE(IsRecordingId("ffffffffffffffff"));
  EXPECT_FALSE(IsRecordingId(""));
  EXPECT_FALSE(IsRecordingId("0123456789abcdef0"));
  EXPECT_FALSE(IsRecordingId("0123456789abcde/"));
  EXPECT_FALSE(IsRecordingId("0123456789abcde:"));
  EXPECT_FALSE(IsRecordingId("0123456789abcde`"));
}

/// SmallSessionJson with teeth p4 (two pose stations) and p5 (one tip station)
/// and a blade face 0.6 mm below the mid-plane: point 0 a single touch (tip),
/// point 1 a fixed point touched from three stations (poses).
json WithExtraTeethAndFace() {
  json j = SmallSessionJson();
  json tip = j["teeth"]["p1"][2];
  tip.erase("tracker_T_probe");
  tip["tracker_p_tip"] = {10.5, -20.25, -1500.0};
  j["teeth"]["p4"] = json::array({j["teeth"]["p1"][0], j["teeth"]["p1"][1]});
  j["teeth"]["p5"] = json::array({tip});
  json face_tip = j["teeth"]["p2"][0];
  face_tip.erase("tracker_T_probe");
  face_tip["tracker_p_tip"] = {1.0, 2.0, -1400.0};
  j["blade_face"] = {
      {"offset_mm", -0.6},
      {"points", json::array({json::array({face_tip}),
                              json::array({j["teeth"]["p3"][0], j["teeth"]["p3"][1], j["teeth"]["p3"][2]})})}};
  return j;
}

/// A session in memory with both new sections, every station's numbers at full
/// precision (0.1 * 3 is not 0.3).
Session WithExtraTeethAndFaceSession(const std::string& recording_id) {
  Session s = SmallSession().session;
  if (!recording_id.empty()) {
    s.recording = Recording{"NDI Vega", "P9-01234", "AUBO-i5", "A5-777", "marker", "probe", recording_id};
  }
  const std::array<std::vector<RecordedToothSample>, 3>& teeth = *s.teeth;
  RecordedToothSample tip = teeth[0][1];
  tip.tracker_T_probe.reset();
  tip.tracker_p_tip = Vec3(0.1 * 3.0, -1.0 / 3.0, -1500.0 + (1.0 / 7.0));
  s.extra_teeth = {PointStations{teeth[0][0], tip}, PointStations{teeth[1][2]},
                   PointStations{teeth[2][3], teeth[2][4]}};
  BladeFace face;
  face.offset_mm = -0.1 * 7.0;
  face.points = {PointStations{tip}, PointStations{teeth[1][0], teeth[1][1], teeth[1][2]}};
  s.blade_face = face;
  return s;
}

::testing::AssertionResult SameStations(const PointStations& expected, const PointStations& actual) {
  if (expected.size() != actual.size()) {
    return ::testing::AssertionFailure() << expected.size() << " stations expected, " << actual.size() << " read";
  }
  for (std::size_t i = 0U; i < expected.size(); ++i) {
    const RecordedToothSample& e = expected[i];
    const RecordedToothSample& a = actual[i];
    if ((e.base_T_flange.matrix() != a.base_T_flange.matrix()) ||
        (e.tracker_T_probe.has_value() != a.tracker_T_probe.has_value()) ||
        (e.tracker_p_tip.has_value() != a.tracker_p_tip.has_value()) ||
        (e.tracker_T_probe && (e.tracker_T_probe->matrix() != a.tracker_T_probe->matrix())) ||
        (e.tracker_p_tip && (*e.tracker_p_tip != *a.tracker_p_tip))) {
      return ::testing::AssertionFailure() << "station " << i << " differs";
    }
  }
  return ::testing::AssertionSuccess();
}

// [utest->req~session.extra-teeth~1]
TEST(SessionTest, GivenTeethP4AndP5_WhenParsing_ThenReadInOrderWithTheirStations) {
  Trace("req~session.extra-teeth~1");
  json j = WithExtraTeethAndFace();
  j.erase("blade_face");
  // Keys not of the form p<digits> are still ignored.
  j["teeth"]["p4_note"] = "touched twice";
  j["teeth"]["P7"] = json::array();
  j["teeth"]["px"] = 1;
  j["teeth"]["p"] = 2;
  const InputResult<Session> sut = ParseSession(j.dump());
  ASSERT_TRUE(sut.has_value()) << sut.error().path << ": " << sut.error().reason;
  const InputResult<Session> plain = ParseSession(SmallSessionJson().dump());
  ASSERT_TRUE(plain.has_value());
  EXPECT_TRUE(plain->extra_teeth.empty());
  EXPECT_FALSE(plain->blade_face.has_value());
  EXPECT_FALSE(sut->blade_face.has_value());
  ASSERT_EQ(sut->extra_teeth.size(), 2U);
  // p4 holds p1's first two stations, read by the same code.
  EXPECT_TRUE(SameStations(PointStations{(*plain->teeth)[0][0], (*plain->teeth)[0][1]}, sut->extra_teeth[0]));
  ASSERT_EQ(sut->extra_teeth[1].size(), 1U);
  const RecordedToothSample& tip = sut->extra_teeth[1][0];
  EXPECT_FALSE(tip.tracker_T_probe.has_value());
  ASSERT_TRUE(tip.tracker_p_tip.has_value());
  EXPECT_EQ(*tip.tracker_p_tip, Vec3(10.5, -20.25, -1500.0));
  EXPECT_EQ(tip.base_T_flange.matrix(), (*plain->teeth)[0][2].base_T_flange.matrix());
  // p1 to p3 are as before.
  for (std::size_t k = 0U; k < 3U; ++k) {
    EXPECT_TRUE(SameStations((*plain->teeth)[k], (*sut->teeth)[k])) << k;
  }
  // Ten extra teeth: p10 sorts before p4 as text, but is read as the seventh.
  json ten = SmallSessionJson();
  for (std::size_t n = 4U; n <= 13U; ++n) {
    ten["teeth"]["p" + std::to_string(n)] = json::array({ten["teeth"]["p1"][(n - 4U) % 6U]});
    ten["teeth"]["p" + std::to_string(n)][0]["base_T_flange"][0][3] = static_cast<double>(n);
  }
  const InputResult<Session> many = ParseSession(ten.dump());
  ASSERT_TRUE(many.has_value()) << many.error().path << ": " << many.error().reason;
  ASSERT_EQ(many->extra_teeth.size(), 10U);
  for (std::size_t k = 0U; k < 10U; ++k) {
    EXPECT_EQ(many->extra_teeth[k][0].base_T_flange(0, 3), static_cast<double>(k + 4U)) << k;
  }
}

// [utest->req~session.blade-face~1]
TEST(SessionTest, GivenABladeFaceWithAndWithoutAnOffset_WhenParsing_ThenPointsStationsAndOffsetRead) {
  Trace("req~session.blade-face~1");
  json j = WithExtraTeethAndFace();
  const InputResult<Session> sut = ParseSession(j.dump());
  ASSERT_TRUE(sut.has_value()) << sut.error().path << ": " << sut.error().reason;
  EXPECT_EQ(sut->extra_teeth.size(), 2U);
  ASSERT_TRUE(sut->blade_face.has_value());
  ASSERT_TRUE(sut->blade_face->offset_mm.has_value());
  EXPECT_EQ(*sut->blade_face->offset_mm, -0.6);
  ASSERT_EQ(sut->blade_face->points.size(), 2U);
  // A single touch, tip form.
  ASSERT_EQ(sut->blade_face->points[0].size(), 1U);
  const RecordedToothSample& touch = sut->blade_face->points[0][0];
  EXPECT_FALSE(touch.tracker_T_probe.has_value());
  ASSERT_TRUE(touch.tracker_p_tip.has_value());
  EXPECT_EQ(*touch.tracker_p_tip, Vec3(1.0, 2.0, -1400.0));
  // A fixed point from three stations, pose form: p3's first three.
  EXPECT_TRUE(SameStations(PointStations{(*sut->teeth)[2][0], (*sut->teeth)[2][1], (*sut->teeth)[2][2]},
                           sut->blade_face->points[1]));
  EXPECT_TRUE(sut->blade_face->points[1][2].tracker_T_probe.has_value());
  // Without offset_mm: absent (estimated later), the points the same; at the limits: accepted.
  j["blade_face"].erase("offset_mm");
  const InputResult<Session> estimated = ParseSession(j.dump());
  ASSERT_TRUE(estimated.has_value()) << estimated.error().path << ": " << estimated.error().reason;
  EXPECT_FALSE(estimated->blade_face->offset_mm.has_value());
  EXPECT_EQ(estimated->blade_face->points.size(), 2U);
  EXPECT_TRUE(SameStations(sut->blade_face->points[1], estimated->blade_face->points[1]));
  for (const double limit : {10.0, -10.0, 0.0}) {
    j["blade_face"]["offset_mm"] = limit;
    const InputResult<Session> edge = ParseSession(j.dump());
    ASSERT_TRUE(edge.has_value()) << limit << ": " << edge.error().path << ": " << edge.error().reason;
    EXPECT_EQ(*edge->blade_face->offset_mm, limit);
  }
  // kMaxBladePoints points are accepted.
  j["blade_face"]["points"] = json::array();
  for (std::size_t i = 0U; i < kMaxBladePoints; ++i) {
    j["blade_face"]["points"].push_back(json::array({j["teeth"]["p1"][i % 6U]}));
  }
  const InputResult<Session> full = ParseSession(j.dump());
  ASSERT_TRUE(full.has_value()) << full.error().path << ": " << full.error().reason;
  EXPECT_EQ(full->blade_face->points.size(), kMaxBladePoints);
}

// [utest->req~session.extra-teeth~1] [utest->req~session.blade-face~1]
TEST(SessionTest, GivenExtraTeethAndABladeFace_WhenSerializingAndParsing_ThenBitExactRoundTrip) {
  Trace("req~session.extra-teeth~1,req~session.blade-face~1");
  const Session s = WithExtraTeethAndFaceSession("");
  const std::string text = SerializeSession(s);
  const json j = json::parse(text);
  EXPECT_TRUE(j["teeth"].contains("p4"));
  EXPECT_TRUE(j["teeth"].contains("p6"));
  EXPECT_FALSE(j["teeth"].contains("p7"));
  EXPECT_EQ(j["blade_face"]["points"].size(), 2U);
  const InputResult<Session> back = ParseSession(text);
  ASSERT_TRUE(back.has_value()) << back.error().path << ": " << back.error().reason;
  ASSERT_EQ(back->extra_teeth.size(), s.extra_teeth.size());
  for (std::size_t k = 0U; k < s.extra_teeth.size(); ++k) {
    EXPECT_TRUE(SameStations(s.extra_teeth[k], back->extra_teeth[k])) << "p" << (k + 4U);
  }
  for (std::size_t k = 0U; k < 3U; ++k) {
    EXPECT_TRUE(SameStations((*s.teeth)[k], (*back->teeth)[k])) << k;
  }
  ASSERT_TRUE(back->blade_face.has_value());
  ASSERT_TRUE(back->blade_face->offset_mm.has_value());
  EXPECT_EQ(*back->blade_face->offset_mm, *s.blade_face->offset_mm);  // bit for bit: -0.7000000000000001
  ASSERT_EQ(back->blade_face->points.size(), s.blade_face->points.size());
  for (std::size_t i = 0U; i < s.blade_face->points.size(); ++i) {
    EXPECT_TRUE(SameStations(s.blade_face->points[i], back->blade_face->points[i])) << i;
  }
  EXPECT_EQ(SerializeSession(*back), text);
  // Without an offset, none is written and none is read; without the sections, none is written.
  Session estimated = s;
  estimated.blade_face->offset_mm.reset();
  const std::string estimated_text = SerializeSession(estimated);
  EXPECT_FALSE(json::parse(estimated_text)["blade_face"].contains("offset_mm"));
  const InputResult<Session> estimated_back = ParseSession(estimated_text);
  ASSERT_TRUE(estimated_back.has_value()) << estimated_back.error().path << ": " << estimated_back.error().reason;
  EXPECT_FALSE(estimated_back->blade_face->offset_mm.has_value());
  EXPECT_EQ(SerializeSession(*estimated_back), estimated_text);
  const json plain = json::parse(SerializeSession(SmallSession().session));
  EXPECT_FALSE(plain.contains("blade_face"));
  EXPECT_EQ(plain["teeth"].size(), 3U);
  // Sections a reader would refuse are still written, so the refusal is made on reading, not lost.
  Session orphan;
  orphan.extra_teeth = s.extra_teeth;
  orphan.blade_face = s.blade_face;
  EXPECT_EQ(ParseError(SerializeSession(orphan)).path, "teeth.p1");
  orphan.extra_teeth.clear();
  EXPECT_EQ(ParseError(SerializeSession(orphan)).path, "blade_face");
}

// [utest->req~session.extra-teeth~1]
TEST(SessionTest, GivenBadTeethBeyondP3_WhenParsing_ThenRefusedWithThePathAndTheRule) {
  Trace("req~session.extra-teeth~1");
  json j = WithExtraTeethAndFace();
  j.erase("blade_face");
  ASSERT_TRUE(ParseSession(j.dump()).has_value());
  const std::vector<Mutation> cases = {
      {[](json& d) {
         d["teeth"]["p6"] = d["teeth"]["p4"];
         d["teeth"].erase("p5");
       },
       "teeth.p6", "teeth beyond p3 must be numbered on from p4 without a gap: p5 is missing"},
      {[](json& d) { d["teeth"].erase("p4"); }, "teeth.p5",
       "teeth beyond p3 must be numbered on from p4 without a gap: p4 is missing"},
      {[](json& d) { d["teeth"]["p40"] = d["teeth"]["p4"]; }, "teeth.p40", "without a gap: p6 is missing"},
      {[](json& d) { d["teeth"]["p04"] = d["teeth"]["p4"]; }, "teeth.p04",
       "ambiguous numbering: 'p04' is not a tooth number (teeth are p1, p2, p3, p4, ..., without a leading zero)"},
      {[](json& d) { d["teeth"]["p0"] = d["teeth"]["p4"]; }, "teeth.p0", "ambiguous numbering: 'p0'"},
      {[](json& d) { d["teeth"]["p01"] = d["teeth"]["p1"]; }, "teeth.p01", "ambiguous numbering: 'p01'"},
      {[](json& d) { d["teeth"]["p4"] = json::array(); }, "teeth.p4", "no stations: a point needs at least one"},
      {[](json& d) { d["teeth"]["p5"] = json::object(); }, "teeth.p5", "expected an array, found an object"},
      {[](json& d) {
         for (std::size_t n = 4U; n <= 3U + kMaxBladePoints + 1U; ++n) {
           d["teeth"]["p" + std::to_string(n)] = json::array({d["teeth"]["p1"][0]});
         }
       },
       "teeth", "65 teeth beyond p3, more than the limit of 64"},
      {[](json& d) { d["teeth"]["p5"][0]["tracker_p_tip"][1] = "x"; }, "teeth.p5[0].tracker_p_tip[1]",
       "expected a number, found a string"},
      {[](json& d) { d["teeth"]["p4"][1]["tracker_T_probe"][1][3] = nullptr; }, "teeth.p4[1].tracker_T_probe[1][3]",
       "expected a number, found null"},
      {[](json& d) {
         d["teeth"]["p4"][0]["tracker_p_tip"] = {1.0, 2.0, 3.0};
       },
       "teeth.p4[0]", "give tracker_T_probe or tracker_p_tip, not both"},
      {[](json& d) { d["teeth"]["p4"][1] = 5; }, "teeth.p4[1]", "expected an object, found a number"},
      // Extra teeth need p1 to p3.
      {[](json& d) { d["teeth"].erase("p2"); }, "teeth.p2", "missing"},
  };
  ASSERT_EQ(cases.size(), 14U);  // the table's size: an emptied or cut table fails
  ExpectRefusals(j, cases);
  // Exactly kMaxBladePoints extra teeth are accepted.
  json at = j;
  for (std::size_t n = 4U; n <= 3U + kMaxBladePoints; ++n) {
    at["teeth"]["p" + std::to_string(n)] = json::array({at["teeth"]["p1"][0]});
  }
  const InputResult<Session> accepted = ParseSession(at.dump());
  ASSERT_TRUE(accepted.has_value()) << accepted.error().path << ": " << accepted.error().reason;
  EXPECT_EQ(accepted->extra_teeth.size(), kMaxBladePoints);
}

// [utest->req~session.blade-face~1]
TEST(SessionTest, GivenABadBladeFace_WhenParsing_ThenRefusedWithThePathAndTheRule) {
  Trace("req~session.blade-face~1");
  const json j = WithExtraTeethAndFace();
  ASSERT_TRUE(ParseSession(j.dump()).has_value());
  const std::vector<Mutation> cases = {
      {[](json& d) { d.erase("teeth"); }, "blade_face",
       "a blade face needs the session's teeth (p1 to p3): its points mean something only in the saw frame"},
      {[](json& d) { d["blade_face"] = json::array(); }, "blade_face", "expected an object, found an array"},
      {[](json& d) { d["blade_face"].erase("points"); }, "blade_face.points", "missing"},
      {[](json& d) {
         d["blade_face"]["points"] = {{"a", 1}};
       },
       "blade_face.points", "expected an array, found an object"},
      {[](json& d) { d["blade_face"]["points"] = json::array(); }, "blade_face.points",
       "no points: a blade face needs at least one"},
      {[](json& d) {
         json& points = d["blade_face"]["points"];
         const json first = points[0];
         while (points.size() <= kMaxBladePoints) {
           points.push_back(first);
         }
       },
       "blade_face.points", "65 points, more than the limit of 64"},
      {[](json& d) { d["blade_face"]["points"][1] = d["teeth"]["p1"][0]; }, "blade_face.points[1]",
       "expected an array, found an object"},
      {[](json& d) { d["blade_face"]["points"][1] = json::array(); }, "blade_face.points[1]",
       "no stations: a point needs at least one"},
      {[](json& d) { d["blade_face"]["offset_mm"] = "0.6"; }, "blade_face.offset_mm",
       "expected a number, found a string"},
      {[](json& d) { d["blade_face"]["offset_mm"] = nullptr; }, "blade_face.offset_mm",
       "expected a number, found null"},
      {[](json& d) { d["blade_face"]["offset_mm"] = 10.5; }, "blade_face.offset_mm",
       "10.5 mm from the blade's mid-plane, more than the limit of 10.0 mm either side"},
      {[](json& d) { d["blade_face"]["offset_mm"] = -1000.0; }, "blade_face.offset_mm",
       "-1000.0 mm from the blade's mid-plane, more than the limit of 10.0 mm"},
      {[](json& d) { d["blade_face"]["points"][1][2]["tracker_T_probe"][1][3] = "1"; },
       "blade_face.points[1][2].tracker_T_probe[1][3]", "expected a number, found a string"},
      {[](json& d) {
         d["blade_face"]["points"][1][0]["base_T_flange"][2] = {1.0, 2.0};
       },
       "blade_face.points[1][0].base_T_flange[2]", "expected a row of 4 numbers, found an array of 2"},
      {[](json& d) {
         d["blade_face"]["points"][0][0]["tracker_p_tip"] = {1.0, 2.0};
       },
       "blade_face.points[0][0].tracker_p_tip", "expected an array of 3 numbers, found an array of 2"},
      {[](json& d) { d["blade_face"]["points"][0][0].erase("tracker_p_tip"); }, "blade_face.points[0][0]",
       "missing tracker_T_probe or tracker_p_tip"},
      {[](json& d) { d["blade_face"]["points"][1][1] = "station"; }, "blade_face.points[1][1]",
       "expected an object, found a string"},
  };
  ASSERT_EQ(cases.size(), 17U);  // the table's size: an emptied or cut table fails
  ExpectRefusals(j, cases);
  // A face point longer than a section is refused by the section bound.
  json longest = j;
  json& point = longest["blade_face"]["points"][0];
  const json touch = point[0];
  while (point.size() <= kMaxSectionEntries) {
    point.push_back(touch);
  }
  const InputError e = ParseError(longest.dump());
  EXPECT_EQ(e.path, "blade_face.points[0]");
  EXPECT_EQ(e.reason, "5001 entries, more than the limit of 5000 per section");
  // A number that is not finite never reaches the face reader: JSON text cannot
  // hold one, and the document parser refuses an overflow first.
  std::string overflow = j.dump();
  const std::string offset = "\"offset_mm\":-0.6";
  ASSERT_NE(overflow.find(offset), std::string::npos);
  overflow.replace(overflow.find(offset), offset.size(), "\"offset_mm\":1e999");
  const InputError inf = ParseError(overflow);
  EXPECT_EQ(inf.path, "$");
  EXPECT_NE(inf.reason.find("number overflow"), std::string::npos) << inf.reason;
}

// [utest->req~session.extra-teeth~1] [utest->req~session.blade-face~1]
TEST(SessionTest,
     GivenARecordingId_WhenWritingAndReadingExtraTeethAndAFace_ThenEverySampleIsTaggedAndAnUntaggedOneRefused) {
  Trace("req~session.extra-teeth~1,req~session.blade-face~1");
  const Session s = WithExtraTeethAndFaceSession("0123456789abcdef");
  const std::string text = SerializeSession(s);
  const InputResult<Session> back = ParseSession(text);
  ASSERT_TRUE(back.has_value()) << back.error().path << ": " << back.error().reason;
  EXPECT_EQ(SerializeSession(*back), text);
  const json j = json::parse(text);
  std::size_t tagged = 0U;
  for (const char* name : {"p4", "p5", "p6"}) {
    for (const json& sample : j["teeth"][name]) {
      EXPECT_EQ(sample.at("recording"), "0123456789abcdef");
      ++tagged;
    }
  }
  for (const json& point : j["blade_face"]["points"]) {
    for (const json& sample : point) {
      EXPECT_EQ(sample.at("recording"), "0123456789abcdef");
      ++tagged;
    }
  }
  EXPECT_EQ(tagged, 5U + 4U);
  const std::vector<Mutation> cases = {
      {[](json& d) { d["blade_face"]["points"][1][2].erase("recording"); }, "blade_face.points[1][2].recording",
       "missing: every sample of recording '0123456789abcdef' carries its id"},
      {[](json& d) { d["blade_face"]["points"][0][0]["recording"] = "fedcba9876543210"; },
       "blade_face.points[0][0].recording",
       "a sample of recording 'fedcba9876543210' in the session of recording '0123456789abcdef'"},
      {[](json& d) { d["teeth"]["p5"][0].erase("recording"); }, "teeth.p5[0].recording",
       "missing: every sample of recording '0123456789abcdef' carries its id"},
      {[](json& d) { d["teeth"]["p6"][1]["recording"] = 7; }, "teeth.p6[1].recording", "expected a string"},
  };
  ASSERT_EQ(cases.size(), 4U);  // the table's size: an emptied or cut table fails
  ExpectRefusals(j, cases);
}

}  // namespace
}  // namespace sawcal
