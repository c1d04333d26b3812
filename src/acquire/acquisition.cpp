#include "sawcal/acquire/acquisition.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <tuple>
#include <utility>

#include "sawcal/io.hpp"
#include "sawcal/pivot.hpp"

namespace sawcal::acquire {
namespace {

constexpr std::size_t kInvalid = kStateCount;  // marks an invalid transition

// kTable[state][event]: the next state, or kInvalid. Rows follow State, columns Event:
// Start, Arrived, MoveRefused, SampleAccepted, SampleRejected, StationSkipped,
// HandEyeComplete, PivotComplete, ToothComplete, AllTeethComplete, Fault, Abort.
constexpr std::size_t I = kInvalid;
constexpr std::size_t kMovHe = 1U;
constexpr std::size_t kSamHe = 2U;
constexpr std::size_t kPiv = 3U;
constexpr std::size_t kMovT = 4U;
constexpr std::size_t kSamT = 5U;
constexpr std::size_t kDone = 6U;
constexpr std::size_t kFail = 7U;
constexpr std::array<std::array<std::size_t, kEventCount>, kStateCount> kTable = {{
    // Start  Arrived MoveRef Accept  Reject  Skip    HeDone  PivDone TthDone AllDone Fault   Abort
    {kMovHe, I, I, I, I, I, kPiv, I, I, I, kFail, kFail},              // Idle
    {I, kSamHe, kMovHe, I, I, I, I, I, I, I, kFail, kFail},            // MovingHandEye
    {I, I, I, kMovHe, kSamHe, kMovHe, kPiv, I, I, I, kFail, kFail},    // SamplingHandEye
    {I, I, I, kPiv, kPiv, I, I, kMovT, I, I, kFail, kFail},            // Pivot
    {I, kSamT, kMovT, I, I, I, I, I, kMovT, kDone, kFail, kFail},      // MovingTooth
    {I, I, I, kMovT, kSamT, kMovT, I, I, kMovT, kDone, kFail, kFail},  // SamplingTooth
    {I, I, I, I, I, I, I, I, I, I, I, I},                              // Done
    {I, I, I, I, I, I, I, I, I, I, I, I},                              // Failed
}};

double AngleDeg(const Pose& a, const Pose& b) { return ToDegrees(RotationAngle(a.linear().transpose() * b.linear())); }

bool Near(const Pose& a, const Pose& b, double mm, double deg) {
  return ((a.translation() - b.translation()).norm() <= mm) && (AngleDeg(a, b) <= deg);
}

/// One run of the workflow: the devices, the state machine, the session so far.
class Run {
 public:
  Run(hw::Arm& arm, hw::Tracker& tracker, hw::Operator& person, const AcquisitionOptions& options,
      const Session& resume)
      : arm_(arm), tracker_(tracker), person_(person), options_(options) {
    report_.session = resume;  // Acquire has checked its setup and recording
  }

  AcquisitionReport Execute(const StationPlan& plan) {
    const std::size_t he_done = HandEyeCount();
    if (he_done >= options_.hand_eye_stations) {
      Fire(Event::kHandEyeComplete, "resumed: " + std::to_string(he_done) + " hand-eye stations on file");
    } else {
      Fire(Event::kStart, "");
      if (!HandEye(plan.hand_eye)) {
        return Finish();
      }
    }
    if (!Pivot()) {
      return Finish();
    }
    Teeth(plan);
    return Finish();
  }

 private:
  // ------------------------------------------------------------ helpers ----
  void Say(const std::string& line) {
    if (options_.progress) {
      options_.progress(line);
    }
  }

  void Fire(Event e, const std::string& why) {
    const State before = machine_.Current();
    const bool ok = machine_.Fire(e);
    // Every event the workflow fires is valid by construction; the table test
    // checks the table itself, and this records the path taken.
    report_.transitions.push_back(std::string(StateName(before)) + " --" + EventName(e) + "--> " +
                                  StateName(machine_.Current()) + (ok ? "" : " (refused)"));
    if (!why.empty()) {
      Say(why);
    }
  }

