// Fuzz target: each core entry point fed arbitrary doubles (NaN, ±Inf, denormals,
// huge values). Invariant: no crash and no sanitizer finding; every success holds
// finite numbers; every refusal has a reason.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <vector>

#include <fuzzer/FuzzedDataProvider.h>

#include "sawcal/hand_eye.hpp"
#include "sawcal/pivot.hpp"
#include "sawcal/saw_frame.hpp"
#include "sawcal/tooth_point.hpp"

namespace {

void Require(bool condition) {
  if (!condition) {
    std::abort();
  }
}

double AnyDouble(FuzzedDataProvider& in) {
  // Half the time a raw bit pattern (every NaN, Inf and denormal), else a value
  // near a plausible range so that the solvers get past validation.
  if (in.ConsumeBool()) {
    return in.ConsumeFloatingPoint<double>();
  }
  return in.ConsumeFloatingPointInRange<double>(-2000.0, 2000.0);
}

sawcal::Vec3 AnyVec(FuzzedDataProvider& in) {
  const double x = AnyDouble(in);
  const double y = AnyDouble(in);
  const double z = AnyDouble(in);
  return sawcal::Vec3(x, y, z);
}

sawcal::Pose AnyPose(FuzzedDataProvider& in) {
  sawcal::Pose p = sawcal::Pose::Identity();
  if (in.ConsumeBool()) {
    for (Eigen::Index i = 0; i < 4; ++i) {
      for (Eigen::Index j = 0; j < 4; ++j) {
        p.matrix()(i, j) = AnyDouble(in);
      }
    }
  } else {
    // A proper rotation from an arbitrary rotation vector, arbitrary translation.
    const sawcal::Vec3 r = AnyVec(in);
    p.linear() = r.allFinite() ? sawcal::RotationExp(r.cwiseMin(10.0).cwiseMax(-10.0)) : sawcal::Mat3::Identity();
    p.translation() = AnyVec(in);
  }
  return p;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  FuzzedDataProvider in(data, size);
  const std::size_t n = in.ConsumeIntegralInRange<std::size_t>(0U, 12U);
  std::vector<sawcal::Pose> poses;
  std::vector<sawcal::HandEyeStation> stations;
  std::vector<sawcal::ToothSample> teeth;
  for (std::size_t i = 0U; i < n; ++i) {
    poses.push_back(AnyPose(in));
    sawcal::HandEyeStation s;
    s.base_T_flange = AnyPose(in);
    s.tracker_T_marker = AnyPose(in);
    stations.push_back(s);
    sawcal::ToothSample t;
    t.base_T_flange = AnyPose(in);
    t.tracker_p_tip = AnyVec(in);
    teeth.push_back(t);
  }
  const sawcal::Result<sawcal::Pose> valid = sawcal::ValidatePose(AnyPose(in).matrix());
  Require(!valid || valid->matrix().allFinite());
  (void)sawcal::RotationLog(AnyPose(in).linear());  // any matrix: must not crash
  const sawcal::Result<sawcal::PivotResult> pivot = sawcal::CalibratePivot(poses);
  Require(!pivot || (pivot->probe_p_tip.allFinite() && std::isfinite(pivot->rms_error_mm)));
  Require(pivot || (pivot.error().reason[0] != '\0'));
  for (const sawcal::HandEyeSetup setup : {sawcal::HandEyeSetup::kEyeToHand, sawcal::HandEyeSetup::kEyeInHand}) {
    for (const sawcal::HandEyeSolver solver : sawcal::kAllHandEyeSolvers) {
      const sawcal::Result<sawcal::HandEyeResult> he = sawcal::SolveHandEye(stations, solver, setup);
      Require(!he || (he->base_T_fixed.matrix().allFinite() && he->flange_T_mounted.matrix().allFinite()));
    }
  }
  const sawcal::Pose base_T_tracker = AnyPose(in);
  for (const sawcal::ToothMethod method : {sawcal::ToothMethod::kDirect, sawcal::ToothMethod::kElimination}) {
    const sawcal::Result<sawcal::ToothResult> t = sawcal::CalibrateToothPoint(teeth, base_T_tracker, method);
    Require(!t || (t->flange_p.allFinite() && std::isfinite(t->metric_mm)));
  }
  const sawcal::Vec3 p1 = AnyVec(in);
  const sawcal::Vec3 p2 = AnyVec(in);
  const sawcal::Vec3 p3 = AnyVec(in);
  const sawcal::Result<sawcal::Pose> saw = sawcal::SawFrameFromPoints(p1, p2, p3);
  Require(!saw || (saw->matrix().allFinite() && std::abs(saw->linear().determinant() - 1.0) < 1e-9));
  return 0;
}
