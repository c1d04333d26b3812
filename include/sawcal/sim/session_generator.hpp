// sawcal — synthetic sessions with known truth, for tests, examples and the
// simulation experiments.
//
// World model (all mm, rad):
//   * base_T_tracker: tracker about 1.6–2.2 m from the base, random orientation.
//   * flange_T_marker: marker 60–120 mm from the flange, random orientation.
//   * probe_p_tip: 120–180 mm along the probe's z axis with a few mm offset.
//   * flange_T_saw: random orientation, origin 150–250 mm from the flange; the
//     three tooth points in the saw frame are p1 = 0, p2 = (a, 0, −h),
//     p3 = (−b, 0, −h) with a, b ∈ [2, 5] and h ∈ [2, 4], so that the method's
//     frame construction returns flange_T_saw itself.
//   * robot stations: flange positions uniform in a 300 mm cube centred 500 mm
//     in front of the base, orientations a nominal "tool down" rotation followed
//     by a random rotation of up to station_tilt_rad about a random axis.
//   * pivot: the probe tilted up to pivot_tilt_rad about random axes around its
//     tip, held in a dimple at a random point in front of the tracker.
// Noise (on-manifold, per measured pose T): T' = T · [Exp(ω) ε; 0 1] with ω and ε
// zero-mean Gaussian, per-axis σ_rot (rad) and σ_trans (mm), drawn independently
// for the tracker (tracker_T_marker, tracker_T_probe) and for the robot
// (base_T_flange). A tooth sample's probe pose is perturbed, then the tip is
// mapped through the true probe_p_tip.
//
// Random numbers: std::mt19937_64 (bit-exact across standard libraries) and a
// Box–Muller transform written here, each draw sequenced in its own statement
// (never two draws as arguments of one call, whose order GCC and Clang evaluate
// differently), so one seed gives the same session with every compiler.
#ifndef SAWCAL_SIM_SESSION_GENERATOR_HPP
#define SAWCAL_SIM_SESSION_GENERATOR_HPP

#include <array>
#include <cstdint>
#include <random>
#include <string>

#include "sawcal/geometry.hpp"
#include "sawcal/session.hpp"

namespace sawcal {
namespace sim {

struct NoiseModel {
  double tracker_sigma_rad{0.0};
  double tracker_sigma_mm{0.0};
  double robot_sigma_rad{0.0};
  double robot_sigma_mm{0.0};
};

struct GeneratorOptions {
  std::uint64_t seed{1U};
  std::size_t hand_eye_stations{30U};
  std::size_t pivot_samples{60U};
  std::size_t tooth_stations{15U};
  double station_tilt_rad{0.6};  ///< ≈ 34°
  double pivot_tilt_rad{0.5};    ///< ≈ 29°
  bool tooth_tip_in_tracker{false};  ///< write tracker_p_tip instead of tracker_T_probe
  bool include_pivot{true};          ///< else write probe_tip (the true tip)
  NoiseModel noise;
};

struct WorldTruth {
  Pose base_T_tracker{Pose::Identity()};
  Pose flange_T_marker{Pose::Identity()};
  Vec3 probe_p_tip{Vec3::Zero()};
  Vec3 tracker_p_pivot{Vec3::Zero()};
  std::array<Vec3, 3> flange_p{{Vec3::Zero(), Vec3::Zero(), Vec3::Zero()}};
  Pose flange_T_saw{Pose::Identity()};
};

struct GeneratedSession {
  Session session;
  WorldTruth truth;
};

/// A seeded source of uniform and Gaussian numbers (see the header comment).
class Random {
 public:
  explicit Random(std::uint64_t seed) : engine_(seed) {}
  /// Uniform in [lo, hi).
  double Uniform(double lo, double hi);
  /// Standard normal (Box–Muller, both values used in turn).
  double Normal();
  /// A uniformly distributed rotation (normalised Gaussian quaternion).
  Mat3 RandomRotation();
  /// A rotation of angle uniform in [0, max_angle] about a uniform axis.
  Mat3 RandomTilt(double max_angle);
  /// Gaussian vector with per-axis σ (x, y, z drawn in that order).
  Vec3 NormalVec(double sigma);
  /// Uniform vector in the box [lo, hi) (x, y, z drawn in that order).
  Vec3 UniformVec(const Vec3& lo, const Vec3& hi);

 private:
  double Unit();
  std::mt19937_64 engine_;
  double spare_{0.0};
  bool has_spare_{false};
};

/// A rotation whose z axis is the unit vector `z`, rolled by `roll` (rad) about it.
[[nodiscard]] Mat3 RotationWithZ(const Vec3& z, double roll);

/// The room of the arm-model worlds (experiment.hpp, sim_world.hpp): the tracker
/// 1.5–2.1 m in front of the base, ±0.4 m sideways, 0.7–1.3 m high, its z axis
/// aimed at (300, 0, 400) within 10° and rolled at random; the marker 40–100 mm
/// out along the flange z axis, ±40 mm sideways, its z axis within 30° of the
/// flange's; then DrawProbeAndSaw. A fixed order of draws.
void DrawArmWorld(Random& rng, WorldTruth& truth);

/// Draws the probe tip and the saw (flange_T_saw and the three teeth, as in the
/// header comment) into `truth`, in a fixed order of draws.
void DrawProbeAndSaw(Random& rng, WorldTruth& truth);

/// Applies the on-manifold noise model to a pose.
// [impl->req~sim.noise-model~1]
[[nodiscard]] Pose Perturb(const Pose& pose, double sigma_rad, double sigma_mm, Random& rng);

/// Generates a session and its truth.
// [impl->req~sim.session-generator~1]
[[nodiscard]] GeneratedSession GenerateSession(const GeneratorOptions& options);

/// Truth document (schema sawcal.truth.v1): base_T_tracker, flange_T_marker,
/// probe_tip, tracker_p_pivot, teeth.p1..p3.flange_p, flange_T_saw.
[[nodiscard]] std::string TruthToJson(const WorldTruth& truth, const GeneratorOptions& options);

}  // namespace sim
}  // namespace sawcal

#endif  // SAWCAL_SIM_SESSION_GENERATOR_HPP
