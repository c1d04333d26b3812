// Fault scripts for the simulated devices (schema sawcal.faults.v1).
#include <array>
#include <cmath>
#include <limits>
#include <string>
#include <utility>

#include "io/json_values.hpp"
#include "sawcal/sim/fault_script_io.hpp"

namespace sawcal {
namespace {

using io::JoinIndex;
using io::JoinKey;
using io::Json;

InputError Fail(const std::string& path, std::string reason) { return InputError{path, std::move(reason)}; }

/// A whole number in [0, max].
InputResult<std::uint64_t> ReadCount(const Json& value, const std::string& path, std::uint64_t max) {
  const InputResult<double> number = io::ReadNumber(value, path);
  if (!number) {
    return tl::make_unexpected(number.error());
  }
  if ((*number < 0.0) || (*number > static_cast<double>(max)) || (std::floor(*number) != *number)) {
    return tl::make_unexpected(
        Fail(path, "expected a whole number from 0 to " + std::to_string(max) + ", found " + std::to_string(*number)));
  }
  return static_cast<std::uint64_t>(*number);
}

InputResult<sim::TrackerFault> ReadTrackerFault(const Json& entry, const std::string& path) {
  if (!entry.is_object()) {
    return tl::make_unexpected(Fail(path, std::string("expected an object, found ") + io::TypeName(entry)));
  }
  static const std::array<std::pair<const char*, sim::TrackerFault::Kind>, 5> kKinds = {{
      {"hide", sim::TrackerFault::Kind::kHide},
      {"drop", sim::TrackerFault::Kind::kDrop},
      {"stale", sim::TrackerFault::Kind::kStale},
      {"nan", sim::TrackerFault::Kind::kNaN},
      {"disconnect", sim::TrackerFault::Kind::kDisconnect},
  }};
  sim::TrackerFault fault;
  const auto kind = entry.find("kind");
  if ((kind == entry.end()) || !kind->is_string()) {
    return tl::make_unexpected(Fail(JoinKey(path, "kind"), "expected one of hide, drop, stale, nan, disconnect"));
  }
  const std::string name = kind->get<std::string>();
  bool known = false;
  for (const auto& [text, value] : kKinds) {
    if (name == text) {
      fault.kind = value;
      known = true;
    }
  }
  if (!known) {
    return tl::make_unexpected(
        Fail(JoinKey(path, "kind"), "expected one of hide, drop, stale, nan, disconnect, found '" + name + "'"));
  }
  const auto tool = entry.find("tool");
  if (tool != entry.end()) {
    if (!tool->is_string()) {
      return tl::make_unexpected(
          Fail(JoinKey(path, "tool"), std::string("expected a string, found ") + io::TypeName(*tool)));
    }
    fault.tool = tool->get<std::string>();
  }
  const auto first = entry.find("first_frame");
  if (first == entry.end()) {
    return tl::make_unexpected(Fail(JoinKey(path, "first_frame"), "missing"));
  }
  const InputResult<std::uint64_t> f = ReadCount(*first, JoinKey(path, "first_frame"), 0xFFFFFFFFU);
  if (!f) {
    return tl::make_unexpected(f.error());
  }
  fault.first_frame = static_cast<std::uint32_t>(*f);
  fault.last_frame = fault.first_frame;
  const auto last = entry.find("last_frame");
  if (last != entry.end()) {
    const InputResult<std::uint64_t> l = ReadCount(*last, JoinKey(path, "last_frame"), 0xFFFFFFFFU);
    if (!l) {
      return tl::make_unexpected(l.error());
    }
    if (*l < *f) {
      return tl::make_unexpected(Fail(JoinKey(path, "last_frame"), "before first_frame"));
    }
    fault.last_frame = static_cast<std::uint32_t>(*l);
  }
  return fault;
}

/// The script's "tracker" list.
InputResult<void> ReadTrackerFaults(const Json& tracker, sim::FaultScript& script) {
  if (!tracker.is_array()) {
    return tl::make_unexpected(Fail("tracker", std::string("expected an array, found ") + io::TypeName(tracker)));
  }
  for (std::size_t i = 0U; i < tracker.size(); ++i) {
    const InputResult<sim::TrackerFault> fault = ReadTrackerFault(tracker[i], JoinIndex("tracker", i));
    if (!fault) {
      return tl::make_unexpected(fault.error());
    }
    script.tracker.push_back(*fault);
  }
  return {};
}

/// The script's "arm" object: refuse_moves and disconnect_at_move.
InputResult<void> ReadArmFaults(const Json& arm, sim::FaultScript& script) {
  if (!arm.is_object()) {
    return tl::make_unexpected(Fail("arm", std::string("expected an object, found ") + io::TypeName(arm)));
  }
  const auto refuse = arm.find("refuse_moves");
  if (refuse != arm.end()) {
    if (!refuse->is_array()) {
      return tl::make_unexpected(
          Fail("arm.refuse_moves", std::string("expected an array, found ") + io::TypeName(*refuse)));
    }
    for (std::size_t i = 0U; i < refuse->size(); ++i) {
      const InputResult<std::uint64_t> move = ReadCount((*refuse)[i], JoinIndex("arm.refuse_moves", i), 1000000U);
      if (!move) {
        return tl::make_unexpected(move.error());
      }
      script.refuse_moves.push_back(static_cast<std::size_t>(*move));
    }
  }
  const auto lost = arm.find("disconnect_at_move");
  if (lost != arm.end()) {
    const InputResult<std::uint64_t> move = ReadCount(*lost, "arm.disconnect_at_move", 1000000U);
    if (!move) {
      return tl::make_unexpected(move.error());
    }
    script.disconnect_at = static_cast<std::size_t>(*move);
  }
  return {};
}

/// The script's "operator" object: wobble_frames.
InputResult<void> ReadOperatorFaults(const Json& person, sim::FaultScript& script) {
  if (!person.is_object()) {
    return tl::make_unexpected(Fail("operator", std::string("expected an object, found ") + io::TypeName(person)));
  }
  const auto wobble = person.find("wobble_frames");
  if (wobble != person.end()) {
    const InputResult<std::uint64_t> frames = ReadCount(*wobble, "operator.wobble_frames", 10000U);
    if (!frames) {
      return tl::make_unexpected(frames.error());
    }
    script.wobble_frames = static_cast<std::size_t>(*frames);
  }
  return {};
}

}  // namespace

InputResult<sim::FaultScript> ParseFaultScript(const std::string& text) {
  // [impl->req~acquire.fault-script~1]
  const InputResult<Json> doc = io::ParseSchemaDocument(text, kFaultSchema);
  if (!doc) {
    return tl::make_unexpected(doc.error());
  }
  for (auto it = doc->begin(); it != doc->end(); ++it) {
    if ((it.key() != "schema") && (it.key() != "tracker") && (it.key() != "arm") && (it.key() != "operator")) {
      return tl::make_unexpected(Fail(JoinKey("$", it.key()), "unknown key (expected schema, tracker, arm, operator)"));
    }
  }
  sim::FaultScript script;
  using Section = InputResult<void> (*)(const Json&, sim::FaultScript&);
  const std::array<std::pair<const char*, Section>, 3> sections = {
      {{"tracker", ReadTrackerFaults}, {"arm", ReadArmFaults}, {"operator", ReadOperatorFaults}}};
  for (const auto& [key, read] : sections) {
    const auto section = doc->find(key);
    if (section == doc->end()) {
      continue;
    }
    const InputResult<void> ok = read(*section, script);
    if (!ok) {
      return tl::make_unexpected(ok.error());
    }
  }
  return script;
}

}  // namespace sawcal
