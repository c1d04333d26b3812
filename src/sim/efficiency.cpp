#include "sawcal/sim/efficiency.hpp"

#include <array>
#include <cmath>

#include "sawcal/calibration.hpp"
#include "sawcal/joint.hpp"
#include "sawcal/sim/session_generator.hpp"
#include "sawcal/statistics.hpp"

#include "number_text.hpp"

namespace sawcal::sim {
namespace {

/// Sums over the sessions one estimator succeeded on.
struct Sums {
  std::size_t sessions{0U};
  std::size_t failures{0U};
  double point2{0.0};
  double normal2{0.0};
  double point_bound2{0.0};
  double normal_bound2{0.0};
  std::size_t points_inside{0U};
  std::size_t normals_inside{0U};
  double variance_factor{0.0};
};

/// The blade normal's two tilts (rad) of an estimated saw frame against the true one.
Eigen::Vector2d Tilt(const Pose& truth, const Pose& estimate) {
  const Vec3 r = RotationLog(truth.linear().transpose() * estimate.linear());
  return Eigen::Vector2d(r.x(), r.z());
}

void Add(Sums& s, const CalibrationReport& r, const WorldTruth& truth, const JointResult& bound) {
  ++s.sessions;
  for (std::size_t k = 0U; k < 3U; ++k) {
    const Vec3 e = r.teeth[k].result.flange_p - truth.flange_p[k];
    s.point2 += e.squaredNorm();
    s.point_bound2 += bound.covariance.flange_p[k].trace();
    if (r.joint) {
      s.points_inside += (e.dot(r.joint->covariance.flange_p[k].ldlt().solve(e)) <= kChiSquare95Dof3) ? 1U : 0U;
    }
  }
  const Eigen::Vector2d t = Tilt(truth.flange_T_saw, r.flange_T_saw);
  s.normal2 += t.squaredNorm();
  s.normal_bound2 += bound.covariance.blade_normal.trace();
  if (r.joint) {
    s.normals_inside += (t.dot(r.joint->covariance.blade_normal.ldlt().solve(t)) <= kChiSquare95Dof2) ? 1U : 0U;
    s.variance_factor += r.joint->variance_factor;
  }
}

EfficiencyRow ToRow(const char* name, const Sums& s, bool joint) {
  EfficiencyRow row;
  row.estimator = name;
  row.sessions = s.sessions;
  row.failures = s.failures;
  const double n = static_cast<double>(s.sessions);
  row.point_rms_mm = std::sqrt(s.point2 / (kToothPointCount * n));
  row.point_bound_mm = std::sqrt(s.point_bound2 / (kToothPointCount * n));
  row.normal_rms_deg = ToDegrees(std::sqrt(s.normal2 / n));
  row.normal_bound_deg = ToDegrees(std::sqrt(s.normal_bound2 / n));
  if (joint) {
    row.point_inside_95 = static_cast<double>(s.points_inside) / (kToothPointCount * n);
    row.normal_inside_95 = static_cast<double>(s.normals_inside) / n;
    row.variance_factor = s.variance_factor / n;
  }
  return row;
}

}  // namespace

std::string CsvNumber(int decimals, double v) {
  // printf writes a NaN with its sign bit ("-nan" for 0/0 on x86), which no
  // reader of the CSV takes: an undefined figure is an empty field, as in
  // ExperimentCsv.
  return FiniteText(decimals, v);
}

JointInitial JointTruth(const WorldTruth& truth) {
  JointInitial at;
  at.base_T_tracker = truth.base_T_tracker;
  at.flange_T_marker = truth.flange_T_marker;
  at.probe_p_tip = truth.probe_p_tip;
  at.tracker_p_pivot = truth.tracker_p_pivot;
  at.flange_p = truth.flange_p;
  at.extra_teeth_p = truth.extra_teeth_p;
  at.face_p = truth.face_p;
  return at;
}

std::vector<EfficiencyRow> RunEfficiency(const EfficiencyOptions& options) {
  // [impl->req~sim.efficiency~2]
  struct Candidate {
    const char* name;
    CalibrationOptions calibration;
  };
  std::array<Candidate, 3> estimators = {Candidate{"joint", {}}, Candidate{"stepwise-direct", {}},
                                         Candidate{"stepwise-elimination", {}}};
  estimators[1].calibration.estimator = Estimator::kStepwise;
  estimators[1].calibration.tspp = ToothMethod::kDirect;
  estimators[2].calibration.estimator = Estimator::kStepwise;
  estimators[2].calibration.tspp = ToothMethod::kElimination;
  std::array<Sums, 3> sums{};
  Sums bound_sums;
  for (std::size_t i = 0U; i < options.sessions; ++i) {
    GeneratorOptions g;
    g.seed = options.seed + i;
    g.hand_eye_stations = kExperimentHandEyeStations;
    g.pivot_samples = kExperimentPivotSamples;
    g.tooth_stations = kExperimentToothStations;
    g.noise.tracker_sigma_mm = kDefaultTrackerSigmaMm * options.data_scale;
    g.noise.tracker_sigma_rad = kDefaultTrackerSigmaRad * options.data_scale;
    const GeneratedSession session = GenerateSession(g);
    const JointSamples samples = JointSamplesOf(session.session);
    const Result<JointResult> bound = JointBoundAt(samples.data, JointTruth(session.truth), JointOptions{});
    if (!bound) {  // LCOV_EXCL_START the generator's sessions are all observable; kept for safety
      ++bound_sums.failures;
      continue;
    }  // LCOV_EXCL_STOP
    ++bound_sums.sessions;
    for (std::size_t e = 0U; e < estimators.size(); ++e) {
      const InputResult<CalibrationReport> r = Calibrate(session.session, estimators[e].calibration);
      if (r) {
        Add(sums[e], *r, session.truth, *bound);
      }
      sums[e].failures += r ? 0U : 1U;
    }
  }
  std::vector<EfficiencyRow> rows;
  EfficiencyRow crlb = ToRow("crlb", sums[0], false);
  crlb.point_rms_mm = crlb.point_bound_mm;
  crlb.normal_rms_deg = crlb.normal_bound_deg;
  crlb.sessions = bound_sums.sessions;
  crlb.failures = bound_sums.failures;
  rows.push_back(crlb);
  for (std::size_t e = 0U; e < estimators.size(); ++e) {
    rows.push_back(ToRow(estimators[e].name, sums[e], e == 0U));
  }
  return rows;
}

std::string EfficiencyCsv(const std::vector<EfficiencyRow>& rows) {
  std::string csv =
      "estimator,sessions,failures,point_rms_mm,point_crlb_mm,point_ratio,normal_rms_deg,normal_crlb_deg,"
      "normal_ratio,point_inside_95,normal_inside_95,variance_factor\n";
  for (const EfficiencyRow& r : rows) {
    csv += r.estimator + "," + std::to_string(r.sessions) + "," + std::to_string(r.failures) + "," +
           CsvNumber(-1, r.point_rms_mm) + "," + CsvNumber(-1, r.point_bound_mm) + "," +
           CsvNumber(4, r.point_rms_mm / r.point_bound_mm) + "," + CsvNumber(-1, r.normal_rms_deg) + "," +
           CsvNumber(-1, r.normal_bound_deg) + "," + CsvNumber(4, r.normal_rms_deg / r.normal_bound_deg) + "," +
           ((r.point_inside_95 < 0.0) ? std::string() : CsvNumber(4, r.point_inside_95)) + "," +
           ((r.normal_inside_95 < 0.0) ? std::string() : CsvNumber(4, r.normal_inside_95)) + "," +
           ((r.variance_factor < 0.0) ? std::string() : CsvNumber(4, r.variance_factor)) + "\n";
  }
  return csv;
}

std::string EfficiencyTable(const std::vector<EfficiencyRow>& rows) {
  std::string t = "efficiency: RMS error against the Cramer-Rao bound of the same sessions\n";
  t += "| estimator | sessions | tooth point RMS mm | x CRLB | blade normal RMS deg | x CRLB | inside 95 % (points / "
       "normal) |\n";
  t += "|---|---|---|---|---|---|---|\n";
  for (const EfficiencyRow& r : rows) {
    t += "| " + r.estimator + " | " + std::to_string(r.sessions) + " | " + NumberText(4, r.point_rms_mm) + " | " +
         NumberText(3, r.point_rms_mm / r.point_bound_mm) + " | " + NumberText(3, r.normal_rms_deg) + " | " +
         NumberText(3, r.normal_rms_deg / r.normal_bound_deg) + " | " +
         ((r.point_inside_95 < 0.0) ? std::string("-")
                                    : NumberText(3, r.point_inside_95) + " / " + NumberText(3, r.normal_inside_95)) +
         " |\n";
  }
  return t;
}

}  // namespace sawcal::sim
