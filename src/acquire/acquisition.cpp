#include "sawcal/acquire/acquisition.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <tuple>
#include <utility>

#include "sawcal/pivot.hpp"

namespace sawcal::acquire {
namespace {

// ------------------------------------------------------------ constants ----

/// A recording id's separator after each field: the ASCII unit separator.
constexpr unsigned char kFieldSeparator = 0x1FU;
/// Bytes of the nonce mixed into a recording id (a std::uint64_t).
constexpr std::size_t kNonceBytes = 8U;
/// Bits in a byte, and the mask of a byte's bits.
constexpr std::size_t kBitsPerByte = 8U;
constexpr unsigned kByteMask = 0xFFU;
/// The mask of a hexadecimal digit's bits.
constexpr unsigned kHexDigitMask = 0xFU;

// ----------------------------------------------------- transition table ----

constexpr std::size_t kInvalid = kStateCount;  // marks an invalid transition

struct Transition {
  State from;
  Event on;
  State to;
};

/// Every valid transition but kFault and kAbort, which lead from every state
/// that is not terminal to kFailed (BuildTable adds them).
constexpr std::array<Transition, 22> kTransitions = {{
    {State::kIdle, Event::kStart, State::kMovingHandEye},
    {State::kIdle, Event::kHandEyeComplete, State::kPivot},  // resumed past the hand–eye stations
    {State::kMovingHandEye, Event::kArrived, State::kSamplingHandEye},
    {State::kMovingHandEye, Event::kMoveRefused, State::kMovingHandEye},
    {State::kMovingHandEye, Event::kStationSkipped, State::kMovingHandEye},  // the arm did not settle
    {State::kSamplingHandEye, Event::kSampleAccepted, State::kMovingHandEye},
    {State::kSamplingHandEye, Event::kSampleRejected, State::kSamplingHandEye},
    {State::kSamplingHandEye, Event::kStationSkipped, State::kMovingHandEye},
    {State::kSamplingHandEye, Event::kHandEyeComplete, State::kPivot},
    {State::kPivot, Event::kSampleAccepted, State::kPivot},
    {State::kPivot, Event::kSampleRejected, State::kPivot},
    {State::kPivot, Event::kPivotComplete, State::kMovingTooth},
    {State::kMovingTooth, Event::kArrived, State::kSamplingTooth},
    {State::kMovingTooth, Event::kMoveRefused, State::kMovingTooth},
    {State::kMovingTooth, Event::kStationSkipped, State::kMovingTooth},  // the arm did not settle
    {State::kMovingTooth, Event::kToothComplete, State::kMovingTooth},   // resumed past a point
    {State::kMovingTooth, Event::kAllTeethComplete, State::kDone},       // resumed past the last point
    {State::kSamplingTooth, Event::kSampleAccepted, State::kMovingTooth},
    {State::kSamplingTooth, Event::kSampleRejected, State::kSamplingTooth},
    {State::kSamplingTooth, Event::kStationSkipped, State::kMovingTooth},
    {State::kSamplingTooth, Event::kToothComplete, State::kMovingTooth},
    {State::kSamplingTooth, Event::kAllTeethComplete, State::kDone},
}};

constexpr std::size_t Index(State s) noexcept { return static_cast<std::size_t>(s); }
constexpr std::size_t Index(Event e) noexcept { return static_cast<std::size_t>(e); }

/// kTable.next[state][event]: the next state's index, or kInvalid; and what
/// the compile-time checks below need to know of how it was built.
struct Table {
  std::array<std::array<std::size_t, kEventCount>, kStateCount> next{};
  bool each_pair_once{true};  ///< no state × event pair was set twice
  bool terminal_rows_empty{true};
  std::size_t valid{0U};
};

constexpr Table BuildTable() noexcept {
  Table t;
  for (std::size_t s = 0U; s < kStateCount; ++s) {
    for (std::size_t e = 0U; e < kEventCount; ++e) {
      t.next[s][e] = kInvalid;
    }
  }
  const auto set = [&t](State from, Event on, State to) {
    std::size_t& cell = t.next[Index(from)][Index(on)];
    t.each_pair_once = t.each_pair_once && (cell == kInvalid);
    t.terminal_rows_empty = t.terminal_rows_empty && !IsTerminal(from);
    cell = Index(to);
    ++t.valid;
  };
  for (const Transition& tr : kTransitions) {
    set(tr.from, tr.on, tr.to);
  }
  for (std::size_t s = 0U; s < kStateCount; ++s) {
    const auto state = static_cast<State>(s);
    if (!IsTerminal(state)) {
      set(state, Event::kFault, State::kFailed);
      set(state, Event::kAbort, State::kFailed);
    }
  }
  return t;
}

constexpr Table kTable = BuildTable();

/// Whether every state can reach done: reachability by repeated relaxation
/// (kStateCount rounds suffice).
constexpr bool EveryStateReachesDone(const Table& t) noexcept {
  std::array<bool, kStateCount> reaches{};
  reaches[Index(State::kDone)] = true;
  for (std::size_t round = 0U; round < kStateCount; ++round) {
    for (std::size_t s = 0U; s < kStateCount; ++s) {
      for (std::size_t e = 0U; e < kEventCount; ++e) {
        const std::size_t n = t.next[s][e];
        reaches[s] = reaches[s] || ((n != kInvalid) && reaches[n]);
      }
    }
  }
  bool all = true;
  for (std::size_t s = 0U; s < kStateCount; ++s) {
    all = all && (reaches[s] || (static_cast<State>(s) == State::kFailed));
  }
  return all;
}

static_assert(kTable.each_pair_once, "a state x event pair is listed twice");
static_assert(kTable.terminal_rows_empty, "done and failed are terminal: no transition leaves them");
static_assert(kTable.valid == kTransitions.size() + 2U * (kStateCount - 2U), "fault and abort from every live state");
static_assert(EveryStateReachesDone(kTable), "every state but failed can reach done");

// -------------------------------------------------------------- helpers ----

double AngleDeg(const Pose& a, const Pose& b) { return ToDegrees(RotationAngle(a.linear().transpose() * b.linear())); }

bool Near(const Pose& a, const Pose& b, double mm, double deg) {
  return ((a.translation() - b.translation()).norm() <= mm) && (AngleDeg(a, b) <= deg);
}

/// The phases every acquisition has before the blade face's points: hand–eye, pivot, teeth p1–p3.
constexpr std::size_t kPhasesBeforeFace = 5U;

/// A planned station counts as recorded when a sample on file was taken within
/// 1 mm and 1° of it (resume).
constexpr double kRecordedMm = 1.0;
constexpr double kRecordedDeg = 1.0;

template <typename Sample>
bool Recorded(const std::vector<Sample>& samples, const Pose& station) {
  return std::any_of(samples.begin(), samples.end(),
                     [&station](const Sample& s) { return Near(s.base_T_flange, station, kRecordedMm, kRecordedDeg); });
}

/// A phase of planned stations: its name in logs ("hand-eye", "tooth p2",
/// "face touch 3"), how many stations it needs, the event that completes it,
/// and the operator's prompts before each move and after each arrival (the
/// hand–eye phase prompts once, before its first station).
struct Phase {
  std::string name;
  std::size_t needed{0U};
  Event complete{Event::kToothComplete};
  std::optional<hw::Prompt> moving;
  std::optional<hw::Prompt> sampling;
};

/// What sampling at one station came to: a sample taken (recorded by the
/// sampler) with the detail its accept line shows, or none with the reason the
/// station is skipped.
struct Sampled {
  bool taken{false};
  std::string detail;
};

/// One run of the workflow: the devices, the session store, the state machine
/// and the session so far. The machine's state is the run's one record of how
/// it stands: whatever ends the run (a lost device, an exhausted plan, unmet
/// pivot criteria, a session the sink refuses, an event the table refuses)
/// leaves the machine in kFailed, and every phase stops there.
class Run {
 public:
  Run(hw::Arm& arm, hw::Tracker& tracker, hw::Operator& person, SessionSink& sink, const AcquisitionOptions& options,
      const Session& resume)
      : arm_(arm), tracker_(tracker), person_(person), sink_(sink), options_(options) {
    report_.session = resume;  // Acquire has checked its setup and recording
  }

