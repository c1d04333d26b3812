// Reading a judged result back: the verdict and the frames a runtime loads.
#include <array>
#include <cstddef>
#include <optional>
#include <string>
#include <utility>

#include "json_values.hpp"
#include "sawcal/io.hpp"

namespace sawcal {
namespace {

using io::BoolMember;
using io::JoinKey;
using io::Json;
using io::Member;
using io::ObjectMember;
using io::PointMember;

InputError Fail(const std::string& path, std::string reason) { return InputError{path, std::move(reason)}; }

/// "accepted" must say what the checks say: true exactly when every one passed.
InputResult<void> CheckVerdict(const Json& root, bool accepted) {
  const InputResult<const Json*> acceptance = ObjectMember(root, "$", "acceptance");
  if (!acceptance) {
    return tl::make_unexpected(acceptance.error());
  }
  const InputResult<const Json*> checks = io::ArrayMember(**acceptance, "acceptance", "checks");
  if (!checks) {
    return tl::make_unexpected(checks.error());
  }
  std::string failed;
  for (std::size_t i = 0U; i < (*checks)->size(); ++i) {
    const std::string item = io::JoinIndex("acceptance.checks", i);
    const Json& check = (**checks)[i];
    if (!check.is_object()) {
      return tl::make_unexpected(Fail(item, std::string("expected an object, found ") + io::TypeName(check)));
    }
    const InputResult<bool> passed = BoolMember(check, item, "passed");
    if (!passed) {
      return tl::make_unexpected(passed.error());
    }
    if (!*passed && failed.empty()) {
      const InputResult<std::string> name = io::StringMember(check, item, "name");
      failed = name ? *name : item;
    }
  }
  if (accepted && !failed.empty()) {
    return tl::make_unexpected(Fail("accepted", "true, but the check '" + failed + "' failed"));
  }
  if (!accepted && failed.empty()) {
    return tl::make_unexpected(Fail("accepted", "false, but every check passed"));
  }
  return {};
}

ResultKind KindOf(const Json& root) {
  if (root.contains("teeth")) {
    return ResultKind::kCalibration;
  }
  if (root.contains("points")) {
    return ResultKind::kFrame;
  }
  if (root.contains("hand_eye")) {
    return ResultKind::kHandEye;
  }
  return ResultKind::kPivot;
}

/// The hand–eye frames of a calibration or hand–eye result, named for its setup.
InputResult<void> ReadHandEyeFrames(const Json& root, ResultDocument& doc) {
  const InputResult<Pose> fixed = io::PoseMember(root, "$", FixedFrameName(doc.setup));
  if (!fixed) {
    return tl::make_unexpected(fixed.error());
  }
  const InputResult<Pose> mounted = io::PoseMember(root, "$", MountedFrameName(doc.setup));
  if (!mounted) {
    return tl::make_unexpected(mounted.error());
  }
  doc.base_T_fixed = *fixed;
  doc.flange_T_mounted = *mounted;
  return {};
}

/// The probe tip and the pivot point of a calibration or pivot result. A
/// calibration without pivot samples (the probe tip from the session) writes a
/// null pivot point; a pivot result always has one.
InputResult<void> ReadProbePoints(const Json& root, bool calibration, ResultDocument& doc) {
  const InputResult<Vec3> tip = PointMember(root, "$", "probe_tip");
  if (!tip) {
    return tl::make_unexpected(tip.error());
  }
  doc.probe_tip = *tip;
  const auto pivot_member = root.find("tracker_p_pivot");
  const bool null_pivot = calibration && (pivot_member != root.end()) && pivot_member->is_null();
  if (!null_pivot) {
    const InputResult<Vec3> pivot = PointMember(root, "$", "tracker_p_pivot");
    if (!pivot) {
      return tl::make_unexpected(pivot.error());
    }
    doc.tracker_p_pivot = *pivot;
  }
  return {};
}

/// A calibration's three tooth points in the flange frame.
InputResult<void> ReadTeeth(const Json& root, ResultDocument& doc) {
  const InputResult<const Json*> teeth = ObjectMember(root, "$", "teeth");
  if (!teeth) {
    return tl::make_unexpected(teeth.error());
  }
  std::array<Vec3, 3> points{};
  const char* const names[3] = {"p1", "p2", "p3"};
  for (std::size_t k = 0U; k < 3U; ++k) {
    const std::string path = JoinKey("teeth", names[k]);
    const InputResult<const Json*> tooth = ObjectMember(**teeth, "teeth", names[k]);
    if (!tooth) {
      return tl::make_unexpected(tooth.error());
    }
    const InputResult<Vec3> p = PointMember(**tooth, path, "flange_p");
    if (!p) {
      return tl::make_unexpected(p.error());
    }
    points[k] = *p;
  }
  doc.teeth_flange_p = points;
  return {};
}

/// The frames and points of the result's kind (io.hpp).
InputResult<void> ReadFrames(const Json& root, ResultDocument& doc) {
  const bool calibration = doc.kind == ResultKind::kCalibration;
  if (calibration || (doc.kind == ResultKind::kFrame)) {
    const InputResult<Pose> saw = io::PoseMember(root, "$", "flange_T_saw");
    if (!saw) {
      return tl::make_unexpected(saw.error());
    }
    doc.flange_T_saw = *saw;
  }
  if (doc.kind == ResultKind::kFrame) {
    return {};
  }
  const InputResult<HandEyeSetup> setup = io::SetupMember(root, "$");
  if (!setup) {
    return tl::make_unexpected(setup.error());
  }
  doc.setup = *setup;
  if (calibration || (doc.kind == ResultKind::kHandEye)) {
    const InputResult<void> frames = ReadHandEyeFrames(root, doc);
    if (!frames) {
      return tl::make_unexpected(frames.error());
    }
  }
  if (doc.kind == ResultKind::kHandEye) {
    return {};
  }
  const InputResult<void> probe = ReadProbePoints(root, calibration, doc);
  if (!probe) {
    return tl::make_unexpected(probe.error());
  }
  if (!calibration) {
    return {};
  }
  return ReadTeeth(root, doc);
}

}  // namespace

const char* ResultKindName(ResultKind kind) {
  switch (kind) {
    case ResultKind::kPivot:
      return "pivot";
    case ResultKind::kHandEye:
      return "hand-eye";
    case ResultKind::kFrame:
      return "frame";
    case ResultKind::kCalibration:
      break;
  }
  return "calibrate";
}

InputResult<ResultDocument> ParseResult(const std::string& text) {
  // [impl->req~io.read-result~1]
  const InputResult<Json> parsed = io::ParseSchemaDocument(text, kResultSchema);
  if (!parsed) {
    return tl::make_unexpected(parsed.error());
  }
  const Json& root = *parsed;
  if (const InputResult<void> units = io::MillimetreUnits(root, "$"); !units) {
    return tl::make_unexpected(units.error());
  }
  ResultDocument doc;
  const InputResult<bool> accepted = BoolMember(root, "$", "accepted");
  if (!accepted) {
    return tl::make_unexpected(accepted.error());
  }
  doc.accepted = *accepted;
  if (const InputResult<void> verdict = CheckVerdict(root, doc.accepted); !verdict) {
    return tl::make_unexpected(verdict.error());
  }
  const InputResult<const Json*> provenance = ObjectMember(root, "$", "provenance");
  if (!provenance) {
    return tl::make_unexpected(provenance.error());
  }
  const InputResult<std::string> version = io::StringMember(**provenance, "provenance", "sawcal_version");
  if (!version) {
    return tl::make_unexpected(version.error());
  }
  doc.sawcal_version = *version;
  // Always written: the session's SHA-256, or null when no session was read (frame).
  const InputResult<const Json*> sha = Member(**provenance, "provenance", "session_sha256");
  if (!sha) {
    return tl::make_unexpected(sha.error());
  }
  if (!(*sha)->is_null()) {
    if (!(*sha)->is_string() || !io::IsLowerHex((*sha)->get_ref<const std::string&>(), io::kSha256HexDigits)) {
      return tl::make_unexpected(
          Fail("provenance.session_sha256", "expected a SHA-256 (64 lower-case hexadecimal digits) or null"));
    }
    doc.session_sha256 = (*sha)->get<std::string>();
  }
  doc.kind = KindOf(root);
  if (const InputResult<void> frames = ReadFrames(root, doc); !frames) {
    return tl::make_unexpected(frames.error());
  }
  return doc;
}

InputResult<ResultDocument> ReadResult(const std::string& path) {
  const InputResult<std::string> text = ReadTextFile(path, kMaxSessionBytes);
  if (!text) {
    return tl::make_unexpected(text.error());
  }
  return ParseResult(*text);
}

}  // namespace sawcal
