// sawcal — the recorded session (file format sawcal.session.v1).
//
// Session file: JSON, millimetres, poses as 4×4 row-major nested arrays.
//   {
//     "schema": "sawcal.session.v1", "units": "mm",
//     "setup": "eye-to-hand" (default) or "eye-in-hand",
//     "recording": {"tracker": {"model": s, "serial": s}, "arm": {"model": s,
//                   "serial": s}, "marker_tool": s, "probe_tool": s,
//                   "id": s (optional)},  optional
//                   (written by `acquire`: what the samples were recorded with)
//     "hand_eye": [ {"base_T_flange": M, "tracker_T_marker": M}, ... ],
//     "pivot":    [ {"tracker_T_probe": M}, ... ],       optional
//     "probe_tip": [x, y, z],                             optional
//     "teeth": { "p1": [ {"base_T_flange": M, "tracker_T_probe": M}  or
//                        {"base_T_flange": M, "tracker_p_tip": [x,y,z]}, ... ],
//                "p2": [...], "p3": [...],
//                "p4": [...], "p5": [...], ... }     more points on the cutting
//                                                      edge, optional, numbered on from p4
//     "blade_face": { "offset_mm": x,                  optional
//                     "points": [ [station, ...], ... ] }   optional
//   }
// A blade_face point is a list of tooth stations (as in "teeth") on one flat
// face of the blade: one station for a single touch (the point may lie anywhere
// on the face), several for a fixed point touched from several stations.
// offset_mm is the signed distance of the touched face from the blade's
// mid-plane along the saw frame's y axis; when absent it is estimated.
// Every section is optional in the file; each command states which it needs.
// A session whose recording has an "id" tags every sample with it
// ("recording": id beside the sample's poses); a sample without the tag, or
// with another recording's, is refused: one session, one recording.
// Keys not listed are ignored (later versions may add keys, never rename these).
//
// This header holds the data model only; reading and writing files is in
// sawcal/io.hpp.
#ifndef SAWCAL_SESSION_HPP
#define SAWCAL_SESSION_HPP

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "sawcal/geometry.hpp"
#include "sawcal/hand_eye.hpp"

// Exported from a shared library build (DEV-007); everything else is hidden.
#pragma GCC visibility push(default)

namespace sawcal {

constexpr const char* kSessionSchema = "sawcal.session.v1";
constexpr const char* kResultSchema = "sawcal.result.v1";
constexpr const char* kTruthSchema = "sawcal.truth.v1";
/// Largest session file accepted, bytes.
constexpr std::size_t kMaxSessionBytes = std::size_t{64U} * 1024U * 1024U;
/// Deepest JSON nesting accepted (the format itself needs 5 levels).
constexpr std::size_t kMaxJsonDepth = 32U;
/// Most entries in one section of a session (hand_eye, pivot, each tooth
/// point). It bounds the cost of a session: the closed-form hand-eye solvers
/// other than Andreff and Shah visit every pair of stations, as does the tooth
/// metric, so time grows with the square of the count (see the README's
/// "Cost of a session" for the benchmark at this bound).
constexpr std::size_t kMaxSectionEntries = 5000U;
/// Most points in the session's extra teeth (p4, p5, …) and in its
/// blade_face.points, each; every point's stations are a section
/// (kMaxSectionEntries).
constexpr std::size_t kMaxBladePoints = 64U;
/// Most JSON values (objects, arrays, numbers, strings, …) one document may
/// hold: about twice what the largest valid session needs (kMaxSectionEntries
/// in every section: about 1 M values), counted by a first pass that keeps
/// nothing, so that the parser's memory is bounded whatever the bytes.
constexpr std::size_t kMaxJsonValues = 2000000U;

/// What kind of refusal an InputError is; the command line's exit code follows
/// from it (cli.hpp: kExitInvalidInput for kInvalid, kExitIoError for the
/// others), never from the message.
enum class InputErrorKind : std::uint8_t {
  kInvalid,     ///< the content is wrong (a value, a key, a size over a limit)
  kUnreadable,  ///< the file or stream could not be opened or read
  kUnwritable,  ///< the file could not be written (a session store, a result)
};

/// A refusal at the I/O boundary, the one error type of reading and writing
/// files: the JSON path of the offending value ("hand_eye[3].tracker_T_marker[0][1]",
/// "$" for the whole file), the reason (naming the file where the kind is
/// kUnreadable or kUnwritable), and its kind.
struct InputError {
  std::string path;
  std::string reason;
  InputErrorKind kind{InputErrorKind::kInvalid};
};

template <typename T>
using InputResult = tl::expected<T, InputError>;

/// The session's "setup" (default eye-to-hand); see hand_eye.hpp.
using Setup = HandEyeSetup;

/// One tooth station as recorded: the probe pose, or the tip already in tracker
/// coordinates (exactly one of the two).
struct RecordedToothSample {
  Pose base_T_flange{Pose::Identity()};
  std::optional<Pose> tracker_T_probe;
  std::optional<Vec3> tracker_p_tip;
};

/// What a session was recorded against: the devices and the tool names. An
/// acquisition writes it; a resume against different devices, tools or setup is
/// refused. Absent from sessions written by hand or by older versions.
struct Recording {
  std::string tracker_model;
  std::string tracker_serial;
  std::string arm_model;
  std::string arm_serial;
  std::string marker_tool;
  std::string probe_tool;
  /// Identifies one recording (16 hex digits; empty in files written before
  /// sessions carried it). Every sample the recording wrote carries it.
  std::string id;
};

/// Stations of one touched point (teeth beyond p3, points of the blade face).
using PointStations = std::vector<RecordedToothSample>;

/// Points touched on one flat face of the blade (the session's "blade_face").
struct BladeFace {
  /// Signed distance of the face from the blade's mid-plane along the saw
  /// frame's y axis, mm; absent: estimated with the plane.
  std::optional<double> offset_mm;
  /// One entry per point: one station for a single touch, several for a fixed point.
  std::vector<PointStations> points;
};

struct Session {
  Setup setup{Setup::kEyeToHand};
  std::optional<Recording> recording;
  std::optional<std::vector<HandEyeStation>> hand_eye;
  std::optional<std::vector<Pose>> pivot;  ///< tracker_T_probe per sample
  std::optional<Vec3> probe_tip;           ///< probe_p_tip, if known
  std::optional<std::array<std::vector<RecordedToothSample>, 3>> teeth;
  /// Points on the cutting edge beyond p1–p3: p4, p5, … in order (empty: none).
  std::vector<PointStations> extra_teeth;
  std::optional<BladeFace> blade_face;
};

/// Where a session is kept while it is recorded: acquire::Acquire stores the
/// whole session after each accepted sample. io's SessionFile keeps it in a
/// file written atomically; a test may keep it in memory. The interface only:
/// the acquisition depends on it, not on the I/O layer.
class SessionSink {
 public:
  SessionSink() = default;
  SessionSink(const SessionSink&) = delete;
  SessionSink& operator=(const SessionSink&) = delete;
  SessionSink(SessionSink&&) = delete;
  SessionSink& operator=(SessionSink&&) = delete;
  virtual ~SessionSink() = default;
  /// Stores `session` in full, replacing what was stored. A refusal (kind
  /// kUnwritable, the reason naming where it was to go) leaves what was stored
  /// before as it was.
  [[nodiscard]] virtual InputResult<void> Store(const Session& session) = 0;
};

}  // namespace sawcal

#pragma GCC visibility pop

#endif  // SAWCAL_SESSION_HPP