  void Fail(const std::string& error) {
    report_.error = error;
    Fire(Event::kFault, "stopped: " + error);
  }

  void Reject(const std::string& phase, std::size_t station, const std::string& reason) {
    report_.rejections.push_back(Rejection{phase, station, reason});
    Fire(Event::kSampleRejected, "  " + phase + " station " + std::to_string(station) + ": refused: " + reason);
  }

  bool Save() {
    const std::optional<std::string> failure =
        WriteFileAtomically(options_.session_path, SerializeSession(report_.session));
    if (failure) {
      report_.write_failed = true;
      Fail(*failure);
      return false;
    }
    ++report_.writes;
    return true;
  }

  AcquisitionReport Finish() {
    report_.final_state = machine_.Current();
    return report_;
  }

  std::size_t HandEyeCount() const { return report_.session.hand_eye ? report_.session.hand_eye->size() : 0U; }

  /// A device error that ends the run (the link is gone), or nothing.
  static bool Lost(const hw::DeviceError& e) { return e.kind == hw::DeviceErrorKind::kDisconnected; }

  /// Moves to a station and waits until the arm has settled; the arrival read.
  /// Returns nothing when the station is to be skipped (refused, logged) or the
  /// run has failed (lost_ set).
  std::optional<hw::FlangeSample> MoveAndSettle(const Pose& target, const std::string& phase, std::size_t station) {
    const hw::DeviceResult<bool> moved = arm_.MoveTo(target, options_.move_timeout);
    if (!moved) {
      if (Lost(moved.error())) {
        lost_ = true;
        Fail("arm: " + moved.error().reason);
        return std::nullopt;
      }
      report_.rejections.push_back(Rejection{phase, station, "move refused: " + moved.error().reason});
      Fire(Event::kMoveRefused,
           "  " + phase + " station " + std::to_string(station) + ": move refused: " + moved.error().reason);
      return std::nullopt;
    }
    std::optional<hw::FlangeSample> previous;
    for (std::size_t i = 0U; i < options_.attempts_per_station; ++i) {
      const hw::DeviceResult<hw::ArmStatus> status = arm_.Status(options_.timeout);
      const hw::DeviceResult<hw::FlangeSample> read = arm_.ReadFlange(options_.timeout);
      if (!status || !read) {
        const hw::DeviceError& e = !status ? status.error() : read.error();
        if (Lost(e)) {
          lost_ = true;
          Fail("arm: " + e.reason);
          return std::nullopt;
        }
        continue;
      }
      if (status->state == hw::ArmState::kIdle && previous &&
          Near(previous->base_T_flange, read->base_T_flange, options_.settle_mm, options_.settle_deg)) {
        Fire(Event::kArrived, "");
        return *read;
      }
      previous = *read;
    }
    report_.rejections.push_back(Rejection{phase, station, "the arm did not settle"});
    Fire(Event::kArrived, "");
    Fire(Event::kStationSkipped, "  " + phase + " station " + std::to_string(station) + ": the arm did not settle");
    return std::nullopt;
  }

  /// The pose of `tool` in a fresh, valid frame, or the reason it is refused.
  /// Sets lost_ when the tracker is gone.
  std::optional<std::pair<hw::TrackerFrame, Pose>> ToolFrame(const std::string& tool, std::string& reason) {
    const hw::DeviceResult<hw::TrackerFrame> frame = tracker_.ReadFrame(options_.timeout);
    if (!frame) {
      if (Lost(frame.error())) {
        lost_ = true;
        Fail("tracker: " + frame.error().reason);
      }
      reason = "tracker: " + frame.error().reason;
      return std::nullopt;
    }
    if (last_frame_ && (frame->frame_number <= *last_frame_)) {
      reason = "stale frame (frame number " + std::to_string(frame->frame_number) + " already seen)";
      return std::nullopt;
    }
    last_frame_ = frame->frame_number;
    const auto it = std::find_if(frame->tools.begin(), frame->tools.end(),
                                 [&tool](const hw::ToolPose& t) { return t.name == tool; });
    if ((it == frame->tools.end()) || !it->visible) {
      reason = tool + " not visible (frame " + std::to_string(frame->frame_number) + ")";
      return std::nullopt;
    }
    const Result<Pose> valid = ValidatePose(it->tracker_T_tool.matrix());
    if (!valid) {
      reason = tool + " pose invalid: " + Describe(valid.error());
      return std::nullopt;
    }
    if (!(it->quality_mm <= options_.max_quality_mm)) {
      reason = tool + " quality " + std::to_string(it->quality_mm) + " mm above the limit " +
               std::to_string(options_.max_quality_mm) + " mm";
      return std::nullopt;
    }
    return std::make_pair(*frame, *valid);
  }

