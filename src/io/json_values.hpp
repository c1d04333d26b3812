// Internal to the I/O layer: typed reads of JSON values with JSON-path errors.
#ifndef SAWCAL_SRC_IO_JSON_VALUES_HPP
#define SAWCAL_SRC_IO_JSON_VALUES_HPP

#include <string>

#include <nlohmann/json.hpp>

#include "sawcal/geometry.hpp"
#include "sawcal/io.hpp"

namespace sawcal {
namespace io {

using Json = nlohmann::json;

/// "a" + "b" → "a.b"; "$" + "b" → "b".
[[nodiscard]] std::string JoinKey(const std::string& path, const char* key);
/// "a" + 3 → "a[3]".
[[nodiscard]] std::string JoinIndex(const std::string& path, std::size_t index);

/// Names a JSON value's type for messages ("a string", "null", ...).
[[nodiscard]] const char* TypeName(const Json& value);

[[nodiscard]] InputResult<double> ReadNumber(const Json& value, const std::string& path);
/// A 3-element array of numbers, then ValidatePoint.
[[nodiscard]] InputResult<Vec3> ReadPoint(const Json& value, const std::string& path);
/// A 4×4 row-major nested array of numbers, then ValidatePose.
[[nodiscard]] InputResult<Pose> ReadPose(const Json& value, const std::string& path);

/// Serialises a pose as a 4×4 row-major nested array.
[[nodiscard]] Json PoseToJson(const Pose& pose);
[[nodiscard]] Json PointToJson(const Vec3& p);

/// Parses a document, refusing empty, too deep, or malformed text (path "$").
[[nodiscard]] InputResult<Json> ParseDocument(const std::string& text);

}  // namespace io
}  // namespace sawcal

#endif  // SAWCAL_SRC_IO_JSON_VALUES_HPP
