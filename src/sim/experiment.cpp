#include "sawcal/sim/experiment.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <thread>

#include "sawcal/joint.hpp"
#include "sawcal/refine.hpp"
#include "sawcal/saw_frame.hpp"

namespace sawcal::sim {
namespace {

constexpr double kReferenceGain = 0.05;

std::uint64_t SplitMix(std::uint64_t x) {
  std::uint64_t z = x + 0x9E3779B97F4A7C15ULL;
  z = (z ^ (z >> 30U)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27U)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31U);
}

std::uint64_t TrialSeed(std::uint64_t seed, std::size_t trial) {
  return SplitMix(SplitMix(seed) + static_cast<std::uint64_t>(trial));
}

double AngleBetween(const Vec3& a, const Vec3& b) { return std::atan2(a.cross(b).norm(), a.dot(b)); }

Statistic Summarise(const std::vector<double>& values) {
  Statistic s;
  if (values.empty()) {
    s.mean = std::nan("");
    s.sd = std::nan("");
    return s;
  }
  double sum = 0.0;
  for (const double v : values) {
    sum += v;
  }
  s.mean = sum / static_cast<double>(values.size());
  double sq = 0.0;
  for (const double v : values) {
    sq += (v - s.mean) * (v - s.mean);
  }
  s.sd = (values.size() > 1U) ? std::sqrt(sq / static_cast<double>(values.size() - 1U)) : 0.0;
  return s;
}

}  // namespace

NoiseDraw DrawNoise(Random& rng) {
  NoiseDraw d;
  d.rotation = rng.NormalVec(1.0);
  d.translation = rng.NormalVec(1.0);
  return d;
}

Pose ApplyNoise(const Pose& pose, const NoiseDraw& draw, const ExperimentNoise& noise, bool robot) noexcept {
  // [impl->req~sim.experiment-noise~1]
  if (noise.kind == NoiseKind::kPaper) {
    const Vec3 r = RotationLog(pose.linear()) + noise.gain * noise.rotation_unit_rad * draw.rotation;
    const Vec3 t = pose.translation() + noise.gain * noise.translation_sigma_mm * draw.translation;
    return MakePose(RotationExp(r), t);
  }
  const double scale = noise.gain / kReferenceGain;
  const double sigma_rad = scale * (robot ? noise.manifold.robot_sigma_rad : noise.manifold.tracker_sigma_rad);
  const double sigma_mm = scale * (robot ? noise.manifold.robot_sigma_mm : noise.manifold.tracker_sigma_mm);
  return pose * MakePose(RotationExp(sigma_rad * draw.rotation), sigma_mm * draw.translation);
}

std::array<double, 2> TrackerSigma(const ExperimentNoise& noise) noexcept {
  const double gain = (noise.gain > 0.0) ? noise.gain : kReferenceGain;
  if (noise.kind == NoiseKind::kPaper) {
    return {gain * noise.rotation_unit_rad, gain * noise.translation_sigma_mm};
  }
  const double scale = gain / kReferenceGain;
  const double rad =
      noise.manifold.tracker_sigma_rad > 0.0 ? noise.manifold.tracker_sigma_rad : kDefaultTrackerSigmaRad;
  const double mm = noise.manifold.tracker_sigma_mm > 0.0 ? noise.manifold.tracker_sigma_mm : kDefaultTrackerSigmaMm;
  return {scale * rad, scale * mm};
}

