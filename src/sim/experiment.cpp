#include "sawcal/sim/experiment.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <optional>
#include <thread>

#include "sawcal/joint.hpp"
#include "sawcal/refine.hpp"
#include "sawcal/saw_frame.hpp"

#include "number_text.hpp"

namespace sawcal::sim {
namespace {

// SplitMix64 (Steele, Lea and Flood 2014; Vigna's splitmix64.c): the golden-ratio
// increment, then the finaliser's two multipliers and three shifts (bits).
constexpr std::uint64_t kSplitMixIncrement = 0x9E3779B97F4A7C15ULL;
constexpr std::uint64_t kSplitMixMultiplier1 = 0xBF58476D1CE4E5B9ULL;
constexpr std::uint64_t kSplitMixMultiplier2 = 0x94D049BB133111EBULL;
constexpr unsigned kSplitMixShift1 = 30U;
constexpr unsigned kSplitMixShift2 = 27U;
constexpr unsigned kSplitMixShift3 = 31U;

std::uint64_t SplitMix(std::uint64_t x) {
  std::uint64_t z = x + kSplitMixIncrement;
  z = (z ^ (z >> kSplitMixShift1)) * kSplitMixMultiplier1;
  z = (z ^ (z >> kSplitMixShift2)) * kSplitMixMultiplier2;
  return z ^ (z >> kSplitMixShift3);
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
  const double scale = noise.gain / kReferenceNoiseGain;
  const double sigma_rad = scale * (robot ? noise.manifold.robot_sigma_rad : noise.manifold.tracker_sigma_rad);
  const double sigma_mm = scale * (robot ? noise.manifold.robot_sigma_mm : noise.manifold.tracker_sigma_mm);
  return pose * MakePose(RotationExp(sigma_rad * draw.rotation), sigma_mm * draw.translation);
}

std::array<double, 2> TrackerSigma(const ExperimentNoise& noise) noexcept {
  const double gain = (noise.gain > 0.0) ? noise.gain : kReferenceNoiseGain;
  if (noise.kind == NoiseKind::kPaper) {
    return {gain * noise.rotation_unit_rad, gain * noise.translation_sigma_mm};
  }
  const double scale = gain / kReferenceNoiseGain;
  const double rad =
      noise.manifold.tracker_sigma_rad > 0.0 ? noise.manifold.tracker_sigma_rad : kDefaultTrackerSigmaRad;
  const double mm = noise.manifold.tracker_sigma_mm > 0.0 ? noise.manifold.tracker_sigma_mm : kDefaultTrackerSigmaMm;
  return {scale * rad, scale * mm};
}

namespace {

/// The trial's hand–eye stations: options.hand_eye_stations reachable stations
/// at which the tracker sees the marker, each with its noise draws (tracker,
/// then robot); refused (kTooFewSamples) when max_draws draws do not find them.
Result<void> DrawHandEyeStations(const WorldOptions& options, const Pose& tracker_T_base, Random& rng, Trial& trial) {
  const WorldTruth& truth = trial.truth;
  const Result<std::vector<ReachableStation>> he =
      ReachableVisibleStations(options.arm, truth.base_T_tracker, truth.flange_T_marker, options.cone,
                               options.hand_eye_stations, options.min_height_mm, options.max_draws, rng);
  if (!he) {
    return make_unexpected(he.error());
  }
  for (const ReachableStation& s : *he) {
    TrialStation t;
    t.base_T_flange = s.base_T_flange;
    t.tracker_T_measured = tracker_T_base * s.base_T_flange * truth.flange_T_marker;
    t.tracker_noise = DrawNoise(rng);
    t.robot_noise = DrawNoise(rng);
    trial.hand_eye.push_back(t);
  }
  return {};
}

/// A tooth station candidate's joints, each joint in turn: near `first_q`
/// (within ±tooth_tilt_max_rad) when `near_first`, else uniform within its limits.
JointVector DrawToothJoints(const WorldOptions& options, bool near_first, const JointVector& first_q, Random& rng) {
  JointVector q{};
  for (std::size_t i = 0U; i < kArmJoints; ++i) {
    // With a turn limit, the later stations of a tooth are drawn near the first
    // one's joints (a joint turned by θ turns the flange by θ at most).
    q[i] = near_first ? first_q[i] + rng.Uniform(-options.tooth_tilt_max_rad, options.tooth_tilt_max_rad)
                      : rng.Uniform(options.arm.links[i].min_rad, options.arm.links[i].max_rad);
  }
  return q;
}

/// The station of tooth `k` at joints q, its probe at a random orientation and
/// its noise drawn; none (and no draw) when the flange is too low, the tooth out
/// of the tracker's range or the flange turned more than tooth_tilt_max_rad from
/// the tooth's first station (`stations`, the tooth's stations so far).
std::optional<TrialStation> ToothStationAt(const WorldOptions& options, const WorldTruth& truth,
                                           const Pose& tracker_T_base, std::size_t k,
                                           const std::vector<TrialStation>& stations, const JointVector& q,
                                           Random& rng) {
  const Result<Pose> fk = ForwardKinematics(options.arm, q);
  if (!fk || (fk->translation().z() <= options.min_height_mm)) {
    return std::nullopt;
  }
  const Vec3 tracker_p = tracker_T_base * (*fk * truth.flange_p[k]);
  const double distance = tracker_p.norm();
  if ((distance < options.cone.min_distance_mm) || (distance > options.cone.max_distance_mm)) {
    return std::nullopt;
  }
  if (!stations.empty() && (RotationAngle(stations.front().base_T_flange.linear().transpose() * fk->linear()) >
                            options.tooth_tilt_max_rad)) {
    return std::nullopt;
  }
  const Mat3 probe_rotation = rng.RandomRotation();
  TrialStation t;
  t.base_T_flange = *fk;
  t.tracker_T_measured = MakePose(probe_rotation, tracker_p - probe_rotation * truth.probe_p_tip);
  t.tracker_noise = DrawNoise(rng);
  t.robot_noise = DrawNoise(rng);
  return t;
}

/// Tooth `k`'s options.tooth_stations stations (see the header comment);
/// refused (kTooFewSamples) when max_draws candidates do not give them.
Result<void> DrawToothStations(const WorldOptions& options, const Pose& tracker_T_base, std::size_t k, Random& rng,
                               Trial& trial) {
  const bool limited = options.tooth_tilt_max_rad < kPi;
  std::vector<TrialStation>& stations = trial.teeth[k];
  std::size_t draws = 0U;
  JointVector first_q{};
  while (stations.size() < options.tooth_stations) {
    if (draws == options.max_draws) {
      return make_unexpected(MakeError(ErrorCode::kTooFewSamples, "too few reachable tooth stations in range",
                                       static_cast<double>(stations.size()),
                                       static_cast<double>(options.tooth_stations)));
    }
    ++draws;
    const JointVector q = DrawToothJoints(options, limited && !stations.empty(), first_q, rng);
    const std::optional<TrialStation> t = ToothStationAt(options, trial.truth, tracker_T_base, k, stations, q, rng);
    if (!t) {
      continue;
    }
    if (stations.empty()) {
      first_q = q;
    }
    stations.push_back(*t);
  }
  return {};
}

}  // namespace

Result<Trial> GenerateTrial(const WorldOptions& options, std::uint64_t seed) {
  // [impl->req~sim.experiment-world~1]
  Random rng(seed);
  Trial trial;
  DrawArmWorld(rng, trial.truth);
  const Pose tracker_T_base = trial.truth.base_T_tracker.inverse(Eigen::Isometry);
  const Result<void> he = DrawHandEyeStations(options, tracker_T_base, rng, trial);
  if (!he) {
    return make_unexpected(he.error());
  }
  for (std::size_t k = 0U; k < 3U; ++k) {
    const Result<void> tooth = DrawToothStations(options, tracker_T_base, k, rng, trial);
    if (!tooth) {
      return make_unexpected(tooth.error());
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
  const double gain = (noise.gain > 0.0) ? noise.gain : kReferenceNoiseGain;
  if (noise.kind == NoiseKind::kPaper) {
    return {gain * noise.rotation_unit_rad, gain * noise.translation_sigma_mm};
  }
  const double scale = gain / kReferenceNoiseGain;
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

/// One trial's measurements at the station counts of EvaluateTrial, as every
/// configuration sees them: the hand–eye stations, the tooth samples, and (for
/// the joint estimate only) the tooth samples in its form.
struct TrialMeasurements {
  std::vector<HandEyeStation> he;
  std::array<std::vector<ToothSample>, 3> teeth;
  std::array<std::vector<JointToothSample>, 3> probes;
};

/// Sets the outcome's hand–eye errors: the rotation (deg) and translation (mm)
/// of an estimate of base_T_tracker against the truth.
void SetHandEyeError(const Trial& trial, const Pose& estimate, Outcome& o) {
  o.hand_eye_rotation_deg =
      ToDegrees(RotationAngle(estimate.linear().transpose() * trial.truth.base_T_tracker.linear()));
  o.hand_eye_translation_mm = (estimate.translation() - trial.truth.base_T_tracker.translation()).norm();
}

/// The joint estimate's data, start and noise model (see Configuration::joint).
Result<JointResult> EstimateJointFrom(const Trial& trial, const TrialMeasurements& m, const HandEyeResult& start,
                                      const std::array<Vec3, 3>& start_points, const ExperimentNoise& noise) {
  JointData data;
  data.hand_eye = Span<const HandEyeStation>(m.he);
  for (std::size_t k = 0U; k < 3U; ++k) {
    data.teeth[k] = Span<const JointToothSample>(m.probes[k]);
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
  return EstimateJoint(data, initial, options);
}

/// The joint estimate from a stepwise start (its hand–eye succeeded, hence
/// hand_eye_ok); ok, and the errors, when the joint estimate succeeds.
Outcome EvaluateJoint(const Trial& trial, const TrialMeasurements& m, const HandEyeResult& start,
                      const std::array<Vec3, 3>& start_points, const ExperimentNoise& noise) {
  Outcome o;
  o.hand_eye_ok = true;
  const Result<JointResult> joint = EstimateJointFrom(trial, m, start, start_points, noise);
  if (!joint) {
    return o;
  }
  const Pose& x = joint->base_T_tracker;
  SetHandEyeError(trial, x, o);
  for (std::size_t k = 0U; k < 3U; ++k) {
    ToothResult tooth;
    tooth.flange_p = joint->flange_p[k];
    SummariseTooth(Span<const ToothSample>(m.teeth[k]), x.linear(), x.translation(), tooth);
    o.eq17_mm += tooth.metric_eq17_printed_mm / kToothPointCount;
    o.tooth_error_mm += (joint->flange_p[k] - trial.truth.flange_p[k]).norm() / kToothPointCount;
  }
  o.normal_error_deg =
      ToDegrees(AngleBetween(joint->flange_T_saw.linear().col(1), trial.truth.flange_T_saw.linear().col(1)));
  o.ok = true;
  return o;
}

/// The stepwise tooth points from a hand–eye estimate with one tooth method,
/// into p and the outcome's tooth errors (mean over the teeth); false, at the
/// first tooth whose step fails.
bool CalibrateTeeth(const Trial& trial, const TrialMeasurements& m, const Pose& estimate, ToothMethod tspp, Outcome& o,
                    std::array<Vec3, 3>& p) {
  for (std::size_t k = 0U; k < 3U; ++k) {
    const Result<ToothResult> tooth = CalibrateToothPoint(m.teeth[k], estimate, tspp);
    if (!tooth) {
      return false;
    }
    p[k] = tooth->flange_p;
    o.eq17_mm += tooth->metric_eq17_printed_mm / kToothPointCount;
    o.tooth_error_mm += (tooth->flange_p - trial.truth.flange_p[k]).norm() / kToothPointCount;
  }
  return true;
}

/// The stepwise outcome of one hand–eye result and tooth method. With
/// `joint_start` (the refined, direct configuration of a run with the joint
/// estimate) the joint estimate from it is appended to joint_out: failed when
/// the hand–eye or a tooth step failed.
Outcome EvaluateStepwise(const Trial& trial, const TrialMeasurements& m, const Result<HandEyeResult>& result,
                         ToothMethod tspp, const ExperimentNoise& noise, bool joint_start,
                         std::vector<Outcome>& joint_out) {
  Outcome o;
  if (!result.has_value()) {
    if (joint_start) {
      joint_out.push_back(Outcome{});
    }
    return o;  // no hand–eye: this configuration failed
  }
  const Pose& estimate = result->base_T_fixed;
  SetHandEyeError(trial, estimate, o);
  std::array<Vec3, 3> p{};
  const bool ok = CalibrateTeeth(trial, m, estimate, tspp, o, p);
  const Result<Pose> saw = ok ? SawFrameFromPoints(p[0], p[1], p[2]) : Result<Pose>(Pose::Identity());
  if (ok && saw) {
    o.normal_error_deg = ToDegrees(AngleBetween(saw->linear().col(1), trial.truth.flange_T_saw.linear().col(1)));
    o.ok = true;
  }
  o.hand_eye_ok = true;
  if (joint_start) {
    Outcome no_start;  // the tooth step failed: the joint estimate has no start
    no_start.hand_eye_ok = true;
    joint_out.push_back(ok ? EvaluateJoint(trial, m, *result, p, noise) : no_start);
  }
  return o;
}

}  // namespace

std::vector<Outcome> EvaluateTrial(const Trial& trial, std::size_t hand_eye_stations, std::size_t tooth_stations,
                                   const ExperimentNoise& noise, bool joint) {
  // [impl->req~sim.experiments~1] [impl->req~sim.experiment-joint~1]
  TrialMeasurements m;
  m.he = MeasureHandEye(trial, hand_eye_stations, noise);
  for (std::size_t k = 0U; k < 3U; ++k) {
    m.teeth[k] = MeasureTooth(trial, k, tooth_stations, noise);
    if (joint) {
      m.probes[k] = MeasureToothForJoint(trial, k, tooth_stations, noise);
    }
  }
  RefineOptions refine;
  const std::array<double, 2> sigma = TrackerSigma(noise);
  refine.tracker_sigma_rad = sigma[0];
  refine.tracker_sigma_mm = sigma[1];

  std::vector<Outcome> out;
  std::vector<Outcome> joint_out;
  for (const HandEyeSolver solver : kAllHandEyeSolvers) {
    const Result<HandEyeResult> closed = SolveHandEye(m.he, solver);
    Result<HandEyeResult> refined = closed;
    if (closed) {
      refined = RefineHandEye(m.he, *closed, refine, nullptr);
    }
    for (const Result<HandEyeResult>* result : std::array<const Result<HandEyeResult>*, 2>{&closed, &refined}) {
      for (const ToothMethod tspp : {ToothMethod::kDirect, ToothMethod::kElimination}) {
        const bool joint_start = joint && (result == &refined) && (tspp == ToothMethod::kDirect);
        out.push_back(EvaluateStepwise(trial, m, *result, tspp, noise, joint_start, joint_out));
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

namespace {

/// One trial's outcomes: per swept value, one Outcome per configuration (empty
/// when the trial's world could not be drawn).
using TrialOutcomes = std::vector<std::vector<Outcome>>;

/// The variable an experiment sweeps and its values (the tables: the hand–eye
/// station count, once).
struct Sweep {
  std::string variable{"he_stations"};
  std::vector<double> values;
};

/// The sweep of `experiment` under `options`.
Sweep SweepOf(Experiment experiment, const ExperimentOptions& options) {
  Sweep sweep;
  switch (experiment) {
    case Experiment::kTable1:
    case Experiment::kTable2:
      sweep.values.push_back(static_cast<double>(options.world.hand_eye_stations));
      break;
    case Experiment::kFig6a:
    case Experiment::kFig6b:
      sweep.variable = (experiment == Experiment::kFig6a) ? "he_stations" : "tooth_stations";
      for (const std::size_t n : options.station_sweep) {
        sweep.values.push_back(static_cast<double>(n));
      }
      break;
    case Experiment::kFig7:
      sweep.variable = "gain";
      sweep.values = options.gain_sweep;
      break;
  }
  return sweep;
}

/// Trial t's outcomes at every swept value (empty when its world failed).
TrialOutcomes RunTrial(Experiment experiment, const ExperimentOptions& options, const std::vector<double>& values,
                       bool joint, std::size_t t) {
  const Result<Trial> trial = GenerateTrial(options.world, TrialSeed(options.seed, t));
  if (!trial) {
    return {};
  }
  TrialOutcomes per_value;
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
  return per_value;
}

/// Every trial's outcomes, in trial order, computed on options.threads worker
/// threads (0: the hardware's count); each trial writes only its own slot.
std::vector<TrialOutcomes> RunTrials(Experiment experiment, const ExperimentOptions& options,
                                     const std::vector<double>& values, bool joint) {
  std::vector<TrialOutcomes> outcomes(options.trials);
  unsigned threads = options.threads;
  if (threads == 0U) {
    threads = std::max(1U, std::thread::hardware_concurrency());
  }
  std::atomic<std::size_t> next{0U};
  const auto worker = [&]() {
    for (std::size_t t = next.fetch_add(1U); t < options.trials; t = next.fetch_add(1U)) {
      outcomes[t] = RunTrial(experiment, options, values, joint, t);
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
  return outcomes;
}

/// Fills the row's counts and statistics from configuration ci at swept value
/// vi of every trial that had a world (table1: the hand–eye figures only).
void SummariseRow(const std::vector<TrialOutcomes>& outcomes, std::size_t vi, std::size_t ci, bool table1, Row& row) {
  std::vector<double> eq17;
  std::vector<double> tooth;
  std::vector<double> normal;
  std::vector<double> rot;
  std::vector<double> trans;
  for (const TrialOutcomes& trial : outcomes) {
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
}

}  // namespace

ExperimentResult RunExperiment(Experiment experiment, const ExperimentOptions& options) {
  // [impl->req~sim.experiments~1]
  ExperimentResult result;
  result.experiment = experiment;
  const Sweep sweep = SweepOf(experiment, options);
  // The joint estimate only in table2 (the method comparison); the sweeps keep
  // to the paper's configurations.
  const bool joint = (experiment == Experiment::kTable2);
  const std::vector<Configuration> configs = AllConfigurations(joint);
  const std::vector<TrialOutcomes> outcomes = RunTrials(experiment, options, sweep.values, joint);
  for (const TrialOutcomes& o : outcomes) {
    if (o.empty()) {
      ++result.world_failures;
    }
  }
  const bool table1 = (experiment == Experiment::kTable1);
  for (std::size_t vi = 0U; vi < sweep.values.size(); ++vi) {
    for (std::size_t ci = 0U; ci < configs.size(); ++ci) {
      if (table1 && (configs[ci].tspp != ToothMethod::kDirect)) {
        continue;  // the hand–eye figures do not depend on the tooth method
      }
      Row row;
      row.config = configs[ci];
      row.hand_eye_only = table1;
      row.variable = sweep.variable;
      row.value = sweep.values[vi];
      SummariseRow(outcomes, vi, ci, table1, row);
      result.rows.push_back(row);
    }
  }
  return result;
}

namespace {

// The terminal tables' columns, characters: the solver name and the refined flag
// (table1, table2), the swept value and a solver's cell (figures).
constexpr std::size_t kSolverColumn = 13U;
constexpr std::size_t kRefinedColumn = 10U;
constexpr std::size_t kValueColumn = 16U;
constexpr std::size_t kFigureCellColumn = 12U;
// Widths of Fixed numbers, characters: a mean (table1, figures), an sd in
// parentheses (table1), table2's tooth error and eq. 17 metric, and its normal.
constexpr int kMeanWidth = 8;
constexpr int kSdWidth = 7;
constexpr int kToothCellWidth = 6;
constexpr int kNormalCellWidth = 5;
// The blade table's widths, characters: σ, a + b, h, the mean, the sd, the RMS,
// the predicted RMS.
constexpr int kBladeSigmaWidth = 8;
constexpr int kBladeSizeWidth = 9;
constexpr int kBladeDepthWidth = 7;
constexpr int kBladeMeanWidth = 11;
constexpr int kBladeSdWidth = 9;
constexpr int kBladeRmsWidth = 11;
constexpr int kBladePredictedWidth = 12;

/// JSON strings: characters below this (the control characters) are written as
/// \u escapes, each made in a buffer of kEscapeBufferChars ("\u00XX" and its NUL).
constexpr unsigned kFirstPrintableChar = 0x20U;
constexpr std::size_t kEscapeBufferChars = 8U;

std::string Padded(const std::string& s, std::size_t width) {
  return (s.size() >= width) ? s : s + std::string(width - s.size(), ' ');
}

}  // namespace

std::string NoiseDescription(const ExperimentNoise& noise, bool gain_swept) {
  const std::string gain = gain_swept ? std::string("d swept") : ("d = " + FiniteText(kSixSignificant, noise.gain));
  std::string out;
  if (noise.kind == NoiseKind::kPaper) {
    out = "paper model, " + gain + ", dr unit " + FiniteText(kSixSignificant, ToDegrees(noise.rotation_unit_rad)) +
          " deg, sigma_t " + FiniteText(kSixSignificant, noise.translation_sigma_mm) + " mm";
  } else {
    const NoiseModel& m = noise.manifold;
    out = "on-manifold, " + gain + ", at d = 0.05 tracker " + FiniteText(kSixSignificant, m.tracker_sigma_mm) +
          " mm / " + FiniteText(kSixSignificant, ToDegrees(m.tracker_sigma_rad)) + " deg, robot " +
          FiniteText(kSixSignificant, m.robot_sigma_mm) + " mm / " +
          FiniteText(kSixSignificant, ToDegrees(m.robot_sigma_rad)) + " deg per axis";
  }
  out += noise.robot ? ", on tracker and robot poses" : ", on tracker poses only";
  return out + ", probe noise x " + FiniteText(kSixSignificant, noise.tooth_scale);
}

std::string StationDescription(Experiment experiment, const ExperimentOptions& options) {
  const std::string hand_eye = std::to_string(options.world.hand_eye_stations);
  const std::string tooth = std::to_string(options.world.tooth_stations);
  std::string out = (experiment == Experiment::kFig6a) ? ("hand-eye stations swept to " + hand_eye)
                                                       : (hand_eye + " hand-eye stations");
  out += (experiment == Experiment::kFig6b) ? (", stations per tooth point swept to " + tooth)
                                            : (", " + tooth + " stations per tooth point");
  if (options.world.tooth_tilt_max_rad < kPi) {
    out += ", flange turns up to " + FiniteText(kSixSignificant, ToDegrees(options.world.tooth_tilt_max_rad)) +
           " deg between one tooth point's stations";
  }
  return out;
}

std::string RunDescriptionJson(const std::string& experiment, std::size_t trials, std::uint64_t seed,
                               const std::string& noise, const std::string& settings) {
  const auto quoted = [](const std::string& text) {
    std::string q = "\"";
    for (const char c : text) {
      const auto u = static_cast<unsigned char>(c);
      if ((c == '"') || (c == '\\') || (u < kFirstPrintableChar)) {
        std::array<char, kEscapeBufferChars> esc{};
        (void)std::snprintf(esc.data(), esc.size(), "\\u%04x", static_cast<unsigned>(u));
        q += esc.data();
      } else {
        q += c;
      }
    }
    return q + "\"";
  };
  return "{\n  \"schema\": \"sawcal.simulate-run.v2\",\n  \"experiment\": " + quoted(experiment) +
         ",\n  \"trials\": " + std::to_string(trials) + ",\n  \"seed\": " + std::to_string(seed) +
         ",\n  \"noise\": " + quoted(noise) + ",\n  \"settings\": " + quoted(settings) + "\n}\n";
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
           r.variable + "," + FiniteText(kSixSignificant, r.value) + "," + std::to_string(r.trials) + "," +
           std::to_string(r.failures) + "," + FiniteText(kSixSignificant, r.eq17_mm.mean) + "," +
           FiniteText(kSixSignificant, r.eq17_mm.sd) + "," + FiniteText(kSixSignificant, r.tooth_error_mm.mean) + "," +
           FiniteText(kSixSignificant, r.tooth_error_mm.sd) + "," +
           FiniteText(kSixSignificant, r.normal_error_deg.mean) + "," +
           FiniteText(kSixSignificant, r.normal_error_deg.sd) + "," +
           FiniteText(kSixSignificant, r.hand_eye_rotation_deg.mean) + "," +
           FiniteText(kSixSignificant, r.hand_eye_rotation_deg.sd) + "," +
           FiniteText(kSixSignificant, r.hand_eye_translation_mm.mean) + "," +
           FiniteText(kSixSignificant, r.hand_eye_translation_mm.sd) + "," + (r.config.joint ? "joint" : "stepwise") +
           "\n";
  }
  return out;
}

namespace {

/// table1's lines: per configuration the hand–eye rotation and translation
/// error, mean (sd), and the failures.
std::string Table1Text(const ExperimentResult& result, const std::string& name, std::size_t trials) {
  std::string out = name + ": hand-eye error of base_T_tracker, mean (sd) over " + std::to_string(trials) + " trials\n";
  out += "solver       refined   rotation deg        translation mm      failures\n";
  for (const Row& r : result.rows) {
    out += Padded(HandEyeSolverName(r.config.solver), kSolverColumn) +
           Padded(r.config.refined ? "yes" : "no", kRefinedColumn) +
           FiniteText(4, r.hand_eye_rotation_deg.mean, "-", kMeanWidth) + " (" +
           FiniteText(4, r.hand_eye_rotation_deg.sd, "-", kSdWidth) + ")  " +
           FiniteText(3, r.hand_eye_translation_mm.mean, "-", kMeanWidth) + " (" +
           FiniteText(3, r.hand_eye_translation_mm.sd, "-", kSdWidth) + ")  " + std::to_string(r.failures) + "\n";
  }
  return out;
}

/// table2's cell of one row: true tooth error [eq. 17 metric] {blade normal}.
std::string Table2Cell(const Row& r) {
  return FiniteText(3, r.tooth_error_mm.mean, "-", kToothCellWidth) + " [" +
         FiniteText(3, r.eq17_mm.mean, "-", kToothCellWidth) + "] {" +
         FiniteText(2, r.normal_error_deg.mean, "-", kNormalCellWidth) + "}  ";
}

/// table2's line of one solver: the stepwise cells (closed form, refined;
/// direct, elimination within each), then the joint estimate's.
std::string Table2Line(const ExperimentResult& result, HandEyeSolver solver) {
  std::string line = Padded(HandEyeSolverName(solver), kSolverColumn);
  for (const bool refined : {false, true}) {
    for (const ToothMethod tspp : {ToothMethod::kDirect, ToothMethod::kElimination}) {
      for (const Row& r : result.rows) {
        if ((r.config.solver == solver) && !r.config.joint && (r.config.refined == refined) &&
            (r.config.tspp == tspp)) {
          line += Table2Cell(r);
        }
      }
    }
  }
  for (const Row& r : result.rows) {
    if ((r.config.solver == solver) && r.config.joint) {
      line += Table2Cell(r);
    }
  }
  return line + "\n";
}

/// table2's lines: one per solver (Table2Line).
std::string Table2Text(const ExperimentResult& result, const std::string& name, std::size_t trials) {
  std::string out = name + ": tooth-point error, mean over " + std::to_string(trials) +
                    " trials: true |p - p_true| mm [eq. 17 metric mm] {blade normal deg}\n";
  out +=
      "solver       direct                     elimination                direct, refined"
      "            elimination, refined       joint\n";
  for (const HandEyeSolver solver : kAllHandEyeSolvers) {
    out += Table2Line(result, solver);
  }
  return out;
}

/// A figure's block for one (refined, tspp): the swept variable down, in the
/// order of first appearance, solvers across, and a blank line.
std::string FigureBlock(const ExperimentResult& result, const std::string& name, std::size_t trials, bool refined,
                        ToothMethod tspp) {
  std::string out = name + ": true tooth-point error mm, mean over " + std::to_string(trials) + " trials, " +
                    ToothMethodName(tspp) + (refined ? ", refined" : ", closed form") + "\n";
  std::string header = Padded(result.rows.empty() ? std::string("value") : result.rows.front().variable, kValueColumn);
  for (const HandEyeSolver solver : kAllHandEyeSolvers) {
    header += Padded(HandEyeSolverName(solver), kFigureCellColumn);
  }
  out += header + "\n";
  std::vector<double> values;
  for (const Row& r : result.rows) {
    if (std::find(values.begin(), values.end(), r.value) == values.end()) {
      values.push_back(r.value);
    }
  }
  for (const double v : values) {
    std::string line = Padded(FiniteText(kSixSignificant, v), kValueColumn);
    for (const HandEyeSolver solver : kAllHandEyeSolvers) {
      for (const Row& r : result.rows) {
        if ((r.value == v) && (r.config.solver == solver) && (r.config.refined == refined) && (r.config.tspp == tspp)) {
          line += Padded(FiniteText(3, r.tooth_error_mm.mean, "-", kMeanWidth), kFigureCellColumn);
        }
      }
    }
    out += line + "\n";
  }
  return out + "\n";
}

}  // namespace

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
    return out + Table1Text(result, name, trials);
  }
  if (result.experiment == Experiment::kTable2) {
    return out + Table2Text(result, name, trials);
  }
  // Figures: one block per (refined, tspp), the swept variable down, solvers across.
  for (const bool refined : {false, true}) {
    for (const ToothMethod tspp : {ToothMethod::kDirect, ToothMethod::kElimination}) {
      out += FigureBlock(result, name, trials, refined, tspp);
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
    out += "blade," + FiniteText(kSixSignificant, r.scale) + "," + FiniteText(kSixSignificant, r.a_mm) + "," +
           FiniteText(kSixSignificant, r.b_mm) + "," + FiniteText(kSixSignificant, r.h_mm) + "," +
           FiniteText(kSixSignificant, r.point_sigma_mm) + "," + std::to_string(r.trials) + "," +
           std::to_string(r.failures) + "," + FiniteText(kSixSignificant, r.normal_error_deg.mean) + "," +
           FiniteText(kSixSignificant, r.normal_error_deg.sd) + "," + FiniteText(kSixSignificant, r.rms_deg) + "," +
           FiniteText(kSixSignificant, r.predicted_rms_deg) + "\n";
  }
  return out;
}

std::string BladeTable(const std::vector<BladeRow>& rows) {
  std::string out = "blade: normal error vs tooth-point error and triangle size (p2-p3 = a + b, depth h)\n";
  out += "sigma mm   a+b mm   h mm     mean deg   sd deg     rms deg    predicted rms deg\n";
  for (const BladeRow& r : rows) {
    out += FiniteText(3, r.point_sigma_mm, "-", kBladeSigmaWidth) +
           FiniteText(1, r.a_mm + r.b_mm, "-", kBladeSizeWidth) + FiniteText(1, r.h_mm, "-", kBladeDepthWidth) +
           FiniteText(3, r.normal_error_deg.mean, "-", kBladeMeanWidth) +
           FiniteText(3, r.normal_error_deg.sd, "-", kBladeSdWidth) + FiniteText(3, r.rms_deg, "-", kBladeRmsWidth) +
           FiniteText(3, r.predicted_rms_deg, "-", kBladePredictedWidth) + "\n";
  }
  return out;
}

}  // namespace sawcal::sim
