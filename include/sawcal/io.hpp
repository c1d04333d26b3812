// sawcal — the I/O boundary: session files in, result files out.
//
// JSON parser exceptions stop here: every function returns a result value and
// none throws for any content of its input (allocation failure aside).
#ifndef SAWCAL_IO_HPP
#define SAWCAL_IO_HPP

#include <array>
#include <istream>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "sawcal/acceptance.hpp"
#include "sawcal/calibration.hpp"
#include "sawcal/session.hpp"

// Exported from a shared library build (DEV-007); everything else is hidden.
#pragma GCC visibility push(default)

namespace sawcal {

/// Parses and validates a session document (every pose and point through
/// ValidatePose / ValidatePoint). Refuses empty, non-JSON, truncated, too large
/// or too deeply nested text, a wrong schema or units, mistyped sections and
/// values, with the JSON path of the first offence.
// [impl->req~session.parse~1] [impl->req~session.refusals~1]
[[nodiscard]] InputResult<Session> ParseSession(const std::string& text);

/// Whether text is a recording id: exactly 16 lower-case hexadecimal digits.
[[nodiscard]] bool IsRecordingId(const std::string& text);

/// Writes a session document (the inverse of ParseSession; full double precision).
[[nodiscard]] std::string SerializeSession(const Session& session);

/// Reads a whole file. Refuses a missing or unreadable file and files larger
/// than max_bytes (path "$").
[[nodiscard]] InputResult<std::string> ReadTextFile(const std::string& path, std::size_t max_bytes);

/// Reads a stream to its end (standard input for a file name "-"); refuses more
/// than max_bytes, and a stream that fails, naming it as `name` (path "$").
[[nodiscard]] InputResult<std::string> ReadTextStream(std::istream& in, const std::string& name, std::size_t max_bytes);

/// Writes text to `path` atomically: a temporary file `.sawcal-XXXXXX` created
/// exclusively in the same folder (O_EXCL: a file or link planted there is never
/// followed or reused; a target name of NAME_MAX bytes works), given the mode of
/// the file it replaces (or 0666 less the umask), written, flushed, then renamed
/// over `path`. On failure nothing is left at `path` (an existing file there is
/// untouched), the temporary file is removed, and the refusal is returned: kind
/// kUnwritable, path "$", the reason naming the file. Callers check beforehand
/// that `path` is a regular file or a new name.
// [impl->req~cli.atomic-output~2]
[[nodiscard]] InputResult<void> WriteFileAtomically(const std::string& path, const std::string& text);

/// The session store of a recording on disk: each Store writes the whole
/// session (SerializeSession) to `path` with WriteFileAtomically, so the file
/// is always the last session stored, or what was there before.
// [impl->req~acquire.session-sink~1]
class SessionFile final : public SessionSink {
 public:
  explicit SessionFile(std::string path) : path_(std::move(path)) {}
  [[nodiscard]] InputResult<void> Store(const Session& session) override;
  [[nodiscard]] const std::string& Path() const noexcept { return path_; }