// NOLINTNEXTLINE(readability-function-size,readability-function-cognitive-complexity) DEV-008: not yet split
Result<Trial> GenerateTrial(const WorldOptions& options, std::uint64_t seed) {
  // [impl->req~sim.experiment-world~1]
  Random rng(seed);
  Trial trial;
  WorldTruth& truth = trial.truth;
  DrawArmWorld(rng, truth);

  const Result<std::vector<ReachableStation>> he =
      ReachableVisibleStations(options.arm, truth.base_T_tracker, truth.flange_T_marker, options.cone,
                               options.hand_eye_stations, options.min_height_mm, options.max_draws, rng);
  if (!he) {
    return make_unexpected(he.error());
  }
  const Pose tracker_T_base = truth.base_T_tracker.inverse(Eigen::Isometry);
  for (const ReachableStation& s : *he) {
    TrialStation t;
    t.base_T_flange = s.base_T_flange;
    t.tracker_T_measured = tracker_T_base * s.base_T_flange * truth.flange_T_marker;
    t.tracker_noise = DrawNoise(rng);
    t.robot_noise = DrawNoise(rng);
    trial.hand_eye.push_back(t);
  }
  const bool limited = options.tooth_tilt_max_rad < kPi;
  for (std::size_t k = 0U; k < 3U; ++k) {
    std::size_t draws = 0U;
    JointVector first_q{};
    while (trial.teeth[k].size() < options.tooth_stations) {
      if (draws == options.max_draws) {
        return make_unexpected(MakeError(ErrorCode::kTooFewSamples, "too few reachable tooth stations in range",
                                         static_cast<double>(trial.teeth[k].size()),
                                         static_cast<double>(options.tooth_stations)));
      }
      ++draws;
      JointVector q{};
      for (std::size_t i = 0U; i < kArmJoints; ++i) {
        // With a turn limit, the later stations of a tooth are drawn near the first
        // one's joints (a joint turned by θ turns the flange by θ at most).
        q[i] = (limited && !trial.teeth[k].empty())
                   ? first_q[i] + rng.Uniform(-options.tooth_tilt_max_rad, options.tooth_tilt_max_rad)
                   : rng.Uniform(options.arm.links[i].min_rad, options.arm.links[i].max_rad);
      }
      const Result<Pose> fk = ForwardKinematics(options.arm, q);
      if (!fk || (fk->translation().z() <= options.min_height_mm)) {
        continue;
      }
      const Vec3 tracker_p = tracker_T_base * (*fk * truth.flange_p[k]);
      const double distance = tracker_p.norm();
      if ((distance < options.cone.min_distance_mm) || (distance > options.cone.max_distance_mm)) {
        continue;
      }
      if (!trial.teeth[k].empty() && (RotationAngle(trial.teeth[k].front().base_T_flange.linear().transpose() *
                                                    fk->linear()) > options.tooth_tilt_max_rad)) {
        continue;
      }
      const Mat3 probe_rotation = rng.RandomRotation();
      TrialStation t;
      t.base_T_flange = *fk;
      t.tracker_T_measured = MakePose(probe_rotation, tracker_p - probe_rotation * truth.probe_p_tip);
      t.tracker_noise = DrawNoise(rng);
      t.robot_noise = DrawNoise(rng);
      if (trial.teeth[k].empty()) {
        first_q = q;
      }
      trial.teeth[k].push_back(t);
    }
  }
  return trial;
}

std::vector<HandEyeStation> MeasureHandEye(const Trial& trial, std::size_t count, const ExperimentNoise& noise) {
  std::vector<HandEyeStation> out;
  const std::size_t n = std::min(count, trial.hand_eye.size());
  out.reserve(n);
  for (std::size_t i = 0U; i < n; ++i) {
    const TrialStation& s = trial.hand_eye[i];
    HandEyeStation m;
    m.base_T_flange = noise.robot ? ApplyNoise(s.base_T_flange, s.robot_noise, noise, true) : s.base_T_flange;
    const Pose& measured = s.tracker_T_measured;
    m.tracker_T_marker = noise.hand_eye_tracker ? ApplyNoise(measured, s.tracker_noise, noise, false) : measured;
    out.push_back(m);
  }
  return out;
}

namespace {

/// The measured (robot, probe) poses of one tooth's first `count` stations.
struct ToothStationMeasurement {
  Pose base_T_flange;
  Pose tracker_T_probe;
};

std::vector<ToothStationMeasurement> MeasureToothStations(const Trial& trial, std::size_t tooth, std::size_t count,
                                                          const ExperimentNoise& noise) {
  std::vector<ToothStationMeasurement> out;
  const std::vector<TrialStation>& stations = trial.teeth.at(tooth);
  const std::size_t n = std::min(count, stations.size());
  out.reserve(n);
  ExperimentNoise tooth_noise = noise;
  tooth_noise.gain = noise.gain * noise.tooth_scale;
  for (std::size_t i = 0U; i < n; ++i) {
    const TrialStation& s = stations[i];
    out.push_back(
        ToothStationMeasurement{noise.robot ? ApplyNoise(s.base_T_flange, s.robot_noise, noise, true) : s.base_T_flange,
                                ApplyNoise(s.tracker_T_measured, s.tracker_noise, tooth_noise, false)});
  }
  return out;
}

}  // namespace

std::vector<ToothSample> MeasureTooth(const Trial& trial, std::size_t tooth, std::size_t count,
                                      const ExperimentNoise& noise) {
  std::vector<ToothSample> out;
  for (const ToothStationMeasurement& m : MeasureToothStations(trial, tooth, count, noise)) {
    ToothSample sample;
    sample.base_T_flange = m.base_T_flange;
    sample.tracker_p_tip = m.tracker_T_probe * trial.truth.probe_p_tip;
    out.push_back(sample);
  }
  return out;
}