  /// Whether the frame's measurement time is within the skew of the flange read.
  bool Paired(const hw::TrackerFrame& frame, const hw::FlangeSample& flange, std::string& reason) const {
    const auto measured = frame.received - options_.tracker_latency;
    const auto skew = (measured > flange.stamp) ? (measured - flange.stamp) : (flange.stamp - measured);
    if (skew > options_.max_pair_skew) {
      const std::chrono::duration<double, std::milli> apart = skew;
      const std::chrono::duration<double, std::milli> limit = options_.max_pair_skew;
      reason = "robot and tracker readings " + std::to_string(apart.count()) + " ms apart (limit " +
               std::to_string(limit.count()) + " ms)";
      return false;
    }
    return true;
  }

  // ----------------------------------------------------------- hand–eye ----
  bool HandEye(const std::vector<Pose>& plan) {
    person_.Show(hw::Prompt{hw::Instruction::kPutProbeAway, 0U, "put the probe away: hand-eye stations"});
    if (!report_.session.hand_eye) {
      report_.session.hand_eye = std::vector<HandEyeStation>{};
    }
    std::vector<HandEyeStation>& stations = *report_.session.hand_eye;
    for (std::size_t i = 0U; i < plan.size(); ++i) {
      const bool recorded = std::any_of(stations.begin(), stations.end(), [&](const HandEyeStation& s) {
        return Near(s.base_T_flange, plan[i], 1.0, 1.0);
      });
      if (recorded) {
        continue;
      }
      const std::optional<hw::FlangeSample> arrival = MoveAndSettle(plan[i], "hand-eye", i);
      if (lost_) {
        return false;
      }
      if (!arrival) {
        continue;  // MoveRefused / StationSkipped fired; still MovingHandEye
      }
      bool taken = false;
      for (std::size_t a = 0U; (a < options_.attempts_per_station) && !taken; ++a) {
        const hw::DeviceResult<hw::FlangeSample> flange = arm_.ReadFlange(options_.timeout);
        if (!flange) {
          if (Lost(flange.error())) {
            lost_ = true;
            Fail("arm: " + flange.error().reason);
            return false;
          }
          Reject("hand-eye", i, "arm: " + flange.error().reason);
          continue;
        }
        std::string reason;
        const auto tool = ToolFrame(options_.marker_tool, reason);
        if (lost_) {
          return false;
        }
        if (!tool || !Paired(tool->first, *flange, reason)) {
          Reject("hand-eye", i, reason);
          continue;
        }
        stations.push_back(HandEyeStation{flange->base_T_flange, tool->second});
        taken = true;
        if (!Save()) {
          return false;
        }
        const std::string line = "[hand-eye " + std::to_string(stations.size()) + "/" +
                                 std::to_string(options_.hand_eye_stations) + "] station " + std::to_string(i) +
                                 " accepted (frame " + std::to_string(tool->first.frame_number) + ")";
        if (stations.size() >= options_.hand_eye_stations) {
          Fire(Event::kHandEyeComplete, line);
          return true;
        }
        Fire(Event::kSampleAccepted, line);
      }
      if (!taken) {
        Fire(Event::kStationSkipped, "  hand-eye station " + std::to_string(i) + ": skipped after " +
                                         std::to_string(options_.attempts_per_station) + " refused frames");
      }
    }
    Fail("hand-eye plan exhausted: " + std::to_string(stations.size()) + " of " +
         std::to_string(options_.hand_eye_stations) + " stations recorded");
    return false;
  }

