// Tests of the simulated world's locked devices (sim/locked_devices.hpp): every
// call of the tracker and the arm they wrap waits for the world's mutex and
// answers as the wrapped device does.
#include <atomic>
#include <chrono>
#include <mutex>
#include <thread>

#include "sawcal/sim/arm_model.hpp"
#include "sawcal/sim/locked_devices.hpp"
#include "sawcal/sim/sim_arm.hpp"
#include "sawcal/sim/sim_tracker.hpp"
#include "support/test_support.hpp"

namespace sawcal::sim {
namespace {

using std::chrono::milliseconds;
using test::Trace;

// [utest->req~sim.device-world~1]
TEST(LockedDevicesTest, GivenTheWorldsMutexHeld_WhenEveryCallIsMade_ThenEachWaitsForItAndAnswersAsTheInnerDevice) {
  Trace("req~sim.device-world~1");
  std::mutex world;
  SimulatedTracker tracker{SimTrackerOptions{}};
  SimulatedArm arm(AuboI5(), SimArmOptions{});
  LockedTracker locked_tracker(world, tracker);
  LockedArm locked_arm(world, arm);
  EXPECT_EQ(locked_tracker.Identity().model, tracker.Identity().model);
  EXPECT_EQ(locked_arm.Identity().serial, arm.Identity().serial);
  std::atomic<int> answered{0};
  std::atomic<bool> all_good{true};
  std::unique_lock<std::mutex> hold(world);
  std::thread caller([&]() {
    const auto note = [&](bool ok) {
      all_good = all_good.load() && ok;
      answered.fetch_add(1);
    };
    note(locked_tracker.ReadFrame(milliseconds(100)).has_value());
    const hw::DeviceResult<hw::FlangeSample> flange = locked_arm.ReadFlange(milliseconds(100));
    note(flange.has_value());
    note(flange.has_value() && locked_arm.MoveTo(flange->base_T_flange, milliseconds(1000)).has_value());
    note(locked_arm.Status(milliseconds(100)).has_value());
  });
  std::this_thread::sleep_for(milliseconds(100));
  EXPECT_EQ(answered.load(), 0);  // the first call waits for the mutex
  hold.unlock();
  caller.join();
  EXPECT_EQ(answered.load(), 4);
  EXPECT_TRUE(all_good.load());
}

}  // namespace
}  // namespace sawcal::sim
