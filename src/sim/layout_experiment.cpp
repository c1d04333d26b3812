#include "sawcal/sim/layout_experiment.hpp"

#include <algorithm>
#include <array>
#include <cmath>

#include "sawcal/calibration.hpp"
#include "sawcal/joint.hpp"
#include "sawcal/sim/efficiency.hpp"
#include "sawcal/sim/session_generator.hpp"
#include "sawcal/statistics.hpp"

#include "number_text.hpp"

namespace sawcal::sim {
namespace {

struct Layout {
  const char* name;
  std::size_t extra_teeth;
  std::size_t face_points;
  std::size_t face_stations;
};

constexpr std::array<Layout, 8> kLayouts = {{{"3 teeth", 0U, 0U, 0U},
                                             {"5 teeth", 2U, 0U, 0U},
                                             {"3 teeth + 3 face", 0U, 3U, 15U},
                                             {"3 teeth + 6 face", 0U, 6U, 15U},
                                             {"3 teeth + 12 face", 0U, 12U, 15U},
                                             {"3 teeth + 10 touches", 0U, 10U, 1U},
                                             {"3 teeth + 20 touches", 0U, 20U, 1U},
                                             {"3 teeth + 40 touches", 0U, 40U, 1U}}};

LayoutRow RunOne(const Layout& layout, double sigma, const LayoutOptions& options) {
  LayoutRow row;
  row.layout = layout.name;
  row.sigma = sigma;
  row.extra_teeth = layout.extra_teeth;
  row.face_points = layout.face_points;
  row.face_stations = layout.face_stations;
  row.stations = kExperimentHandEyeStations + kExperimentPivotSamples +
                 (3U + layout.extra_teeth) * kExperimentToothStations + layout.face_points * layout.face_stations;
  double normal2 = 0.0;
  double normal_bound2 = 0.0;
  double tcp2 = 0.0;
  double tcp_bound2 = 0.0;
  std::size_t inside = 0U;
  JointOptions model;
  model.tracker_sigma_mm = sigma;
  model.tracker_sigma_rad = ToRadians(sigma);
  CalibrationOptions calibration;
  calibration.refine_options.tracker_sigma_mm = sigma;
  calibration.refine_options.tracker_sigma_rad = ToRadians(sigma);
  for (std::size_t i = 0U; i < options.sessions; ++i) {
    GeneratorOptions g;
    g.seed = options.seed + i;
    g.hand_eye_stations = kExperimentHandEyeStations;
    g.pivot_samples = kExperimentPivotSamples;
    g.tooth_stations = kExperimentToothStations;
    g.extra_teeth = layout.extra_teeth;
    g.face_points = layout.face_points;
    g.face_stations = layout.face_stations;
    g.noise.tracker_sigma_mm = sigma;
    g.noise.tracker_sigma_rad = ToRadians(sigma);
    const GeneratedSession session = GenerateSession(g);
    const JointSamples samples = JointSamplesOf(session.session);
    const Result<JointResult> bound = JointBoundAt(samples.data, JointTruth(session.truth), model);
    const InputResult<CalibrationReport> r = Calibrate(session.session, calibration);
    // LCOV_EXCL_START the generator's layouts are all observable and spread; counted for safety
    if (!bound || !r || !r->joint) {
      ++row.failures;
      continue;
    }  // LCOV_EXCL_STOP
    ++row.sessions;
    const Vec3 log = RotationLog(session.truth.flange_T_saw.linear().transpose() * r->flange_T_saw.linear());
    const Eigen::Vector2d tilt(log.x(), log.z());
    normal2 += tilt.squaredNorm();
    normal_bound2 += bound->covariance.blade_normal.trace();
    inside += (tilt.dot(r->joint->covariance.blade_normal.ldlt().solve(tilt)) <= kChiSquare95Dof2) ? 1U : 0U;
    tcp2 += (r->flange_T_saw.translation() - session.truth.flange_p[0]).squaredNorm();
    tcp_bound2 += bound->covariance.flange_p[0].trace();
  }
  const double n = static_cast<double>(std::max<std::size_t>(row.sessions, 1U));
  row.normal_rms_deg = ToDegrees(std::sqrt(normal2 / n));
  row.normal_bound_deg = ToDegrees(std::sqrt(normal_bound2 / n));
  row.tcp_rms_mm = std::sqrt(tcp2 / n);
  row.tcp_bound_mm = std::sqrt(tcp_bound2 / n);
  row.normal_inside_95 = static_cast<double>(inside) / n;
  return row;
}

}  // namespace

std::vector<LayoutRow> RunLayout(const LayoutOptions& options) {
  // [impl->req~sim.layout~2] [impl->req~blade-plane.target~1]
  std::vector<LayoutRow> rows;
  for (const double sigma : options.sigmas) {
    for (const Layout& layout : kLayouts) {
      const bool wanted = options.layouts.empty() || (std::find(options.layouts.begin(), options.layouts.end(),
                                                                layout.name) != options.layouts.end());
      if (wanted) {
        rows.push_back(RunOne(layout, sigma, options));
      }
    }
  }
  return rows;
}

std::string LayoutCsv(const std::vector<LayoutRow>& rows) {
  std::string csv =
      "layout,sigma,extra_teeth,face_points,face_stations,stations,sessions,failures,normal_rms_deg,"
      "normal_crlb_deg,normal_ratio,tcp_rms_mm,tcp_crlb_mm,tcp_ratio,normal_inside_95\n";
  for (const LayoutRow& r : rows) {
    csv += r.layout + "," + CsvNumber(3, r.sigma) + "," + std::to_string(r.extra_teeth) + "," +
           std::to_string(r.face_points) + "," + std::to_string(r.face_stations) + "," + std::to_string(r.stations) +
           "," + std::to_string(r.sessions) + "," + std::to_string(r.failures) + "," + CsvNumber(4, r.normal_rms_deg) +
           "," + CsvNumber(4, r.normal_bound_deg) + "," + CsvNumber(3, r.normal_rms_deg / r.normal_bound_deg) + "," +
           CsvNumber(4, r.tcp_rms_mm) + "," + CsvNumber(4, r.tcp_bound_mm) + "," +
           CsvNumber(3, r.tcp_rms_mm / r.tcp_bound_mm) + "," + CsvNumber(3, r.normal_inside_95) + "\n";
  }
  return csv;
}

std::string LayoutTable(const std::vector<LayoutRow>& rows) {
  std::string t = "layout: the blade normal and the TCP against their Cramer-Rao bound, per layout of points\n";
  t += "| layout | sigma | stations | normal RMS deg | x CRLB | TCP RMS mm | x CRLB | normal inside 95 % |\n";
  t += "|---|---|---|---|---|---|---|---|\n";
  for (const LayoutRow& r : rows) {
    t += "| " + r.layout + " | " + NumberText(2, r.sigma) + " | " + std::to_string(r.stations) + " | " +
         NumberText(3, r.normal_rms_deg) + " | " + NumberText(3, r.normal_rms_deg / r.normal_bound_deg) + " | " +
         NumberText(3, r.tcp_rms_mm) + " | " + NumberText(3, r.tcp_rms_mm / r.tcp_bound_mm) + " | " +
         NumberText(3, r.normal_inside_95) + " |\n";
  }
  return t;
}

}  // namespace sawcal::sim
