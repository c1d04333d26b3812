#include "sawcal/sim/session_generator.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <utility>

#include <nlohmann/json.hpp>

namespace sawcal {
namespace sim {
namespace {

constexpr double kTwoPi = 2.0 * kPi;

nlohmann::json PoseJson(const Pose& pose) {
  nlohmann::json rows = nlohmann::json::array();
  for (Eigen::Index i = 0; i < 4; ++i) {
    rows.push_back({pose.matrix()(i, 0), pose.matrix()(i, 1), pose.matrix()(i, 2), pose.matrix()(i, 3)});
  }
  return rows;
}

nlohmann::json PointJson(const Vec3& p) { return {p.x(), p.y(), p.z()}; }

}  // namespace

double Random::Unit() {
  // 53 random bits → [0, 1).
  return static_cast<double>(engine_() >> 11U) * (1.0 / 9007199254740992.0);
}

double Random::Uniform(double lo, double hi) { return lo + (hi - lo) * Unit(); }

double Random::Normal() {
  if (has_spare_) {
    has_spare_ = false;
    return spare_;
  }
  const double u1 = 1.0 - Unit();  // in (0, 1]: log(u1) is finite
  const double u2 = Unit();
  const double radius = std::sqrt(-2.0 * std::log(u1));
  spare_ = radius * std::sin(kTwoPi * u2);
  has_spare_ = true;
  return radius * std::cos(kTwoPi * u2);
}

Mat3 Random::RandomRotation() {
  // Each draw in its own statement: the order of evaluation of function
  // arguments is unspecified (GCC and Clang differ), and the stream must not be.
  const double w = Normal();
  const double x = Normal();
  const double y = Normal();
  const double z = Normal();
  Eigen::Quaterniond q(w, x, y, z);
  q.normalize();
  return q.toRotationMatrix();
}

Mat3 Random::RandomTilt(double max_angle) {
  const Vec3 axis = NormalVec(1.0).normalized();
  const double angle = Uniform(0.0, max_angle);
  return RotationExp(axis * angle);
}

Vec3 Random::NormalVec(double sigma) {
  const double x = Normal();
  const double y = Normal();
  const double z = Normal();
  return Vec3(x, y, z) * sigma;
}

Vec3 Random::UniformVec(const Vec3& lo, const Vec3& hi) {
  const double x = Uniform(lo.x(), hi.x());
  const double y = Uniform(lo.y(), hi.y());
  const double z = Uniform(lo.z(), hi.z());
  return Vec3(x, y, z);
}

Mat3 RotationWithZ(const Vec3& z, double roll) {
  const Vec3 helper = (std::abs(z.x()) < 0.9) ? Vec3::UnitX() : Vec3::UnitY();
  const Vec3 x0 = (helper - z * z.dot(helper)).normalized();
  const Vec3 y0 = z.cross(x0);
  Mat3 r;
  r.col(0) = std::cos(roll) * x0 + std::sin(roll) * y0;
  r.col(1) = z.cross(r.col(0));
  r.col(2) = z;
  return r;
}

void DrawArmWorld(Random& rng, WorldTruth& truth) {
  // One draw per statement (see Random::RandomRotation).
  const Vec3 tracker_position = rng.UniformVec(Vec3(1500.0, -400.0, 700.0), Vec3(2100.0, 400.0, 1300.0));
  const Vec3 aim = (Vec3(300.0, 0.0, 400.0) - tracker_position).normalized();
  const Mat3 aim_tilt = rng.RandomTilt(ToRadians(10.0));
  const double roll = rng.Uniform(0.0, kTwoPi);
  truth.base_T_tracker = MakePose(RotationWithZ(aim_tilt * aim, roll), tracker_position);
  const Mat3 marker_tilt = rng.RandomTilt(ToRadians(30.0));
  truth.flange_T_marker = MakePose(marker_tilt, rng.UniformVec(Vec3(-40.0, -40.0, 40.0), Vec3(40.0, 40.0, 100.0)));
  DrawProbeAndSaw(rng, truth);
}

void DrawProbeAndSaw(Random& rng, WorldTruth& truth) {
  truth.probe_p_tip = rng.UniformVec(Vec3(-5.0, -5.0, 120.0), Vec3(5.0, 5.0, 180.0));
  const double a = rng.Uniform(2.0, 5.0);
  const double b = rng.Uniform(2.0, 5.0);
  const double h = rng.Uniform(2.0, 4.0);
  const Mat3 saw_rotation = rng.RandomRotation();
  truth.flange_T_saw = MakePose(saw_rotation, rng.UniformVec(Vec3(-30.0, -30.0, 150.0), Vec3(30.0, 30.0, 250.0)));
  truth.flange_p[0] = truth.flange_T_saw * Vec3(0.0, 0.0, 0.0);
  truth.flange_p[1] = truth.flange_T_saw * Vec3(a, 0.0, -h);
  truth.flange_p[2] = truth.flange_T_saw * Vec3(-b, 0.0, -h);
}

Pose Perturb(const Pose& pose, double sigma_rad, double sigma_mm, Random& rng) {
  const Vec3 omega = rng.NormalVec(sigma_rad);
  const Vec3 eps = rng.NormalVec(sigma_mm);
  return pose * MakePose(RotationExp(omega), eps);
}

Vec3 FaceMarkInSaw(double phase, std::size_t i, std::size_t count, double dx, double dz, double offset_mm) {
  const double step = kTwoPi / static_cast<double>(std::max<std::size_t>(count, 1U));
  const double angle = phase + (step * static_cast<double>(i));
  return Vec3((10.0 * std::cos(angle)) + dx, offset_mm, (32.5 + (10.0 * std::sin(angle))) + dz);
}

// NOLINTNEXTLINE(readability-function-size,readability-function-cognitive-complexity) DEV-008: not yet split
GeneratedSession GenerateSession(const GeneratorOptions& options) {
  // [impl->req~sim.session-generator~1]
  Random rng(options.seed);
  const NoiseModel& noise = options.noise;
  WorldTruth truth;
  // Tracker 1.6–2.2 m from the base, above the workspace.
  // One draw per statement (see Random::RandomRotation).
  const Vec3 tracker_dir = rng.UniformVec(Vec3(0.6, -0.5, 0.2), Vec3(1.0, 0.5, 0.6)).normalized();
  const double tracker_distance = rng.Uniform(1600.0, 2200.0);
  const Mat3 tracker_rotation = rng.RandomRotation();
  truth.base_T_tracker = MakePose(tracker_rotation, tracker_dir * tracker_distance);
  const Mat3 marker_rotation = rng.RandomRotation();
  truth.flange_T_marker = MakePose(marker_rotation, rng.UniformVec(Vec3(-40.0, -40.0, 60.0), Vec3(40.0, 40.0, 100.0)));
  DrawProbeAndSaw(rng, truth);

  const Pose tracker_T_base = truth.base_T_tracker.inverse(Eigen::Isometry);
  // Tool pointing down (flange z along −base z), then tilted.
  const Mat3 nominal = Eigen::AngleAxisd(kPi, Vec3::UnitX()).toRotationMatrix();
  const auto station = [&]() {
    const Vec3 centre(500.0, 0.0, 400.0);
    const Vec3 offset = rng.UniformVec(Vec3::Constant(-150.0), Vec3::Constant(150.0));
    const Mat3 tilt = rng.RandomTilt(options.station_tilt_rad);
    return MakePose(nominal * tilt, centre + offset);
  };

  GeneratedSession out;
  std::vector<HandEyeStation> hand_eye;
  for (std::size_t i = 0U; i < options.hand_eye_stations; ++i) {
    const Pose base_T_flange = station();
    HandEyeStation s;
    s.tracker_T_marker = Perturb(tracker_T_base * base_T_flange * truth.flange_T_marker, noise.tracker_sigma_rad,
                                 noise.tracker_sigma_mm, rng);
    s.base_T_flange = Perturb(base_T_flange, noise.robot_sigma_rad, noise.robot_sigma_mm, rng);
    hand_eye.push_back(s);
  }
  out.session.hand_eye = hand_eye;

  truth.tracker_p_pivot = rng.UniformVec(Vec3(-200.0, -200.0, -1600.0), Vec3(200.0, 200.0, -1200.0));
  const Mat3 probe_nominal = rng.RandomRotation();
  if (options.include_pivot) {
    std::vector<Pose> pivot;
    for (std::size_t i = 0U; i < options.pivot_samples; ++i) {
      const Mat3 r = probe_nominal * rng.RandomTilt(options.pivot_tilt_rad);
      const Pose tracker_T_probe = MakePose(r, truth.tracker_p_pivot - r * truth.probe_p_tip);
      pivot.push_back(Perturb(tracker_T_probe, noise.tracker_sigma_rad, noise.tracker_sigma_mm, rng));
    }
    out.session.pivot = pivot;
  } else {
    out.session.probe_tip = truth.probe_p_tip;
  }

  // The stations of one touched point (flange frame), every tooth and face
  // point alike.
  const auto touches = [&](const Vec3& flange_p, std::size_t stations) {
    PointStations samples;
    for (std::size_t n = 0U; n < stations; ++n) {
      const Pose base_T_flange = station();
      const Vec3 tracker_p = tracker_T_base * (base_T_flange * flange_p);
      const Mat3 r = probe_nominal * rng.RandomTilt(options.pivot_tilt_rad);
      const Pose tracker_T_probe =
          Perturb(MakePose(r, tracker_p - r * truth.probe_p_tip), noise.tracker_sigma_rad, noise.tracker_sigma_mm, rng);
      RecordedToothSample s;
      s.base_T_flange = Perturb(base_T_flange, noise.robot_sigma_rad, noise.robot_sigma_mm, rng);
      if (options.tooth_tip_in_tracker) {
        s.tracker_p_tip = tracker_T_probe * truth.probe_p_tip;
      } else {
        s.tracker_T_probe = tracker_T_probe;
      }
      samples.push_back(s);
    }
    return samples;
  };

  std::array<std::vector<RecordedToothSample>, 3> teeth;
  for (std::size_t k = 0U; k < 3U; ++k) {
    teeth[k] = touches(truth.flange_p[k], options.tooth_stations);
  }
  out.session.teeth = teeth;

  // The extra points, drawn after everything above (see the header comment).
  // a, b and h of DrawProbeAndSaw, from p2 = (a, 0, −h) and p3 = (−b, 0, −h).
  const Pose saw_T_flange = truth.flange_T_saw.inverse(Eigen::Isometry);
  const Vec3 saw_p2 = saw_T_flange * truth.flange_p[1];
  const Vec3 saw_p3 = saw_T_flange * truth.flange_p[2];
  const double a = saw_p2.x();
  const double b = -saw_p3.x();
  const double h = -saw_p2.z();
  for (std::size_t i = 0U; i < options.extra_teeth; ++i) {
    const double x = rng.Uniform(-b - 3.0, a + 3.0);
    const double z = rng.Uniform(-h - 1.0, 0.0);
    const Vec3 flange_p = truth.flange_T_saw * Vec3(x, 0.0, z);
    truth.extra_teeth_p.push_back(flange_p);
    out.session.extra_teeth.push_back(touches(flange_p, options.tooth_stations));
  }
  truth.face_offset_mm = options.face_offset_mm;
  if (options.face_points > 0U) {
    BladeFace face;
    if (options.write_face_offset) {
      face.offset_mm = options.face_offset_mm;
    }
    // Fixed points (several stations) are marks the user places spread out: on
    // a ring of radius 10 mm about (0, 32.5) at equal angles from a random
    // phase, each moved up to 2 mm along x and z. Single touches land anywhere.
    const bool fixed = options.face_stations > 1U;
    const double phase = fixed ? rng.Uniform(0.0, kTwoPi) : 0.0;
    for (std::size_t i = 0U; i < options.face_points; ++i) {
      const double x = fixed ? rng.Uniform(-2.0, 2.0) : rng.Uniform(-12.0, 12.0);
      const double z = fixed ? rng.Uniform(-2.0, 2.0) : rng.Uniform(20.0, 45.0);
      const Vec3 in_saw = fixed ? FaceMarkInSaw(phase, i, options.face_points, x, z, options.face_offset_mm)
                                : Vec3(x, options.face_offset_mm, z);
      const Vec3 flange_p = truth.flange_T_saw * in_saw;
      truth.face_p.push_back(flange_p);
      face.points.push_back(touches(flange_p, options.face_stations));
    }
    out.session.blade_face = std::move(face);
  }
  out.truth = truth;
  return out;
}

std::string TruthToJson(const WorldTruth& truth, const GeneratorOptions& options) {
  nlohmann::json root = nlohmann::json::object();
  root["schema"] = kTruthSchema;
  root["units"] = "mm";
  root["seed"] = options.seed;
  nlohmann::json noise = nlohmann::json::object();
  noise["tracker_sigma_deg"] = ToDegrees(options.noise.tracker_sigma_rad);
  noise["tracker_sigma_mm"] = options.noise.tracker_sigma_mm;
  noise["robot_sigma_deg"] = ToDegrees(options.noise.robot_sigma_rad);
  noise["robot_sigma_mm"] = options.noise.robot_sigma_mm;
  root["noise"] = noise;
  root["base_T_tracker"] = PoseJson(truth.base_T_tracker);
  root["flange_T_marker"] = PoseJson(truth.flange_T_marker);
  root["probe_tip"] = PointJson(truth.probe_p_tip);
  root["tracker_p_pivot"] = PointJson(truth.tracker_p_pivot);
  root["teeth"] = {{"p1", {{"flange_p", PointJson(truth.flange_p[0])}}},
                   {"p2", {{"flange_p", PointJson(truth.flange_p[1])}}},
                   {"p3", {{"flange_p", PointJson(truth.flange_p[2])}}}};
  root["flange_T_saw"] = PoseJson(truth.flange_T_saw);
  // Only when present, so that documents without them are unchanged.
  if (!truth.extra_teeth_p.empty()) {
    nlohmann::json extra = nlohmann::json::array();
    for (const Vec3& p : truth.extra_teeth_p) {
      extra.push_back(PointJson(p));
    }
    root["extra_teeth"] = extra;
  }
  if (!truth.face_p.empty()) {
    nlohmann::json points = nlohmann::json::array();
    for (const Vec3& p : truth.face_p) {
      points.push_back(PointJson(p));
    }
    root["blade_face"] = {{"offset_mm", truth.face_offset_mm}, {"points", points}};
  }
  return root.dump(2) + "\n";
}

}  // namespace sim
}  // namespace sawcal