  AcquisitionReport Execute(const StationPlan& plan) {
    const std::size_t he_done = report_.session.hand_eye ? report_.session.hand_eye->size() : 0U;
    if (he_done >= options_.hand_eye_stations) {
      Fire(Event::kHandEyeComplete, "resumed: " + std::to_string(he_done) + " hand-eye stations on file");
      PhaseDone("hand-eye", "resumed: " + std::to_string(he_done) + " stations on file");
    } else {
      Fire(Event::kStart, "");
      HandEye(plan.hand_eye);
    }
    if (!Failed()) {
      Pivot();
    }
    if (!Failed()) {
      Teeth(plan);
    }
    report_.final_state = machine_.Current();
    return report_;
  }

 private:
  // ------------------------------------------------------------ helpers ----
  [[nodiscard]] bool Failed() const noexcept { return machine_.Current() == State::kFailed; }

  void Say(const std::string& line) {
    if (options_.progress) {
      options_.progress(line);
    }
  }

  /// Fires `e` through the machine and logs the transition; an event the table
  /// refuses has put the machine in kFailed, and the run ends with the reason.
  void Fire(Event e, const std::string& why) {
    const State before = machine_.Current();
    const bool ok = machine_.Fire(e);
    std::string transition =
        std::string(StateName(before)) + " --" + EventName(e) + "--> " + StateName(machine_.Current());
    if (!ok) {  // LCOV_EXCL_START unreachable: every event is fired where the table allows it
      transition += " (refused)";
      if (!report_.error) {  // the first failure is the one reported
        report_.error = AcquisitionError{AcquisitionErrorKind::kInvalidTransition, std::string(),
                                         std::string("internal error: event '") + EventName(e) +
                                             "' is not valid in state '" + StateName(before) + "'"};
      }
    }  // LCOV_EXCL_STOP
    report_.transitions.push_back(std::move(transition));
    if (!why.empty()) {
      Say(why);
    }
  }

