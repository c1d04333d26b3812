// sawcal — a script of faults for a simulated world (sim_world.hpp): the
// tracker's scripted faults, the arm's refused moves and disconnection, and how
// long the simulated operator's probe wobbles before it rests on a tooth. Read
// from a sawcal.faults.v1 file by ParseFaultScript (fault_script_io.hpp).
#ifndef SAWCAL_SIM_FAULT_SCRIPT_HPP
#define SAWCAL_SIM_FAULT_SCRIPT_HPP

#include <cstddef>
#include <optional>
#include <vector>

#include "sawcal/sim/sim_tracker.hpp"

namespace sawcal::sim {

struct FaultScript {
  std::vector<TrackerFault> tracker;
  std::vector<std::size_t> refuse_moves;     ///< 0-based MoveTo indices the arm refuses
  std::optional<std::size_t> disconnect_at;  ///< the arm is lost from this MoveTo on
  std::size_t wobble_frames{12U};            ///< frames the probe takes to settle on a tooth
};

}  // namespace sawcal::sim

#endif  // SAWCAL_SIM_FAULT_SCRIPT_HPP
