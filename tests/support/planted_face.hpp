// A blade face point touched off the face, planted in a generated session (the
// outlier tests of the blade plane, unit and statistical).
#pragma once

#include <cstddef>

#include "sawcal/sim/session_generator.hpp"

namespace sawcal::test {

/// g's session with blade face point m's every station moved `mm` along the true
/// blade normal (the probe moved with its tip, or the tip given in the tracker).
inline Session WithFacePointOff(const sim::GeneratedSession& g, std::size_t m, double mm) {
  Session s = g.session;
  const Vec3 normal_in_flange = g.truth.flange_T_saw.linear().col(1);
  for (RecordedToothSample& r : s.blade_face->points[m]) {
    const Vec3 normal_in_tracker =
        g.truth.base_T_tracker.linear().transpose() * (r.base_T_flange.linear() * normal_in_flange);
    if (r.tracker_T_probe) {
      r.tracker_T_probe->translation() += mm * normal_in_tracker;
    } else {
      *r.tracker_p_tip += mm * normal_in_tracker;
    }
  }
  return s;
}

}  // namespace sawcal::test