std::vector<Configuration> AllConfigurations(bool joint) {
  std::vector<Configuration> out;
  for (const HandEyeSolver solver : kAllHandEyeSolvers) {
    for (const bool refined : {false, true}) {
      for (const ToothMethod tspp : {ToothMethod::kDirect, ToothMethod::kElimination}) {
        out.push_back(Configuration{solver, refined, tspp, false});
      }
    }
  }
  if (joint) {
    for (const HandEyeSolver solver : kAllHandEyeSolvers) {
      out.push_back(Configuration{solver, true, ToothMethod::kDirect, true});
    }
  }
  return out;
}

std::array<double, 2> RobotSigma(const ExperimentNoise& noise) noexcept {
  if (!noise.robot) {
    return {0.0, 0.0};
  }
  const double gain = (noise.gain > 0.0) ? noise.gain : kReferenceGain;
  if (noise.kind == NoiseKind::kPaper) {
    return {gain * noise.rotation_unit_rad, gain * noise.translation_sigma_mm};
  }
  const double scale = gain / kReferenceGain;
  return {scale * noise.manifold.robot_sigma_rad, scale * noise.manifold.robot_sigma_mm};
}

namespace {

/// Smallest σ of a tip sample the joint is given when the probe poses are exact.
constexpr double kExactTipSigmaMm = 1e-3;

/// One tooth's first `count` samples for the joint estimate, with the trial's
/// noise: the probe poses when their noise is the marker's (tooth_scale 1, the
/// joint's pose model then exact); otherwise the tips, whose per-axis σ
/// TipSigma gives.
std::vector<JointToothSample> MeasureToothForJoint(const Trial& trial, std::size_t tooth, std::size_t count,
                                                   const ExperimentNoise& noise) {
  std::vector<JointToothSample> out;
  for (const ToothStationMeasurement& m : MeasureToothStations(trial, tooth, count, noise)) {
    JointToothSample sample;
    sample.base_T_flange = m.base_T_flange;
    if (noise.tooth_scale == 1.0) {
      sample.tracker_T_probe = m.tracker_T_probe;
    } else {
      sample.tracker_p_tip = m.tracker_T_probe * trial.truth.probe_p_tip;
    }
    out.push_back(sample);
  }
  return out;
}

/// Per-axis σ of a tip sample at tooth_scale s: the RMS over axes of the tip's
/// covariance under the pose noise, s·√(σ_mm² + (2/3)·σ_rad²·|t|²), at least
/// kExactTipSigmaMm (exact probe poses).
double TipSigma(const ExperimentNoise& noise, const Vec3& probe_p_tip) noexcept {
  const std::array<double, 2> sigma = TrackerSigma(noise);
  const double lever = probe_p_tip.norm();
  const double rms =
      noise.tooth_scale * std::sqrt((sigma[1] * sigma[1]) + ((2.0 / 3.0) * sigma[0] * sigma[0] * lever * lever));
  return std::max(rms, kExactTipSigmaMm);
}

/// The joint estimate from a stepwise start (its hand–eye succeeded, hence
/// hand_eye_ok); ok, and the errors, when the joint estimate succeeds.
Outcome EvaluateJoint(const Trial& trial, const std::vector<HandEyeStation>& he,
                      const std::array<std::vector<ToothSample>, 3>& teeth,
                      const std::array<std::vector<JointToothSample>, 3>& probes, const HandEyeResult& start,
                      const std::array<Vec3, 3>& start_points, const ExperimentNoise& noise) {
  Outcome o;
  o.hand_eye_ok = true;
  JointData data;
  data.hand_eye = Span<const HandEyeStation>(he);
  for (std::size_t k = 0U; k < 3U; ++k) {
    data.teeth[k] = Span<const JointToothSample>(probes[k]);
  }
  data.known_probe_tip = trial.truth.probe_p_tip;
  JointInitial initial;
  initial.base_T_tracker = start.base_T_fixed;
  initial.flange_T_marker = start.flange_T_mounted;
  initial.probe_p_tip = trial.truth.probe_p_tip;
  initial.flange_p = start_points;
  JointOptions options;
  const std::array<double, 2> tracker = TrackerSigma(noise);
  options.tracker_sigma_rad = tracker[0];
  options.tracker_sigma_mm = tracker[1];
  const std::array<double, 2> robot = RobotSigma(noise);
  options.robot_sigma_rad = robot[0];
  options.robot_sigma_mm = robot[1];
  options.tip_sigma_mm = TipSigma(noise, trial.truth.probe_p_tip);
  const Result<JointResult> joint = EstimateJoint(data, initial, options);
  if (!joint) {
    return o;
  }
  const Pose& x = joint->base_T_tracker;
  o.hand_eye_rotation_deg = ToDegrees(RotationAngle(x.linear().transpose() * trial.truth.base_T_tracker.linear()));
  o.hand_eye_translation_mm = (x.translation() - trial.truth.base_T_tracker.translation()).norm();
  for (std::size_t k = 0U; k < 3U; ++k) {
    ToothResult tooth;
    tooth.flange_p = joint->flange_p[k];
    SummariseTooth(Span<const ToothSample>(teeth[k]), x.linear(), x.translation(), tooth);
    o.eq17_mm += tooth.metric_eq17_printed_mm / 3.0;
    o.tooth_error_mm += (joint->flange_p[k] - trial.truth.flange_p[k]).norm() / 3.0;
  }
  o.normal_error_deg =
      ToDegrees(AngleBetween(joint->flange_T_saw.linear().col(1), trial.truth.flange_T_saw.linear().col(1)));
  o.ok = true;
  return o;
}

}  // namespace

