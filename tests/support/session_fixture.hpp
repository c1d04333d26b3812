// A valid synthetic session as JSON, for tests that corrupt one field at a time.
#ifndef SAWCAL_TESTS_SUPPORT_SESSION_FIXTURE_HPP
#define SAWCAL_TESTS_SUPPORT_SESSION_FIXTURE_HPP

#include <array>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "sawcal/io.hpp"
#include "sawcal/sim/session_generator.hpp"

namespace sawcal {
namespace test {

/// A small noise-free session (8 hand-eye stations, 8 pivot samples, 6 stations
/// per tooth) with its truth.
inline sim::GeneratedSession SmallSession(std::uint64_t seed = 3U) {
  sim::GeneratorOptions o;
  o.seed = seed;
  o.hand_eye_stations = 8U;
  o.pivot_samples = 8U;
  o.tooth_stations = 6U;
  return sim::GenerateSession(o);
}

inline nlohmann::json SmallSessionJson(std::uint64_t seed = 3U) {
  return nlohmann::json::parse(SerializeSession(SmallSession(seed).session));
}

/// Replaces the tooth samples by ones that touch the given flange points
/// (tracker_p_tip form), keeping the stations' robot poses.
inline nlohmann::json WithToothPoints(const sim::GeneratedSession& g, const std::array<Vec3, 3>& flange_p) {
  nlohmann::json j = nlohmann::json::parse(SerializeSession(g.session));
  const Pose tracker_T_base = g.truth.base_T_tracker.inverse(Eigen::Isometry);
  const char* names[3] = {"p1", "p2", "p3"};
  for (std::size_t k = 0; k < 3; ++k) {
    nlohmann::json& arr = j["teeth"][names[k]];
    for (std::size_t n = 0; n < arr.size(); ++n) {
      const Pose& f = (*g.session.teeth)[k][n].base_T_flange;
      const Vec3 tip = tracker_T_base * (f * flange_p[k]);
      arr[n].erase("tracker_T_probe");
      arr[n]["tracker_p_tip"] = {tip.x(), tip.y(), tip.z()};
    }
  }
  return j;
}

/// A session text that must be refused, with the path and a part of the reason
/// the refusal must name.
struct BadCase {
  const char* name;
  std::string text;
  const char* path;
  const char* reason_part;
};

inline std::string Mutated(void (*mutate)(nlohmann::json&)) {
  nlohmann::json j = SmallSessionJson();
  mutate(j);
  return j.dump();
}

inline std::vector<BadCase> ParserBadCases() {
  std::vector<BadCase> c;
  c.push_back({"empty", "", "$", "file is empty"});
  c.push_back({"blank", " \n\t ", "$", "file is empty"});
  c.push_back({"not nlohmann::json", "calibrate me", "$", "not valid JSON"});
  const std::string full = SmallSessionJson().dump();
  c.push_back({"truncated", full.substr(0, full.size() / 2), "$", "unexpected end of input"});
  c.push_back({"deep nesting", std::string(100000, '[') + std::string(100000, ']'), "$", "nested 100000 levels deep"});
  c.push_back({"number overflow", R"({"schema":"sawcal.session.v1","units":"mm","probe_tip":[1e999,0,0]})", "$",
               "number overflow"});
  c.push_back({"root array", "[1,2,3]", "$", "expected an object, found an array"});
  c.push_back({"no schema", Mutated([](nlohmann::json& j) { j.erase("schema"); }), "schema", "missing"});
  c.push_back({"schema type", Mutated([](nlohmann::json& j) { j["schema"] = 1; }), "schema",
               "expected a string, found a number"});
  c.push_back({"wrong schema", Mutated([](nlohmann::json& j) { j["schema"] = "sawcal.session.v0"; }), "schema",
               "unsupported schema 'sawcal.session.v0'"});
  c.push_back({"wrong units", Mutated([](nlohmann::json& j) { j["units"] = "m"; }), "units", "unsupported units 'm'"});
  c.push_back({"no units", Mutated([](nlohmann::json& j) { j.erase("units"); }), "units", "missing"});
  c.push_back({"setup", Mutated([](nlohmann::json& j) { j["setup"] = "eye-on-elbow"; }), "setup",
               "unsupported setup 'eye-on-elbow', expected 'eye-to-hand' or 'eye-in-hand'"});
  c.push_back({"setup type", Mutated([](nlohmann::json& j) { j["setup"] = nullptr; }), "setup",
               "expected a string, found null"});
  c.push_back({"hand_eye object", Mutated([](nlohmann::json& j) { j["hand_eye"] = nlohmann::json::object(); }),
               "hand_eye", "expected an array, found an object"});
  c.push_back({"station not object", Mutated([](nlohmann::json& j) { j["hand_eye"][2] = 5; }), "hand_eye[2]",
               "expected an object, found a number"});
  c.push_back({"station missing pose", Mutated([](nlohmann::json& j) { j["hand_eye"][1].erase("tracker_T_marker"); }),
               "hand_eye[1].tracker_T_marker", "missing"});
  c.push_back({"station missing flange", Mutated([](nlohmann::json& j) { j["hand_eye"][1].erase("base_T_flange"); }),
               "hand_eye[1].base_T_flange", "missing"});
  c.push_back({"3 rows", Mutated([](nlohmann::json& j) { j["hand_eye"][0]["base_T_flange"].erase(3); }),
               "hand_eye[0].base_T_flange", "found an array of 3 rows"});
  c.push_back({"matrix string", Mutated([](nlohmann::json& j) { j["hand_eye"][0]["base_T_flange"] = "identity"; }),
               "hand_eye[0].base_T_flange", "found a string"});
  c.push_back({"short row", Mutated([](nlohmann::json& j) { j["hand_eye"][0]["base_T_flange"][1].erase(0); }),
               "hand_eye[0].base_T_flange[1]", "expected a row of 4 numbers, found an array of 3"});
  c.push_back({"row not array", Mutated([](nlohmann::json& j) { j["hand_eye"][0]["base_T_flange"][1] = true; }),
               "hand_eye[0].base_T_flange[1]", "found a boolean"});
  c.push_back({"null element", Mutated([](nlohmann::json& j) { j["hand_eye"][3]["tracker_T_marker"][0][1] = nullptr; }),
               "hand_eye[3].tracker_T_marker[0][1]", "expected a number, found null"});
  c.push_back({"string element", Mutated([](nlohmann::json& j) { j["pivot"][2]["tracker_T_probe"][2][2] = "0.5"; }),
               "pivot[2].tracker_T_probe[2][2]", "found a string"});
  c.push_back({"not orthonormal", Mutated([](nlohmann::json& j) { j["hand_eye"][0]["tracker_T_marker"][0][0] = 1.5; }),
               "hand_eye[0].tracker_T_marker", "not orthonormal"});
  c.push_back({"reflection", Mutated([](nlohmann::json& j) {
                 for (std::size_t i = 0; i < 3; ++i) {
                   j["pivot"][1]["tracker_T_probe"][i][2] = -j["pivot"][1]["tracker_T_probe"][i][2].get<double>();
                 }
               }),
               "pivot[1].tracker_T_probe", "reflection"});
  c.push_back({"last row", Mutated([](nlohmann::json& j) { j["teeth"]["p3"][4]["base_T_flange"][3][3] = 0.0; }),
               "teeth.p3[4].base_T_flange", "last row is not 0 0 0 1"});
  c.push_back({"out of range", Mutated([](nlohmann::json& j) { j["hand_eye"][5]["base_T_flange"][0][3] = 25000.0; }),
               "hand_eye[5].base_T_flange", "outside the physical range (mm) (found 25000"});
  c.push_back({"pivot not array", Mutated([](nlohmann::json& j) { j["pivot"] = 3; }), "pivot",
               "expected an array, found a number"});
  c.push_back({"pivot item", Mutated([](nlohmann::json& j) { j["pivot"][0] = nlohmann::json::array(); }), "pivot[0]",
               "expected an object, found an array"});
  c.push_back({"pivot missing", Mutated([](nlohmann::json& j) { j["pivot"][0].erase("tracker_T_probe"); }),
               "pivot[0].tracker_T_probe", "missing"});
  c.push_back({"tip shape", Mutated([](nlohmann::json& j) {
                 j["probe_tip"] = {1.0, 2.0};
               }),
               "probe_tip", "expected an array of 3 numbers, found an array of 2"});
  c.push_back({"tip type", Mutated([](nlohmann::json& j) { j["probe_tip"] = "x"; }), "probe_tip", "found a string"});
  c.push_back({"tip element", Mutated([](nlohmann::json& j) {
                 j["probe_tip"] = {1.0, nullptr, 2.0};
               }),
               "probe_tip[1]", "found null"});
  c.push_back({"tip range", Mutated([](nlohmann::json& j) {
                 j["probe_tip"] = {1.0, 2.0, -2e4};
               }),
               "probe_tip", "outside the physical range"});
  c.push_back({"teeth array", Mutated([](nlohmann::json& j) { j["teeth"] = nlohmann::json::array(); }), "teeth",
               "expected an object, found an array"});
  c.push_back({"teeth p2 missing", Mutated([](nlohmann::json& j) { j["teeth"].erase("p2"); }), "teeth.p2", "missing"});
  c.push_back({"teeth p3 type", Mutated([](nlohmann::json& j) { j["teeth"]["p3"] = nlohmann::json::object(); }),
               "teeth.p3", "expected an array, found an object"});
  c.push_back({"tooth item", Mutated([](nlohmann::json& j) { j["teeth"]["p1"][0] = "sample"; }), "teeth.p1[0]",
               "expected an object, found a string"});
  c.push_back({"tooth both", Mutated([](nlohmann::json& j) {
                 j["teeth"]["p1"][1]["tracker_p_tip"] = {1, 2, 3};
               }),
               "teeth.p1[1]", "not both"});
  c.push_back({"tooth neither", Mutated([](nlohmann::json& j) { j["teeth"]["p1"][1].erase("tracker_T_probe"); }),
               "teeth.p1[1]", "missing tracker_T_probe or tracker_p_tip"});
  c.push_back({"tooth flange", Mutated([](nlohmann::json& j) { j["teeth"]["p2"][1].erase("base_T_flange"); }),
               "teeth.p2[1].base_T_flange", "missing"});
  c.push_back({"tooth probe",
               Mutated([](nlohmann::json& j) { j["teeth"]["p2"][1]["tracker_T_probe"] = nlohmann::json::array(); }),
               "teeth.p2[1].tracker_T_probe", "found an array of 0 rows"});
  c.push_back({"tooth tip", Mutated([](nlohmann::json& j) {
                 j["teeth"]["p2"][1].erase("tracker_T_probe");
                 j["teeth"]["p2"][1]["tracker_p_tip"] = {1, 2};
               }),
               "teeth.p2[1].tracker_p_tip", "array of 3 numbers"});
  return c;
}

/// Sessions that parse but that `sawcal calibrate` must refuse.
inline std::vector<BadCase> PipelineBadCases() {
  using nlohmann::json;
  std::vector<BadCase> c;
  const sim::GeneratedSession g = SmallSession();
  const Pose tracker_T_base = g.truth.base_T_tracker.inverse(Eigen::Isometry);
  const auto pose_json = [](const Pose& p) {
    json rows = json::array();
    for (Eigen::Index i = 0; i < 4; ++i) {
      rows.push_back({p.matrix()(i, 0), p.matrix()(i, 1), p.matrix()(i, 2), p.matrix()(i, 3)});
    }
    return rows;
  };
  json j = SmallSessionJson();
  j.erase("hand_eye");
  c.push_back({"no hand_eye", j.dump(), "hand_eye", "missing"});
  j = SmallSessionJson();
  j["setup"] = "eye-in-hand";
  c.push_back({"eye-in-hand calibrate", j.dump(), "setup", "the saw calibration needs the tracker fixed in the room"});
  j = SmallSessionJson();
  j.erase("teeth");
  c.push_back({"no teeth", j.dump(), "teeth", "missing"});
  j = SmallSessionJson();
  j["hand_eye"].erase(2);
  j["hand_eye"].erase(2);
  j["hand_eye"].erase(2);
  j["hand_eye"].erase(2);
  j["hand_eye"].erase(2);
  j["hand_eye"].erase(2);
  c.push_back({"two stations", j.dump(), "hand_eye", "too few hand-eye stations (found 2, limit 3)"});
  // Static: every station the same orientation, only translations change.
  j = SmallSessionJson();
  for (std::size_t i = 0; i < j["hand_eye"].size(); ++i) {
    Pose f = Pose::Identity();
    f.translation() = Vec3(400.0 + 30.0 * static_cast<double>(i), 20.0 * static_cast<double>(i), 300.0);
    j["hand_eye"][i]["base_T_flange"] = pose_json(f);
    j["hand_eye"][i]["tracker_T_marker"] = pose_json(tracker_T_base * f * g.truth.flange_T_marker);
  }
  c.push_back({"static hand-eye", j.dump(), "hand_eye", "barely rotate"});
  // Single axis: every station rotated about the flange z axis only.
  for (std::size_t i = 0; i < j["hand_eye"].size(); ++i) {
    Pose f = Pose::Identity();
    f.linear() = Eigen::AngleAxisd(0.3 * static_cast<double>(i), Vec3::UnitZ()).toRotationMatrix();
    f.translation() = Vec3(400.0 + 30.0 * static_cast<double>(i), 20.0 * static_cast<double>(i), 300.0);
    j["hand_eye"][i]["base_T_flange"] = pose_json(f);
    j["hand_eye"][i]["tracker_T_marker"] = pose_json(tracker_T_base * f * g.truth.flange_T_marker);
  }
  c.push_back({"single-axis hand-eye", j.dump(), "hand_eye", "rotation axes do not span"});
  j = SmallSessionJson();
  j["pivot"] = {j["pivot"][0], j["pivot"][1], j["pivot"][2]};
  c.push_back({"three pivot samples", j.dump(), "pivot", "too few pivot samples (found 3, limit 4)"});
  j = SmallSessionJson();
  for (std::size_t i = 1; i < j["pivot"].size(); ++i) {
    j["pivot"][i] = j["pivot"][0];
  }
  c.push_back({"static pivot", j.dump(), "pivot", "barely tilt"});
  j = SmallSessionJson();
  j["teeth"]["p2"] = {j["teeth"]["p2"][0], j["teeth"]["p2"][1]};
  c.push_back({"two tooth stations", j.dump(), "teeth.p2", "too few tooth-point stations (found 2, limit 3)"});
  j = SmallSessionJson();
  for (std::size_t i = 1; i < j["teeth"]["p1"].size(); ++i) {
    j["teeth"]["p1"][i]["base_T_flange"] = j["teeth"]["p1"][0]["base_T_flange"];
  }
  c.push_back({"tooth without spread", j.dump(), "teeth.p1", "barely rotate"});
  j = SmallSessionJson();
  j.erase("pivot");
  c.push_back({"no probe tip", j.dump(), "probe_tip", "no way to get the probe tip"});
  const Vec3 p1 = g.truth.flange_p[0];
  const Vec3 p3 = g.truth.flange_p[2];
  c.push_back({"coincident teeth", WithToothPoints(g, {p1, p1 + Vec3(0.1, 0.0, 0.0), p3}).dump(), "teeth",
               "saw points coincide"});
  c.push_back({"collinear teeth",
               WithToothPoints(g, {0.5 * (p1 + p3) + Vec3(0.0, 0.0, 0.1), p1 + 2.0 * (p1 - p3), p3}).dump(), "teeth",
               "saw points are collinear"});
  return c;
}

}  // namespace test
}  // namespace sawcal

#endif  // SAWCAL_TESTS_SUPPORT_SESSION_FIXTURE_HPP
