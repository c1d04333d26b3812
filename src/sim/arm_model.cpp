#include "sawcal/sim/arm_model.hpp"

#include <cmath>

namespace sawcal::sim {
namespace {

/// Rz(θ) · Tz(d) · Tx(a) · Rx(α).
Pose DhTransform(const DhLink& link, double q) noexcept {
  const double theta = q + link.theta_offset_rad;
  const double ct = std::cos(theta);
  const double st = std::sin(theta);
  const double ca = std::cos(link.alpha_rad);
  const double sa = std::sin(link.alpha_rad);
  Pose t = Pose::Identity();
  t.linear() << ct, -st * ca, st * sa,  //
      st, ct * ca, -ct * sa,            //
      0.0, sa, ca;
  t.translation() = Vec3(link.a_mm * ct, link.a_mm * st, link.d_mm);
  return t;
}

}  // namespace

ArmModel AuboI5() {
  // standard_DH_equivalent rows (d, a, α, θ offset) of aubo_i5_kinematics.json, m → mm.
  constexpr double kHalfPi = kPi / 2.0;
  const double limit = ToRadians(175.0);
  ArmModel arm;
  arm.name = "AUBO-i5";
  arm.links = {{{122.0, 0.0, -kHalfPi, kPi, -limit, limit},
                {121.5, 408.0, kPi, -kHalfPi, -limit, limit},
                {0.0, 376.0, kPi, 0.0, -limit, limit},
                {0.0, 0.0, -kHalfPi, -kHalfPi, -limit, limit},
                {102.5, 0.0, kHalfPi, 0.0, -limit, limit},
                {94.0, 0.0, 0.0, 0.0, -limit, limit}}};
  return arm;
}

Result<Pose> ForwardKinematics(const ArmModel& arm, const JointVector& q) noexcept {
  // [impl->req~sim.arm-model~1]
  Pose base_T_flange = Pose::Identity();
  for (std::size_t i = 0U; i < kArmJoints; ++i) {
    const DhLink& link = arm.links[i];
    if (!std::isfinite(q[i])) {
      return make_unexpected(MakeError(ErrorCode::kNotFinite, "joint angle is not finite", i));
    }
    if ((q[i] < link.min_rad) || (q[i] > link.max_rad)) {
      const double limit = (q[i] < link.min_rad) ? link.min_rad : link.max_rad;
      return make_unexpected(MakeError(ErrorCode::kInvalidArgument, "joint angle outside its limit (deg)",
                                       ToDegrees(q[i]), ToDegrees(limit), i));
    }
    base_T_flange = base_T_flange * DhTransform(link, q[i]);
  }
  return base_T_flange;
}

bool MarkerVisible(const Pose& tracker_T_marker, const VisibilityCone& cone) noexcept {
  // [impl->req~sim.arm-model~1]
  const Vec3 to_tracker = -tracker_T_marker.translation();  // in tracker coordinates
  const double distance = to_tracker.norm();
  if ((distance < cone.min_distance_mm) || (distance > cone.max_distance_mm)) {
    return false;
  }
  const Vec3 normal = tracker_T_marker.linear().col(2);
  return normal.dot(to_tracker / distance) >= std::cos(cone.half_angle_rad);
}

Result<std::vector<ReachableStation>> ReachableVisibleStations(const ArmModel& arm, const Pose& base_T_tracker,
                                                               const Pose& flange_T_marker, const VisibilityCone& cone,
                                                               std::size_t count, double min_height_mm,
                                                               std::size_t max_draws, Random& rng) {
  // [impl->req~sim.arm-model~1]
  const Pose tracker_T_base = base_T_tracker.inverse(Eigen::Isometry);
  std::vector<ReachableStation> out;
  out.reserve(count);
  for (std::size_t draw = 0U; (draw < max_draws) && (out.size() < count); ++draw) {
    ReachableStation s;
    for (std::size_t i = 0U; i < kArmJoints; ++i) {
      s.q[i] = rng.Uniform(arm.links[i].min_rad, arm.links[i].max_rad);  // one draw per statement
    }
    const Result<Pose> fk = ForwardKinematics(arm, s.q);
    if (!fk || (fk->translation().z() <= min_height_mm)) {
      continue;
    }
    s.base_T_flange = *fk;
    if (MarkerVisible(tracker_T_base * s.base_T_flange * flange_T_marker, cone)) {
      out.push_back(s);
    }
  }
  if (out.size() < count) {
    return make_unexpected(MakeError(ErrorCode::kTooFewSamples, "too few reachable visible stations found",
                                     static_cast<double>(out.size()), static_cast<double>(count)));
  }
  return out;
}

}  // namespace sawcal::sim