// NOLINTNEXTLINE(readability-function-size,readability-function-cognitive-complexity) DEV-008: not yet split
std::vector<Outcome> EvaluateTrial(const Trial& trial, std::size_t hand_eye_stations, std::size_t tooth_stations,
                                   const ExperimentNoise& noise, bool joint) {
  // [impl->req~sim.experiments~1] [impl->req~sim.experiment-joint~1]
  const std::vector<HandEyeStation> he = MeasureHandEye(trial, hand_eye_stations, noise);
  std::array<std::vector<ToothSample>, 3> teeth;
  std::array<std::vector<JointToothSample>, 3> probes;
  for (std::size_t k = 0U; k < 3U; ++k) {
    teeth[k] = MeasureTooth(trial, k, tooth_stations, noise);
    if (joint) {
      probes[k] = MeasureToothForJoint(trial, k, tooth_stations, noise);
    }
  }
  RefineOptions refine;
  const std::array<double, 2> sigma = TrackerSigma(noise);
  refine.tracker_sigma_rad = sigma[0];
  refine.tracker_sigma_mm = sigma[1];

  std::vector<Outcome> out;
  std::vector<Outcome> joint_out;
  for (const HandEyeSolver solver : kAllHandEyeSolvers) {
    const Result<HandEyeResult> closed = SolveHandEye(he, solver);
    Result<HandEyeResult> refined = closed;
    if (closed) {
      refined = RefineHandEye(he, *closed, refine, nullptr);
    }
    for (const Result<HandEyeResult>* result : std::array<const Result<HandEyeResult>*, 2>{&closed, &refined}) {
      for (const ToothMethod tspp : {ToothMethod::kDirect, ToothMethod::kElimination}) {
        Outcome o;
        if (result->has_value()) {
          const Pose& estimate = (*result)->base_T_fixed;
          o.hand_eye_rotation_deg =
              ToDegrees(RotationAngle(estimate.linear().transpose() * trial.truth.base_T_tracker.linear()));
          o.hand_eye_translation_mm = (estimate.translation() - trial.truth.base_T_tracker.translation()).norm();
          std::array<Vec3, 3> p{};
          bool ok = true;
          for (std::size_t k = 0U; k < 3U; ++k) {
            const Result<ToothResult> tooth = CalibrateToothPoint(teeth[k], estimate, tspp);
            if (!tooth) {
              ok = false;
              break;
            }
            p[k] = tooth->flange_p;
            o.eq17_mm += tooth->metric_eq17_printed_mm / 3.0;
            o.tooth_error_mm += (tooth->flange_p - trial.truth.flange_p[k]).norm() / 3.0;
          }
          const Result<Pose> saw = ok ? SawFrameFromPoints(p[0], p[1], p[2]) : Result<Pose>(Pose::Identity());
          if (ok && saw) {
            o.normal_error_deg =
                ToDegrees(AngleBetween(saw->linear().col(1), trial.truth.flange_T_saw.linear().col(1)));
            o.ok = true;
          }
          o.hand_eye_ok = true;
          if (joint && (result == &refined) && (tspp == ToothMethod::kDirect)) {
            Outcome no_start;  // the tooth step failed: the joint estimate has no start
            no_start.hand_eye_ok = true;
            joint_out.push_back(ok ? EvaluateJoint(trial, he, teeth, probes, **result, p, noise) : no_start);
          }
        } else if (joint && (result == &refined) && (tspp == ToothMethod::kDirect)) {
          joint_out.push_back(Outcome{});
        } else {
          // no hand–eye: this configuration failed
        }
        out.push_back(o);
      }
    }
  }
  out.insert(out.end(), joint_out.begin(), joint_out.end());
  return out;
}

