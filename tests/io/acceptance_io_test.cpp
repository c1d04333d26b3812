// Acceptance files: the printed defaults read back, every refusal with its
// JSON path, and the verdict's place in a result.
#include <gtest/gtest.h>

#include <string>

#include <nlohmann/json.hpp>

#include "io/verdict_json.hpp"
#include "sawcal/io.hpp"
#include "support/test_support.hpp"

namespace sawcal {
namespace {

using nlohmann::json;

TEST(AcceptanceFileTest, GivenThePrintedDefaults_WhenParsed_ThenTheyReadBackAsTheDefaults) {
  // [utest->req~accept.file~1]
  test::Trace("req~accept.file~1");
  const std::string text = AcceptanceToJson(AcceptanceLimits{});
  const json j = json::parse(text);
  EXPECT_EQ(j["schema"], kAcceptanceSchema);
  EXPECT_EQ(j["limits"]["tcp_r95"]["limit"], 0.5);
  EXPECT_EQ(j["limits"]["tcp_r95"]["unit"], "mm");
  EXPECT_EQ(j["limits"]["blade_normal_r95"]["limit"], 1.0);
  EXPECT_EQ(j["limits"]["fit_chi2_p"]["bound"], "at_least");
  EXPECT_EQ(j["limits"]["rejected_fraction"]["limit"], 0.1);
  EXPECT_EQ(j["limits"]["tooth_stations"]["limit"], 6.0);
  EXPECT_EQ(j["limits"].size(), AcceptanceLimits::kCount);
  // Printed in the order of AcceptanceLimits (an ordered file), schema first.
  EXPECT_EQ(text.find("\"schema\""), text.find('"'));
  EXPECT_LT(text.find("\"tcp_r95\""), text.find("\"tooth_stations\""));

  const InputResult<AcceptanceLimits> back = ParseAcceptance(text, "limits.json");
  ASSERT_TRUE(back) << back.error().path << ": " << back.error().reason;
  EXPECT_EQ(back->source, "limits.json");
  EXPECT_EQ(back->source_sha256, Sha256Hex(text));
  for (std::size_t i = 0U; i < AcceptanceLimits::kCount; ++i) {
    EXPECT_EQ(back->limits[i].value, AcceptanceLimits{}.limits[i].value) << back->limits[i].key;
  }
}

TEST(AcceptanceFileTest, GivenSomeLimits_WhenParsed_ThenTheyReplaceTheirDefaultsAndTheRestStay) {
  // [utest->req~accept.file~1]
  test::Trace("req~accept.file~1");
  const std::string text = R"({"schema": "sawcal.acceptance.v1", "comment": "site limits",
    "limits": {"blade_normal_r95": {"limit": 3.5, "unit": "deg"}, "hand_eye_stations": {"limit": 25, "unit": "count",
               "bound": "at_least", "meaning": "ours"}}})";
  const InputResult<AcceptanceLimits> l = ParseAcceptance(text, "site.json");
  ASSERT_TRUE(l) << l.error().path << ": " << l.error().reason;
  EXPECT_EQ(l->Find("blade_normal_r95")->value, 3.5);
  EXPECT_EQ(l->Find("hand_eye_stations")->value, 25.0);
  EXPECT_EQ(l->Find("tcp_r95")->value, 0.5);
  EXPECT_EQ(json::parse(AcceptanceToJson(*l))["limits"]["blade_normal_r95"]["limit"], 3.5);
  EXPECT_TRUE(ParseAcceptance(R"({"schema": "sawcal.acceptance.v1", "limits": {}})", "x"));
}

