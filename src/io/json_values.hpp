// Internal to the I/O layer: typed reads of JSON values with JSON-path errors.
#ifndef SAWCAL_SRC_IO_JSON_VALUES_HPP
#define SAWCAL_SRC_IO_JSON_VALUES_HPP

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "sawcal/geometry.hpp"
#include "sawcal/hand_eye.hpp"
#include "sawcal/session.hpp"

namespace sawcal {
namespace io {

using Json = nlohmann::json;
/// Keys in insertion order (a result's verdict first; an acceptance file as printed).
using OrderedJson = nlohmann::ordered_json;

/// "a" + "b" → "a.b"; "$" + "b" → "b". A key that is not a plain name (empty,
/// or holding anything but ASCII letters, digits, '_' and '-') is written in
/// brackets, quoted and escaped: "$" + "" → "$[\"\"]", "a" + "x.y" → "a[\"x.y\"]",
/// bytes outside printable ASCII as \xNN, cut after kMaxKeyShown characters.
/// A path built from a file's own keys is therefore never empty and never
/// ambiguous.
[[nodiscard]] std::string JoinKey(const std::string& path, std::string_view key);
/// The longest key written out in full in a path.
inline constexpr std::size_t kMaxKeyShown = 40U;
/// "a" + 3 → "a[3]".
[[nodiscard]] std::string JoinIndex(const std::string& path, std::size_t index);

/// The length of a SHA-256 written as hexadecimal digits (Sha256Hex).
inline constexpr std::size_t kSha256HexDigits = 64U;

/// Whether `text` is exactly `digits` lower-case hexadecimal digits (a recording
/// id, a SHA-256 as Sha256Hex writes it).
[[nodiscard]] bool IsLowerHex(const std::string& text, std::size_t digits);

/// Names a JSON value's type for messages ("a string", "null", ...).
[[nodiscard]] const char* TypeName(const Json& value);

[[nodiscard]] InputResult<double> ReadNumber(const Json& value, const std::string& path);
/// A 3-element array of numbers, then ValidatePoint.
[[nodiscard]] InputResult<Vec3> ReadPoint(const Json& value, const std::string& path);
/// A 4×4 row-major nested array of numbers, then ValidatePose.
[[nodiscard]] InputResult<Pose> ReadPose(const Json& value, const std::string& path);

/// The member `key` of `object`, or an error naming the missing key
/// (path JoinKey(path, key), reason "missing").
[[nodiscard]] InputResult<const Json*> Member(const Json& object, const std::string& path, const char* key);
/// Member, which must be an array.
[[nodiscard]] InputResult<const Json*> ArrayMember(const Json& object, const std::string& path, const char* key);
/// Member, which must be an object.
[[nodiscard]] InputResult<const Json*> ObjectMember(const Json& object, const std::string& path, const char* key);
/// Member, which must be true or false.
[[nodiscard]] InputResult<bool> BoolMember(const Json& object, const std::string& path, const char* key);
/// Member, which must be a string.
[[nodiscard]] InputResult<std::string> StringMember(const Json& object, const std::string& path, const char* key);
/// Member, read by ReadPoint.
[[nodiscard]] InputResult<Vec3> PointMember(const Json& object, const std::string& path, const char* key);
/// Member, read by ReadPose.
[[nodiscard]] InputResult<Pose> PoseMember(const Json& object, const std::string& path, const char* key);

/// The member "units", which must be "mm" (sessions and results).
[[nodiscard]] InputResult<void> MillimetreUnits(const Json& object, const std::string& path);
/// The member "setup": "eye-to-hand" or "eye-in-hand" (sessions and results).
[[nodiscard]] InputResult<HandEyeSetup> SetupMember(const Json& object, const std::string& path);

/// Serialises a pose as a 4×4 row-major nested array.
[[nodiscard]] Json PoseToJson(const Pose& pose);
[[nodiscard]] Json PointToJson(const Vec3& p);

/// Parses a document, refusing empty, too deep, or malformed text (path "$").
[[nodiscard]] InputResult<Json> ParseDocument(const std::string& text);

/// ParseDocument, then: an object whose "schema" is `schema` (path "$" or
/// "schema" on refusal). The documents sawcal reads besides sessions.
[[nodiscard]] InputResult<Json> ParseSchemaDocument(const std::string& text, const char* schema);

}  // namespace io
}  // namespace sawcal

#endif  // SAWCAL_SRC_IO_JSON_VALUES_HPP