const char* ExperimentName(Experiment e) noexcept {
  switch (e) {
    case Experiment::kTable1:
      return "table1";
    case Experiment::kTable2:
      return "table2";
    case Experiment::kFig6a:
      return "fig6a";
    case Experiment::kFig6b:
      return "fig6b";
    case Experiment::kFig7:
      return "fig7";
  }
  return "unknown";
}

// NOLINTNEXTLINE(readability-function-size,readability-function-cognitive-complexity) DEV-008: not yet split
ExperimentResult RunExperiment(Experiment experiment, const ExperimentOptions& options) {
  // [impl->req~sim.experiments~1]
  ExperimentResult result;
  result.experiment = experiment;
  std::string variable = "he_stations";
  std::vector<double> values;
  switch (experiment) {
    case Experiment::kTable1:
    case Experiment::kTable2:
      values.push_back(static_cast<double>(options.world.hand_eye_stations));
      break;
    case Experiment::kFig6a:
    case Experiment::kFig6b:
      variable = (experiment == Experiment::kFig6a) ? "he_stations" : "tooth_stations";
      for (const std::size_t n : options.station_sweep) {
        values.push_back(static_cast<double>(n));
      }
      break;
    case Experiment::kFig7:
      variable = "gain";
      values = options.gain_sweep;
      break;
  }
  // The joint estimate only in table2 (the method comparison); the sweeps keep
  // to the paper's configurations.
  const bool joint = (experiment == Experiment::kTable2);
  const std::vector<Configuration> configs = AllConfigurations(joint);
  // outcomes[trial][value] = one Outcome per configuration; empty when the world failed.
  std::vector<std::vector<std::vector<Outcome>>> outcomes(options.trials);
  const auto run_trial = [&](std::size_t t) {
    const Result<Trial> trial = GenerateTrial(options.world, TrialSeed(options.seed, t));
    if (!trial) {
      return;
    }
    std::vector<std::vector<Outcome>> per_value;
    for (const double v : values) {
      std::size_t he_n = options.world.hand_eye_stations;
      std::size_t tooth_n = options.world.tooth_stations;
      ExperimentNoise noise = options.noise;
      if (experiment == Experiment::kFig6a) {
        he_n = static_cast<std::size_t>(v);
      } else if (experiment == Experiment::kFig6b) {
        tooth_n = static_cast<std::size_t>(v);
      } else if (experiment == Experiment::kFig7) {
        noise.gain = v;
      } else {
        // tables: the defaults
      }
      per_value.push_back(EvaluateTrial(*trial, he_n, tooth_n, noise, joint));
    }
    outcomes[t] = std::move(per_value);
  };
  unsigned threads = options.threads;
  if (threads == 0U) {
    threads = std::max(1U, std::thread::hardware_concurrency());
  }
  std::atomic<std::size_t> next{0U};
  const auto worker = [&]() {
    for (std::size_t t = next.fetch_add(1U); t < options.trials; t = next.fetch_add(1U)) {
      run_trial(t);
    }
  };
  std::vector<std::thread> pool;
  for (unsigned i = 1U; i < threads; ++i) {
    pool.emplace_back(worker);
  }
  worker();
  for (std::thread& th : pool) {
    th.join();
  }

  for (const std::vector<std::vector<Outcome>>& o : outcomes) {
    if (o.empty()) {
      ++result.world_failures;
    }
  }
  for (std::size_t vi = 0U; vi < values.size(); ++vi) {
    for (std::size_t ci = 0U; ci < configs.size(); ++ci) {
      const bool table1 = (experiment == Experiment::kTable1);
      if (table1 && (configs[ci].tspp != ToothMethod::kDirect)) {
        continue;  // the hand–eye figures do not depend on the tooth method
      }
      Row row;
      row.config = configs[ci];
      row.hand_eye_only = table1;
      row.variable = variable;
      row.value = values[vi];
      std::vector<double> eq17;
      std::vector<double> tooth;
      std::vector<double> normal;
      std::vector<double> rot;
      std::vector<double> trans;
      for (const std::vector<std::vector<Outcome>>& trial : outcomes) {
        if (trial.empty()) {
          continue;
        }
        ++row.trials;
        const Outcome& o = trial[vi][ci];
        const bool ok = table1 ? o.hand_eye_ok : o.ok;
        if (!ok) {
          ++row.failures;
          continue;
        }
        rot.push_back(o.hand_eye_rotation_deg);
        trans.push_back(o.hand_eye_translation_mm);
        if (!table1) {
          eq17.push_back(o.eq17_mm);
          tooth.push_back(o.tooth_error_mm);
          normal.push_back(o.normal_error_deg);
        }
      }
      row.eq17_mm = Summarise(eq17);
      row.tooth_error_mm = Summarise(tooth);
      row.normal_error_deg = Summarise(normal);
      row.hand_eye_rotation_deg = Summarise(rot);
      row.hand_eye_translation_mm = Summarise(trans);
      result.rows.push_back(row);
    }
  }
  return result;
}