  // -------------------------------------------------------------- pivot ----
  bool Pivot() {
    if (report_.session.pivot) {
      const Result<PivotResult> done = CalibratePivot(*report_.session.pivot);
      if (done && PivotGood(*done)) {
        tip_ = done->probe_p_tip;
        Fire(Event::kPivotComplete,
             "resumed: pivot on file (" + std::to_string(report_.session.pivot->size()) + " samples)");
        return true;
      }
    } else {
      report_.session.pivot = std::vector<Pose>{};
    }
    person_.Show(hw::Prompt{hw::Instruction::kPivot, 0U, "seat the probe in the dimple and tilt it around"});
    std::vector<Pose>& samples = *report_.session.pivot;
    for (std::size_t f = 0U; f < options_.pivot_max_frames; ++f) {
      std::string reason;
      const auto tool = ToolFrame(options_.probe_tool, reason);
      if (lost_) {
        return false;
      }
      if (!tool) {
        Reject("pivot", samples.size(), reason);
        continue;
      }
      if (!samples.empty() && (AngleDeg(samples.back(), tool->second) < options_.pivot_min_step_deg)) {
        continue;  // not a new sample: the probe has hardly turned since the last one
      }
      samples.push_back(tool->second);
      if (!Save()) {
        return false;
      }
      if ((samples.size() >= options_.pivot_min_samples) && (samples.size() % options_.pivot_check_every == 0U)) {
        const Result<PivotResult> r = CalibratePivot(samples);
        if (r && PivotGood(*r)) {
          tip_ = r->probe_p_tip;
          Fire(Event::kPivotComplete, "[pivot] " + std::to_string(samples.size()) + " samples, spread " +
                                          std::to_string(ToDegrees(r->rotation_spread_rad)) + " deg, RMS " +
                                          std::to_string(r->rms_error_mm) + " mm: done");
          return true;
        }
      }
      Fire(Event::kSampleAccepted, "");
    }
    Fail("pivot criteria not met within " + std::to_string(options_.pivot_max_frames) + " frames (" +
         std::to_string(samples.size()) + " samples)");
    return false;
  }

  bool PivotGood(const PivotResult& r) const {
    return (ToDegrees(r.rotation_spread_rad) >= options_.pivot_min_spread_deg) &&
           (r.rms_error_mm <= options_.pivot_max_rms_mm);
  }

  // -------------------------------------------------------------- teeth ----
  /// One touched point: a tooth or a point of the blade face.
  struct Point {
    hw::Instruction instruction;
    std::size_t index;   ///< the tooth (0 = p1), or the face point
    std::string phase;   ///< "tooth p2", "face point 1", "face touch 3"
    std::size_t needed;  ///< stations to record
    bool last;           ///< the last point of the session
  };

  void Teeth(const StationPlan& plan) {
    if (!report_.session.teeth) {
      report_.session.teeth = std::array<std::vector<RecordedToothSample>, 3>{};
    }
    const std::size_t face_total = options_.face_points + options_.face_touches;
    for (std::size_t k = 0U; k < 3U; ++k) {
      // The phase built in a statement of its own: gcov counted the first line of a braced
      // initialiser building it as never executed (CI of 8aac5d2), though every run passes it.
      std::string phase = "tooth p" + std::to_string(k + 1U);
      const bool last = (k == 2U) && (face_total == 0U);
      const Point point{hw::Instruction::kTouchTooth, k, std::move(phase), options_.tooth_stations, last};
      if (!Touch(point, plan.teeth[k], (*report_.session.teeth)[k])) {
        return;
      }
    }
    // [impl->req~acquire.face~1]
    for (std::size_t m = 0U; m < face_total; ++m) {
      const bool fixed = m < options_.face_points;
      const Point point{hw::Instruction::kTouchFace, m,
                        fixed ? "face point " + std::to_string(m + 1U)
                              : "face touch " + std::to_string(m - options_.face_points + 1U),
                        fixed ? options_.tooth_stations : 1U, m + 1U == face_total};
      // A point enters the session with its first station (a file never holds
      // an empty one); a resumed file may hold the first points already.
      if (!report_.session.blade_face) {
        report_.session.blade_face = BladeFace{options_.face_offset_mm, {}};
      }
      std::vector<PointStations>& points = report_.session.blade_face->points;
      if (points.size() <= m) {
        points.emplace_back();
      }
      const std::vector<Pose> none;
      if (!Touch(point, (m < plan.face.size()) ? plan.face[m] : none, points[m])) {
        if (points.back().empty()) {
          points.pop_back();
        }
        if (points.empty()) {
          report_.session.blade_face.reset();
        }
        return;
      }
    }
    person_.Show(hw::Prompt{hw::Instruction::kPutProbeAway, 0U, "done: put the probe away"});
  }

