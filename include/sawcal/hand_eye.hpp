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
//
// Eye-in-hand: the tracker rides on the flange and the marker is fixed in the
// room. The same samples then satisfy base_T_flange_m · flange_T_tracker ·
// tracker_T_marker_m = base_T_marker, i.e. X · flange_T_base_m = tracker_T_marker_m · Z
// with X = tracker_T_flange and Z = marker_T_base: the equation above with the
// robot pose inverted. Every solver runs on that form (so the unknown solved from
// the pairs is the tracker's pose, the classical eye-in-hand formulation); the
// result names the frame fixed in the room and the frame mounted on the flange
// (see HandEyeResult), and no caller inverts anything.
//
// Shah (J. Mech. Robot. 5(3), 2013) solves the AX = ZB form directly, station by
// station and without pairs; see SolveHandEye.
#ifndef SAWCAL_HAND_EYE_HPP
#define SAWCAL_HAND_EYE_HPP

#include <cstddef>
#include <cstdint>

#include "sawcal/geometry.hpp"

// Exported from a shared library build (DEV-007); everything else is hidden.
#pragma GCC visibility push(default)

namespace sawcal {

/// Where the tracker is: fixed in the room looking at a marker on the flange
/// (eye-to-hand, the default), or on the flange looking at a marker fixed in
/// the room (eye-in-hand).
enum class HandEyeSetup : std::uint8_t { kEyeToHand, kEyeInHand };

/// "eye-to-hand" or "eye-in-hand", as in the session file.
[[nodiscard]] const char* HandEyeSetupName(HandEyeSetup setup) noexcept;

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
  kShah,            ///< Shah 2013: AX = ZB, Kronecker SVD over stations (no pairs), both unknowns at once
};

/// Every solver, for loops over them.
constexpr HandEyeSolver kAllHandEyeSolvers[] = {HandEyeSolver::kTsaiLenz,       HandEyeSolver::kParkMartin,
                                                HandEyeSolver::kHoraudDornaika, HandEyeSolver::kDaniilidis,
                                                HandEyeSolver::kAndreff,        HandEyeSolver::kShah};

/// Lower-case solver name as used on the command line ("tsai", "park", "horaud", "daniilidis", "andreff", "shah").
[[nodiscard]] const char* HandEyeSolverName(HandEyeSolver solver) noexcept;

/// The two constant poses the calibration finds. "Fixed" is the frame fixed in
/// the room, "mounted" the frame on the flange:
///   eye-to-hand: base_T_fixed = base_T_tracker, flange_T_mounted = flange_T_marker;
///   eye-in-hand: base_T_fixed = base_T_marker,  flange_T_mounted = flange_T_tracker.
/// The report writer and the CLI name them by the setup (FixedFrameName()).
struct HandEyeResult {
  HandEyeSetup setup{HandEyeSetup::kEyeToHand};
  Pose base_T_fixed{Pose::Identity()};
  Pose flange_T_mounted{Pose::Identity()};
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
  /// Ratio of the largest to the smallest eigenvalue of that matrix (≥ 1; at
  /// most kMaxHandEyeConditionNumber in a result).
  double condition_number{1.0};
};

/// Largest condition number of the rotation-spread matrix a hand-eye solution
/// is computed for. The eigenvalues grow with the square of the rotation about
/// each axis, so this allows the weakest axis 1/10 of the strongest one's
/// rotation: well-spread recordings are near 1 (the bundled example 1.58,
/// simulated acquisitions 1.48, the real ViSP and Tabb data sets in the tests
/// 3.4–9.6), the one-axis-plus-wobble recording that is 6 mm off 3 268.
constexpr double kMaxHandEyeConditionNumber = 100.0;

/// The pose names of a result's two unknowns for a setup: {"base_T_tracker",
/// "flange_T_marker"} for eye-to-hand, {"base_T_marker", "flange_T_tracker"} for eye-in-hand.
[[nodiscard]] const char* FixedFrameName(HandEyeSetup setup) noexcept;
[[nodiscard]] const char* MountedFrameName(HandEyeSetup setup) noexcept;

/// Residual of one station: the tracker_T_marker predicted from the result
/// (eye-to-hand: base_T_tracker⁻¹ · base_T_flange · flange_T_marker; eye-in-hand:
/// (base_T_flange · flange_T_tracker)⁻¹ · base_T_marker) against the measured one
/// (position difference in mm, rotation angle in rad).
struct StationResidual {
  double translation_mm{0.0};
  double rotation_rad{0.0};
};

/// Solves eye-to-hand calibration. Refuses fewer than kMinHandEyeStations
/// (kTooFewSamples), invalid poses (with the station index; translations must
/// be within range), near-static motion (kStaticMotion: largest eigenvalue of
/// (1/P)Σ(2I − R_B − R_Bᵀ) ≈ mean θ²(I − u uᵀ) below kMinRotationSpreadRad²) and motions whose rotation axes do
/// not span (kDegenerateAxes: smallest eigenvalue of (1/P)Σ(R_A − I)ᵀ(R_A − I)
/// below kMinRotationSpreadRad²), or that span too unevenly (kDegenerateAxes:
/// ratio of its largest to smallest eigenvalue above kMaxHandEyeConditionNumber).
/// Figures in degrees. The setup says how to read tracker_T_marker (see the top
/// of this file).
// [impl->req~hand-eye.park-martin~1] [impl->req~hand-eye.observability~1] [impl->req~hand-eye.conditioning~1]
// [impl->req~hand-eye.order-invariance~1] [impl->req~hand-eye.solvers~1]
// [impl->req~hand-eye.shah~1] [impl->req~hand-eye.eye-in-hand~1] [impl->req~hand-eye.small-motions~1]
// [impl->req~core.no-heap~1]
[[nodiscard]] Result<HandEyeResult> SolveHandEye(Span<const HandEyeStation> stations, HandEyeSolver solver,
                                                 HandEyeSetup setup = HandEyeSetup::kEyeToHand) noexcept;

/// Residual of one station against a result.
// [impl->req~hand-eye.residuals~1]
[[nodiscard]] StationResidual HandEyeResidual(const HandEyeStation& station, const HandEyeResult& result) noexcept;

/// Fills result.residual_rms_* and residual_max_* from the stations.
void SummariseResiduals(Span<const HandEyeStation> stations, HandEyeResult& result) noexcept;

}  // namespace sawcal

#pragma GCC visibility pop

#endif  // SAWCAL_HAND_EYE_HPP
