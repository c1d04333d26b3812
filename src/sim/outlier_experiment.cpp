#include "sawcal/sim/outlier_experiment.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <utility>

#include "number_text.hpp"

namespace sawcal::sim {
namespace {

/// A session counts as accepted when its largest rejected share stays within
/// this: the acceptance limit rejected_fraction's default (acceptance.hpp).
constexpr double kAcceptedRejectedFraction = 0.10;
/// The spoiling draws' seed from a session's seed s: 7919 s + 17 (7919 a prime).
constexpr unsigned kSpoilSeedFactor = 7919U;
constexpr unsigned kSpoilSeedOffset = 17U;

/// `count` distinct indices below n, in random order.
std::vector<std::size_t> DistinctIndices(std::size_t n, std::size_t count, Random& rng) {
  std::vector<std::size_t> all(n);
  for (std::size_t i = 0U; i < n; ++i) {
    all[i] = i;
  }
  for (std::size_t i = 0U; (i < count) && (i < n); ++i) {
    const std::size_t j =
        i + std::min(n - i - 1U, static_cast<std::size_t>(rng.Uniform(0.0, static_cast<double>(n - i))));
    std::swap(all[i], all[j]);
  }
  all.resize(std::min(count, n));
  return all;
}

std::size_t CountOf(double fraction, std::size_t n) {
  return std::max<std::size_t>(1U, static_cast<std::size_t>(std::lround(fraction * static_cast<double>(n))));
}

/// A length drawn from 2–5 mm, then a random direction, in that order (the
/// operands of one expression would be drawn in an order each compiler picks).
Vec3 Slip(Random& rng) {
  const double length = rng.Uniform(2.0, 5.0);
  const Vec3 direction = rng.NormalVec(1.0).normalized();
  return direction * length;
}

/// Half a turn about marker axis `axis` (0, 1, 2).
Mat3 HalfTurn(std::size_t axis) {
  Vec3 v = Vec3::Zero();
  v(static_cast<Eigen::Index>(axis)) = kPi;
  return RotationExp(v);
}

struct Tally {
  std::size_t sessions{0U};
  std::size_t failures{0U};
  std::size_t planted{0U};
  std::size_t found{0U};
  std::size_t sound{0U};
  std::size_t false_rejections{0U};
  double error2{0.0};
  double clean_error2{0.0};
  double unscreened_error2{0.0};
  double unscreened_clean_error2{0.0};  ///< the sound sessions' part matching unscreened_error2
  std::size_t unscreened_failures{0U};
  std::size_t accepted{0U};
};

double ToothError2(const CalibrationReport& r, const WorldTruth& truth) {
  double e2 = 0.0;
  for (std::size_t k = 0U; k < 3U; ++k) {
    e2 += (r.teeth[k].result.flange_p - truth.flange_p[k]).squaredNorm();
  }
  return e2;
}

std::size_t SampleCount(const Session& s) {
  std::size_t n = s.hand_eye->size() + (s.pivot ? s.pivot->size() : 0U);
  for (const std::vector<RecordedToothSample>& t : *s.teeth) {
    n += t.size();
  }
  return n;
}

/// Scores one screened report against the planted samples.
void Score(const CalibrationReport& r, const std::vector<PlantedOutlier>& planted, std::size_t samples, Tally& t) {
  t.planted += planted.size();
  t.sound += samples - planted.size();
  for (const Rejection& rej : r.outliers.rejected) {
    const bool was_planted = std::any_of(planted.begin(), planted.end(), [&rej](const PlantedOutlier& p) {
      return (p.section == rej.section) && (p.index == rej.index);
    });
    t.found += was_planted ? 1U : 0U;
    t.false_rejections += was_planted ? 0U : 1U;
  }
  const std::optional<double> f = r.outliers.MaxRejectedFraction();
  t.accepted += (f.value_or(0.0) <= kAcceptedRejectedFraction) ? 1U : 0U;
}

OutlierRow ToRow(const std::string& kind, double fraction, const Tally& t) {
  OutlierRow row;
  row.kind = kind;
  row.fraction = fraction;
  row.sessions = t.sessions;
  row.failures = t.failures;
  row.planted = t.planted;
  row.found = t.found;
  row.sound = t.sound;
  row.false_rejections = t.false_rejections;
  row.tooth_error_ratio = (t.clean_error2 > 0.0) ? std::sqrt(t.error2 / t.clean_error2) : 0.0;
  row.tooth_error_ratio_unscreened =
      (t.unscreened_clean_error2 > 0.0) ? std::sqrt(t.unscreened_error2 / t.unscreened_clean_error2) : 0.0;
  row.unscreened_failures = t.unscreened_failures;
  row.accepted = t.accepted;
  return row;
}

}  // namespace

const char* OutlierKindName(OutlierKind kind) noexcept {
  switch (kind) {
    case OutlierKind::kSwappedPairing:
      return "swapped pairing";
    case OutlierKind::kToothSlip:
      return "tooth slip 2-5 mm";
    case OutlierKind::kMarkerFlip:
      return "marker flipped 180 deg";
    default:
      return "pivot off the dimple 2-5 mm";
  }
}

std::vector<PlantedOutlier> PlantOutliers(Session& session, OutlierKind kind, double fraction, Random& rng) {
  // [impl->req~outlier.experiment~1]
  std::vector<PlantedOutlier> planted;
  if ((kind == OutlierKind::kSwappedPairing) || (kind == OutlierKind::kMarkerFlip)) {
    std::vector<HandEyeStation>& stations = *session.hand_eye;
    const std::vector<HandEyeStation> given = stations;
    for (const std::size_t i : DistinctIndices(stations.size(), CountOf(fraction, stations.size()), rng)) {
      if (kind == OutlierKind::kSwappedPairing) {
        stations[i].tracker_T_marker = given[(i + 1U) % given.size()].tracker_T_marker;
      } else {
        const std::size_t axis = std::min<std::size_t>(2U, static_cast<std::size_t>(rng.Uniform(0.0, 3.0)));
        stations[i].tracker_T_marker.linear() = given[i].tracker_T_marker.linear() * HalfTurn(axis);
      }
      planted.push_back(PlantedOutlier{SampleSection::kHandEye, i});
    }
  } else if (kind == OutlierKind::kPivotSlip) {
    std::vector<Pose>& pivot = *session.pivot;
    for (const std::size_t i : DistinctIndices(pivot.size(), CountOf(fraction, pivot.size()), rng)) {
      pivot[i].translation() += Slip(rng);
      planted.push_back(PlantedOutlier{SampleSection::kPivot, i});
    }
  } else {
    std::array<std::vector<RecordedToothSample>, 3>& teeth = *session.teeth;
    const std::size_t total = teeth[0].size() + teeth[1].size() + teeth[2].size();
    const std::size_t count = CountOf(fraction, total);
    std::array<std::size_t, 3> per{{0U, 0U, 0U}};
    for (std::size_t c = 0U; c < count; ++c) {
      ++per[c % 3U];
    }
    for (std::size_t k = 0U; k < 3U; ++k) {
      for (const std::size_t i : DistinctIndices(teeth[k].size(), per[k], rng)) {
        RecordedToothSample& s = teeth[k][i];
        const Vec3 slip = Slip(rng);
        if (s.tracker_T_probe) {
          s.tracker_T_probe->translation() += slip;
        } else {
          *s.tracker_p_tip += slip;
        }
        planted.push_back(PlantedOutlier{static_cast<SampleSection>(2U + k), i});
      }
    }
  }
  return planted;
}

namespace {

/// What a spoiled session is calibrated with and compared against.
struct Screening {
  const CalibrationOptions& screened;
  const CalibrationOptions& unscreened;
  std::size_t samples;  ///< in the sound session
  double sound_error2;  ///< the sound session's squared tooth error
};

/// Calibrates a session with planted outliers with and without the screening
/// and adds the outcome to its tally.
void ScoreSpoiled(const Session& bad, const std::vector<PlantedOutlier>& planted, const WorldTruth& truth,
                  const Screening& runs, Tally& t) {
  const InputResult<CalibrationReport> r = Calibrate(bad, runs.screened);
  const InputResult<CalibrationReport> plain = Calibrate(bad, runs.unscreened);
  if (plain) {
    t.unscreened_error2 += ToothError2(*plain, truth);
    t.unscreened_clean_error2 += runs.sound_error2;
  }
  t.unscreened_failures += plain ? 0U : 1U;
  if (!r) {
    ++t.failures;
    return;
  }
  ++t.sessions;
  Score(*r, planted, runs.samples, t);
  t.error2 += ToothError2(*r, truth);
  t.clean_error2 += runs.sound_error2;
}

}  // namespace

std::vector<OutlierRow> RunOutlierExperiment(const OutlierExperimentOptions& options) {
  // [impl->req~outlier.experiment~1]
  CalibrationOptions screened;
  screened.estimator = options.estimator;
  CalibrationOptions unscreened = screened;
  unscreened.outliers.enabled = false;
  const std::size_t kinds = sizeof(kAllOutlierKinds) / sizeof(kAllOutlierKinds[0]);
  Tally clean;
  std::vector<Tally> tallies(kinds * options.fractions.size());
  for (std::size_t i = 0U; i < options.sessions; ++i) {
    GeneratorOptions g;
    g.seed = options.seed + i;
    g.hand_eye_stations = kExperimentHandEyeStations;
    g.pivot_samples = kExperimentPivotSamples;
    g.tooth_stations = kExperimentToothStations;
    g.noise.tracker_sigma_mm = kDefaultTrackerSigmaMm;
    g.noise.tracker_sigma_rad = kDefaultTrackerSigmaRad;
    const GeneratedSession session = GenerateSession(g);
    const std::size_t samples = SampleCount(session.session);
    const InputResult<CalibrationReport> sound = Calibrate(session.session, screened);
    if (!sound) {
      // LCOV_EXCL_START the generator's sound sessions calibrate; counted should one not
      ++clean.failures;
      continue;
      // LCOV_EXCL_STOP
    }
    ++clean.sessions;
    Score(*sound, {}, samples, clean);
    const double sound_error2 = ToothError2(*sound, session.truth);
    clean.error2 += sound_error2;
    clean.clean_error2 += sound_error2;
    clean.unscreened_error2 += sound_error2;
    clean.unscreened_clean_error2 += sound_error2;
    Random rng(g.seed * kSpoilSeedFactor + kSpoilSeedOffset);
    for (std::size_t k = 0U; k < kinds; ++k) {
      for (std::size_t f = 0U; f < options.fractions.size(); ++f) {
        Session bad = session.session;
        const std::vector<PlantedOutlier> planted = PlantOutliers(bad, kAllOutlierKinds[k], options.fractions[f], rng);
        const Screening runs{screened, unscreened, samples, sound_error2};
        ScoreSpoiled(bad, planted, session.truth, runs, tallies[k * options.fractions.size() + f]);
      }
    }
  }
  std::vector<OutlierRow> rows;
  rows.push_back(ToRow("none", 0.0, clean));
  for (std::size_t k = 0U; k < kinds; ++k) {
    for (std::size_t f = 0U; f < options.fractions.size(); ++f) {
      rows.push_back(
          ToRow(OutlierKindName(kAllOutlierKinds[k]), options.fractions[f], tallies[k * options.fractions.size() + f]));
    }
  }
  return rows;
}

std::string OutlierCsv(const std::vector<OutlierRow>& rows) {
  std::string csv =
      "kind,fraction,sessions,failures,planted,found,sound,false_rejections,tooth_error_ratio,"
      "tooth_error_ratio_unscreened,unscreened_failures,accepted\n";
  for (const OutlierRow& r : rows) {
    csv += r.kind + "," + NumberText(3, r.fraction) + "," + std::to_string(r.sessions) + "," +
           std::to_string(r.failures) + "," + std::to_string(r.planted) + "," + std::to_string(r.found) + "," +
           std::to_string(r.sound) + "," + std::to_string(r.false_rejections) + "," +
           NumberText(4, r.tooth_error_ratio) + "," + NumberText(4, r.tooth_error_ratio_unscreened) + "," +
           std::to_string(r.unscreened_failures) + "," + std::to_string(r.accepted) + "\n";
  }
  return csv;
}

std::string OutlierTable(const std::vector<OutlierRow>& rows) {
  std::string t =
      "outliers: gross errors planted in seeded sessions, rejection on (alpha 0.01 over the samples tested)\n";
  t += "| kind | share | sessions (refused) | planted | found | false rejections | tooth error x sound | without "
       "rejection (refused) |\n";
  t += "|---|---|---|---|---|---|---|---|\n";
  for (const OutlierRow& r : rows) {
    const double found = (r.planted > 0U) ? static_cast<double>(r.found) / static_cast<double>(r.planted) : 0.0;
    const double false_share =
        (r.sound > 0U) ? static_cast<double>(r.false_rejections) / static_cast<double>(r.sound) : 0.0;
    t += "| " + r.kind + " | " + NumberText(0, 100.0 * r.fraction) + " %" + " | " + std::to_string(r.sessions) + " (" +
         std::to_string(r.failures) + ") | " + std::to_string(r.planted) + " | " +
         ((r.planted > 0U) ? NumberText(1, 100.0 * found) + " %" : "-") + " | " + NumberText(2, 100.0 * false_share) +
         " %" + " | " + NumberText(3, r.tooth_error_ratio) + " | " + NumberText(3, r.tooth_error_ratio_unscreened) +
         " (" + std::to_string(r.unscreened_failures) + ") |\n";
  }
  return t;
}

}  // namespace sawcal::sim