  /// A point's stations, or nothing more when they are on file (resume).
  bool Touch(const Point& point, const std::vector<Pose>& plan, std::vector<RecordedToothSample>& samples) {
    if (samples.size() >= point.needed) {
      Fire(point.last ? Event::kAllTeethComplete : Event::kToothComplete,
           "resumed: " + point.phase + " on file (" + std::to_string(samples.size()) + " stations)");
      return true;
    }
    return Tooth(point, plan, samples);
  }

  bool Tooth(const Point& point, const std::vector<Pose>& plan, std::vector<RecordedToothSample>& samples) {
    const std::string& phase = point.phase;
    for (std::size_t i = 0U; i < plan.size(); ++i) {
      const bool recorded = std::any_of(samples.begin(), samples.end(), [&](const RecordedToothSample& s) {
        return Near(s.base_T_flange, plan[i], 1.0, 1.0);
      });
      if (recorded) {
        continue;
      }
      person_.Show(hw::Prompt{hw::Instruction::kPutProbeAway, point.index, "arm moving"});
      const std::optional<hw::FlangeSample> arrival = MoveAndSettle(plan[i], phase, i);
      if (lost_) {
        return false;
      }
      if (!arrival) {
        continue;
      }
      person_.Show(hw::Prompt{point.instruction, point.index, "hold the probe tip still on " + phase});
      std::vector<Vec3> window;
      bool taken = false;
      std::string last_reason = "probe not still (RMS spread above the limit)";
      for (std::size_t f = 0U; (f < options_.tooth_max_frames) && !taken; ++f) {
        std::string reason;
        const auto tool = ToolFrame(options_.probe_tool, reason);
        if (lost_) {
          return false;
        }
        if (!tool) {
          window.clear();
          Reject(phase, i, reason);
          last_reason = reason;
          continue;
        }
        window.push_back(tool->second * tip_);
        if (window.size() > options_.still_frames) {
          window.erase(window.begin());
        }
        if (window.size() < options_.still_frames) {
          continue;
        }
        // A slow drift hides in the spread of a window; the fitted motion shows it.
        const Stillness still = MeasureStillness(window);
        const double spread = still.spread_mm;
        const Vec3 mean = still.mean;
        if ((spread > options_.still_mm) || (still.drift_mm > options_.still_drift_mm)) {
          last_reason = "probe not still: moved " + std::to_string(still.drift_mm) + " mm across " +
                        std::to_string(window.size()) + " frames (limit " + std::to_string(options_.still_drift_mm) +
                        "), RMS spread " + std::to_string(spread) + " mm (limit " + std::to_string(options_.still_mm) +
                        ")";
          continue;  // still moving: wait (refused only if it never comes to rest)
        }
        const hw::DeviceResult<hw::FlangeSample> flange = arm_.ReadFlange(options_.timeout);
        if (!flange) {
          if (Lost(flange.error())) {
            lost_ = true;
            Fail("arm: " + flange.error().reason);
            return false;
          }
          Reject(phase, i, "arm: " + flange.error().reason);
          window.clear();
          continue;
        }
        if (!Near(flange->base_T_flange, arrival->base_T_flange, options_.settle_mm, options_.settle_deg)) {
          last_reason = (point.instruction == hw::Instruction::kTouchFace)
                            ? "the arm moved while the face point was probed"
                            : "the arm moved while the tooth was probed";
          Reject(phase, i, last_reason);
          window.clear();
          continue;
        }
        if (!Paired(tool->first, *flange, reason)) {
          last_reason = reason;
          Reject(phase, i, reason);
          window.clear();
          continue;
        }
        RecordedToothSample s;
        s.base_T_flange = flange->base_T_flange;
        s.tracker_p_tip = mean;
        samples.push_back(s);
        taken = true;
        if (!Save()) {
          return false;
        }
        const std::string line = "[" + phase + " " + std::to_string(samples.size()) + "/" +
                                 std::to_string(point.needed) + "] station " + std::to_string(i) +
                                 " accepted (still within " + std::to_string(spread) + " mm)";
        if (samples.size() >= point.needed) {
          Fire(point.last ? Event::kAllTeethComplete : Event::kToothComplete, line);
          return true;
        }
        Fire(Event::kSampleAccepted, line);
      }
      if (!taken) {
        const std::string why = "no still probe within " + std::to_string(options_.tooth_max_frames) +
                                " frames (last: " + last_reason + ")";
        report_.rejections.push_back(Rejection{phase, i, why});
        std::string line = "  " + phase;
        line += " station " + std::to_string(i) + ": skipped: ";
        line += why;
        Fire(Event::kStationSkipped, line);
      }
    }
    Fail(phase + " plan exhausted: " + std::to_string(samples.size()) + " of " + std::to_string(point.needed) +
         " stations recorded");
    return false;
  }