namespace {

std::string Number(double v) {
  if (!std::isfinite(v)) {
    return "";
  }
  std::array<char, 32> buf{};
  (void)std::snprintf(buf.data(), buf.size(), "%.6g", v);
  return std::string(buf.data());
}

std::string Fixed(double v, int width, int precision) {
  std::array<char, 48> buf{};
  if (!std::isfinite(v)) {
    (void)std::snprintf(buf.data(), buf.size(), "%*s", width, "-");
  } else {
    (void)std::snprintf(buf.data(), buf.size(), "%*.*f", width, precision, v);
  }
  return std::string(buf.data());
}

std::string Padded(const std::string& s, std::size_t width) {
  return (s.size() >= width) ? s : s + std::string(width - s.size(), ' ');
}

}  // namespace

std::string NoiseDescription(const ExperimentNoise& noise, bool gain_swept) {
  const std::string gain = gain_swept ? std::string("d swept") : ("d = " + Number(noise.gain));
  std::string out;
  if (noise.kind == NoiseKind::kPaper) {
    out = "paper model, " + gain + ", dr unit " + Number(ToDegrees(noise.rotation_unit_rad)) + " deg, sigma_t " +
          Number(noise.translation_sigma_mm) + " mm";
  } else {
    const NoiseModel& m = noise.manifold;
    out = "on-manifold, " + gain + ", at d = 0.05 tracker " + Number(m.tracker_sigma_mm) + " mm / " +
          Number(ToDegrees(m.tracker_sigma_rad)) + " deg, robot " + Number(m.robot_sigma_mm) + " mm / " +
          Number(ToDegrees(m.robot_sigma_rad)) + " deg per axis";
  }
  out += noise.robot ? ", on tracker and robot poses" : ", on tracker poses only";
  return out + ", probe noise x " + Number(noise.tooth_scale);
}

std::string RunDescriptionJson(const std::string& experiment, std::size_t trials, std::uint64_t seed,
                               const std::string& noise) {
  const auto quoted = [](const std::string& text) {
    std::string q = "\"";
    for (const char c : text) {
      const auto u = static_cast<unsigned char>(c);
      if ((c == '"') || (c == '\\') || (u < 0x20U)) {
        std::array<char, 8> esc{};
        (void)std::snprintf(esc.data(), esc.size(), "\\u%04x", static_cast<unsigned>(u));
        q += esc.data();
      } else {
        q += c;
      }
    }
    return q + "\"";
  };
  return "{\n  \"schema\": \"sawcal.simulate-run.v1\",\n  \"experiment\": " + quoted(experiment) +
         ",\n  \"trials\": " + std::to_string(trials) + ",\n  \"seed\": " + std::to_string(seed) +
         ",\n  \"noise\": " + quoted(noise) + "\n}\n";
}