TEST(AcceptanceFileTest, GivenABadFile_WhenParsed_ThenItIsRefusedWithTheJsonPathAndTheReason) {
  // [utest->req~accept.file~1]
  test::Trace("req~accept.file~1");
  struct Case {
    const char* name;
    std::string text;
    const char* path;
    const char* reason_part;
  };
  const auto with_limit = [](const std::string& entry) {
    return R"({"schema": "sawcal.acceptance.v1", "limits": {)" + entry + "}}";
  };
  const Case cases[] = {
      {"empty", "", "$", "empty"},
      {"not JSON", "{limits", "$", ""},
      {"an array", "[]", "$", "expected an object"},
      {"no schema", R"({"limits": {}})", "schema", "sawcal.acceptance.v1"},
      {"another schema", R"({"schema": "sawcal.session.v1", "limits": {}})", "schema", "sawcal.acceptance.v1"},
      {"a schema that is not text", R"({"schema": 1, "limits": {}})", "schema", "expected \"sawcal.acceptance.v1\""},
      {"a comment that is not text", R"({"schema": "sawcal.acceptance.v1", "limits": {}, "comment": 1})", "comment",
       "expected a string"},
      {"unknown top key", R"({"schema": "sawcal.acceptance.v1", "limits": {}, "limit": 1})", "limit", "unknown key"},
      {"no limits", R"({"schema": "sawcal.acceptance.v1"})", "limits", "missing"},
      {"limits not an object", R"({"schema": "sawcal.acceptance.v1", "limits": [1]})", "limits",
       "expected an object, found an array"},
      {"unknown check", with_limit(R"("tcp_r99": {"limit": 1, "unit": "mm"})"), "limits.tcp_r99", "unknown check"},
      {"a bare number", with_limit(R"("tcp_r95": 0.5)"), "limits.tcp_r95", "expected an object"},
      {"wrong unit", with_limit(R"("tcp_r95": {"limit": 0.5, "unit": "m"})"), "limits.tcp_r95.unit", "expected \"mm\""},
      {"no unit", with_limit(R"("blade_normal_r95": {"limit": 1})"), "limits.blade_normal_r95.unit",
       "expected \"deg\""},
      {"a unit that is not text", with_limit(R"("tcp_r95": {"limit": 0.5, "unit": 1})"), "limits.tcp_r95.unit",
       "expected \"mm\""},
      {"a null unit", with_limit(R"("tcp_r95": {"limit": 0.5, "unit": null})"), "limits.tcp_r95.unit",
       "expected \"mm\""},
      {"negative limit", with_limit(R"("pivot_rms": {"limit": -0.5, "unit": "mm"})"), "limits.pivot_rms.limit",
       "from 0 to"},
      {"a probability above 1", with_limit(R"("fit_chi2_p": {"limit": 1.5, "unit": "p"})"), "limits.fit_chi2_p.limit",
       "from 0 to 1"},
      {"a fraction above 1", with_limit(R"("rejected_fraction": {"limit": 2, "unit": "fraction"})"),
       "limits.rejected_fraction.limit", "from 0 to 1"},
      {"a count not whole", with_limit(R"("pivot_samples": {"limit": 20.5, "unit": "count"})"),
       "limits.pivot_samples.limit", "whole number"},
      {"a huge limit", with_limit(R"("tcp_r95": {"limit": 1e300, "unit": "mm"})"), "limits.tcp_r95.limit", "from 0 to"},
      {"a string limit", with_limit(R"("tcp_r95": {"limit": "0.5", "unit": "mm"})"), "limits.tcp_r95.limit", "number"},
      {"no limit", with_limit(R"("tcp_r95": {"unit": "mm"})"), "limits.tcp_r95.limit", "missing"},
      {"wrong bound", with_limit(R"("tcp_r95": {"limit": 0.5, "unit": "mm", "bound": "at_least"})"),
       "limits.tcp_r95.bound", "expected \"at_most\""},
      {"a bound that is not text", with_limit(R"("fit_chi2_p": {"limit": 0.01, "unit": "p", "bound": 1})"),
       "limits.fit_chi2_p.bound", "expected \"at_least\""},
      {"a null bound", with_limit(R"("tcp_r95": {"limit": 0.5, "unit": "mm", "bound": null})"), "limits.tcp_r95.bound",
       "expected \"at_most\""},
      {"meaning not text", with_limit(R"("tcp_r95": {"limit": 0.5, "unit": "mm", "meaning": 3})"),
       "limits.tcp_r95.meaning", "expected a string"},
      {"unknown entry key", with_limit(R"("tcp_r95": {"limit": 0.5, "unit": "mm", "max": 1})"), "limits.tcp_r95.max",
       "unknown key"},
      {"a duplicate check",
       with_limit(R"("tcp_r95": {"limit": 0.5, "unit": "mm"}, "tcp_r95": {"limit": 9, "unit": "mm"})"),
       "limits.tcp_r95", "more than once"},
      {"an empty key", with_limit(R"("": {"limit": 0.5, "unit": "mm"})"), "limits[\"\"]", "unknown check"},
  };
  ASSERT_EQ(std::size(cases), 30U);  // the table's size: an emptied or cut table fails
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const InputResult<AcceptanceLimits> r = ParseAcceptance(c.text, "bad.json");
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().path, c.path);
    EXPECT_NE(r.error().reason.find(c.reason_part), std::string::npos) << r.error().reason;
  }
}