  hw::Arm& arm_;
  hw::Tracker& tracker_;
  hw::Operator& person_;
  const AcquisitionOptions& options_;
  StateMachine machine_;
  AcquisitionReport report_;
  std::optional<std::uint32_t> last_frame_;
  Vec3 tip_{Vec3::Zero()};
  bool lost_{false};
};

/// Radical inverse of `index` in base kBase (one coordinate of a Halton
/// sequence): the digits mirrored behind the point, for spread-out prefixes.
template <std::size_t kBase>
double Halton(std::size_t index) {
  static_assert(kBase >= 2U, "a radix of at least 2");
  double f = 1.0;
  double r = 0.0;
  for (std::size_t i = index; i != 0U;) {
    const std::size_t quotient = i / kBase;
    const std::size_t digit = i - quotient * kBase;
    f /= static_cast<double>(kBase);
    r += f * static_cast<double>(digit);
    i = quotient;
  }
  return r;
}

std::vector<Pose> PlanAround(const Pose& home, std::size_t count, double max_angle, double max_offset,
                             std::size_t phase) {
  constexpr double kGolden = 2.39996322972865332;  // π (3 − √5)
  std::vector<Pose> out;
  for (std::size_t n = 0U; n < count; ++n) {
    const std::size_t i = n + phase;
    // Fibonacci sphere axis i of count.
    const double z = 1.0 - 2.0 * (static_cast<double>(n) + 0.5) / static_cast<double>(count);
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    const double phi = kGolden * static_cast<double>(i);
    const Vec3 axis(r * std::cos(phi), r * std::sin(phi), z);
    const double angle = max_angle * (0.5 + 0.5 * Halton<2U>(i + 1U));
    const Vec3 offset(max_offset * (2.0 * Halton<3U>(i + 1U) - 1.0), max_offset * (2.0 * Halton<5U>(i + 1U) - 1.0),
                      max_offset * (2.0 * Halton<7U>(i + 1U) - 1.0));
    Pose step = Pose::Identity();
    step.linear() = RotationExp(axis * angle);
    step.translation() = offset;
    out.push_back(home * step);
  }
  return out;
}

}  // namespace

const char* StateName(State s) noexcept {
  switch (s) {
    case State::kIdle:
      return "idle";
    case State::kMovingHandEye:
      return "moving-hand-eye";
    case State::kSamplingHandEye:
      return "sampling-hand-eye";
    case State::kPivot:
      return "pivot";
    case State::kMovingTooth:
      return "moving-tooth";
    case State::kSamplingTooth:
      return "sampling-tooth";
    case State::kDone:
      return "done";
    case State::kFailed:
      return "failed";
  }
  return "unknown";
}

const char* EventName(Event e) noexcept {
  switch (e) {
    case Event::kStart:
      return "start";
    case Event::kArrived:
      return "arrived";
    case Event::kMoveRefused:
      return "move-refused";
    case Event::kSampleAccepted:
      return "sample-accepted";
    case Event::kSampleRejected:
      return "sample-rejected";
    case Event::kStationSkipped:
      return "station-skipped";
    case Event::kHandEyeComplete:
      return "hand-eye-complete";
    case Event::kPivotComplete:
      return "pivot-complete";
    case Event::kToothComplete:
      return "tooth-complete";
    case Event::kAllTeethComplete:
      return "all-teeth-complete";
    case Event::kFault:
      return "fault";
    case Event::kAbort:
      return "abort";
  }
  return "unknown";
}

std::optional<State> Next(State s, Event e) noexcept {
  // [impl->req~acquire.state-machine~1]
  const auto si = static_cast<std::size_t>(s);
  const auto ei = static_cast<std::size_t>(e);
  if ((si >= kStateCount) || (ei >= kEventCount)) {
    return std::nullopt;
  }
  const std::size_t next = kTable[si][ei];
  if (next == kInvalid) {
    return std::nullopt;
  }
  return static_cast<State>(next);
}

bool StateMachine::Fire(Event e) noexcept {
  const std::optional<State> next = Next(state_, e);
  if (!next) {
    return false;
  }
  state_ = *next;
  return true;
}

Stillness MeasureStillness(const std::vector<Vec3>& window) {
  // [impl->req~acquire.stillness~1]
  Stillness out;
  const double n = static_cast<double>(window.size());
  for (const Vec3& p : window) {
    out.mean += p;
  }
  out.mean /= n;
  // Least-squares slope against the frame index centred on the window:
  // v = Σ tⱼ (pⱼ − p̄) / Σ tⱼ², tⱼ = j − (n − 1)/2.
  double sq = 0.0;
  double tt = 0.0;
  Vec3 tp = Vec3::Zero();
  for (std::size_t j = 0U; j < window.size(); ++j) {
    const Vec3 d = window[j] - out.mean;
    const double t = static_cast<double>(j) - 0.5 * (n - 1.0);
    sq += d.squaredNorm();
    tt += t * t;
    tp += t * d;
  }
  out.spread_mm = std::sqrt(sq / n);
  out.drift_mm = (tp / tt).norm() * (n - 1.0);
  return out;
}

StationPlan PlanStations(const Pose& home, const PlanOptions& options) {
  // [impl->req~acquire.workflow~1]
  StationPlan plan;
  plan.hand_eye =
      PlanAround(home, options.hand_eye_stations, options.hand_eye_max_angle_rad, options.hand_eye_max_offset_mm, 0U);
  for (std::size_t k = 0U; k < 3U; ++k) {
    plan.teeth[k] = PlanAround(home, options.tooth_stations, options.tooth_max_angle_rad, options.tooth_max_offset_mm,
                               7U * (k + 1U));
  }
  for (std::size_t m = 0U; m < options.face_points + options.face_touches; ++m) {
    const std::size_t count = (m < options.face_points) ? options.tooth_stations : options.touch_stations;
    plan.face.push_back(
        PlanAround(home, count, options.tooth_max_angle_rad, options.tooth_max_offset_mm, 7U * (m + 4U)));
  }
  return plan;
}

Recording RecordingOf(const hw::Arm& arm, const hw::Tracker& tracker, const AcquisitionOptions& options) {
  // [impl->req~acquire.recording~1]
  const hw::DeviceIdentity t = tracker.Identity();
  const hw::DeviceIdentity a = arm.Identity();
  return Recording{t.model, t.serial, a.model, a.serial, options.marker_tool, options.probe_tool, std::string()};
}

std::string RecordingIdOf(const Recording& recording, std::uint64_t nonce) {
  // [impl->req~session.one-recording~1]
  constexpr std::uint64_t kOffset = 14695981039346656037ULL;
  constexpr std::uint64_t kPrime = 1099511628211ULL;
  std::uint64_t h = kOffset;
  const auto mix = [&h](unsigned char byte) {
    h ^= byte;
    h *= kPrime;
  };
  for (const std::string* field : {&recording.tracker_model, &recording.tracker_serial, &recording.arm_model,
                                   &recording.arm_serial, &recording.marker_tool, &recording.probe_tool}) {
    for (const char c : *field) {
      mix(static_cast<unsigned char>(c));
    }
    mix(0x1FU);  // unit separator: ("ab","c") and ("a","bc") differ
  }
  for (std::size_t b = 0U; b < 8U; ++b) {
    mix(static_cast<unsigned char>((nonce >> (8U * b)) & 0xFFU));
  }
  constexpr std::size_t kDigits = 16U;
  std::string id(kDigits, '0');
  for (std::size_t d = 0U; d < kDigits; ++d) {
    id[kDigits - 1U - d] = "0123456789abcdef"[(h >> (4U * d)) & 0xFU];
  }
  return id;
}

std::optional<InputError> CheckResume(const Session& resume, const Recording& current) {
  // [impl->req~acquire.recording~1]
  bool samples = (resume.hand_eye && !resume.hand_eye->empty()) || (resume.pivot && !resume.pivot->empty());
  if (resume.teeth) {
    for (const std::vector<RecordedToothSample>& t : *resume.teeth) {
      samples = samples || !t.empty();
    }
  }
  samples = samples || !resume.extra_teeth.empty() || resume.blade_face.has_value();
  if (!samples && !resume.recording) {
    return std::nullopt;  // nothing recorded yet
  }
  const std::string fresh = " (start a new session file, or connect what it was recorded with)";
  if (resume.setup != HandEyeSetup::kEyeToHand) {
    return InputError{"setup", std::string("the session on file is '") + HandEyeSetupName(resume.setup) +
                                   "'; acquire records 'eye-to-hand' sessions" + fresh};
  }
  if (!resume.recording) {
    return InputError{"recording",
                      "missing: the session on file does not say what it was recorded with, so it "
                      "cannot be resumed" +
                          fresh};
  }
  const Recording& r = *resume.recording;
  const std::array<std::tuple<const char*, const std::string*, const std::string*>, 6> fields = {
      std::tuple<const char*, const std::string*, const std::string*>{"recording.tracker.model", &r.tracker_model,
                                                                      &current.tracker_model},
      {"recording.tracker.serial", &r.tracker_serial, &current.tracker_serial},
      {"recording.arm.model", &r.arm_model, &current.arm_model},
      {"recording.arm.serial", &r.arm_serial, &current.arm_serial},
      {"recording.marker_tool", &r.marker_tool, &current.marker_tool},
      {"recording.probe_tool", &r.probe_tool, &current.probe_tool}};
  for (const auto& [path, on_file, now] : fields) {
    if (*on_file != *now) {
      return InputError{path, "on file '" + *on_file + "', now '" + *now +
                                  "': the session belongs to another "
                                  "recording" +
                                  fresh};
    }
  }
  return std::nullopt;
}

AcquisitionReport Acquire(hw::Arm& arm, hw::Tracker& tracker, hw::Operator& person, const StationPlan& plan,
                          const AcquisitionOptions& options, const Session& resume) {
  // [impl->req~acquire.workflow~1] [impl->req~acquire.recording~1]
  const Recording current = RecordingOf(arm, tracker, options);
  const std::optional<InputError> refused = CheckResume(resume, current);
  if (refused) {
    AcquisitionReport report;
    report.final_state = State::kFailed;
    report.error = refused->path + ": " + refused->reason;
    report.resume_refused = refused;
    report.session = resume;
    return report;
  }
  Session start = resume;
  start.recording = current;
  // Resuming continues the recording on file (a file written before sessions
  // carried an id stays untagged, so old and new samples agree); a new one gets
  // its own id.
  start.recording->id = resume.recording ? resume.recording->id : RecordingIdOf(current, options.recording_nonce);
  Run run(arm, tracker, person, options, start);
  return run.Execute(plan);
}

}  // namespace sawcal::acquire