 private:
  std::string path_;
};

/// Installs handlers for SIGINT, SIGTERM and SIGHUP that remove the temporary
/// file of a WriteFileAtomically in progress, then end the process with the
/// same signal. For executables (the `sawcal` main calls it); a library user
/// with handlers of its own need not.
// [impl->req~cli.atomic-output~2]
void InstallTempFileCleanup();

/// Result documents (schema sawcal.result.v1), pretty-printed JSON with full
/// double precision. Pinned keys: base_T_tracker, flange_T_marker, probe_tip,
/// tracker_p_pivot, teeth.p1/p2/p3.flange_p, flange_T_saw. This one carries no
/// verdict (for a library user who judges the report itself); the command
/// line writes the judged documents below.
// [impl->req~cli.result-keys~1]
[[nodiscard]] std::string CalibrationReportToJson(const CalibrationReport& report);

/// What a judged result was computed from, for whoever reads or signs it.
struct Provenance {
  std::string sawcal_version;
  std::string session_file;            ///< empty when there is none (frame)
  std::string session_sha256;          ///< SHA-256 of the session file's bytes, lower-case hex (Sha256Hex);
                                       ///< written as null unless it is 64 such digits
  std::vector<std::string> arguments;  ///< the command line after the program name
};

/// SHA-256 (FIPS 180-4) of `bytes`, 64 lower-case hexadecimal digits.
// [impl->req~accept.provenance~1]
[[nodiscard]] std::string Sha256Hex(const std::string& bytes);

/// Judged documents: "accepted" (true or false) the first
/// key, then "acceptance": {"limits_source", "checks": [{"name", "value" (null
/// when not computed), "limit", "unit", "bound", "passed"}]}, then
/// "provenance": {"sawcal_version", "session_file", "session_sha256" (null
/// without a session), "arguments"}, then the keys above. Text that is not
/// UTF-8 (a path, an argument) is written with U+FFFD in place of bad bytes.
// [impl->req~accept.result~1] [impl->req~accept.provenance~1]
[[nodiscard]] std::string CalibrationReportToJson(const CalibrationReport& report, const Verdict& verdict,
                                                  const Provenance& provenance);
[[nodiscard]] std::string PivotReportToJson(const PivotReport& report, const Verdict& verdict,
                                            const Provenance& provenance);
[[nodiscard]] std::string HandEyeReportToJson(const HandEyeReport& report, const Verdict& verdict,
                                              const Provenance& provenance);
[[nodiscard]] std::string SawFrameToJson(const Vec3& p1, const Vec3& p2, const Vec3& p3, const Pose& flange_T_saw,
                                         double point_sigma_mm, const Verdict& verdict, const Provenance& provenance);

/// Which command wrote a result, told by its keys: "teeth" (calibrate),
/// "points" (frame), a hand–eye frame without teeth (hand-eye), else pivot.
enum class ResultKind { kCalibration, kPivot, kHandEye, kFrame };
[[nodiscard]] const char* ResultKindName(ResultKind kind);

/// A judged result as a runtime that uses it needs it: the verdict and the
/// frames, typed and validated like a session's (a pose is a rigid 4×4, a point
/// finite). The optional members are present exactly when the kind has them.
struct ResultDocument {
  ResultKind kind{ResultKind::kCalibration};
  bool accepted{false};
  std::string sawcal_version;
  std::string session_sha256;                    ///< empty for frame
  HandEyeSetup setup{HandEyeSetup::kEyeToHand};  ///< calibrate, hand-eye, pivot
  std::optional<Pose> flange_T_saw;              ///< calibrate, frame
  std::optional<Pose> base_T_fixed;              ///< base_T_tracker (eye-to-hand) or base_T_marker (eye-in-hand)
  std::optional<Pose> flange_T_mounted;          ///< flange_T_marker (eye-to-hand) or flange_T_tracker (eye-in-hand)
  std::optional<Vec3> probe_tip;                 ///< calibrate, pivot (probe_p_tip)
  std::optional<Vec3> tracker_p_pivot;           ///< pivot; calibrate unless written null (no pivot samples)
  std::optional<std::array<Vec3, 3>> teeth_flange_p;  ///< calibrate: p1, p2, p3 in the flange frame
};

/// Reads a judged result document (schema sawcal.result.v1, as the command line
/// writes it). Refuses, with the JSON path and the reason: text that is not one
/// strict JSON object of that schema, units other than mm, a missing or
/// mistyped "accepted", "acceptance.checks" or "provenance", an "accepted"
/// that contradicts its checks (true with a failed check, or false with none),
/// and a missing, non-rigid or non-finite frame or point of the result's kind.
// [impl->req~io.read-result~1]
[[nodiscard]] InputResult<ResultDocument> ParseResult(const std::string& text);
/// ReadTextFile (at most kMaxSessionBytes), then ParseResult.
[[nodiscard]] InputResult<ResultDocument> ReadResult(const std::string& path);

/// Parses an acceptance file (schema sawcal.acceptance.v1):
/// {"schema", "comment"?, "limits": {KEY: {"limit": x, "unit": u, "bound"?,
/// "meaning"?}}}, KEY one of AcceptanceLimits' keys, each optional (a key left
/// out keeps its default). Refuses an unknown key or check, a unit or bound
/// that is not the check's, a limit that is negative, not finite, above 1 for
/// a probability or fraction, or not whole for a count, with the JSON path.
/// `source` becomes the limits' source (the file's name).
// [impl->req~accept.file~1]
[[nodiscard]] InputResult<AcceptanceLimits> ParseAcceptance(const std::string& text, const std::string& source);

/// The limits as an acceptance file (what `calibrate --print-acceptance` prints).
// [impl->req~accept.file~1]
[[nodiscard]] std::string AcceptanceToJson(const AcceptanceLimits& limits);

}  // namespace sawcal

#pragma GCC visibility pop

#endif  // SAWCAL_IO_HPP
