#include <algorithm>
#include <cmath>

#include "sawcal/io.hpp"
#include "verdict_json.hpp"

namespace sawcal {
namespace {

using io::Json;
using io::PointToJson;
using io::PoseToJson;

Json Header(HandEyeSetup setup) {
  Json root = Json::object();
  root["schema"] = kResultSchema;
  root["units"] = "mm";
  root["setup"] = HandEyeSetupName(setup);
  return root;
}

/// The two unknowns under their setup's names (hand_eye.hpp): base_T_tracker and
/// flange_T_marker, or base_T_marker and flange_T_tracker.
// [impl->req~hand-eye.eye-in-hand~1]
void PutFrames(Json& j, const HandEyeResult& r) {
  j[FixedFrameName(r.setup)] = PoseToJson(r.base_T_fixed);
  j[MountedFrameName(r.setup)] = PoseToJson(r.flange_T_mounted);
}

Json PivotJson(const PivotReport& report) {
  const PivotResult& r = report.result;
  Json j = Json::object();
  j["samples"] = r.samples;
  j["probe_tip"] = PointToJson(r.probe_p_tip);
  j["tracker_p_pivot"] = PointToJson(r.tracker_p_pivot);
  j["mean_error_mm"] = r.mean_error_mm;
  j["rms_error_mm"] = r.rms_error_mm;
  j["max_error_mm"] = r.max_error_mm;
  j["rotation_spread_deg"] = ToDegrees(r.rotation_spread_rad);
  j["residuals_mm"] = report.residuals_mm;
  return j;
}

Json HandEyeJson(const HandEyeReport& report) {
  const HandEyeResult& r = report.result;
  Json j = Json::object();
  j["solver"] = HandEyeSolverName(r.solver);
  j["refined"] = r.refined;
  j["stations"] = r.stations;
  j["setup"] = HandEyeSetupName(r.setup);
  PutFrames(j, r);
  j["residual_rms_mm"] = r.residual_rms_mm;
  j["residual_rms_deg"] = ToDegrees(r.residual_rms_rad);
  j["residual_max_mm"] = r.residual_max_mm;
  j["residual_max_deg"] = ToDegrees(r.residual_max_rad);
  j["rotation_spread_deg"] = ToDegrees(r.rotation_spread_rad);
  j["condition_number"] = r.condition_number;
  Json per = Json::array();
  for (const StationResidual& s : report.residuals) {
    per.push_back({{"translation_mm", s.translation_mm}, {"rotation_deg", ToDegrees(s.rotation_rad)}});
  }
  j["station_residuals"] = per;
  const HandEyeResult& c = report.closed_form;
  Json closed = Json::object();
  closed["solver"] = HandEyeSolverName(c.solver);
  PutFrames(closed, c);
  closed["residual_rms_mm"] = c.residual_rms_mm;
  closed["residual_rms_deg"] = ToDegrees(c.residual_rms_rad);
  j["closed_form"] = closed;
  if (report.refinement) {
    Json refinement = Json::object();
    refinement["initial_cost"] = report.refinement->initial_cost;
    refinement["final_cost"] = report.refinement->final_cost;
    refinement["iterations"] = report.refinement->iterations;
    const RefineOptions& o = report.refinement->options;
    refinement["tracker_sigma_mm"] = o.tracker_sigma_mm;
    refinement["tracker_sigma_deg"] = ToDegrees(o.tracker_sigma_rad);
    refinement["robust"] = o.robust;
    j["refinement"] = refinement;
  }
  return j;
}

Json MatrixToJson(const Eigen::MatrixXd& m) {
  Json rows = Json::array();
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    Json row = Json::array();
    for (Eigen::Index c = 0; c < m.cols(); ++c) {
      row.push_back(m(r, c));
    }
    rows.push_back(row);
  }
  return rows;
}

/// The keys every estimator's `uncertainty` object has (see the README).
// [impl->req~joint.result-keys~1]
Json CovarianceJson(const JointCovariance& c, double variance_factor, double chi2, double dof, double chi2_p,
                    bool scaled) {
  Json u = Json::object();
  u["convention"] =
      "covariances at the estimate, after scaling when 'scaled'; a pose's 6x6 is ordered (rotation vector of "
      "the child frame, rad; translation in the parent frame, mm); points in mm^2; r95 is the radius of the "
      "sphere (circle) bounding the 95 % ellipsoid (ellipse)";
  Json teeth = Json::object();
  const char* const names[3] = {"p1", "p2", "p3"};
  for (std::size_t k = 0U; k < 3U; ++k) {
    teeth[names[k]] = {{"cov_mm2", MatrixToJson(c.flange_p[k])},
                       {"sd_mm", std::sqrt(c.flange_p[k].trace())},
                       {"r95_mm", Radius95(c.flange_p[k])}};
  }
  u["teeth"] = teeth;
  u["blade_normal"] = {{"sd_deg", ToDegrees(std::sqrt(c.blade_normal.trace()))},
                       {"r95_deg", ToDegrees(Radius95(c.blade_normal))}};
  u["tcp_r95_mm"] = Radius95(c.flange_p[0]);
  u["flange_T_saw_cov"] = MatrixToJson(c.flange_T_saw);
  u["base_T_tracker_cov"] = MatrixToJson(c.base_T_tracker);
  u["flange_T_marker_cov"] = MatrixToJson(c.flange_T_marker);
  u["probe_tip_cov_mm2"] = MatrixToJson(c.probe_p_tip);
  u["variance_factor"] = variance_factor;
  u["chi2"] = chi2;
  u["dof"] = dof;
  u["chi2_p"] = chi2_p;
  u["scaled"] = scaled;
  return u;
}

/// The blade plane of a joint estimate with points beyond p1–p3.
// [impl->req~blade-plane.result~1]
/// Each face point's "index": its place in the session's blade_face.points (a
/// rejected point is absent here and listed under "rejected").
Json BladePlaneJson(const BladePlane& plane, const OutlierScreening& screening) {
  Json out = Json::object();
  out["normal"] = PointToJson(plane.normal);
  out["distance_mm"] = plane.distance_mm;
  out["face_offset_mm"] = plane.face_offset_mm;
  out["face_offset_source"] = plane.face_offset_estimated ? "estimated" : "given";
  out["face_offset_sd_mm"] = plane.face_offset_sd_mm;
  Json extra = Json::object();
  for (std::size_t k = 0U; k < plane.extra_teeth_p.size(); ++k) {
    extra["p" + std::to_string(k + 4U)] = {{"flange_p", PointToJson(plane.extra_teeth_p[k])},
                                           {"cov_mm2", MatrixToJson(plane.extra_teeth_covariance[k])},
                                           {"r95_mm", Radius95(plane.extra_teeth_covariance[k])}};
  }
  out["extra_teeth"] = extra;
  std::vector<std::size_t> kept;
  const std::size_t given = plane.face_p.size() + screening.RejectedIn(SampleSection::kBladeFace);
  for (std::size_t i = 0U; i < given; ++i) {
    const bool rejected = std::any_of(screening.rejected.begin(), screening.rejected.end(), [i](const Rejection& r) {
      return (r.section == SampleSection::kBladeFace) && (r.index == i);
    });
    if (!rejected) {
      kept.push_back(i);
    }
  }
  Json face = Json::array();
  for (std::size_t m = 0U; m < plane.face_p.size(); ++m) {
    face.push_back({{"index", kept[m]},
                    {"flange_p", PointToJson(plane.face_p[m])},
                    {"first_distance_mm", plane.face_first_distance_mm[m]}});
  }
  out["face_points"] = face;
  return out;
}

Json UncertaintyJson(const JointResult& joint) {
  Json u = CovarianceJson(joint.covariance, joint.variance_factor, joint.chi2, static_cast<double>(joint.dof),
                          joint.chi2_p, joint.scaled);
  u["dof"] = joint.dof;  // a count here (an integer in the file)
  u["method"] = "joint: the inverse Fisher information at the estimate, nuisance rotations marginalised";
  u["min_scaled_information"] = joint.min_scaled_information;
  u["tracker_sigma_mm"] = joint.options.tracker_sigma_mm;
  u["tracker_sigma_deg"] = ToDegrees(joint.options.tracker_sigma_rad);
  u["tip_sigma_mm"] = joint.options.tip_sigma_mm;
  u["robot_sigma_mm"] = joint.options.robot_sigma_mm;
  u["robot_sigma_deg"] = ToDegrees(joint.options.robot_sigma_rad);
  u["iterations"] = joint.iterations;
  return u;
}

// [impl->req~stepwise.uncertainty~1]
Json UncertaintyJson(const StepwiseUncertainty& s) {
  Json u = CovarianceJson(s.covariance, s.variance_factor, s.chi2, s.dof, s.chi2_p, s.scaled);
  u["method"] = "stepwise: first-order propagation of tracker noise through the pivot, hand-eye and tooth steps";
  u["chi2_by_step"] = {{"hand_eye", s.hand_eye_chi2},
                       {"pivot", s.pivot_chi2},
                       {"p1", s.tooth_chi2[0]},
                       {"p2", s.tooth_chi2[1]},
                       {"p3", s.tooth_chi2[2]}};
  u["tracker_sigma_mm"] = s.noise.sigma_mm;
  u["tracker_sigma_deg"] = ToDegrees(s.noise.sigma_rad);
  u["tip_sigma_mm"] = s.tip_sigma_mm;
  return u;
}

/// The outlier rejection: "outlier_rejection" (what ran, on which sections, how
/// many samples each had and lost) and "rejected" (each sample by its JSON path,
/// with its test figure).
// [impl->req~outlier.result~1]
void PutOutliers(Json& root, const OutlierScreening& screening) {
  Json o = Json::object();
  o["enabled"] = screening.options.enabled;
  o["test"] = "normalised residual (chi-square form of Baarda's w-test), one sample at a time, re-estimated after each";
  o["alpha"] = screening.options.alpha;
  o["max_fraction"] = screening.options.max_fraction;
  Json sections = Json::object();
  for (std::size_t s = 0U; s < kSampleSectionCount; ++s) {
    const SampleSection section = static_cast<SampleSection>(s);
    if (screening.samples[s] > 0U) {
      sections[SectionPath(section)] = {{"samples", screening.samples[s]},
                                        {"tested", screening.options.enabled && screening.tested[s]},
                                        {"rejected", screening.RejectedIn(section)}};
    }
  }
  o["sections"] = sections;
  root["outlier_rejection"] = o;
  Json rejected = Json::array();
  for (const Rejection& r : screening.rejected) {
    Json e = Json::object();
    e["path"] = r.Path();
    e["statistic"] = r.test.statistic;
    e["dof"] = r.test.dof;
    e["scale"] = r.scale;
    e["level"] = screening.options.alpha / static_cast<double>(std::max<std::size_t>(r.tested, 1U));
    e["p"] = r.test.p;
    e["reason"] = DescribeRejection(r, screening.options.alpha);
    rejected.push_back(e);
  }
  root["rejected"] = rejected;
}

Json PivotDocument(const PivotReport& report) {
  Json root = Header(HandEyeSetup::kEyeToHand);
  root["probe_tip"] = PointToJson(report.result.probe_p_tip);
  root["tracker_p_pivot"] = PointToJson(report.result.tracker_p_pivot);
  root["pivot"] = PivotJson(report);
  PutOutliers(root, report.outliers);
  return root;
}

Json HandEyeDocument(const HandEyeReport& report) {
  Json root = Header(report.result.setup);
  PutFrames(root, report.result);
  root["hand_eye"] = HandEyeJson(report);
  PutOutliers(root, report.outliers);
  return root;
}

Json CalibrationDocument(const CalibrationReport& report) {
  // [impl->req~cli.result-keys~1]
  Json root = Header(report.hand_eye.result.setup);
  PutFrames(root, report.hand_eye.result);
  root["probe_tip"] = PointToJson(report.probe_tip);
  root["probe_tip_source"] = report.probe_tip_source;
  root["estimator"] = EstimatorName(report.estimator);
  if (report.joint && report.joint->tracker_p_pivot) {
    root["tracker_p_pivot"] = PointToJson(*report.joint->tracker_p_pivot);
  } else {
    root["tracker_p_pivot"] = report.pivot ? PointToJson(report.pivot->result.tracker_p_pivot) : Json(nullptr);
  }
  root["flange_T_saw"] = PoseToJson(report.flange_T_saw);
  root["hand_eye"] = HandEyeJson(report.hand_eye);
  if (report.pivot) {
    root["pivot"] = PivotJson(*report.pivot);
  }
  Json teeth = Json::object();
  const char* const names[3] = {"p1", "p2", "p3"};
  for (std::size_t k = 0U; k < 3U; ++k) {
    const ToothResult& t = report.teeth[k].result;
    Json tooth = Json::object();
    tooth["flange_p"] = PointToJson(t.flange_p);
    tooth["method"] = ToothMethodName(t.method);
    tooth["stations"] = t.stations;
    tooth["metric_mm"] = t.metric_mm;
    tooth["metric_eq17_printed_mm"] = t.metric_eq17_printed_mm;
    tooth["residual_rms_mm"] = t.residual_rms_mm;
    tooth["residual_max_mm"] = t.residual_max_mm;
    tooth["residuals_mm"] = report.teeth[k].residuals_mm;
    tooth["rotation_spread_deg"] = ToDegrees(t.rotation_spread_rad);
    teeth[names[k]] = tooth;
  }
  root["teeth"] = teeth;
  root["tspp_method"] = ToothMethodName(report.teeth[0].result.method);
  if (report.joint) {
    root["uncertainty"] = UncertaintyJson(*report.joint);
  } else if (report.stepwise_uncertainty) {
    root["uncertainty"] = UncertaintyJson(*report.stepwise_uncertainty);
  } else {
    root["uncertainty"] = nullptr;
    root["uncertainty_unavailable"] =
        "the stepwise estimate with a closed-form hand-eye (--no-refine) has no propagated uncertainty; "
        "refine the hand-eye or use --estimator joint";
  }
  if (report.joint && report.joint->blade_plane) {
    root["blade_plane"] = BladePlaneJson(*report.joint->blade_plane, report.outliers);
  }
  PutOutliers(root, report.outliers);
  root["metric_definition"] =
      "teeth.*.metric_mm is the paper's eq. 17 summed over station pairs and divided by the "
      "number of pairs t(t-1)/2; metric_eq17_printed_mm divides by t(t+1)/2 as printed";
  return root;
}

Json SawFrameDocument(const Vec3& p1, const Vec3& p2, const Vec3& p3, const Pose& flange_T_saw) {
  Json root = Json::object();
  root["schema"] = kResultSchema;
  root["units"] = "mm";
  root["points"] = {{"p1", PointToJson(p1)}, {"p2", PointToJson(p2)}, {"p3", PointToJson(p3)}};
  root["flange_T_saw"] = PoseToJson(flange_T_saw);
  root["blade_normal"] = PointToJson(flange_T_saw.linear().col(1));
  return root;
}

}  // namespace

std::string CalibrationReportToJson(const CalibrationReport& report) {
  return CalibrationDocument(report).dump(2) + "\n";
}

std::string PivotReportToJson(const PivotReport& report, const Verdict& verdict, const Provenance& provenance) {
  return io::WithVerdict(PivotDocument(report), verdict, provenance);
}

std::string HandEyeReportToJson(const HandEyeReport& report, const Verdict& verdict, const Provenance& provenance) {
  return io::WithVerdict(HandEyeDocument(report), verdict, provenance);
}

std::string CalibrationReportToJson(const CalibrationReport& report, const Verdict& verdict,
                                    const Provenance& provenance) {
  return io::WithVerdict(CalibrationDocument(report), verdict, provenance);
}

std::string SawFrameToJson(const Vec3& p1, const Vec3& p2, const Vec3& p3, const Pose& flange_T_saw,
                           double point_sigma_mm, const Verdict& verdict, const Provenance& provenance) {
  Json root = SawFrameDocument(p1, p2, p3, flange_T_saw);
  root["point_sigma_mm"] = point_sigma_mm;
  return io::WithVerdict(root, verdict, provenance);
}

}  // namespace sawcal