std::string ExperimentCsv(const ExperimentResult& result) {
  std::string out =
      "experiment,solver,refined,tspp,variable,value,trials,failures,eq17_mean_mm,eq17_sd_mm,"
      "tooth_error_mean_mm,tooth_error_sd_mm,normal_error_mean_deg,normal_error_sd_deg,"
      "hand_eye_rotation_mean_deg,hand_eye_rotation_sd_deg,hand_eye_translation_mean_mm,"
      "hand_eye_translation_sd_mm,estimator\n";
  for (const Row& r : result.rows) {
    out += std::string(ExperimentName(result.experiment)) + "," + HandEyeSolverName(r.config.solver) + "," +
           (r.config.refined ? "yes" : "no") + "," + (r.hand_eye_only ? "-" : ToothMethodName(r.config.tspp)) + "," +
           r.variable + "," + Number(r.value) + "," + std::to_string(r.trials) + "," + std::to_string(r.failures) +
           "," + Number(r.eq17_mm.mean) + "," + Number(r.eq17_mm.sd) + "," + Number(r.tooth_error_mm.mean) + "," +
           Number(r.tooth_error_mm.sd) + "," + Number(r.normal_error_deg.mean) + "," + Number(r.normal_error_deg.sd) +
           "," + Number(r.hand_eye_rotation_deg.mean) + "," + Number(r.hand_eye_rotation_deg.sd) + "," +
           Number(r.hand_eye_translation_mm.mean) + "," + Number(r.hand_eye_translation_mm.sd) + "," +
           (r.config.joint ? "joint" : "stepwise") + "\n";
  }
  return out;
}

// NOLINTNEXTLINE(readability-function-size,readability-function-cognitive-complexity) DEV-008: not yet split
std::string ExperimentTable(const ExperimentResult& result) {
  std::string out;
  if (result.world_failures > 0U) {
    out += std::string(ExperimentName(result.experiment)) + ": " + std::to_string(result.world_failures) +
           " trial(s) had no world (too few reachable stations) and are left out\n";
  }
  const std::string name = ExperimentName(result.experiment);
  std::size_t trials = 0U;
  if (!result.rows.empty()) {
    trials = result.rows.front().trials;
  }
  if (result.experiment == Experiment::kTable1) {
    out += name + ": hand-eye error of base_T_tracker, mean (sd) over " + std::to_string(trials) + " trials\n";
    out += "solver       refined   rotation deg        translation mm      failures\n";
    for (const Row& r : result.rows) {
      out += Padded(HandEyeSolverName(r.config.solver), 13) + Padded(r.config.refined ? "yes" : "no", 10) +
             Fixed(r.hand_eye_rotation_deg.mean, 8, 4) + " (" + Fixed(r.hand_eye_rotation_deg.sd, 7, 4) + ")  " +
             Fixed(r.hand_eye_translation_mm.mean, 8, 3) + " (" + Fixed(r.hand_eye_translation_mm.sd, 7, 3) + ")  " +
             std::to_string(r.failures) + "\n";
    }
    return out;
  }
  if (result.experiment == Experiment::kTable2) {
    out += name + ": tooth-point error, mean over " + std::to_string(trials) +
           " trials: true |p - p_true| mm [eq. 17 metric mm] {blade normal deg}\n";
    out +=
        "solver       direct                     elimination                direct, refined"
        "            elimination, refined       joint\n";
    const auto cell = [](const Row& r) {
      return Fixed(r.tooth_error_mm.mean, 6, 3) + " [" + Fixed(r.eq17_mm.mean, 6, 3) + "] {" +
             Fixed(r.normal_error_deg.mean, 5, 2) + "}  ";
    };
    for (const HandEyeSolver solver : kAllHandEyeSolvers) {
      std::string line = Padded(HandEyeSolverName(solver), 13);
      for (const bool refined : {false, true}) {
        for (const ToothMethod tspp : {ToothMethod::kDirect, ToothMethod::kElimination}) {
          for (const Row& r : result.rows) {
            if ((r.config.solver == solver) && !r.config.joint && (r.config.refined == refined) &&
                (r.config.tspp == tspp)) {
              line += cell(r);
            }
          }
        }
      }
      for (const Row& r : result.rows) {
        if ((r.config.solver == solver) && r.config.joint) {
          line += cell(r);
        }
      }
      out += line + "\n";
    }
    return out;
  }
  // Figures: one block per (refined, tspp), the swept variable down, solvers across.
  for (const bool refined : {false, true}) {
    for (const ToothMethod tspp : {ToothMethod::kDirect, ToothMethod::kElimination}) {
      out += name + ": true tooth-point error mm, mean over " + std::to_string(trials) + " trials, " +
             ToothMethodName(tspp) + (refined ? ", refined" : ", closed form") + "\n";
      std::string header = Padded(result.rows.empty() ? std::string("value") : result.rows.front().variable, 16);
      for (const HandEyeSolver solver : kAllHandEyeSolvers) {
        header += Padded(HandEyeSolverName(solver), 12);
      }
      out += header + "\n";
      std::vector<double> values;
      for (const Row& r : result.rows) {
        if (std::find(values.begin(), values.end(), r.value) == values.end()) {
          values.push_back(r.value);
        }
      }
      for (const double v : values) {
        std::string line = Padded(Number(v), 16);
        for (const HandEyeSolver solver : kAllHandEyeSolvers) {
          for (const Row& r : result.rows) {
            if ((r.value == v) && (r.config.solver == solver) && (r.config.refined == refined) &&
                (r.config.tspp == tspp)) {
              line += Padded(Fixed(r.tooth_error_mm.mean, 8, 3), 12);
            }
          }
        }
        out += line + "\n";
      }
      out += "\n";
    }
  }
  return out;
}