TEST(AcceptanceFileTest, GivenAVerdict_WhenAResultIsWritten_ThenAcceptedIsItsFirstKeyAndEveryCheckIsListed) {
  // [utest->req~accept.result~1] [utest->req~accept.provenance~1]
  test::Trace("req~accept.result~1,req~accept.provenance~1");
  Verdict v;
  v.accepted = false;
  v.limits_source = "site.json";
  v.limits_sha256 = std::string(64U, 'b');
  v.limits_changed = {"tcp_r95"};
  AcceptanceCheck computed;
  computed.name = "tcp_r95";
  computed.value = 0.25;
  computed.limit = 0.5;
  computed.unit = "mm";
  computed.passed = true;
  AcceptanceCheck missing;
  missing.name = "blade_normal_r95";
  missing.limit = 1.0;
  missing.unit = "deg";
  v.checks = {computed, missing};
  const io::Json result = {{"schema", "sawcal.result.v1"}, {"aardvark", 1}, {"zebra", 2}};
  Provenance provenance;
  provenance.sawcal_version = "9.9.9";
  provenance.session_file = "s\xff.json";  // not UTF-8: written with U+FFFD
  provenance.session_sha256 = std::string(64U, 'a');
  provenance.arguments = {"calibrate", "s\xff.json"};
  const std::string text = io::WithVerdict(result, v, provenance);
  // The first key of the document is "accepted", then "acceptance", then the result's own.
  const std::size_t first = text.find('"');
  EXPECT_EQ(text.compare(first, 10, "\"accepted\""), 0) << text;
  EXPECT_LT(text.find("\"acceptance\""), text.find("\"aardvark\""));
  const json j = json::parse(text);
  EXPECT_EQ(j["accepted"], false);
  EXPECT_EQ(j["schema"], "sawcal.result.v1");
  EXPECT_EQ(j["acceptance"]["limits_source"], "site.json");
  ASSERT_EQ(j["acceptance"]["checks"].size(), 2U);
  EXPECT_EQ(j["acceptance"]["checks"][0], json({{"name", "tcp_r95"},
                                                {"value", 0.25},
                                                {"limit", 0.5},
                                                {"unit", "mm"},
                                                {"bound", "at_most"},
                                                {"passed", true}}));
  EXPECT_TRUE(j["acceptance"]["checks"][1]["value"].is_null());
  EXPECT_EQ(j["acceptance"]["limits_sha256"], std::string(64U, 'b'));
  EXPECT_EQ(j["acceptance"]["limits_changed"], json({"tcp_r95"}));
  // Keys in the order the requirement lists them: the source first, a check's name first.
  EXPECT_LT(text.find("\"limits_source\""), text.find("\"checks\""));
  EXPECT_LT(text.find("\"name\""), text.find("\"bound\""));
  EXPECT_EQ(j["acceptance"]["checks"][1]["passed"], false);
  EXPECT_LT(text.find("\"acceptance\""), text.find("\"provenance\""));
  EXPECT_EQ(j["provenance"]["sawcal_version"], "9.9.9");
  EXPECT_EQ(j["provenance"]["session_file"], "s\xef\xbf\xbd.json");
  EXPECT_EQ(j["provenance"]["arguments"], json({"calibrate", "s\xef\xbf\xbd.json"}));
  EXPECT_EQ(j["provenance"]["session_sha256"], std::string(64U, 'a'));
  // Without a session (frame) the file and its hash are null.
  const json frame = json::parse(io::WithVerdict(result, v, Provenance{"1", "", "", {"frame"}}));
  EXPECT_TRUE(frame["provenance"]["session_file"].is_null());
  EXPECT_TRUE(frame["provenance"]["session_sha256"].is_null());
  // A hash that is not a SHA-256 as Sha256Hex writes it is written as null, so
  // that what is written always reads back (ReadResult refuses any other text).
  for (const std::string& bad : {std::string(), std::string("abc123"), std::string(64U, 'A'), std::string(65U, 'a'),
                                 std::string(63U, '0') + "g"}) {
    SCOPED_TRACE(bad);
    Provenance odd = provenance;
    odd.session_sha256 = bad;
    const json written = json::parse(io::WithVerdict(result, v, odd));
    EXPECT_TRUE(written["provenance"]["session_sha256"].is_null());
    EXPECT_EQ(written["provenance"]["session_file"], "s\xef\xbf\xbd.json");
  }
}

TEST(AcceptanceFileTest, GivenTheStandardsTestVectors_WhenHashed_ThenSha256MatchesThem) {
  // [utest->req~accept.provenance~1]
  test::Trace("req~accept.provenance~1");
  // FIPS 180-4 examples (one block, two blocks), the empty string, and lengths around the padding edges.
  EXPECT_EQ(Sha256Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(Sha256Hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  EXPECT_EQ(Sha256Hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(Sha256Hex(std::string(1000000U, 'a')), "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
  // Python's hashlib on the same bytes: 55 and 56 bytes straddle the one-block tail, 63 and 64 a whole block.
  const std::pair<std::size_t, const char*> lengths[] = {
      {55U, "d5e285683cd4efc02d021a5c62014694958901005d6f71e89e0989fac77e4072"},
      {56U, "04c26261370ee7541549d16dee320c723e3fd14671e66a099afe0a377c16888e"},
      {63U, "75220b47218278e656f2013bb8f0c455a25eaf01e86c64924e9d48d89776d6f2"},
      {64U, "7ce100971f64e7001e8fe5a51973ecdfe1ced42befe7ee8d5fd6219506b5393c"},
      {119U, "000b48d4edf0fa7bee3c6236ecd2785baa5db4eeb8bb54341b029e0d9fa5fb0c"}};
  for (const auto& [n, hex] : lengths) {
    EXPECT_EQ(Sha256Hex(std::string(n, 'x')), hex) << n;
  }
  std::string binary;
  for (int i = 0; i < 100; ++i) {
    binary += std::string(1U, '\0') + "\xff";
  }
  EXPECT_EQ(Sha256Hex(binary), "1d8f4aa690fea048ce553451118f3f7fcbed9a1685d0d41f9127e7b71725bbcb");
}

}  // namespace
}  // namespace sawcal