  void Fail(AcquisitionErrorKind kind, const std::string& reason) {
    report_.error = AcquisitionError{kind, std::string(), reason};
    Fire(Event::kFault, "stopped: " + reason);
  }

  /// Tells the operator that the next phase, `name`, has ended, with what it recorded.
  void PhaseDone(const std::string& name, const std::string& detail) {
    // [impl->req~acquire.phase-progress~1]
    ++phases_done_;
    const std::size_t phases = kPhasesBeforeFace + options_.face_points + options_.face_touches;
    person_.Progress(hw::PhaseProgress{phases_done_, phases, name, detail});
  }

  /// Whether the operator has asked to stop; if so the run has failed (kStopped).
  bool StopAsked() {
    if (!person_.StopRequested()) {
      return false;
    }
    report_.error = AcquisitionError{AcquisitionErrorKind::kStopped, std::string(), "stopped by the operator"};
    Fire(Event::kAbort, "stopped by the operator");
    return true;
  }

  /// Whether a device error ends the run (the link is gone); if so the run has failed.
  bool Lost(const char* device, const hw::DeviceError& e) {
    if (e.kind != hw::DeviceErrorKind::kDisconnected) {
      return false;
    }
    Fail(AcquisitionErrorKind::kDeviceLost, std::string(device) + ": " + e.reason);
    return true;
  }

  /// The start of a log line about a station: "  tooth p2 station 3: ".
  static std::string StationLine(const std::string& phase, std::size_t station) {
    return "  " + phase + " station " + std::to_string(station) + ": ";
  }

  void Reject(const std::string& phase, std::size_t station, const std::string& reason) {
    report_.rejections.push_back(Rejection{phase, station, reason});
    Fire(Event::kSampleRejected, StationLine(phase, station) + "refused: " + reason);
  }

  /// Stores the session so far; a refusal ends the run.
  bool Store() {
    const InputResult<void> stored = sink_.Store(report_.session);
    if (!stored) {
      Fail(AcquisitionErrorKind::kSessionUnwritable, stored.error().reason);
      return false;
    }
    ++report_.writes;
    return true;
  }