std::vector<BladeRow> RunBladeSensitivity(const std::vector<double>& scales, const std::vector<double>& sigmas_mm,
                                          std::size_t trials, std::uint64_t seed) {
  // [impl->req~sim.blade-sensitivity~1]
  // The nominal triangle: the middle of the world generator's ranges (a, b ∈ [2, 5], h ∈ [2, 4]).
  constexpr double kA = 3.5;
  constexpr double kB = 3.5;
  constexpr double kH = 3.0;
  std::vector<BladeRow> rows;
  for (const double sigma : sigmas_mm) {
    for (const double scale : scales) {
      BladeRow row;
      row.scale = scale;
      row.a_mm = kA * scale;
      row.b_mm = kB * scale;
      row.h_mm = kH * scale;
      row.point_sigma_mm = sigma;
      row.trials = trials;
      const double ab = row.a_mm + row.b_mm;
      row.predicted_rms_deg = ToDegrees(
          sigma * std::sqrt(2.0 / (ab * ab) +
                            (1.0 + (row.a_mm * row.a_mm + row.b_mm * row.b_mm) / (ab * ab)) / (row.h_mm * row.h_mm)));
      std::array<Vec3, 3> truth{};
      truth[0] = Vec3::Zero();
      truth[1] = Vec3(row.a_mm, 0.0, -row.h_mm);
      truth[2] = Vec3(-row.b_mm, 0.0, -row.h_mm);
      Random rng(SplitMix(seed) ^ SplitMix(static_cast<std::uint64_t>(rows.size()) + 1U));
      std::vector<double> angles;
      double sq = 0.0;
      for (std::size_t t = 0U; t < trials; ++t) {
        std::array<Vec3, 3> p = truth;
        for (Vec3& q : p) {
          q += rng.NormalVec(sigma);
        }
        const Result<Pose> saw = SawFrameFromPoints(p[0], p[1], p[2]);
        if (!saw) {
          ++row.failures;
          continue;
        }
        const double angle = ToDegrees(AngleBetween(saw->linear().col(1), Vec3::UnitY()));
        angles.push_back(angle);
        sq += angle * angle;
      }
      row.normal_error_deg = Summarise(angles);
      row.rms_deg = angles.empty() ? std::nan("") : std::sqrt(sq / static_cast<double>(angles.size()));
      rows.push_back(row);
    }
  }
  return rows;
}

std::string BladeCsv(const std::vector<BladeRow>& rows) {
  std::string out =
      "experiment,scale,a_mm,b_mm,h_mm,point_sigma_mm,trials,failures,normal_error_mean_deg,normal_error_sd_deg,"
      "normal_error_rms_deg,predicted_rms_deg\n";
  for (const BladeRow& r : rows) {
    out += "blade," + Number(r.scale) + "," + Number(r.a_mm) + "," + Number(r.b_mm) + "," + Number(r.h_mm) + "," +
           Number(r.point_sigma_mm) + "," + std::to_string(r.trials) + "," + std::to_string(r.failures) + "," +
           Number(r.normal_error_deg.mean) + "," + Number(r.normal_error_deg.sd) + "," + Number(r.rms_deg) + "," +
           Number(r.predicted_rms_deg) + "\n";
  }
  return out;
}

std::string BladeTable(const std::vector<BladeRow>& rows) {
  std::string out = "blade: normal error vs tooth-point error and triangle size (p2-p3 = a + b, depth h)\n";
  out += "sigma mm   a+b mm   h mm     mean deg   sd deg     rms deg    predicted rms deg\n";
  for (const BladeRow& r : rows) {
    out += Fixed(r.point_sigma_mm, 8, 3) + Fixed(r.a_mm + r.b_mm, 9, 1) + Fixed(r.h_mm, 7, 1) +
           Fixed(r.normal_error_deg.mean, 11, 3) + Fixed(r.normal_error_deg.sd, 9, 3) + Fixed(r.rms_deg, 11, 3) +
           Fixed(r.predicted_rms_deg, 12, 3) + "\n";
  }
  return out;
}

}  // namespace sawcal::sim
