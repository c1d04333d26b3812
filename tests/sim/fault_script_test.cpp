// Tests of the fault-script reader (schema sawcal.faults.v1).
#include <string>
#include <vector>

#include "sawcal/sim/fault_script_io.hpp"
#include "sawcal/sim/session_generator.hpp"
#include "support/test_support.hpp"

namespace sawcal {
namespace {

using test::Trace;

// [utest->req~acquire.fault-script~1]
TEST(FaultScriptTest, GivenEveryKindOfFault_WhenParsing_ThenEachLandsInTheScript) {
  Trace("req~acquire.fault-script~1");
  const InputResult<sim::FaultScript> s = ParseFaultScript(R"({
    "schema": "sawcal.faults.v1",
    "tracker": [
      {"kind": "hide", "tool": "marker", "first_frame": 40, "last_frame": 60},
      {"kind": "drop", "first_frame": 5, "last_frame": 9},
      {"kind": "stale", "first_frame": 100},
      {"kind": "nan", "tool": "probe", "first_frame": 7, "last_frame": 7},
      {"kind": "disconnect", "first_frame": 5000}
    ],
    "arm": {"refuse_moves": [7, 9], "disconnect_at_move": 30},
    "operator": {"wobble_frames": 25}
  })");
  ASSERT_TRUE(s.has_value()) << s.error().path << ": " << s.error().reason;
  ASSERT_EQ(s->tracker.size(), 5U);
  EXPECT_EQ(s->tracker[0].kind, sim::TrackerFault::Kind::kHide);
  EXPECT_EQ(s->tracker[0].tool, "marker");
  EXPECT_EQ(s->tracker[0].first_frame, 40U);
  EXPECT_EQ(s->tracker[0].last_frame, 60U);
  EXPECT_EQ(s->tracker[1].kind, sim::TrackerFault::Kind::kDrop);
  EXPECT_TRUE(s->tracker[1].tool.empty());
  EXPECT_EQ(s->tracker[2].kind, sim::TrackerFault::Kind::kStale);
  EXPECT_EQ(s->tracker[2].last_frame, 100U);  // one frame when last_frame is left out
  EXPECT_EQ(s->tracker[3].kind, sim::TrackerFault::Kind::kNaN);
  EXPECT_EQ(s->tracker[4].kind, sim::TrackerFault::Kind::kDisconnect);
  EXPECT_EQ(s->refuse_moves, (std::vector<std::size_t>{7U, 9U}));
  ASSERT_TRUE(s->disconnect_at.has_value());
  EXPECT_EQ(*s->disconnect_at, 30U);
  EXPECT_EQ(s->wobble_frames, 25U);
  const InputResult<sim::FaultScript> empty = ParseFaultScript(R"({"schema": "sawcal.faults.v1"})");
  ASSERT_TRUE(empty.has_value());
  EXPECT_TRUE(empty->tracker.empty());
  EXPECT_FALSE(empty->disconnect_at.has_value());
  // An operator section without wobble_frames keeps the default settling time.
  const InputResult<sim::FaultScript> still = ParseFaultScript(R"({"schema": "sawcal.faults.v1", "operator": {}})");
  ASSERT_TRUE(still.has_value()) << still.error().path << ": " << still.error().reason;
  EXPECT_EQ(still->wobble_frames, sim::FaultScript{}.wobble_frames);
  EXPECT_EQ(still->wobble_frames, 12U);
}

// [utest->req~acquire.fault-script~1]
TEST(FaultScriptTest, GivenMalformedScripts_WhenParsing_ThenTheOffendingPathAndReasonAreNamed) {
  Trace("req~acquire.fault-script~1");
  struct Bad {
    const char* text;
    const char* path;
    const char* reason;
  };
  const std::vector<Bad> cases = {
      {"", "$", ""},
      {"[1]", "$", "expected an object"},
      {R"({"schema": "other"})", "schema", "sawcal.faults.v1"},
      {R"({"schema": "sawcal.faults.v1", "trackers": []})", "trackers", "unknown key"},
      // A key that is not a plain name is quoted in the path, as the session reader does.
      {R"({"schema": "sawcal.faults.v1", "arm.x": []})", R"($["arm.x"])", "unknown key"},
      {R"({"schema": "sawcal.faults.v1", "tracker": {}})", "tracker", "expected an array"},
      {R"({"schema": "sawcal.faults.v1", "tracker": [3]})", "tracker[0]", "expected an object"},
      {R"({"schema": "sawcal.faults.v1", "tracker": [{"first_frame": 1}]})", "tracker[0].kind", "expected one of"},
      {R"({"schema": "sawcal.faults.v1", "tracker": [{"kind": 3, "first_frame": 1}]})", "tracker[0].kind",
       "expected one of"},
      {R"({"schema": "sawcal.faults.v1", "tracker": [{"kind": "melt", "first_frame": 1}]})", "tracker[0].kind",
       "found 'melt'"},
      {R"({"schema": "sawcal.faults.v1", "tracker": [{"kind": "hide", "tool": 3, "first_frame": 1}]})",
       "tracker[0].tool", "expected a string"},
      {R"({"schema": "sawcal.faults.v1", "tracker": [{"kind": "hide"}]})", "tracker[0].first_frame", "missing"},
      {R"({"schema": "sawcal.faults.v1", "tracker": [{"kind": "hide", "first_frame": -1}]})", "tracker[0].first_frame",
       "whole number"},
      {R"({"schema": "sawcal.faults.v1", "tracker": [{"kind": "hide", "first_frame": 1.5}]})", "tracker[0].first_frame",
       "whole number"},
      {R"({"schema": "sawcal.faults.v1", "tracker": [{"kind": "hide", "first_frame": "a"}]})", "tracker[0].first_frame",
       ""},
      {R"({"schema": "sawcal.faults.v1", "tracker": [{"kind": "hide", "first_frame": 9, "last_frame": 3}]})",
       "tracker[0].last_frame", "before first_frame"},
      {R"({"schema": "sawcal.faults.v1", "tracker": [{"kind": "hide", "first_frame": 9, "last_frame": null}]})",
       "tracker[0].last_frame", ""},
      {R"({"schema": "sawcal.faults.v1", "arm": []})", "arm", "expected an object"},
      {R"({"schema": "sawcal.faults.v1", "arm": {"refuse_moves": 3}})", "arm.refuse_moves", "expected an array"},
      {R"({"schema": "sawcal.faults.v1", "arm": {"refuse_moves": [1, -2]}})", "arm.refuse_moves[1]", "whole number"},
      {R"({"schema": "sawcal.faults.v1", "arm": {"disconnect_at_move": 1e9}})", "arm.disconnect_at_move",
       "whole number"},
      {R"({"schema": "sawcal.faults.v1", "operator": 1})", "operator", "expected an object"},
      {R"({"schema": "sawcal.faults.v1", "operator": {"wobble_frames": 1e6}})", "operator.wobble_frames",
       "whole number"},
  };
  ASSERT_EQ(std::size(cases), 23U);  // the table's size: an emptied or cut table fails
  for (const Bad& c : cases) {
    const InputResult<sim::FaultScript> s = ParseFaultScript(c.text);
    ASSERT_FALSE(s.has_value()) << c.text;
    EXPECT_EQ(s.error().path, c.path) << c.text;
    EXPECT_NE(s.error().reason.find(c.reason), std::string::npos) << c.text << " → " << s.error().reason;
  }
}

// [utest->req~session.strict-json~1]
TEST(FaultScriptTest, GivenAKeyTwiceOrANulByte_WhenParsing_ThenRefusedWithThePath) {
  Trace("req~session.strict-json~1");
  struct Bad {
    std::string text;
    const char* path;
    const char* reason;
  };
  const std::vector<Bad> cases = {
      {R"({"schema": "sawcal.faults.v1", "arm": {}, "arm": {"disconnect_at_move": 3}})", "arm",
       "key appears more than once"},
      {R"({"schema": "sawcal.faults.v1", "tracker": [{"kind": "hide", "first_frame": 1},
          {"kind": "drop", "first_frame": 2, "kind": "hide"}]})",
       "tracker[1].kind", "key appears more than once"},
      {std::string(R"({"schema": "sawcal.faults.v1"})") + std::string(1U, '\0') + "{", "$", "NUL byte at offset 30"},
  };
  ASSERT_EQ(std::size(cases), 3U);  // the table's size: an emptied or cut table fails
  for (const Bad& c : cases) {
    const InputResult<sim::FaultScript> r = ParseFaultScript(c.text);
    ASSERT_FALSE(r.has_value()) << c.text;
    EXPECT_EQ(r.error().path, c.path);
    EXPECT_NE(r.error().reason.find(c.reason), std::string::npos) << r.error().reason;
  }
  EXPECT_TRUE(ParseFaultScript(R"({"schema": "sawcal.faults.v1", "arm": {"disconnect_at_move": 3}})").has_value());
}

}  // namespace
}  // namespace sawcal