  /// Moves to a station and waits until the arm has settled; the arrival read.
  /// Returns nothing when the station is to be skipped (refused or not
  /// settled, logged) or the run has failed.
  std::optional<hw::FlangeSample> MoveAndSettle(const Pose& target, const std::string& phase, std::size_t station) {
    const hw::DeviceResult<void> moved = arm_.MoveTo(target, options_.move_timeout);
    if (!moved) {
      if (!Lost("arm", moved.error())) {
        report_.rejections.push_back(Rejection{phase, station, "move refused: " + moved.error().reason});
        Fire(Event::kMoveRefused, StationLine(phase, station) + "move refused: " + moved.error().reason);
      }
      return std::nullopt;
    }
    std::optional<hw::FlangeSample> previous;
    for (std::size_t i = 0U; i < options_.attempts_per_station; ++i) {
      const hw::DeviceResult<hw::ArmStatus> status = arm_.Status(options_.timeout);
      const hw::DeviceResult<hw::FlangeSample> read = arm_.ReadFlange(options_.timeout);
      if (!status || !read) {
        if (Lost("arm", !status ? status.error() : read.error())) {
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
    Fire(Event::kStationSkipped, StationLine(phase, station) + "the arm did not settle");
    return std::nullopt;
  }

  /// The arrival at station i of `phase`: moved to `target` and settled, or
  /// (hand-guided) the new still pose the operator moved the arm to.
  template <typename Sample>
  std::optional<hw::FlangeSample> Arrive(const Phase& phase, const Pose& target, std::size_t i,
                                         const std::vector<Sample>& samples) {
    // [impl->req~acquire.hand-guided~1]
    if (options_.hand_guided) {
      return WaitForNewPose(phase, i, samples);
    }
    if (phase.moving) {
      person_.Show(*phase.moving);
    }
    return MoveAndSettle(target, phase.name, i);
  }

  /// Why `pose` is too near a station of the phase on record (the first one it
  /// is too near), or empty when it is new.
  template <typename Sample>
  std::string TooNear(const Pose& pose, const std::vector<Sample>& samples) const {
    for (std::size_t k = 0U; k < samples.size(); ++k) {
      const double deg = AngleDeg(pose, samples[k].base_T_flange);
      const double mm = (pose.translation() - samples[k].base_T_flange.translation()).norm();
      if ((deg < options_.guided_min_deg) || (mm < options_.guided_min_mm)) {
        return "not a new pose: " + std::to_string(deg) + " deg and " + std::to_string(mm) + " mm from recorded " +
               "station " + std::to_string(k + 1U) + " (at least " + std::to_string(options_.guided_min_deg) +
               " deg and " + std::to_string(options_.guided_min_mm) + " mm)";
      }
    }
    return std::string();
  }

  /// What a hand-guided phase still lacks, for the operator: the stations to
  /// go, and the flange axis its recorded stations have turned about least
  /// (the spread of their rotation vectors from the first, per axis).
  template <typename Sample>
  std::string Missing(const Phase& phase, const std::vector<Sample>& samples) const {
    std::string text = "move the arm by hand to a new pose and hold it still: " + phase.name + ", " +
                       std::to_string(samples.size()) + " of " + std::to_string(phase.needed) + " stations recorded";
    if (samples.size() < 2U) {
      return text;
    }
    Vec3 low = Vec3::Zero();
    Vec3 high = Vec3::Zero();
    const Mat3 first_T_base = samples.front().base_T_flange.linear().transpose();
    for (const Sample& s : samples) {
      const Vec3 turn = RotationLog(first_T_base * s.base_T_flange.linear());
      low = low.cwiseMin(turn);
      high = high.cwiseMax(turn);
    }
    Vec3::Index axis = 0;
    const double spread = (high - low).minCoeff(&axis);
    constexpr std::array<const char*, 3> kAxes = {"x", "y", "z"};
    return text + "; turned least about the flange's " + kAxes[static_cast<std::size_t>(axis)] + " axis (spread " +
           std::to_string(ToDegrees(spread)) + " deg)";
  }

  /// Hand-guided station i of `phase`: the operator is asked to move the arm
  /// by hand, and the flange is read until it is still at a new pose (the
  /// arrival read), or the station is skipped after guided_max_reads reads.
  template <typename Sample>
  std::optional<hw::FlangeSample> WaitForNewPose(const Phase& phase, std::size_t i,
                                                 const std::vector<Sample>& samples) {
    // [impl->req~acquire.hand-guided~1]
    person_.Show(hw::Prompt{hw::Instruction::kMoveArm, i, Missing(phase, samples)});
    std::optional<hw::FlangeSample> first;
    std::optional<Pose> refused;
    std::size_t still = 0U;
    for (std::size_t r = 0U; r < options_.guided_max_reads; ++r) {
      if (StopAsked()) {
        return std::nullopt;
      }
      const hw::DeviceResult<hw::FlangeSample> read = arm_.ReadFlange(options_.timeout);
      if (!read) {
        if (Lost("arm", read.error())) {
          return std::nullopt;
        }
        continue;
      }
      const bool held =
          first && Near(first->base_T_flange, read->base_T_flange, options_.settle_mm, options_.settle_deg);
      still = held ? still + 1U : 1U;
      if (!held) {
        first = *read;
      }
      if ((still < options_.guided_still_reads) ||
          (refused && Near(*refused, read->base_T_flange, options_.settle_mm, options_.settle_deg))) {
        continue;  // moving, or still held where it was refused: wait
      }
      const std::string near = TooNear(read->base_T_flange, samples);
      if (near.empty()) {
        Fire(Event::kArrived, "");
        return *read;
      }
      refused = read->base_T_flange;
      report_.rejections.push_back(Rejection{phase.name, i, near});
      Say(StationLine(phase.name, i) + "refused: " + near);
      person_.Show(hw::Prompt{hw::Instruction::kMoveArm, i, near + "; " + Missing(phase, samples)});
    }
    const std::string reason =
        "no new still pose of the arm in " + std::to_string(options_.guided_max_reads) + " reads";
    report_.rejections.push_back(Rejection{phase.name, i, reason});
    Fire(Event::kStationSkipped, StationLine(phase.name, i) + reason);
    return std::nullopt;
  }

  /// The frame and the pose of `tool` in it when the frame is fresh and valid,
  /// or the reason it is refused (the run has failed when the tracker is gone).
  tl::expected<std::pair<hw::TrackerFrame, Pose>, std::string> ToolFrame(const std::string& tool) {
    const hw::DeviceResult<hw::TrackerFrame> frame = tracker_.ReadFrame(options_.timeout);
    if (!frame) {
      (void)Lost("tracker", frame.error());
      return tl::make_unexpected("tracker: " + frame.error().reason);
    }
    if (last_frame_ && (frame->frame_number <= *last_frame_)) {
      return tl::make_unexpected("stale frame (frame number " + std::to_string(frame->frame_number) + " already seen)");
    }
    last_frame_ = frame->frame_number;
    const auto it = std::find_if(frame->tools.begin(), frame->tools.end(),
                                 [&tool](const hw::ToolPose& t) { return t.name == tool; });
    if ((it == frame->tools.end()) || !it->visible) {
      return tl::make_unexpected(tool + " not visible (frame " + std::to_string(frame->frame_number) + ")");
    }
    const Result<Pose> valid = ValidatePose(it->tracker_T_tool.matrix());
    if (!valid) {
      return tl::make_unexpected(tool + " pose invalid: " + Describe(valid.error()));
    }
    if (!(it->quality_mm <= options_.max_quality_mm)) {
      return tl::make_unexpected(tool + " quality " + std::to_string(it->quality_mm) + " mm above the limit " +
                                 std::to_string(options_.max_quality_mm) + " mm");
    }
    return std::make_pair(*frame, *valid);
  }

  /// Whether the frame's measurement time is within the skew of the flange
  /// read, or why not.
  tl::expected<void, std::string> Paired(const hw::TrackerFrame& frame, const hw::FlangeSample& flange) const {
    const auto measured = frame.received - options_.tracker_latency;
    const auto skew = (measured > flange.stamp) ? (measured - flange.stamp) : (flange.stamp - measured);
    if (skew > options_.max_pair_skew) {
      const std::chrono::duration<double, std::milli> apart = skew;
      const std::chrono::duration<double, std::milli> limit = options_.max_pair_skew;
      return tl::make_unexpected("robot and tracker readings " + std::to_string(apart.count()) + " ms apart (limit " +
                                 std::to_string(limit.count()) + " ms)");
    }
    return {};
  }

  /// The station loop every phase of stations shares: the planned stations in
  /// order, each not yet recorded moved to and settled at, then sampled by
  /// `sample(station, arrival)`; each sample taken is stored, and the phase
  /// completes with `phase.complete` once `phase.needed` are recorded. A
  /// station the sampler gives up on is skipped with its reason; a plan that
  /// runs out first ends the run.
  template <typename Sample, typename Sampler>
  void Stations(const Phase& phase, const std::vector<Pose>& plan, const std::vector<Sample>& samples,
                Sampler&& sample) {
    std::size_t skipped = 0U;
    for (std::size_t i = 0U; i < plan.size(); ++i) {
      if (StopAsked()) {
        return;
      }
      if (!options_.hand_guided && Recorded(samples, plan[i])) {
        continue;
      }
      const std::optional<hw::FlangeSample> arrival = Arrive(phase, plan[i], i, samples);
      if (Failed()) {
        return;
      }
      if (!arrival) {
        ++skipped;
        continue;  // move refused or not settled: logged, the next station
      }
      if (phase.sampling) {
        person_.Show(*phase.sampling);
      }
      const Sampled got = sample(i, *arrival);
      if (Failed()) {
        return;
      }
      if (!got.taken) {
        report_.rejections.push_back(Rejection{phase.name, i, got.detail});
        Fire(Event::kStationSkipped, StationLine(phase.name, i) + "skipped: " + got.detail);
        ++skipped;
        continue;
      }
      if (!Store()) {
        return;
      }
      const std::string line = "[" + phase.name + " " + std::to_string(samples.size()) + "/" +
                               std::to_string(phase.needed) + "] station " + std::to_string(i) + " accepted (" +
                               got.detail + ")";
      if (samples.size() >= phase.needed) {
        Fire(phase.complete, line);
        PhaseDone(phase.name, std::to_string(samples.size()) + " of " + std::to_string(phase.needed) + " stations, " +
                                  std::to_string(skipped) + " skipped");
        return;
      }
      Fire(Event::kSampleAccepted, line);
    }
    Fail(AcquisitionErrorKind::kPlanExhausted, phase.name + " plan exhausted: " + std::to_string(samples.size()) +
                                                   " of " + std::to_string(phase.needed) + " stations recorded");
  }

  // ----------------------------------------------------------- hand–eye ----
  void HandEye(const std::vector<Pose>& plan) {
    person_.Show(hw::Prompt{hw::Instruction::kPutProbeAway, 0U, "put the probe away: hand-eye stations"});
    if (!report_.session.hand_eye) {
      report_.session.hand_eye = std::vector<HandEyeStation>{};
    }
    std::vector<HandEyeStation>& stations = *report_.session.hand_eye;
    const Phase phase{"hand-eye", options_.hand_eye_stations, Event::kHandEyeComplete, std::nullopt, std::nullopt};
    Stations(phase, plan, stations, [this, &phase, &stations](std::size_t i, const hw::FlangeSample& /*arrival*/) {
      return SampleMarker(phase.name, i, stations);
    });
  }

  /// A hand–eye sample at station i of `phase`: a flange read paired with an
  /// acceptable marker frame, within attempts_per_station tries.
  Sampled SampleMarker(const std::string& phase, std::size_t i, std::vector<HandEyeStation>& stations) {
    std::string last_reason;
    for (std::size_t a = 0U; a < options_.attempts_per_station; ++a) {
      const hw::DeviceResult<hw::FlangeSample> flange = arm_.ReadFlange(options_.timeout);
      if (!flange) {
        if (Lost("arm", flange.error())) {
          return Sampled{};
        }
        last_reason = "arm: " + flange.error().reason;
        Reject(phase, i, last_reason);
        continue;
      }
      const auto tool = ToolFrame(options_.marker_tool);
      if (Failed()) {
        return Sampled{};
      }
      if (!tool) {
        last_reason = tool.error();
        Reject(phase, i, last_reason);
        continue;
      }
      const tl::expected<void, std::string> paired = Paired(tool->first, *flange);
      if (!paired) {
        last_reason = paired.error();
        Reject(phase, i, last_reason);
        continue;
      }
      stations.push_back(HandEyeStation{flange->base_T_flange, tool->second});
      return Sampled{true, "frame " + std::to_string(tool->first.frame_number)};
    }
    return Sampled{false, "no acceptable frame in " + std::to_string(options_.attempts_per_station) +
                              " attempts (last: " + last_reason + ")"};
  }

  // -------------------------------------------------------------- pivot ----
  void Pivot() {
    if (report_.session.pivot) {
      const Result<PivotResult> done = CalibratePivot(*report_.session.pivot);
      if (done && PivotGood(*done)) {
        tip_ = done->probe_p_tip;
        Fire(Event::kPivotComplete,
             "resumed: pivot on file (" + std::to_string(report_.session.pivot->size()) + " samples)");
        PhaseDone("pivot", "resumed: " + std::to_string(report_.session.pivot->size()) + " samples on file");
        return;
      }
    } else {
      report_.session.pivot = std::vector<Pose>{};
    }
    person_.Show(hw::Prompt{hw::Instruction::kPivot, 0U, "seat the probe in the dimple and tilt it around"});
    std::vector<Pose>& samples = *report_.session.pivot;
    for (std::size_t f = 0U; f < options_.pivot_max_frames; ++f) {
      if (StopAsked()) {
        return;
      }
      const auto tool = ToolFrame(options_.probe_tool);
      if (Failed()) {
        return;
      }
      if (!tool) {
        Reject("pivot", samples.size(), tool.error());
        continue;
      }
      if (!samples.empty() && (AngleDeg(samples.back(), tool->second) < options_.pivot_min_step_deg)) {
        continue;  // not a new sample: the probe has hardly turned since the last one
      }
      samples.push_back(tool->second);
      if (!Store()) {
        return;
      }
      if ((samples.size() >= options_.pivot_min_samples) && (samples.size() % options_.pivot_check_every == 0U)) {
        const Result<PivotResult> r = CalibratePivot(samples);
        if (r && PivotGood(*r)) {
          tip_ = r->probe_p_tip;
          const std::string figures = std::to_string(samples.size()) + " samples, spread " +
                                      std::to_string(ToDegrees(r->rotation_spread_rad)) + " deg, RMS " +
                                      std::to_string(r->rms_error_mm) + " mm";
          Fire(Event::kPivotComplete, "[pivot] " + figures + ": done");
          PhaseDone("pivot", figures);
          return;
        }
      }
      Fire(Event::kSampleAccepted, "");
    }
    Fail(AcquisitionErrorKind::kCriteriaNotMet, "pivot criteria not met within " +
                                                    std::to_string(options_.pivot_max_frames) + " frames (" +
                                                    std::to_string(samples.size()) + " samples)");
  }

  bool PivotGood(const PivotResult& r) const {
    return (ToDegrees(r.rotation_spread_rad) >= options_.pivot_min_spread_deg) &&
           (r.rms_error_mm <= options_.pivot_max_rms_mm);
  }

  // -------------------------------------------------------------- teeth ----
  /// One touched point: a tooth or a point of the blade face, and the phase
  /// of its stations, which holds the point's name ("tooth p2", "face point 1",
  /// "face touch 3"), the stations to record and the prompts.
  struct Point {
    hw::Instruction instruction;
    Phase phase;
  };

  /// The point `index` (the tooth, 0 = p1, or the face point) touched as
  /// `instruction`, named `name`, with `needed` stations to record; `last`:
  /// the last point of the session. Its phase completes with
  /// kAllTeethComplete if last, else kToothComplete, and prompts "arm moving"
  /// before each move and the touch after each arrival.
  static Point MakePoint(hw::Instruction instruction, std::size_t index, std::string name, std::size_t needed,
                         bool last) {
    Point point{instruction, Phase{}};
    point.phase.name = std::move(name);
    point.phase.needed = needed;
    point.phase.complete = last ? Event::kAllTeethComplete : Event::kToothComplete;
    // The prompts built in statements of their own: gcov counts the first line of a braced
    // initialiser that builds them as never executed (as for the phase name in Teeth).
    point.phase.moving = hw::Prompt{hw::Instruction::kPutProbeAway, index, "arm moving"};
    point.phase.sampling = hw::Prompt{instruction, index, "hold the probe tip still on " + point.phase.name};
    return point;
  }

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
      const Point point = MakePoint(hw::Instruction::kTouchTooth, k, std::move(phase), options_.tooth_stations, last);
      Touch(point, plan.teeth[k], (*report_.session.teeth)[k]);
      if (Failed()) {
        return;
      }
    }
    // [impl->req~acquire.face~1]
    for (std::size_t m = 0U; m < face_total; ++m) {
      const bool fixed = m < options_.face_points;
      const Point point = MakePoint(hw::Instruction::kTouchFace, m,
                                    fixed ? "face point " + std::to_string(m + 1U)
                                          : "face touch " + std::to_string(m - options_.face_points + 1U),
                                    fixed ? options_.tooth_stations : 1U, m + 1U == face_total);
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
      Touch(point, (m < plan.face.size()) ? plan.face[m] : none, points[m]);
      if (Failed()) {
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
  void Touch(const Point& point, const std::vector<Pose>& plan, std::vector<RecordedToothSample>& samples) {
    const Phase& phase = point.phase;
    if (samples.size() >= phase.needed) {
      Fire(phase.complete, "resumed: " + phase.name + " on file (" + std::to_string(samples.size()) + " stations)");
      PhaseDone(phase.name, "resumed: " + std::to_string(samples.size()) + " stations on file");
      return;
    }
    Stations(phase, plan, samples, [this, &point, &samples](std::size_t i, const hw::FlangeSample& arrival) {
      return SampleTip(point, i, arrival, samples);
    });
  }

  /// Why a window of `frames` tips is not still, with both figures and their limits.
  [[nodiscard]] std::string NotStill(const Stillness& still, std::size_t frames) const {
    return "probe not still: moved " + std::to_string(still.drift_mm) + " mm across " + std::to_string(frames) +
           " frames (limit " + std::to_string(options_.still_drift_mm) + "), RMS spread " +
           std::to_string(still.spread_mm) + " mm (limit " + std::to_string(options_.still_mm) + ")";
  }

  /// A touch sample at station i: the mean tip over a still window, paired
  /// with a flange read that agrees with the arrival read, within
  /// tooth_max_frames frames.
  Sampled SampleTip(const Point& point, std::size_t i, const hw::FlangeSample& arrival,
                    std::vector<RecordedToothSample>& samples) {
    const std::string& phase = point.phase.name;
    StillnessWindow window(options_.still_frames);
    std::string last_reason = "probe not still (RMS spread above the limit)";
    for (std::size_t f = 0U; f < options_.tooth_max_frames; ++f) {
      if (StopAsked()) {
        return Sampled{};
      }
      const auto tool = ToolFrame(options_.probe_tool);
      if (Failed()) {
        return Sampled{};
      }
      if (!tool) {
        window.Clear();
        last_reason = tool.error();
        Reject(phase, i, last_reason);
        continue;
      }
      window.Add(tool->second * tip_);
      if (!window.Full()) {
        continue;
      }
      // A slow drift hides in the spread of a window; the fitted motion shows it.
      const Stillness still = window.Measure();
      if ((still.spread_mm > options_.still_mm) || (still.drift_mm > options_.still_drift_mm)) {
        last_reason = NotStill(still, window.Size());
        continue;  // still moving: wait (refused only if it never comes to rest)
      }
      const hw::DeviceResult<hw::FlangeSample> flange = arm_.ReadFlange(options_.timeout);
      if (!flange) {
        if (Lost("arm", flange.error())) {
          return Sampled{};
        }
        Reject(phase, i, "arm: " + flange.error().reason);
        window.Clear();
        continue;
      }
      if (!Near(flange->base_T_flange, arrival.base_T_flange, options_.settle_mm, options_.settle_deg)) {
        last_reason = (point.instruction == hw::Instruction::kTouchFace)
                          ? "the arm moved while the face point was probed"
                          : "the arm moved while the tooth was probed";
        Reject(phase, i, last_reason);
        window.Clear();
        continue;
      }
      const tl::expected<void, std::string> paired = Paired(tool->first, *flange);
      if (!paired) {
        last_reason = paired.error();
        Reject(phase, i, last_reason);
        window.Clear();
        continue;
      }
      RecordedToothSample s;
      s.base_T_flange = flange->base_T_flange;
      s.tracker_p_tip = still.mean;
      samples.push_back(s);
      return Sampled{true, "still within " + std::to_string(still.spread_mm) + " mm"};
    }
    return Sampled{false, "no still probe within " + std::to_string(options_.tooth_max_frames) +
                              " frames (last: " + last_reason + ")"};
  }

  hw::Arm& arm_;
  hw::Tracker& tracker_;
  hw::Operator& person_;
  SessionSink& sink_;
  const AcquisitionOptions& options_;
  StateMachine machine_;
  AcquisitionReport report_;
  std::optional<std::uint32_t> last_frame_;
  Vec3 tip_{Vec3::Zero()};
  std::size_t phases_done_{0U};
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
  // [impl->req~acquire.state-machine~2]
  const std::size_t si = Index(s);
  const std::size_t ei = Index(e);
  if ((si >= kStateCount) || (ei >= kEventCount)) {
    return std::nullopt;
  }
  const std::size_t next = kTable.next[si][ei];
  if (next == kInvalid) {
    return std::nullopt;
  }
  return static_cast<State>(next);
}

bool StateMachine::Fire(Event e) noexcept {
  // [impl->req~acquire.state-machine~2]
  const std::optional<State> next = Next(state_, e);
  if (!next) {
    if (!IsTerminal(state_)) {
      state_ = State::kFailed;
    }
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

StillnessWindow::StillnessWindow(std::size_t frames) : frames_(std::max<std::size_t>(frames, 2U)) {
  tips_.reserve(frames_ + 1U);
}

void StillnessWindow::Add(const Vec3& tip) {
  // [impl->req~acquire.stillness~1]
  tips_.push_back(tip);
  if (tips_.size() > frames_) {
    tips_.erase(tips_.begin());
  }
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
    mix(kFieldSeparator);  // ("ab","c") and ("a","bc") differ
  }
  for (std::size_t b = 0U; b < kNonceBytes; ++b) {
    mix(static_cast<unsigned char>((nonce >> (kBitsPerByte * b)) & kByteMask));
  }
  constexpr std::size_t kDigits = 16U;
  std::string id(kDigits, '0');
  for (std::size_t d = 0U; d < kDigits; ++d) {
    id[kDigits - 1U - d] = "0123456789abcdef"[(h >> (4U * d)) & kHexDigitMask];
  }
  return id;
}

InputResult<void> CheckResume(const Session& resume, const Recording& current) {
  // [impl->req~acquire.recording~1]
  bool samples = (resume.hand_eye && !resume.hand_eye->empty()) || (resume.pivot && !resume.pivot->empty());
  if (resume.teeth) {
    for (const std::vector<RecordedToothSample>& t : *resume.teeth) {
      samples = samples || !t.empty();
    }
  }
  samples = samples || !resume.extra_teeth.empty() || resume.blade_face.has_value();
  if (!samples && !resume.recording) {
    return {};  // nothing recorded yet
  }
  const std::string fresh = " (start a new session file, or connect what it was recorded with)";
  if (resume.setup != HandEyeSetup::kEyeToHand) {
    return tl::make_unexpected(InputError{"setup", std::string("the session on file is '") +
                                                       HandEyeSetupName(resume.setup) +
                                                       "'; acquire records 'eye-to-hand' sessions" + fresh});
  }
  if (!resume.recording) {
    return tl::make_unexpected(InputError{"recording",
                                          "missing: the session on file does not say what it was recorded with, so it "
                                          "cannot be resumed" +
                                              fresh});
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
      return tl::make_unexpected(InputError{path, "on file '" + *on_file + "', now '" + *now +
                                                      "': the session belongs to another "
                                                      "recording" +
                                                      fresh});
    }
  }
  return {};
}

AcquisitionReport Acquire(hw::Arm& arm, hw::Tracker& tracker, hw::Operator& person, SessionSink& sink,
                          const StationPlan& plan, const AcquisitionOptions& options, const Session& resume) {
  // [impl->req~acquire.workflow~1] [impl->req~acquire.recording~1] [impl->req~acquire.session-sink~1]
  const Recording current = RecordingOf(arm, tracker, options);
  const InputResult<void> resumable = CheckResume(resume, current);
  if (!resumable) {
    AcquisitionReport report;
    report.final_state = State::kFailed;
    report.error =
        AcquisitionError{AcquisitionErrorKind::kResumeRefused, resumable.error().path, resumable.error().reason};
    report.session = resume;
    return report;
  }
  Session start = resume;
  start.recording = current;
  // Resuming continues the recording on file (a file written before sessions
  // carried an id stays untagged, so old and new samples agree); a new one gets
  // its own id.
  start.recording->id = resume.recording ? resume.recording->id : RecordingIdOf(current, options.recording_nonce);
  Run run(arm, tracker, person, sink, options, start);
  return run.Execute(plan);
}

}  // namespace sawcal::acquire
