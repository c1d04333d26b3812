#include "sawcal/hand_eye.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>

#include "fixed_point.hpp"

namespace sawcal {
namespace {

/// Relative rotations above this angle (rad) have a rotation vector whose sign
/// noise can flip (θ and 2π − θ meet at π). The first Park–Martin pass leaves
/// them out; the second pass keeps them with the sign that agrees with the
/// first estimate.
constexpr double kNearHalfTurnRad = 3.14159265358979323846 - 0.2;

struct PairMotion {
  Pose a;  // tracker_T_marker_q · tracker_T_marker_p⁻¹
  Pose b;  // base_T_flange_q · base_T_flange_p⁻¹
};

PairMotion MakePair(const HandEyeStation& p, const HandEyeStation& q) noexcept {
  PairMotion m;
  m.a = q.tracker_T_marker * p.tracker_T_marker.inverse(Eigen::Isometry);
  m.b = q.base_T_flange * p.base_T_flange.inverse(Eigen::Isometry);
  return m;
}

/// Σ β αᵀ over all pairs. Without an estimate, half-turn pairs are skipped when
/// skip_half_turns is set and taken with their raw signs otherwise; with an
/// estimate, α takes the sign that agrees with R_X·β. Returns the pair count used.
std::size_t AccumulateRotation(Span<const HandEyeStation> st, const Mat3* estimate,
                               bool skip_half_turns, Mat3& m_out, Mat3& beta_beta_out) noexcept {
  m_out.setZero();
  beta_beta_out.setZero();
  std::size_t used = 0U;
  for (std::size_t p = 0U; p < st.size(); ++p) {
    for (std::size_t q = p + 1U; q < st.size(); ++q) {
      const PairMotion pm = MakePair(st[p], st[q]);
      Vec3 alpha = RotationLog(pm.a.linear());
      const Vec3 beta = RotationLog(pm.b.linear());
      if (estimate == nullptr) {
        if (skip_half_turns && (beta.norm() > kNearHalfTurnRad)) {
          continue;
        }
      } else if (alpha.dot((*estimate) * beta) < 0.0) {
        alpha = -alpha;
      }
      m_out.noalias() += beta * alpha.transpose();
      beta_beta_out.noalias() += beta * beta.transpose();
      ++used;
    }
  }
  return used;
}

/// Orthogonal Procrustes: the R minimising Σ|α − Rβ|² given M = Σ β αᵀ.
Mat3 ProcrustesFromCrossCovariance(const Mat3& m) noexcept {
  const Eigen::JacobiSVD<Mat3> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Mat3 d = Mat3::Identity();
  d(2, 2) = (svd.matrixV() * svd.matrixU().transpose()).determinant() < 0.0 ? -1.0 : 1.0;
  return svd.matrixV() * d * svd.matrixU().transpose();
}

}  // namespace

const char* HandEyeSolverName(HandEyeSolver solver) noexcept {
  switch (solver) {
    case HandEyeSolver::kParkMartin:
      return "park";
  }
  return "unknown";  // LCOV_EXCL_LINE unreachable: the switch covers every enumerator (-Wswitch)
}

Result<HandEyeResult> SolveHandEye(Span<const HandEyeStation> stations,
                                   HandEyeSolver solver) noexcept {
  const std::size_t n = stations.size();
  if (n < kMinHandEyeStations) {
    return make_unexpected(MakeError(ErrorCode::kTooFewSamples, "too few hand-eye stations",
                                     static_cast<double>(n),
                                     static_cast<double>(kMinHandEyeStations)));
  }
  for (std::size_t i = 0U; i < n; ++i) {
    for (const Pose* pose : {&stations[i].base_T_flange, &stations[i].tracker_T_marker}) {
      const Result<Pose> valid = ValidatePose(pose->matrix());
      if (!valid) {
        Error e = valid.error();
        e.index = i;
        return make_unexpected(e);
      }
    }
  }
  // [impl->req~hand-eye.park-martin~1] rotation: α = R_X β over all pairs.
  Mat3 m = Mat3::Zero();
  Mat3 beta_beta = Mat3::Zero();
  std::size_t pairs = AccumulateRotation(stations, nullptr, true, m, beta_beta);
  if (pairs == 0U) {
    // Every pair is a near half-turn: use them all with their raw signs first.
    pairs = AccumulateRotation(stations, nullptr, false, m, beta_beta);
  }
  // [impl->req~hand-eye.observability~1]
  const double threshold = kMinRotationSpreadRad * kMinRotationSpreadRad;
  const Eigen::SelfAdjointEigenSolver<Mat3> spread(beta_beta / static_cast<double>(pairs));
  if (spread.eigenvalues()(2) < threshold) {
    return make_unexpected(MakeError(ErrorCode::kStaticMotion,
                                     "hand-eye stations barely rotate: largest rotation (deg)",
                                     ToDegrees(detail::SpreadToRad(spread.eigenvalues()(2))),
                                     ToDegrees(kMinRotationSpreadRad)));
  }
  Mat3 r_x = ProcrustesFromCrossCovariance(m);
  // Second pass: every pair, half-turn signs aligned with the first estimate.
  (void)AccumulateRotation(stations, &r_x, false, m, beta_beta);
  r_x = ProcrustesFromCrossCovariance(m);

  // Translation: Σ(R_A − I)ᵀ(R_A − I) t_X = Σ(R_A − I)ᵀ(R_X t_B − t_A), over both
  // directions of every pair: with noise the reversed pair's equation is not the
  // forward one rotated, so using one direction would make the answer depend on
  // which station of a pair comes first, i.e. on the station order.
  Mat3 normal = Mat3::Zero();
  Vec3 rhs = Vec3::Zero();
  for (std::size_t p = 0U; p < n; ++p) {
    for (std::size_t q = 0U; q < n; ++q) {
      if (p == q) {
        continue;
      }
      const PairMotion pm = MakePair(stations[p], stations[q]);
      const Mat3 c = pm.a.linear() - Mat3::Identity();
      normal.noalias() += c.transpose() * c;
      rhs.noalias() += c.transpose() * (r_x * pm.b.translation() - pm.a.translation());
    }
  }
  const double total_pairs = static_cast<double>(n * (n - 1U));
  const Eigen::SelfAdjointEigenSolver<Mat3> tn(normal / total_pairs);
  if (tn.eigenvalues()(0) < threshold) {
    return make_unexpected(MakeError(
        ErrorCode::kDegenerateAxes,
        "hand-eye rotation axes do not span: smallest rotation spread (deg)",
        ToDegrees(detail::SpreadToRad(tn.eigenvalues()(0))), ToDegrees(kMinRotationSpreadRad)));
  }
  const Vec3 t_x = tn.eigenvectors() *
                   (tn.eigenvectors().transpose() * (rhs / total_pairs)).cwiseQuotient(tn.eigenvalues());

  Pose tracker_T_base = Pose::Identity();
  tracker_T_base.linear() = r_x;
  tracker_T_base.translation() = t_x;

  // Z = marker_T_flange from every station: chordal mean of rotations, mean translation.
  Mat3 r_sum = Mat3::Zero();
  Vec3 t_sum = Vec3::Zero();
  for (std::size_t i = 0U; i < n; ++i) {
    const Pose z = stations[i].tracker_T_marker.inverse(Eigen::Isometry) * tracker_T_base *
                   stations[i].base_T_flange;
    r_sum += z.linear();
    t_sum += z.translation();
  }
  Pose marker_T_flange = Pose::Identity();
  marker_T_flange.linear() = ProjectToRotation(r_sum);
  marker_T_flange.translation() = t_sum / static_cast<double>(n);

  HandEyeResult out;
  out.solver = solver;
  out.stations = n;
  out.base_T_tracker = tracker_T_base.inverse(Eigen::Isometry);
  out.flange_T_marker = marker_T_flange.inverse(Eigen::Isometry);
  out.rotation_spread_rad = detail::SpreadToRad(tn.eigenvalues()(0));
  out.condition_number = tn.eigenvalues()(2) / tn.eigenvalues()(0);

  SummariseResiduals(stations, out);
  return out;
}

void SummariseResiduals(Span<const HandEyeStation> stations, HandEyeResult& result) noexcept {
  // [impl->req~hand-eye.residuals~1]
  double sum_t = 0.0;
  double sum_r = 0.0;
  result.residual_max_mm = 0.0;
  result.residual_max_rad = 0.0;
  for (const HandEyeStation& s : stations) {
    const StationResidual res = HandEyeResidual(s, result);
    sum_t += res.translation_mm * res.translation_mm;
    sum_r += res.rotation_rad * res.rotation_rad;
    result.residual_max_mm = std::max(result.residual_max_mm, res.translation_mm);
    result.residual_max_rad = std::max(result.residual_max_rad, res.rotation_rad);
  }
  const double n = static_cast<double>(stations.size());
  result.residual_rms_mm = std::sqrt(sum_t / n);
  result.residual_rms_rad = std::sqrt(sum_r / n);
}

StationResidual HandEyeResidual(const HandEyeStation& station, const HandEyeResult& result) noexcept {
  const Pose predicted =
      result.base_T_tracker.inverse(Eigen::Isometry) * station.base_T_flange * result.flange_T_marker;
  StationResidual r;
  r.translation_mm = (predicted.translation() - station.tracker_T_marker.translation()).norm();
  r.rotation_rad = RotationAngle(predicted.linear().transpose() * station.tracker_T_marker.linear());
  return r;
}

}  // namespace sawcal
