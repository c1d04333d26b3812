// A session from a simulated world calibrates near that world's truth: the
// bounds the acquisition's tests hold, with the simulated devices in-process
// (tests/acquire) and served over real links (tests/cli/acquire_devices_test).
#pragma once

#include <gtest/gtest.h>

#include "sawcal/calibration.hpp"
#include "sawcal/sim/session_generator.hpp"

namespace sawcal::test {

/// `session` calibrates (default options) within 1 mm of the truth's p1 (TCP),
/// 1.5 mm of its base_T_tracker translation and 0.5 mm of its probe tip; the
/// message gives the three distances.
inline ::testing::AssertionResult CalibratesNearTruth(const Session& session, const sim::WorldTruth& truth) {
  const InputResult<CalibrationReport> r = Calibrate(session, CalibrationOptions{});
  if (!r) {
    return ::testing::AssertionFailure() << r.error().path << ": " << r.error().reason;
  }
  if (!r->pivot) {
    return ::testing::AssertionFailure() << "no pivot in the session";
  }
  const double tcp = (r->teeth[0].result.flange_p - truth.flange_p[0]).norm();
  const double he = (r->hand_eye.result.base_T_fixed.translation() - truth.base_T_tracker.translation()).norm();
  const double tip = (r->pivot->result.probe_p_tip - truth.probe_p_tip).norm();
  constexpr double kTcpMm = 1.0;
  constexpr double kHandEyeMm = 1.5;
  constexpr double kTipMm = 0.5;
  ::testing::AssertionResult near = ((tcp > kTcpMm) || (he > kHandEyeMm) || (tip > kTipMm))
                                        ? ::testing::AssertionFailure()
                                        : ::testing::AssertionSuccess();
  return near << "TCP " << tcp << " mm, base_T_tracker " << he << " mm, tip " << tip << " mm from the truth";
}

}  // namespace sawcal::test
