// sawcal — one simulated time shared by the simulated devices of a world, so
// that their timestamps can be compared (pairing robot and tracker readings).
// Nothing waits: a device advances the clock by the time its action would take.
#ifndef SAWCAL_SIM_VIRTUAL_CLOCK_HPP
#define SAWCAL_SIM_VIRTUAL_CLOCK_HPP

#include <chrono>

namespace sawcal::sim {

struct VirtualClock {
  std::chrono::steady_clock::time_point now{};
};

}  // namespace sawcal::sim

#endif  // SAWCAL_SIM_VIRTUAL_CLOCK_HPP
