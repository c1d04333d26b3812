// Internal to the I/O layer: a result document with its verdict in front.
// (Not in json_values.hpp, which the simulation's files share: a verdict is io's.)
#ifndef SAWCAL_SRC_IO_VERDICT_JSON_HPP
#define SAWCAL_SRC_IO_VERDICT_JSON_HPP

#include <string>

#include "json_values.hpp"
#include "sawcal/acceptance.hpp"
#include "sawcal/io.hpp"

namespace sawcal {
namespace io {

/// A result document with the verdict in front: "accepted" its first key,
/// "acceptance" its second, "provenance" its third, then the result's own keys
/// (io.hpp); bytes that are not UTF-8 written as U+FFFD.
// [impl->req~accept.result~1] [impl->req~accept.provenance~1]
[[nodiscard]] std::string WithVerdict(const Json& result, const Verdict& verdict, const Provenance& provenance);

}  // namespace io
}  // namespace sawcal

#endif  // SAWCAL_SRC_IO_VERDICT_JSON_HPP
