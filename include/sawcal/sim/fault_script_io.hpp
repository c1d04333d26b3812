// sawcal — reading a fault script (sim/fault_script.hpp) from its file. Part of
// the simulation (library sawcal_sim, not installed): the product's I/O layer
// knows nothing of simulated devices.
#ifndef SAWCAL_SIM_FAULT_SCRIPT_IO_HPP
#define SAWCAL_SIM_FAULT_SCRIPT_IO_HPP

#include <string>

#include "sawcal/session.hpp"
#include "sawcal/sim/fault_script.hpp"

namespace sawcal {

constexpr const char* kFaultSchema = "sawcal.faults.v1";

/// Parses a fault script for the simulated devices (schema sawcal.faults.v1):
/// {"schema", "tracker": [{"kind": hide|drop|stale|nan|disconnect, "tool"?,
/// "first_frame", "last_frame"?}], "arm": {"refuse_moves": [i…],
/// "disconnect_at_move": i}, "operator": {"wobble_frames": n}}; every key but
/// schema optional, unknown keys refused, with the JSON path of the offence.
// [impl->req~acquire.fault-script~1]
[[nodiscard]] InputResult<sim::FaultScript> ParseFaultScript(const std::string& text);

}  // namespace sawcal

#endif  // SAWCAL_SIM_FAULT_SCRIPT_IO_HPP
