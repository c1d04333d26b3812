// Uses sawcal::core alone: a pivot calibration of exact poses about a known
// tip and pivot point. Exits 0 when the tip and the version are as expected.
// Built by tools/package.sh against a static install, the .deb and as a subdirectory.
// [utest->req~package.cmake~1] [utest->req~package.shared~1] [utest->req~package.deb~1]
#include <cmath>
#include <cstdio>
#include <cstring>
#include <vector>

#include "sawcal/pivot.hpp"
#include "sawcal/version.hpp"

int main() {
  const sawcal::Vec3 probe_p_tip(1.0, -2.0, 150.0);
  const sawcal::Vec3 tracker_p_pivot(10.0, 20.0, -1500.0);
  std::vector<sawcal::Pose> tracker_T_probe;
  for (int i = 0; i < 12; ++i) {
    const double a = 0.35 * std::sin(0.9 * i);
    const double b = 0.35 * std::cos(1.3 * i);
    sawcal::Pose pose = sawcal::Pose::Identity();
    pose.linear() = (Eigen::AngleAxisd(a, sawcal::Vec3::UnitX()) * Eigen::AngleAxisd(b, sawcal::Vec3::UnitY()) *
                     Eigen::AngleAxisd(0.2 * i, sawcal::Vec3::UnitZ()))
                        .toRotationMatrix();
    pose.translation() = tracker_p_pivot - pose.linear() * probe_p_tip;
    tracker_T_probe.push_back(pose);
  }
  const sawcal::Result<sawcal::PivotResult> pivot = sawcal::CalibratePivot(tracker_T_probe);
  if (!pivot) {
    std::fprintf(stderr, "core_only: the pivot calibration was refused\n");
    return 1;
  }
  const double tip_error = (pivot->probe_p_tip - probe_p_tip).norm();
  const double pivot_error = (pivot->tracker_p_pivot - tracker_p_pivot).norm();
  if (!(tip_error < 1e-6) || !(pivot_error < 1e-6)) {
    std::fprintf(stderr, "core_only: tip off by %g mm, pivot by %g mm\n", tip_error, pivot_error);
    return 1;
  }
  if (std::strcmp(sawcal::kVersion, SAWCAL_EXPECTED_VERSION) != 0) {
    std::fprintf(stderr, "core_only: sawcal/version.hpp says %s, the package %s\n", sawcal::kVersion,
                 SAWCAL_EXPECTED_VERSION);
    return 1;
  }
  std::printf("core_only: sawcal %s, tip within %.1e mm\n", sawcal::kVersion, tip_error);
  return 0;
}
