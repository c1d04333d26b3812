// sawcal — hand–eye calibration of the tracker to the robot base (method.md, Step 1).
//
// Eye-to-hand: the tracker is fixed in the room, a marker is fixed on the flange.
// The robot visits stations m = 1..M; each gives base_T_flange_m (kinematics) and
// tracker_T_marker_m (tracker). With the unknown constants X = tracker_T_base and
// Z = marker_T_flange:
//
//   X · base_T_flange_m = tracker_T_marker_m · Z                       (AX = ZB)
//
// Eliminating Z with two stations p, q (method.md):
//
//   A_pq · X = X · B_pq,  A_pq = tracker_T_marker_q · tracker_T_marker_p⁻¹,
//                         B_pq = base_T_flange_q · base_T_flange_p⁻¹      (AX = XB)
//
// Park–Martin (IEEE T-RA 10(5), 1994): with α = log R_A and β = log R_B, the
// rotation equation becomes α = R_X·β (their eq. 10); R_X minimises Σ|α − R_X β|²,
// whose solution (their eq. 14, (MᵀM)^(−1/2)Mᵀ with M = Σ β αᵀ) is computed here
// as the orthogonal Procrustes solution through the SVD of M, with the determinant
// forced to +1. The translation solves (R_A − I)·t_X = R_X·t_B − t_A for all pairs
// in least squares (their eq. 15). Every pair is used, the translation equations
// in both directions (with noise a reversed pair's equation is not the forward one
// rotated), so the result does not depend on the order of the stations.
// Z then follows from each station, Z_m = tracker_T_marker_m⁻¹ · X · base_T_flange_m,
// averaged (chordal mean of rotations, arithmetic mean of translations).
#ifndef SAWCAL_HAND_EYE_HPP
#define SAWCAL_HAND_EYE_HPP

#include <cstddef>
#include <cstdint>

#include "sawcal/geometry.hpp"

namespace sawcal {

/// Fewest hand–eye stations accepted (three give two independent motions).
constexpr std::size_t kMinHandEyeStations = 3U;

struct HandEyeStation {
  Pose base_T_flange{Pose::Identity()};
  Pose tracker_T_marker{Pose::Identity()};
};

/// Closed-form AX = XB solvers (method.md, Step 1); each solves the rotation
/// from every station pair, with every pair's quaternion sign aligned to a
/// sign-free (Andreff) first estimate so that motions near 180° enter with
/// their axes the right way round, then shares one least-squares translation step.
enum class HandEyeSolver : std::uint8_t {
  kParkMartin,      ///< Park–Martin 1994: Procrustes on rotation vectors
  kTsaiLenz,        ///< Tsai–Lenz 1989: modified Rodrigues parameters
  kHoraudDornaika,  ///< Horaud–Dornaika 1995: quaternion eigenvector
  kAndreff,         ///< Andreff–Horaud–Espiau 2001: Kronecker null space
  kDaniilidis,      ///< Daniilidis 1999: dual-quaternion null space (rotation and translation)
};

/// Every solver, for loops over them.
constexpr HandEyeSolver kAllHandEyeSolvers[] = {HandEyeSolver::kTsaiLenz, HandEyeSolver::kParkMartin,
                                                HandEyeSolver::kHoraudDornaika, HandEyeSolver::kDaniilidis,
                                                HandEyeSolver::kAndreff};

/// Lower-case solver name as used on the command line ("tsai", "park", "horaud", "daniilidis", "andreff").
[[nodiscard]] const char* HandEyeSolverName(HandEyeSolver solver) noexcept;

struct HandEyeResult {
  Pose base_T_tracker{Pose::Identity()};
  Pose flange_T_marker{Pose::Identity()};
  HandEyeSolver solver{HandEyeSolver::kParkMartin};
  bool refined{false};  ///< true when RefineHandEye produced it
  std::size_t stations{0U};
  double residual_rms_mm{0.0};   ///< RMS over stations of the predicted-vs-measured marker position
  double residual_rms_rad{0.0};  ///< RMS over stations of the predicted-vs-measured marker rotation
  double residual_max_mm{0.0};
  double residual_max_rad{0.0};
  /// sqrt of the smallest eigenvalue of the mean translation normal matrix
  /// (1/P)Σ(R_A − I)ᵀ(R_A − I): a rotation figure (rad) that says how well the
  /// motions determine the translation; at least kMinRotationSpreadRad.
  double rotation_spread_rad{0.0};
  /// Ratio of the largest to the smallest eigenvalue of that matrix (≥ 1).
  double condition_number{1.0};
};

/// Residual of one station: the marker pose predicted from the result,
/// base_T_tracker⁻¹ · base_T_flange · flange_T_marker, against the measured
/// tracker_T_marker (position difference in mm, rotation angle in rad).
struct StationResidual {
  double translation_mm{0.0};
  double rotation_rad{0.0};
};

/// Solves eye-to-hand calibration. Refuses fewer than kMinHandEyeStations
/// (kTooFewSamples), invalid poses (with the station index; translations must
/// be within range), near-static motion (kStaticMotion: largest eigenvalue of
/// (1/P)Σ β βᵀ below kMinRotationSpreadRad²) and motions whose rotation axes do
/// not span (kDegenerateAxes: smallest eigenvalue of (1/P)Σ(R_A − I)ᵀ(R_A − I)
/// below kMinRotationSpreadRad²). Figures in degrees.
// [impl->req~hand-eye.park-martin~1] [impl->req~hand-eye.observability~1]
// [impl->req~hand-eye.order-invariance~1] [impl->req~hand-eye.solvers~1]
[[nodiscard]] Result<HandEyeResult> SolveHandEye(Span<const HandEyeStation> stations,
                                                 HandEyeSolver solver) noexcept;

/// Residual of one station against a result.
// [impl->req~hand-eye.residuals~1]
[[nodiscard]] StationResidual HandEyeResidual(const HandEyeStation& station,
                                              const HandEyeResult& result) noexcept;

/// Fills result.residual_rms_* and residual_max_* from the stations.
void SummariseResiduals(Span<const HandEyeStation> stations, HandEyeResult& result) noexcept;

}  // namespace sawcal

#endif  // SAWCAL_HAND_EYE_HPP
