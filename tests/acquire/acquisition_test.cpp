// Tests of the guided acquisition: the state machine's whole table, the station
// planner, the simulated world it runs against, every fault class, resuming,
// and acquisition followed by calibration (the acquire command killed at any
// moment is in tests/cli/acquire_cli_test.cpp).
#include "sawcal/acquire/acquisition.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Eigenvalues>

#include "sawcal/calibration.hpp"
#include "sawcal/io.hpp"
#include "sawcal/sim/session_generator.hpp"
#include "sawcal/sim/sim_world.hpp"
#include "support/near_truth.hpp"
#include "support/test_support.hpp"

namespace sawcal::acquire {
namespace {

using test::CalibratesNearTruth;
using test::ScratchDir;
using test::Trace;

constexpr std::array<State, kStateCount> kStates = {State::kIdle,  State::kMovingHandEye, State::kSamplingHandEye,
                                                    State::kPivot, State::kMovingTooth,   State::kSamplingTooth,
                                                    State::kDone,  State::kFailed};
constexpr std::array<Event, kEventCount> kEvents = {
    Event::kStart,          Event::kArrived,          Event::kMoveRefused,     Event::kSampleAccepted,
    Event::kSampleRejected, Event::kStationSkipped,   Event::kHandEyeComplete, Event::kPivotComplete,
    Event::kToothComplete,  Event::kAllTeethComplete, Event::kFault,           Event::kAbort};

// [utest->req~acquire.state-machine~2]
TEST(AcquisitionStateMachineTest, GivenEveryStateAndEvent_WhenLookingUpTheTransition_ThenItIsTheSpecifiedOneOrInvalid) {
  Trace("req~acquire.state-machine~2");
  // The specification, written out independently of the implementation's table:
  // one row per state, one cell per event, "-" for an invalid event.
  const std::array<std::array<const char*, kEventCount>, kStateCount> expected = {{
      //  start             arrived              move-refused       accepted         rejected             skipped          he-complete pivot-complete  tooth-complete  all-teeth  fault     abort
      {"moving-hand-eye", "-", "-", "-", "-", "-", "pivot", "-", "-", "-", "failed", "failed"},
      {"-", "sampling-hand-eye", "moving-hand-eye", "-", "-", "moving-hand-eye", "-", "-", "-", "-", "failed",
       "failed"},
      {"-", "-", "-", "moving-hand-eye", "sampling-hand-eye", "moving-hand-eye", "pivot", "-", "-", "-", "failed",
       "failed"},
      {"-", "-", "-", "pivot", "pivot", "-", "-", "moving-tooth", "-", "-", "failed", "failed"},
      {"-", "sampling-tooth", "moving-tooth", "-", "-", "moving-tooth", "-", "-", "moving-tooth", "done", "failed",
       "failed"},
      {"-", "-", "-", "moving-tooth", "sampling-tooth", "moving-tooth", "-", "-", "moving-tooth", "done", "failed",
       "failed"},
      {"-", "-", "-", "-", "-", "-", "-", "-", "-", "-", "-", "-"},
      {"-", "-", "-", "-", "-", "-", "-", "-", "-", "-", "-", "-"},
  }};
  std::size_t valid = 0U;
  std::size_t checked_on_machine = 0U;
  for (std::size_t s = 0U; s < kStateCount; ++s) {
    for (std::size_t e = 0U; e < kEventCount; ++e) {
      const std::optional<State> next = Next(kStates[s], kEvents[e]);
      const std::string got = next ? StateName(*next) : "-";
      EXPECT_EQ(got, expected[s][e]) << StateName(kStates[s]) << " × " << EventName(kEvents[e]);
      valid += next ? 1U : 0U;
      // The machine applies exactly the table, and refuses (not ignores) the rest: a
      // refused event ends a live machine in failed; a terminal one stays.
      StateMachine m;
      bool reached = true;
      for (const Event path : {Event::kStart, Event::kArrived, Event::kHandEyeComplete, Event::kPivotComplete,
                               Event::kArrived, Event::kAllTeethComplete}) {
        if (m.Current() == kStates[s]) {
          break;
        }
        reached = m.Fire(path);
      }
      if (kStates[s] == State::kFailed) {
        StateMachine f;
        reached = f.Fire(Event::kFault);
        m = f;
      }
      ASSERT_TRUE(reached);
      if (m.Current() != kStates[s]) {
        continue;  // a state off these paths would be checked through Next above only
      }
      const bool fired = m.Fire(kEvents[e]);
      EXPECT_EQ(fired, next.has_value());
      const State refused = IsTerminal(kStates[s]) ? kStates[s] : State::kFailed;
      EXPECT_EQ(m.Current(), next ? *next : refused) << StateName(kStates[s]) << " × " << EventName(kEvents[e]);
      checked_on_machine += 1U;
    }
  }
  EXPECT_EQ(valid, 34U);
  // Every state is reached on the machine itself (the happy path, and a fault), and
  // every event tried in each.
  EXPECT_EQ(checked_on_machine, kStateCount * kEventCount);
  EXPECT_TRUE(IsTerminal(State::kDone));
  EXPECT_TRUE(IsTerminal(State::kFailed));
  EXPECT_FALSE(IsTerminal(State::kSamplingTooth));
  std::vector<std::string> names;
  for (const State st : kStates) {
    names.emplace_back(StateName(st));
  }
  for (const Event ev : kEvents) {
    names.emplace_back(EventName(ev));
  }
  for (std::size_t i = 0U; i < names.size(); ++i) {
    EXPECT_NE(names[i], "unknown");
    for (std::size_t j = 0U; j < i; ++j) {
      EXPECT_NE(names[i], names[j]);
    }
  }
  EXPECT_FALSE(Next(static_cast<State>(42), Event::kStart).has_value());
  EXPECT_FALSE(Next(State::kIdle, static_cast<Event>(42)).has_value());
  EXPECT_STREQ(StateName(static_cast<State>(42)), "unknown");
  EXPECT_STREQ(EventName(static_cast<Event>(42)), "unknown");
}

// [utest->req~acquire.workflow~1]
TEST(AcquisitionPlanTest, GivenAHome_WhenPlanning_ThenStationsAreDeterministicWithinTheLimitsAndSpreadFromTheStart) {
  Trace("req~acquire.workflow~1");
  const Pose home = test::MakePose(test::RotationFromTenthsOfDegree(1800, 0, 0), Vec3(400.0, 0.0, 500.0));
  const PlanOptions options;
  const StationPlan plan = PlanStations(home, options);
  ASSERT_EQ(plan.hand_eye.size(), options.hand_eye_stations);
  for (const std::vector<Pose>& tooth : plan.teeth) {
    ASSERT_EQ(tooth.size(), options.tooth_stations);
  }
  Eigen::Matrix3d spread = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0U; i < plan.hand_eye.size(); ++i) {
    const Pose step = home.inverse(Eigen::Isometry) * plan.hand_eye[i];
    EXPECT_LE(RotationAngle(step.linear()), options.hand_eye_max_angle_rad + 1e-12);
    EXPECT_GE(RotationAngle(step.linear()), 0.5 * options.hand_eye_max_angle_rad - 1e-12);
    EXPECT_LE(step.translation().cwiseAbs().maxCoeff(), options.hand_eye_max_offset_mm);
    if (i < 10U) {
      const Vec3 axis = RotationLog(step.linear()).normalized();
      spread += axis * axis.transpose();
    }
    for (std::size_t j = 0U; j < i; ++j) {
      EXPECT_GT(RotationAngle(plan.hand_eye[j].linear().transpose() * plan.hand_eye[i].linear()), ToRadians(2.0));
    }
  }
  // The first ten stations already turn about axes in every direction.
  EXPECT_GT(Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(spread).eigenvalues()(0), 1.5);
  EXPECT_TRUE(test::PosesNear(PlanStations(home, options).teeth[2].back(), plan.teeth[2].back(), 0.0, 0.0));
  EXPECT_FALSE(test::PosesNear(plan.teeth[0].front(), plan.teeth[1].front(), 1e-3, 1e-6));
}

sim::SimWorldOptions WorldOptions(std::uint64_t seed) {
  sim::SimWorldOptions o;
  o.seed = seed;
  return o;
}

struct Outcome {
  AcquisitionReport report;
  sim::WorldTruth truth;
};

/// Why the run failed, in words ("" when it did not).
std::string Why(const AcquisitionReport& report) { return report.error ? report.error->reason : std::string(); }

/// The kind of the run's failure (a run that did not fail fails the comparison).
std::optional<AcquisitionErrorKind> KindOf(const AcquisitionReport& report) {
  return report.error ? std::optional<AcquisitionErrorKind>(report.error->kind) : std::nullopt;
}

/// The session on file at `path` (none: an empty one); a file that does not parse fails the test.
Session ResumeFrom(const std::string& path) {
  if (!std::filesystem::exists(path)) {
    return Session{};
  }
  const InputResult<Session> parsed = ParseSession(test::ReadFile(path));
  EXPECT_TRUE(parsed.has_value()) << path;
  return parsed ? *parsed : Session{};
}

/// One acquisition against a fresh simulated world, resuming from the file if any.
Outcome RunAcquisition(const sim::SimWorldOptions& world_options, const std::string& path,
                       AcquisitionOptions options = AcquisitionOptions{}, std::size_t touch_stations = 4U) {
  Result<std::unique_ptr<sim::SimulatedWorld>> world = sim::SimulatedWorld::Create(world_options);
  EXPECT_TRUE(world.has_value());
  sim::SimulatedWorld& w = **world;
  SessionFile file(path);
  options.tracker_latency = world_options.tracker_latency;
  const Session resume = ResumeFrom(path);
  Outcome out;
  PlanOptions plan;
  plan.face_points = options.face_points;
  plan.face_touches = options.face_touches;
  plan.touch_stations = touch_stations;
  out.report = Acquire(w.Arm(), w.Tracker(), w.Person(), file, PlanStations(w.Home(), plan), options, resume);
  out.truth = w.Truth();
  return out;
}

std::size_t Count(const Session& s) {
  std::size_t n = s.hand_eye ? s.hand_eye->size() : 0U;
  n += s.pivot ? s.pivot->size() : 0U;
  if (s.teeth) {
    for (const auto& t : *s.teeth) {
      n += t.size();
    }
  }
  if (s.blade_face) {
    for (const PointStations& p : s.blade_face->points) {
      n += p.size();
    }
  }
  return n;
}

/// The file on disk is a valid session holding exactly the report's samples.
::testing::AssertionResult FileMatches(const std::string& path, const AcquisitionReport& report) {
  const InputResult<Session> parsed = ParseSession(test::ReadFile(path));
  if (!parsed) {
    return ::testing::AssertionFailure() << parsed.error().path << ": " << parsed.error().reason;
  }
  if (Count(*parsed) != Count(report.session)) {
    return ::testing::AssertionFailure() << "file has " << Count(*parsed) << " samples, report "
                                         << Count(report.session);
  }
  return ::testing::AssertionSuccess();
}

// [utest->req~acquire.workflow~1] [utest->req~sim.world~1]
TEST(AcquisitionTest, GivenTheSimulatedWorld_WhenAcquiring_ThenDoneAndTheSessionOnDiskCalibratesNearTheTruth) {
  Trace("req~acquire.workflow~1,req~sim.world~1");
  const ScratchDir dir;
  const Outcome o = RunAcquisition(WorldOptions(11U), dir.Path("s.json"));
  ASSERT_EQ(o.report.final_state, State::kDone) << Why(o.report);
  EXPECT_FALSE(o.report.error.has_value());
  const AcquisitionOptions defaults;
  EXPECT_EQ(o.report.session.hand_eye->size(), defaults.hand_eye_stations);
  for (const auto& tooth : *o.report.session.teeth) {
    EXPECT_EQ(tooth.size(), defaults.tooth_stations);
    for (const RecordedToothSample& s : tooth) {
      EXPECT_TRUE(s.tracker_p_tip.has_value());
    }
  }
  EXPECT_GE(o.report.session.pivot->size(), defaults.pivot_min_samples);
  EXPECT_EQ(o.report.writes, Count(o.report.session));  // one atomic write per accepted sample
  EXPECT_TRUE(FileMatches(dir.Path("s.json"), o.report));
  EXPECT_TRUE(CalibratesNearTruth(o.report.session, o.truth));
  EXPECT_EQ(o.report.transitions.front(), "idle --start--> moving-hand-eye");
  EXPECT_EQ(o.report.transitions.back().substr(o.report.transitions.back().size() - 4U), "done");
  for (const std::string& t : o.report.transitions) {
    EXPECT_EQ(t.find("(refused)"), std::string::npos) << t;
  }
}

/// A face station's tip in the flange frame, through the world's true base_T_tracker.
Vec3 InFlange(const RecordedToothSample& s, const sim::WorldTruth& truth) {
  return s.base_T_flange.inverse() * (truth.base_T_tracker * *s.tracker_p_tip);
}

// [utest->req~acquire.face~1] [utest->req~sim.world~1] [utest->req~blade-plane.estimate~1]
TEST(AcquisitionTest, GivenFaceMarksAndTouches_WhenAcquiring_ThenTheFaceIsRecordedAndTheSessionFixesTheBladePlane) {
  Trace("req~acquire.face~1,req~sim.world~1,req~blade-plane.estimate~1");
  const ScratchDir dir;
  sim::SimWorldOptions world = WorldOptions(23U);
  world.face_marks = 3U;
  AcquisitionOptions options;
  options.face_points = 3U;
  options.face_touches = 4U;
  const Outcome o = RunAcquisition(world, dir.Path("s.json"), options);
  ASSERT_EQ(o.report.final_state, State::kDone) << Why(o.report);
  ASSERT_TRUE(o.report.session.blade_face.has_value());
  const BladeFace& face = *o.report.session.blade_face;
  EXPECT_FALSE(face.offset_mm.has_value());  // not given: estimated
  ASSERT_EQ(face.points.size(), 7U);
  ASSERT_EQ(o.truth.face_p.size(), 3U);
  const Vec3 normal = o.truth.flange_T_saw.linear().col(1);
  const double level = normal.dot(o.truth.flange_T_saw.translation()) + o.truth.face_offset_mm;
  for (std::size_t m = 0U; m < face.points.size(); ++m) {
    EXPECT_EQ(face.points[m].size(), (m < 3U) ? options.tooth_stations : 1U) << m;
    for (const RecordedToothSample& s : face.points[m]) {
      const Vec3 p = InFlange(s, o.truth);
      EXPECT_LT(std::abs(normal.dot(p) - level), 1.0) << m;  // on the face
      if (m < 3U) {
        EXPECT_LT((p - o.truth.face_p[m]).norm(), 1.0) << m;  // on its mark
      }
    }
  }
  // The touches land in different places on the face.
  EXPECT_GT((InFlange(face.points[3][0], o.truth) - InFlange(face.points[4][0], o.truth)).norm(), 0.5);
  EXPECT_EQ(o.report.writes, Count(o.report.session));
  EXPECT_TRUE(FileMatches(dir.Path("s.json"), o.report));
  const InputResult<CalibrationReport> r = Calibrate(o.report.session, CalibrationOptions{});
  ASSERT_TRUE(r.has_value()) << r.error().path << ": " << r.error().reason;
  ASSERT_TRUE(r->joint && r->joint->blade_plane);
  EXPECT_GT(r->joint->blade_plane->normal.dot(normal), std::cos(ToRadians(1.0)));
  EXPECT_TRUE(r->joint->blade_plane->face_offset_estimated);

  // A touch plan too short stops the run in the face phase with the count; a
  // resume with the full plan records the rest and keeps what is on file.
  const ScratchDir again;
  const Outcome stopped = RunAcquisition(world, again.Path("s.json"), options, 0U);
  EXPECT_EQ(stopped.report.final_state, State::kFailed);
  EXPECT_EQ(Why(stopped.report), "face touch 1 plan exhausted: 0 of 1 stations recorded");
  EXPECT_EQ(KindOf(stopped.report), AcquisitionErrorKind::kPlanExhausted);
  ASSERT_TRUE(stopped.report.session.blade_face.has_value());
  EXPECT_EQ(stopped.report.session.blade_face->points.size(), 3U);  // no empty point kept
  EXPECT_TRUE(FileMatches(again.Path("s.json"), stopped.report));
  const Outcome resumed = RunAcquisition(world, again.Path("s.json"), options);
  ASSERT_EQ(resumed.report.final_state, State::kDone) << Why(resumed.report);
  EXPECT_EQ(resumed.report.session.blade_face->points.size(), 7U);
  EXPECT_EQ(resumed.report.writes, 4U);  // only the four touches were recorded
  for (std::size_t m = 0U; m < 3U; ++m) {
    EXPECT_EQ(resumed.report.session.blade_face->points[m].size(), options.tooth_stations);
  }
  // Stopped at the first face point: no blade_face at all in the session.
  AcquisitionOptions touches_only;
  touches_only.face_touches = 3U;
  const ScratchDir third;
  const Outcome none = RunAcquisition(WorldOptions(23U), third.Path("s.json"), touches_only, 0U);
  EXPECT_EQ(none.report.final_state, State::kFailed);
  EXPECT_FALSE(none.report.session.blade_face.has_value());
  EXPECT_TRUE(FileMatches(third.Path("s.json"), none.report));
}

struct FaultCase {
  const char* name;
  sim::FaultScript faults;
  const char* reason;  ///< a logged rejection contains this
};

// [utest->req~acquire.faults~1] [utest->req~sim.world~1]
TEST(AcquisitionTest, GivenEachRecoverableFault_WhenAcquiring_ThenTheRefusalsAreLoggedAndTheSessionStillCalibrates) {
  Trace("req~acquire.faults~1,req~sim.world~1");
  using Kind = sim::TrackerFault::Kind;
  std::vector<FaultCase> cases;
  cases.push_back(
      {"marker hidden for frames 10-25", {{{Kind::kHide, "marker", 10U, 25U}}, {}, {}, 12U}, "marker not visible"});
  cases.push_back({"dropped frames", {{{Kind::kDrop, "", 10U, 30U}}, {}, {}, 12U}, "dropped"});
  cases.push_back({"stale frames", {{{Kind::kStale, "", 5U, 25U}}, {}, {}, 12U}, "stale frame"});
  cases.push_back(
      {"NaN from the driver, now and then", {{{Kind::kNaN, "probe", 40U, 45U}}, {}, {}, 12U}, "pose invalid"});
  cases.push_back({"NaN from the driver, always", {{{Kind::kNaN, "probe", 0U, 100000U}}, {}, {}, 12U}, "pose invalid"});
  cases.push_back({"arm refuses stations 3, 7 and tooth stations", {{}, {3U, 7U, 33U, 40U}, {}, 12U}, "move refused"});
  cases.push_back({"frames lost while a tooth is probed",
                   {{{Kind::kDrop, "", 500U, 504U}, {Kind::kHide, "probe", 700U, 703U}}, {}, {}, 12U},
                   "probe not visible"});
  cases.push_back({"probe drifts onto the tooth slowly", {{}, {}, {}, 60U}, ""});
  ASSERT_EQ(std::size(cases), 8U);  // the table's size: an emptied or cut table fails
  for (const FaultCase& c : cases) {
    SCOPED_TRACE(c.name);
    const ScratchDir dir;
    sim::SimWorldOptions w = WorldOptions(12U);
    w.faults = c.faults;
    const Outcome o = RunAcquisition(w, dir.Path("s.json"));
    if (std::string(c.name) == "NaN from the driver, always") {  // the pivot cannot finish
      EXPECT_EQ(o.report.final_state, State::kFailed);
      EXPECT_NE(Why(o.report).find("pivot criteria not met"), std::string::npos) << Why(o.report);
      EXPECT_EQ(KindOf(o.report), AcquisitionErrorKind::kCriteriaNotMet);
    } else {
      ASSERT_EQ(o.report.final_state, State::kDone) << Why(o.report);
      EXPECT_TRUE(CalibratesNearTruth(o.report.session, o.truth));
    }
    EXPECT_TRUE(FileMatches(dir.Path("s.json"), o.report));
    if (std::string(c.reason).empty()) {
      continue;  // a drifting probe is waited for, not refused: the accuracy above is the check
    }
    const bool logged = std::any_of(o.report.rejections.begin(), o.report.rejections.end(),
                                    [&c](const Rejection& r) { return r.reason.find(c.reason) != std::string::npos; });
    EXPECT_TRUE(logged) << c.reason;
  }
}

// [utest->req~acquire.faults~1] [utest->req~acquire.resume~1]
TEST(AcquisitionTest, GivenALostDevice_WhenAcquiring_ThenItStopsWithTheReasonAndResumingFromTheFileCompletes) {
  Trace("req~acquire.faults~1,req~acquire.resume~1");
  struct Loss {
    const char* name;
    sim::FaultScript faults;
    const char* error;
  };
  const std::vector<Loss> losses = {
      {"arm lost at move 12", {{}, {}, 12U, 12U}, "arm: simulated arm disconnected"},
      {"arm lost during the teeth", {{}, {}, 40U, 12U}, "arm: simulated arm disconnected"},
      {"arm lost on the last tooth", {{}, {}, 68U, 12U}, "arm: simulated arm disconnected"},
      {"tracker cable pulled",
       {{{sim::TrackerFault::Kind::kDisconnect, "", 300U, 300U}}, {}, {}, 12U},
       "tracker: simulated tracker disconnected"},
  };
  for (const Loss& loss : losses) {
    SCOPED_TRACE(loss.name);
    const ScratchDir dir;
    const std::string path = dir.Path("s.json");
    sim::SimWorldOptions w = WorldOptions(13U);
    w.faults = loss.faults;
    const Outcome broken = RunAcquisition(w, path);
    EXPECT_EQ(broken.report.final_state, State::kFailed);
    EXPECT_NE(Why(broken.report).find(loss.error), std::string::npos) << Why(broken.report);
    EXPECT_EQ(KindOf(broken.report), AcquisitionErrorKind::kDeviceLost);
    EXPECT_TRUE(FileMatches(path, broken.report));
    // Resume with the devices back: finished phases are skipped, nothing recorded twice.
    const Outcome resumed = RunAcquisition(WorldOptions(13U), path);
    ASSERT_EQ(resumed.report.final_state, State::kDone) << Why(resumed.report);
    EXPECT_EQ(resumed.report.session.hand_eye->size(), AcquisitionOptions{}.hand_eye_stations);
    const std::vector<HandEyeStation>& he = *resumed.report.session.hand_eye;
    for (std::size_t i = 0U; i < he.size(); ++i) {
      for (std::size_t j = 0U; j < i; ++j) {
        EXPECT_GT((he[i].base_T_flange.translation() - he[j].base_T_flange.translation()).norm() +
                      RotationAngle(he[i].base_T_flange.linear().transpose() * he[j].base_T_flange.linear()),
                  1e-3);
      }
    }
    EXPECT_TRUE(FileMatches(path, resumed.report));
    EXPECT_TRUE(CalibratesNearTruth(resumed.report.session, resumed.truth));
    if (broken.report.session.hand_eye->size() == AcquisitionOptions{}.hand_eye_stations) {
      EXPECT_EQ(resumed.report.transitions.front(), "idle --hand-eye-complete--> pivot");
    }
    if (std::string(loss.name) == "arm lost on the last tooth") {
      // p1 and p2 were finished before the loss: the resumed run takes them from
      // the file (one tooth-complete each, no new sample) and records p3 only.
      ASSERT_TRUE(broken.report.session.teeth.has_value());
      const std::size_t n = AcquisitionOptions{}.tooth_stations;
      ASSERT_EQ((*broken.report.session.teeth)[0].size(), n);
      ASSERT_EQ((*broken.report.session.teeth)[1].size(), n);
      ASSERT_LT((*broken.report.session.teeth)[2].size(), n);
      const auto count = [&resumed](const std::string& event) {
        return std::count_if(
            resumed.report.transitions.begin(), resumed.report.transitions.end(),
            [&event](const std::string& t) { return t.find("--" + event + "-->") != std::string::npos; });
      };
      EXPECT_EQ(count("tooth-complete"), 2);
      EXPECT_EQ(count("all-teeth-complete"), 1);
      for (std::size_t k = 0U; k < 2U; ++k) {
        const std::vector<RecordedToothSample>& before = (*broken.report.session.teeth)[k];
        const std::vector<RecordedToothSample>& after = (*resumed.report.session.teeth)[k];
        ASSERT_EQ(after.size(), before.size());
        for (std::size_t i = 0U; i < before.size(); ++i) {
          EXPECT_TRUE(after[i].base_T_flange.isApprox(before[i].base_T_flange, 1e-12)) << "p" << (k + 1U) << " #" << i;
        }
      }
    }
  }
}

// [utest->req~acquire.stillness~1]
TEST(AcquisitionTest, GivenWindowsAtRestOrDrifting_WhenMeasuringStillness_ThenTheFittedMotionIsTheDrift) {
  Trace("req~acquire.stillness~1");
  const Vec3 at(10.0, -20.0, 30.0);
  const Vec3 velocity(0.03, -0.04, 0.0);  // 0.05 mm per frame
  std::vector<Vec3> rest;
  std::vector<Vec3> ramp;
  for (std::size_t j = 0U; j < 32U; ++j) {
    const double sign = (j % 2U == 0U) ? 1.0 : -1.0;  // a jitter with no trend
    rest.push_back(at + Vec3(0.2 * sign, 0.0, -0.1 * sign));
    ramp.push_back(at + static_cast<double>(j) * velocity);
  }
  const Stillness still = MeasureStillness(rest);
  EXPECT_TRUE(test::PointsNear(at, still.mean, 1e-12));
  EXPECT_NEAR(still.spread_mm, std::sqrt(0.05), 1e-12);
  // The alternating jitter fits a slope of Σ tⱼ(±1) / Σ tⱼ² = −16 / 2728 jitters per frame.
  EXPECT_NEAR(still.drift_mm, 31.0 * 16.0 / 2728.0 * std::sqrt(0.05), 1e-12);
  EXPECT_LT(still.drift_mm, 0.1 * AcquisitionOptions{}.still_drift_mm);
  const Stillness moving = MeasureStillness(ramp);
  EXPECT_NEAR(moving.drift_mm, 0.05 * 31.0, 1e-9);  // exactly the motion across the window
  EXPECT_NEAR(moving.spread_mm, 0.05 * std::sqrt((32.0 * 32.0 - 1.0) / 12.0), 1e-9);
  EXPECT_LT(moving.spread_mm, AcquisitionOptions{}.still_mm);  // the spread alone would pass it
  EXPECT_GT(moving.drift_mm, AcquisitionOptions{}.still_drift_mm);
}

// [utest->req~acquire.stillness~1]
TEST(AcquisitionTest, GivenTipsAddedToAStillnessWindow_WhenFullOrCleared_ThenItMeasuresOnlyTheLastFrames) {
  Trace("req~acquire.stillness~1");
  const Vec3 at(1.0, 2.0, 3.0);
  const Vec3 velocity(0.1, 0.0, 0.0);
  StillnessWindow window(4U);
  EXPECT_FALSE(window.Full());
  // A probe sliding in, then at rest: once the four frames at rest are all that
  // is held, the window measures them alone.
  for (std::size_t j = 0U; j < 6U; ++j) {
    window.Add(at + static_cast<double>(j) * velocity);
  }
  EXPECT_TRUE(window.Full());
  EXPECT_EQ(window.Size(), 4U);
  EXPECT_NEAR(window.Measure().drift_mm, 0.3, 1e-12);  // frames 2 to 5: 0.1 mm per frame
  EXPECT_TRUE(test::PointsNear(window.Measure().mean, at + 3.5 * velocity, 1e-12));
  const Vec3 rest = at + 5.0 * velocity;
  for (std::size_t j = 0U; j < 4U; ++j) {
    window.Add(rest);
  }
  EXPECT_EQ(window.Size(), 4U);
  EXPECT_NEAR(window.Measure().drift_mm, 0.0, 1e-12);
  EXPECT_NEAR(window.Measure().spread_mm, 0.0, 1e-12);
  EXPECT_TRUE(test::PointsNear(window.Measure().mean, rest, 1e-12));
  // A refused frame breaks the run of consecutive frames: the window starts again.
  window.Clear();
  EXPECT_EQ(window.Size(), 0U);
  EXPECT_FALSE(window.Full());
  window.Add(rest);
  EXPECT_FALSE(window.Full());
  // Fewer than two frames cannot show a motion: such a window holds two.
  StillnessWindow tiny(1U);
  tiny.Add(at);
  EXPECT_FALSE(tiny.Full());
  tiny.Add(at + velocity);
  EXPECT_TRUE(tiny.Full());
  EXPECT_NEAR(tiny.Measure().drift_mm, 0.1, 1e-12);
}

/// A session store in memory that refuses every store from the `refuse_from`-th on (0-based).
class MemorySink final : public SessionSink {
 public:
  explicit MemorySink(std::size_t refuse_from = std::numeric_limits<std::size_t>::max()) : refuse_from_(refuse_from) {}
  InputResult<void> Store(const Session& session) override {
    if (stored_.size() >= refuse_from_) {
      return tl::make_unexpected(InputError{"$", "the store is full", InputErrorKind::kUnwritable});
    }
    stored_.push_back(session);
    return {};
  }
  const std::vector<Session>& Stored() const { return stored_; }

 private:
  std::size_t refuse_from_;
  std::vector<Session> stored_;
};

// [utest->req~acquire.session-sink~1]
TEST(AcquisitionTest, GivenASessionSinkInMemory_WhenAcquiring_ThenEachStoreHoldsOneMoreSampleAndARefusalEndsTheRun) {
  Trace("req~acquire.session-sink~1");
  Result<std::unique_ptr<sim::SimulatedWorld>> world = sim::SimulatedWorld::Create(WorldOptions(16U));
  ASSERT_TRUE(world.has_value());
  AcquisitionOptions options;
  options.tracker_latency = WorldOptions(16U).tracker_latency;
  MemorySink sink;
  const AcquisitionReport report = Acquire((*world)->Arm(), (*world)->Tracker(), (*world)->Person(), sink,
                                           PlanStations((*world)->Home(), PlanOptions{}), options, Session{});
  ASSERT_EQ(report.final_state, State::kDone) << Why(report);
  ASSERT_EQ(sink.Stored().size(), report.writes);
  ASSERT_EQ(report.writes, Count(report.session));
  for (std::size_t k = 0U; k < sink.Stored().size(); ++k) {
    ASSERT_EQ(Count(sink.Stored()[k]), k + 1U) << k;  // the whole session so far, one sample more each time
  }
  // The last store is the session reported, sample for sample.
  EXPECT_EQ(SerializeSession(sink.Stored().back()), SerializeSession(report.session));

  // A sink that refuses its 11th store: ten samples stored, the run failed with the sink's reason.
  Result<std::unique_ptr<sim::SimulatedWorld>> again = sim::SimulatedWorld::Create(WorldOptions(16U));
  ASSERT_TRUE(again.has_value());
  MemorySink full(10U);
  const AcquisitionReport refused = Acquire((*again)->Arm(), (*again)->Tracker(), (*again)->Person(), full,
                                            PlanStations((*again)->Home(), PlanOptions{}), options, Session{});
  EXPECT_EQ(refused.final_state, State::kFailed);
  EXPECT_EQ(KindOf(refused), AcquisitionErrorKind::kSessionUnwritable);
  EXPECT_EQ(Why(refused), "the store is full");
  EXPECT_EQ(refused.writes, 10U);
  EXPECT_EQ(full.Stored().size(), 10U);
  EXPECT_EQ(refused.transitions.back(), "sampling-hand-eye --fault--> failed");
}

// [utest->req~acquire.stillness~1]
TEST(AcquisitionTest, GivenASlowApproachOntoEachTooth_WhenAcquiring_ThenEveryTouchIsRecordedAtRestOrRefused) {
  Trace("req~acquire.stillness~1");
  for (const std::size_t approach : {100U, 300U}) {
    SCOPED_TRACE(approach);
    const ScratchDir dir;
    sim::SimWorldOptions w = WorldOptions(3U);
    w.faults.wobble_frames = approach;  // 15 mm in `approach` frames: 0.15 and 0.05 mm per frame
    const Outcome o = RunAcquisition(w, dir.Path("s.json"));
    ASSERT_EQ(o.report.final_state, State::kDone) << Why(o.report);
    // Every recorded touch is where the tooth is, not on the way to it.
    const Pose tracker_T_base = o.truth.base_T_tracker.inverse(Eigen::Isometry);
    double worst = 0.0;
    for (std::size_t k = 0U; k < 3U; ++k) {
      for (const RecordedToothSample& s : (*o.report.session.teeth)[k]) {
        const Vec3 truth = tracker_T_base * (s.base_T_flange * o.truth.flange_p[k]);
        worst = std::max(worst, (*s.tracker_p_tip - truth).norm());
      }
    }
    EXPECT_LT(worst, 1.0) << "a tooth sample " << worst << " mm from its tooth";
    EXPECT_TRUE(CalibratesNearTruth(o.report.session, o.truth));
  }
  // An approach that outlasts the wait (0.025 mm per frame, 1.6 mm across a window,
  // for 600 frames; 200 allowed): every station refused with the figure, never recorded.
  const ScratchDir dir;
  sim::SimWorldOptions w = WorldOptions(3U);
  w.faults.wobble_frames = 600U;
  AcquisitionOptions options;
  options.tooth_max_frames = 200U;
  const Outcome o = RunAcquisition(w, dir.Path("s.json"), options);
  EXPECT_EQ(o.report.final_state, State::kFailed);
  ASSERT_TRUE(o.report.session.teeth.has_value());
  EXPECT_TRUE((*o.report.session.teeth)[0].empty());
  const bool figure = std::any_of(o.report.rejections.begin(), o.report.rejections.end(), [](const Rejection& r) {
    return r.reason.find("no still probe within 200 frames (last: probe not still: moved ") != std::string::npos;
  });
  EXPECT_TRUE(figure);
}

// [utest->req~acquire.recording~1]
TEST(AcquisitionTest, GivenASessionOfAnotherRecordingOrSetup_WhenResuming_ThenRefusedWithTheFieldAndTheFileUntouched) {
  Trace("req~acquire.recording~1");
  const ScratchDir dir;
  const std::string path = dir.Path("s.json");
  sim::SimWorldOptions stopped = WorldOptions(13U);
  stopped.faults.disconnect_at = 12U;
  const Outcome broken = RunAcquisition(stopped, path);
  ASSERT_EQ(broken.report.final_state, State::kFailed);
  const InputResult<Session> on_file = ParseSession(test::ReadFile(path));
  ASSERT_TRUE(on_file.has_value());
  ASSERT_TRUE(on_file->recording.has_value());
  EXPECT_EQ(on_file->recording->tracker_serial, "world seed 13");
  EXPECT_EQ(on_file->recording->arm_model, "sawcal simulated AUBO-i5");
  EXPECT_EQ(on_file->recording->probe_tool, "probe");
  const std::string before = test::ReadFile(path);
  // Another world (the seed names it).
  const Outcome other = RunAcquisition(WorldOptions(14U), path);
  EXPECT_EQ(other.report.final_state, State::kFailed);
  ASSERT_TRUE(other.report.error.has_value());
  EXPECT_EQ(other.report.error->kind, AcquisitionErrorKind::kResumeRefused);
  EXPECT_EQ(other.report.error->path, "recording.tracker.serial");
  EXPECT_NE(Why(other.report).find("on file 'world seed 13', now 'world seed 14'"), std::string::npos)
      << Why(other.report);
  EXPECT_EQ(other.report.writes, 0U);
  EXPECT_EQ(test::ReadFile(path), before);
  // An eye-in-hand file, and a file that names no recording.
  Session in_hand = *on_file;
  in_hand.setup = HandEyeSetup::kEyeInHand;
  Session anonymous = *on_file;
  anonymous.recording.reset();
  const Recording current = *on_file->recording;
  const InputResult<void> setup = CheckResume(in_hand, current);
  ASSERT_FALSE(setup.has_value());
  EXPECT_EQ(setup.error().path, "setup");
  const InputResult<void> missing = CheckResume(anonymous, current);
  ASSERT_FALSE(missing.has_value());
  EXPECT_EQ(missing.error().path, "recording");
  EXPECT_NE(missing.error().reason.find("missing"), std::string::npos);
  Recording renamed = current;
  renamed.probe_tool = "stylus";
  const InputResult<void> tool = CheckResume(*on_file, renamed);
  ASSERT_FALSE(tool.has_value());
  EXPECT_EQ(tool.error().path, "recording.probe_tool");
  // The same recording resumes; an empty file starts afresh whatever it says.
  EXPECT_TRUE(CheckResume(*on_file, current).has_value());
  EXPECT_TRUE(CheckResume(Session{}, current).has_value());
  const Outcome same = RunAcquisition(WorldOptions(13U), path);
  EXPECT_EQ(same.report.final_state, State::kDone) << Why(same.report);
}

// [utest->req~acquire.recording~1]
TEST(AcquisitionTest,
     GivenOnlySomeSectionsHoldSamples_WhenCheckingAResume_ThenAnySampleCountsAndOnlyARecordingOrSampleIsChecked) {
  Trace("req~acquire.recording~1");
  Recording current;
  current.tracker_model = "NDI Combined API tracker";
  current.tracker_serial = "world seed 5";
  current.arm_model = "sawcal simulated AUBO-i5";
  current.arm_serial = "arm 5";
  current.marker_tool = "marker";
  current.probe_tool = "probe";
  // An eye-in-hand file is refused as soon as it holds one sample, in whichever
  // section: the samples are found past empty sections.
  Session pivot_only;
  pivot_only.setup = HandEyeSetup::kEyeInHand;
  pivot_only.hand_eye = std::vector<HandEyeStation>{};
  pivot_only.pivot = std::vector<Pose>{Pose::Identity()};
  Session tooth_only;
  tooth_only.setup = HandEyeSetup::kEyeInHand;
  tooth_only.pivot = std::vector<Pose>{};
  tooth_only.teeth = std::array<std::vector<RecordedToothSample>, 3>{};
  (*tooth_only.teeth)[1].push_back(RecordedToothSample{});
  for (const Session* s : {&pivot_only, &tooth_only}) {
    const InputResult<void> refused = CheckResume(*s, current);
    ASSERT_FALSE(refused.has_value());
    EXPECT_EQ(refused.error().path, "setup");
    EXPECT_NE(refused.error().reason.find("'eye-in-hand'"), std::string::npos) << refused.error().reason;
  }
  // Empty sections only and no recording: nothing was recorded, the file starts afresh.
  Session empty_sections;
  empty_sections.setup = HandEyeSetup::kEyeInHand;
  empty_sections.hand_eye = std::vector<HandEyeStation>{};
  empty_sections.teeth = std::array<std::vector<RecordedToothSample>, 3>{};
  EXPECT_TRUE(CheckResume(empty_sections, current).has_value());
  // No sample but a recording: the recording is still checked against the devices.
  Session recorded_only;
  recorded_only.recording = current;
  recorded_only.recording->tracker_serial = "world seed 6";
  const InputResult<void> other = CheckResume(recorded_only, current);
  ASSERT_FALSE(other.has_value());
  EXPECT_EQ(other.error().path, "recording.tracker.serial");
  EXPECT_NE(other.error().reason.find("on file 'world seed 6', now 'world seed 5'"), std::string::npos)
      << other.error().reason;
  recorded_only.recording = current;
  EXPECT_TRUE(CheckResume(recorded_only, current).has_value());
}

// [utest->req~session.one-recording~1]
TEST(AcquisitionTest, GivenARecording_WhenStartedAndResumed_ThenOneIdTagsEverySampleAndAnUntaggedFileStaysUntagged) {
  Trace("req~session.one-recording~1");
  const ScratchDir dir;
  const std::string path = dir.Path("s.json");
  sim::SimWorldOptions stopped = WorldOptions(13U);
  stopped.faults.disconnect_at = 12U;
  ASSERT_EQ(RunAcquisition(stopped, path).report.final_state, State::kFailed);
  const InputResult<Session> first = ParseSession(test::ReadFile(path));
  ASSERT_TRUE(first.has_value()) << first.error().path << ": " << first.error().reason;
  Recording fields = *first->recording;
  fields.id.clear();
  EXPECT_EQ(first->recording->id, RecordingIdOf(fields, 0U));
  const Outcome resumed = RunAcquisition(WorldOptions(13U), path);
  ASSERT_EQ(resumed.report.final_state, State::kDone) << Why(resumed.report);
  const InputResult<Session> done = ParseSession(test::ReadFile(path));  // every sample carries the one id
  ASSERT_TRUE(done.has_value()) << done.error().path << ": " << done.error().reason;
  EXPECT_EQ(done->recording->id, first->recording->id);
  // A file from before the id: resumed, and nothing tagged, so it still parses.
  Session old = *first;
  old.recording->id.clear();
  const std::string old_path = dir.Write("old.json", SerializeSession(old));
  ASSERT_EQ(RunAcquisition(WorldOptions(13U), old_path).report.final_state, State::kDone);
  const InputResult<Session> old_done = ParseSession(test::ReadFile(old_path));
  ASSERT_TRUE(old_done.has_value()) << old_done.error().path << ": " << old_done.error().reason;
  EXPECT_TRUE(old_done->recording->id.empty());
  // The id depends on every field and on the nonce, and on where fields end.
  const std::string base = RecordingIdOf(fields, 0U);
  EXPECT_TRUE(IsRecordingId(base)) << base;
  EXPECT_EQ(RecordingIdOf(fields, 0U), base);
  EXPECT_NE(RecordingIdOf(fields, 1U), base);
  EXPECT_NE(RecordingIdOf(fields, std::uint64_t{1} << 63U), base);
  for (std::string Recording::*member : {&Recording::tracker_model, &Recording::tracker_serial, &Recording::arm_model,
                                         &Recording::arm_serial, &Recording::marker_tool, &Recording::probe_tool}) {
    Recording changed = fields;
    changed.*member += "x";
    EXPECT_NE(RecordingIdOf(changed, 0U), base);
  }
  Recording a = fields;
  a.marker_tool = "ab";
  a.probe_tool = "c";
  Recording b = fields;
  b.marker_tool = "a";
  b.probe_tool = "bc";
  EXPECT_NE(RecordingIdOf(a, 0U), RecordingIdOf(b, 0U));
}

// [utest->req~acquire.resume~1]
TEST(AcquisitionTest,
     GivenACompleteSessionOnFile_WhenAcquiringAgain_ThenEveryPhaseIsTakenFromTheFileAndNothingIsWritten) {
  Trace("req~acquire.resume~1");
  const ScratchDir dir;
  const std::string path = dir.Path("s.json");
  const Outcome first = RunAcquisition(WorldOptions(16U), path);
  ASSERT_EQ(first.report.final_state, State::kDone) << Why(first.report);
  const std::string before = test::ReadFile(path);
  const Outcome again = RunAcquisition(WorldOptions(16U), path);
  ASSERT_EQ(again.report.final_state, State::kDone) << Why(again.report);
  EXPECT_EQ(again.report.writes, 0U);
  EXPECT_TRUE(again.report.rejections.empty());
  EXPECT_EQ(test::ReadFile(path), before);
  const std::vector<std::string> expected = {
      "idle --hand-eye-complete--> pivot",
      "pivot --pivot-complete--> moving-tooth",
      "moving-tooth --tooth-complete--> moving-tooth",
      "moving-tooth --tooth-complete--> moving-tooth",
      "moving-tooth --all-teeth-complete--> done",
  };
  EXPECT_EQ(again.report.transitions, expected);
}

// [utest->req~acquire.faults~1]
TEST(AcquisitionTest, GivenAPlanTooShort_WhenAcquiring_ThenItStopsWithThePlanExhaustedAndTheCount) {
  Trace("req~acquire.faults~1");
  const ScratchDir dir;
  AcquisitionOptions options;
  options.hand_eye_stations = 60U;  // the plan has 45
  const Outcome o = RunAcquisition(WorldOptions(14U), dir.Path("s.json"), options);
  EXPECT_EQ(o.report.final_state, State::kFailed);
  EXPECT_NE(Why(o.report).find("hand-eye plan exhausted"), std::string::npos) << Why(o.report);
  EXPECT_NE(Why(o.report).find("of 60 stations"), std::string::npos) << Why(o.report);
  EXPECT_EQ(KindOf(o.report), AcquisitionErrorKind::kPlanExhausted);
  EXPECT_TRUE(FileMatches(dir.Path("s.json"), o.report));
}

/// An arm in front of another that fails chosen calls: ReadFlange / Status call
/// number n (0-based, counted separately) gives the error instead.
class FlakyArm final : public hw::Arm {
 public:
  FlakyArm(hw::Arm& inner, std::vector<std::size_t> bad_reads, std::vector<std::size_t> bad_status,
           hw::DeviceErrorKind kind, std::optional<std::size_t> jolt_read = std::nullopt)
      : inner_(inner),
        bad_reads_(std::move(bad_reads)),
        bad_status_(std::move(bad_status)),
        kind_(kind),
        jolt_read_(jolt_read) {}
  hw::DeviceResult<hw::FlangeSample> ReadFlange(hw::Timeout timeout) override {
    const std::size_t n = reads_++;
    if (std::find(bad_reads_.begin(), bad_reads_.end(), n) != bad_reads_.end()) {
      return tl::make_unexpected(hw::DeviceError{kind_, "scripted read failure"});
    }
    hw::DeviceResult<hw::FlangeSample> r = inner_.ReadFlange(timeout);
    if (r && jolt_read_ && (n == *jolt_read_)) {
      r->base_T_flange.translation().x() += 5.0;  // someone bumped the arm
    }
    return r;
  }
  hw::DeviceResult<void> MoveTo(const Pose& target, hw::Timeout timeout) override {
    return inner_.MoveTo(target, timeout);
  }
  hw::DeviceIdentity Identity() const override { return inner_.Identity(); }
  hw::DeviceResult<hw::ArmStatus> Status(hw::Timeout timeout) override {
    const std::size_t n = status_++;
    if (std::find(bad_status_.begin(), bad_status_.end(), n) != bad_status_.end()) {
      return tl::make_unexpected(hw::DeviceError{kind_, "scripted status failure"});
    }
    return inner_.Status(timeout);
  }

 private:
  hw::Arm& inner_;
  std::vector<std::size_t> bad_reads_;
  std::vector<std::size_t> bad_status_;
  hw::DeviceErrorKind kind_;
  std::optional<std::size_t> jolt_read_;
  std::size_t reads_{0U};
  std::size_t status_{0U};
};

AcquisitionReport RunWithArm(std::uint64_t seed, const std::string& path, std::vector<std::size_t> bad_reads,
                             std::vector<std::size_t> bad_status, hw::DeviceErrorKind kind,
                             std::optional<std::size_t> jolt = std::nullopt,
                             AcquisitionOptions options = AcquisitionOptions{}) {
  Result<std::unique_ptr<sim::SimulatedWorld>> world = sim::SimulatedWorld::Create(WorldOptions(seed));
  EXPECT_TRUE(world.has_value());
  FlakyArm arm((*world)->Arm(), std::move(bad_reads), std::move(bad_status), kind, jolt);
  SessionFile file(path);
  options.tracker_latency = WorldOptions(seed).tracker_latency;
  return Acquire(arm, (*world)->Tracker(), (*world)->Person(), file, PlanStations((*world)->Home(), PlanOptions{}),
                 options, Session{});
}

// [utest->req~acquire.faults~1]
TEST(AcquisitionTest, GivenArmReadsThatTimeOutOrFail_WhenAcquiring_ThenTheyAreRefusedOrEndTheRunWithTheReason) {
  Trace("req~acquire.faults~1");
  const ScratchDir dir;
  // Timeouts scattered over the settle checks and the sampling reads of every phase: refused, retried.
  std::vector<std::size_t> reads = {2U};  // the first hand–eye sample read (after two settle reads)
  for (std::size_t n = 100U; n < 400U; n += 5U) {
    reads.push_back(n);  // settle and sample reads of the later phases
  }
  const AcquisitionReport flaky = RunWithArm(16U, dir.Path("a.json"), reads, {}, hw::DeviceErrorKind::kTimeout);
  const AcquisitionReport status_flaky =
      RunWithArm(16U, dir.Path("b.json"), {}, {0U, 5U, 40U, 90U}, hw::DeviceErrorKind::kTimeout);
  EXPECT_EQ(status_flaky.final_state, State::kDone) << Why(status_flaky);
  EXPECT_EQ(flaky.final_state, State::kDone) << Why(flaky);
  EXPECT_TRUE(std::any_of(flaky.rejections.begin(), flaky.rejections.end(),
                          [](const Rejection& r) { return r.reason == "arm: scripted read failure"; }))
      << flaky.rejections.size() << " " << (flaky.rejections.empty() ? "" : flaky.rejections.front().reason);
  // The link lost at a read: settle check, hand–eye sample, tooth sample.
  for (const std::size_t at : {0U, 2U, 200U}) {
    SCOPED_TRACE(at);
    const AcquisitionReport lost =
        RunWithArm(16U, dir.Path("l" + std::to_string(at) + ".json"), {at}, {}, hw::DeviceErrorKind::kDisconnected);
    EXPECT_EQ(lost.final_state, State::kFailed);
    EXPECT_EQ(Why(lost), "arm: scripted read failure");
    EXPECT_EQ(KindOf(lost), AcquisitionErrorKind::kDeviceLost);
  }
  const AcquisitionReport status_lost =
      RunWithArm(16U, dir.Path("s.json"), {}, {3U}, hw::DeviceErrorKind::kDisconnected);
  EXPECT_EQ(Why(status_lost), "arm: scripted status failure");
}

// [utest->req~acquire.workflow~1]
TEST(AcquisitionTest,
     GivenUnpairedTimesNoisyQualityOrAnArmThatMoves_WhenSampling_ThenEachSampleIsRefusedWithItsReason) {
  Trace("req~acquire.workflow~1");
  const ScratchDir dir;
  AcquisitionOptions skewed;
  skewed.tracker_latency = std::chrono::milliseconds(80);  // wrongly assumed: every pair looks 77 ms apart
  Result<std::unique_ptr<sim::SimulatedWorld>> world = sim::SimulatedWorld::Create(WorldOptions(17U));
  ASSERT_TRUE(world.has_value());
  SessionFile skewed_file(dir.Path("a.json"));
  const AcquisitionReport unpaired = Acquire((*world)->Arm(), (*world)->Tracker(), (*world)->Person(), skewed_file,
                                             PlanStations((*world)->Home(), PlanOptions{}), skewed, Session{});
  EXPECT_EQ(unpaired.final_state, State::kFailed);
  ASSERT_FALSE(unpaired.rejections.empty());
  EXPECT_NE(unpaired.rejections.back().reason.find("ms apart (limit 20"), std::string::npos)
      << unpaired.rejections.back().reason;
  EXPECT_NE(Why(unpaired).find("hand-eye plan exhausted: 0 of 30"), std::string::npos) << Why(unpaired);

  {
    const Outcome full = RunAcquisition(WorldOptions(17U), dir.Path("full.json"));
    ASSERT_EQ(full.report.final_state, State::kDone);
    Session partial = full.report.session;
    partial.teeth.reset();
    Result<std::unique_ptr<sim::SimulatedWorld>> again = sim::SimulatedWorld::Create(WorldOptions(17U));
    ASSERT_TRUE(again.has_value());
    AcquisitionOptions late = skewed;
    SessionFile late_file(dir.Path("late.json"));
    late.tooth_max_frames = 80U;
    const AcquisitionReport r = Acquire((*again)->Arm(), (*again)->Tracker(), (*again)->Person(), late_file,
                                        PlanStations((*again)->Home(), PlanOptions{}), late, partial);
    EXPECT_EQ(r.final_state, State::kFailed);
    EXPECT_NE(Why(r).find("tooth p1 plan exhausted: 0 of 15"), std::string::npos) << Why(r);
    EXPECT_NE(r.rejections.back().reason.find("no still probe within 80 frames (last: robot and tracker"),
              std::string::npos)
        << r.rejections.back().reason;
  }

  AcquisitionOptions strict;
  strict.max_quality_mm = 1e-6;
  const Outcome noisy = RunAcquisition(WorldOptions(17U), dir.Path("b.json"), strict);
  EXPECT_EQ(noisy.report.final_state, State::kFailed);
  EXPECT_NE(noisy.report.rejections.front().reason.find("quality"), std::string::npos);

  // Bumped while a tooth is probed: 30 hand-eye stations take reads 0-89 (two settle reads and one
  // sample each), tooth station j reads 90 + 3j and 91 + 3j to settle and 92 + 3j for its sample.
  const AcquisitionReport bumped = RunWithArm(17U, dir.Path("c.json"), {}, {}, hw::DeviceErrorKind::kTimeout, 152U);
  EXPECT_EQ(bumped.final_state, State::kDone) << Why(bumped);
  EXPECT_TRUE(std::any_of(bumped.rejections.begin(), bumped.rejections.end(),
                          [](const Rejection& r) { return r.reason == "the arm moved while the tooth was probed"; }));
  // A jolt either breaks a settle check (the station is settled again) or a sample (refused).
  const AcquisitionReport settle = RunWithArm(17U, dir.Path("d.json"), {}, {}, hw::DeviceErrorKind::kTimeout, 1U);
  EXPECT_EQ(settle.final_state, State::kDone) << Why(settle);
}

// [utest->req~acquire.workflow~1]
TEST(AcquisitionTest, GivenAnArmThatNeverSettles_WhenAcquiring_ThenEveryStationIsSkippedWithTheReason) {
  Trace("req~acquire.workflow~1");
  const ScratchDir dir;
  sim::SimWorldOptions w = WorldOptions(18U);
  w.robot_sigma_mm = 2.0;  // every flange read jumps by millimetres
  const Outcome o = RunAcquisition(w, dir.Path("s.json"));
  EXPECT_EQ(o.report.final_state, State::kFailed);
  EXPECT_EQ(o.report.rejections.front().reason, "the arm did not settle");
}

/// An operator who moves the arm by hand as a hand-guided world's does, and
/// records every prompt it was shown.
class RecordingOperator final : public hw::Operator {
 public:
  explicit RecordingOperator(hw::Operator& inner) : inner_(inner) {}
  void Show(const hw::Prompt& prompt) override {
    shown.push_back(prompt);
    inner_.Show(prompt);
  }
  std::vector<hw::Prompt> shown;

 private:
  hw::Operator& inner_;
};

// [utest->req~acquire.hand-guided~1] [utest->req~sim.world~1]
TEST(AcquisitionTest, GivenAHandGuidedArm_WhenAcquiring_ThenNoMoveIsAskedEachStationIsNewAndTheSessionCalibrates) {
  Trace("req~acquire.hand-guided~1,req~sim.world~1");
  const ScratchDir dir;
  sim::SimWorldOptions wo = WorldOptions(21U);
  wo.hand_guided = true;
  Result<std::unique_ptr<sim::SimulatedWorld>> world = sim::SimulatedWorld::Create(wo);
  ASSERT_TRUE(world.has_value());
  sim::SimulatedWorld& w = **world;
  // The arm refuses every move: an acquisition that asked for one would log it.
  EXPECT_FALSE(w.Arm().MoveTo(w.Home(), hw::Timeout{100}).has_value());
  const hw::DeviceResult<hw::ArmStatus> status = w.Arm().Status(hw::Timeout{100});
  ASSERT_TRUE(status.has_value());
  EXPECT_EQ(status->state, hw::ArmState::kIdle);  // read through to the simulated arm
  AcquisitionOptions options;
  options.hand_guided = true;
  options.tracker_latency = wo.tracker_latency;
  options.guided_max_reads = 200U;
  SessionFile file(dir.Path("s.json"));
  RecordingOperator person(w.Person());
  const AcquisitionReport report =
      Acquire(w.Arm(), w.Tracker(), person, file, PlanStations(w.Home(), PlanOptions{}), options, Session{});
  ASSERT_EQ(report.final_state, State::kDone) << Why(report);
  for (const Rejection& r : report.rejections) {
    EXPECT_EQ(r.reason.find("move refused"), std::string::npos) << r.reason;
  }
  EXPECT_EQ(report.session.hand_eye->size(), options.hand_eye_stations);
  // Every station of a phase at least 5 deg and 10 mm from every other one of it.
  const auto distinct = [&options](const auto& samples) {
    for (std::size_t a = 0U; a < samples.size(); ++a) {
      for (std::size_t b = a + 1U; b < samples.size(); ++b) {
        const Pose& pa = samples[a].base_T_flange;
        const Pose& pb = samples[b].base_T_flange;
        const double deg = ToDegrees(RotationAngle(pa.linear().transpose() * pb.linear()));
        if ((deg < options.guided_min_deg) || ((pa.translation() - pb.translation()).norm() < options.guided_min_mm)) {
          return false;
        }
      }
    }
    return true;
  };
  EXPECT_TRUE(distinct(*report.session.hand_eye));
  for (const auto& tooth : *report.session.teeth) {
    EXPECT_EQ(tooth.size(), options.tooth_stations);
    EXPECT_TRUE(distinct(tooth));
  }
  EXPECT_TRUE(CalibratesNearTruth(report.session, w.Truth()));
  EXPECT_TRUE(FileMatches(dir.Path("s.json"), report));
  // The operator was asked to move the arm before every station, with what the phase still lacks.
  std::size_t move_prompts = 0U;
  bool named_an_axis = false;
  for (const hw::Prompt& p : person.shown) {
    if (p.instruction == hw::Instruction::kMoveArm) {
      ++move_prompts;
      EXPECT_NE(p.text.find("stations recorded"), std::string::npos) << p.text;
      named_an_axis = named_an_axis || (p.text.find("turned least about the flange's") != std::string::npos);
    }
  }
  EXPECT_GE(move_prompts, options.hand_eye_stations + 3U * options.tooth_stations);
  EXPECT_TRUE(named_an_axis);
}

/// An operator who asks to stop after `prompts` prompts (a terminal's q).
class StoppingOperator final : public hw::Operator {
 public:
  StoppingOperator(hw::Operator& inner, std::size_t prompts) : inner_(inner), left_(prompts) {}
  void Show(const hw::Prompt& prompt) override {
    left_ -= (left_ > 0U) ? 1U : 0U;
    inner_.Show(prompt);
  }
  bool StopRequested() override { return left_ == 0U; }

 private:
  hw::Operator& inner_;
  std::size_t left_;
};

// [utest->req~acquire.faults~1] [utest->req~acquire.resume~1]
TEST(AcquisitionTest, GivenTheOperatorAsksToStopInEachPhase_WhenAcquiring_ThenItStopsThereAndResumingCompletes) {
  Trace("req~acquire.faults~1,req~acquire.resume~1");
  // Prompts: 1 put away (hand-eye), then 1 pivot, then per tooth station "arm moving" and "touch".
  for (const std::size_t prompts : {1U, 2U, 5U}) {
    const ScratchDir dir;
    const std::string path = dir.Path("s.json");
    Result<std::unique_ptr<sim::SimulatedWorld>> world = sim::SimulatedWorld::Create(WorldOptions(23U));
    ASSERT_TRUE(world.has_value());
    sim::SimulatedWorld& w = **world;
    AcquisitionOptions options;
    options.tracker_latency = WorldOptions(23U).tracker_latency;
    StoppingOperator person(w.Person(), prompts);
    SessionFile file(path);
    const AcquisitionReport report =
        Acquire(w.Arm(), w.Tracker(), person, file, PlanStations(w.Home(), PlanOptions{}), options, Session{});
    EXPECT_EQ(KindOf(report), AcquisitionErrorKind::kStopped) << prompts << ": " << Why(report);
    EXPECT_EQ(Why(report), "stopped by the operator");
    EXPECT_EQ(report.transitions.back().substr(report.transitions.back().find(" --")), " --abort--> failed");
    const std::size_t before = Count(report.session);
    if (before > 0U) {
      EXPECT_TRUE(FileMatches(path, report));
    }
    const Outcome resumed = RunAcquisition(WorldOptions(23U), path);
    EXPECT_EQ(resumed.report.final_state, State::kDone) << Why(resumed.report);
    EXPECT_GE(Count(resumed.report.session), before);
  }
}

/// An operator who records the phases' progress reports, and asks to stop
/// after `prompts` prompts (0: never).
class ProgressOperator final : public hw::Operator {
 public:
  ProgressOperator(hw::Operator& inner, std::size_t prompts) : inner_(inner), left_(prompts), stops_(prompts > 0U) {}
  void Show(const hw::Prompt& prompt) override {
    left_ -= (left_ > 0U) ? 1U : 0U;
    inner_.Show(prompt);
  }
  bool StopRequested() override { return stops_ && (left_ == 0U); }
  void Progress(const hw::PhaseProgress& progress) override { reports.push_back(progress); }
  std::vector<hw::PhaseProgress> reports;

 private:
  hw::Operator& inner_;
  std::size_t left_;
  bool stops_;
};

/// An arm that refuses its moves number `from` to `to` (1-based) and obeys the others.
class RefusingArm final : public hw::Arm {
 public:
  RefusingArm(hw::Arm& inner, std::size_t from, std::size_t to) : inner_(inner), from_(from), to_(to) {}
  hw::DeviceResult<hw::FlangeSample> ReadFlange(hw::Timeout timeout) override { return inner_.ReadFlange(timeout); }
  hw::DeviceResult<void> MoveTo(const Pose& p, hw::Timeout t) override {
    ++moves_;
    if ((moves_ >= from_) && (moves_ <= to_)) {
      return tl::make_unexpected(hw::DeviceError{hw::DeviceErrorKind::kDevice, "target out of reach"});
    }
    return inner_.MoveTo(p, t);
  }
  hw::DeviceResult<hw::ArmStatus> Status(hw::Timeout timeout) override { return inner_.Status(timeout); }
  hw::DeviceIdentity Identity() const override { return inner_.Identity(); }

 private:
  hw::Arm& inner_;
  std::size_t from_;
  std::size_t to_;
  std::size_t moves_{0U};
};

// [utest->req~acquire.phase-progress~1]
TEST(AcquisitionTest, GivenFacePointsAndRefusedMoves_WhenAcquiring_ThenEachPhaseEndsWithOneProgressReportInOrder) {
  Trace("req~acquire.phase-progress~1");
  const ScratchDir dir;
  sim::SimWorldOptions wo = WorldOptions(24U);
  wo.face_marks = 1U;
  Result<std::unique_ptr<sim::SimulatedWorld>> world = sim::SimulatedWorld::Create(wo);
  ASSERT_TRUE(world.has_value());
  sim::SimulatedWorld& w = **world;
  AcquisitionOptions options;
  options.tracker_latency = wo.tracker_latency;
  options.face_points = 1U;
  options.face_touches = 1U;
  PlanOptions plan;
  plan.face_points = 1U;
  plan.face_touches = 1U;
  ProgressOperator person(w.Person(), 0U);
  RefusingArm arm(w.Arm(), 2U, 3U);  // two hand–eye stations skipped
  SessionFile file(dir.Path("s.json"));
  const AcquisitionReport report =
      Acquire(arm, w.Tracker(), person, file, PlanStations(w.Home(), plan), options, Session{});
  ASSERT_EQ(report.final_state, State::kDone) << Why(report);
  const std::array<const char*, 7> names = {"hand-eye", "pivot",        "tooth p1",    "tooth p2",
                                            "tooth p3", "face point 1", "face touch 1"};
  ASSERT_EQ(person.reports.size(), names.size());
  for (std::size_t k = 0U; k < names.size(); ++k) {
    const hw::PhaseProgress& p = person.reports[k];
    EXPECT_EQ(p.phase, k + 1U);
    EXPECT_EQ(p.phases, names.size());
    EXPECT_EQ(p.name, names[k]);
    const std::string line = hw::ProgressLine(p);
    EXPECT_EQ(line, "progress: phase " + std::to_string(k + 1U) + " of 7 done: " + names[k] + " (" + p.detail + ")");
    EXPECT_FALSE(hw::ParsePromptLine("sawcal: " + line).has_value()) << line;
  }
  EXPECT_EQ(person.reports[0].detail, "30 of 30 stations, 2 skipped");
  EXPECT_EQ(person.reports[1].detail.rfind(std::to_string(report.session.pivot->size()) + " samples, spread ", 0U), 0U)
      << person.reports[1].detail;
  const std::string teeth = std::to_string(options.tooth_stations);
  EXPECT_EQ(person.reports[2].detail, teeth + " of " + teeth + " stations, 0 skipped");
  EXPECT_EQ(person.reports[6].detail, "1 of 1 stations, 0 skipped");
}

// [utest->req~acquire.phase-progress~1]
TEST(AcquisitionTest, GivenARunStoppedInToothP1_WhenResumed_ThenOnlyEndedPhasesReportAndThoseOnFileSaySo) {
  Trace("req~acquire.phase-progress~1");
  const ScratchDir dir;
  const std::string path = dir.Path("s.json");
  std::vector<hw::PhaseProgress> first;
  std::vector<hw::PhaseProgress> second;
  // Prompts: hand-eye's, the pivot's, then tooth p1's "arm moving" and touch; the fifth stops in tooth p1.
  for (const std::size_t prompts : {5U, 0U}) {
    Result<std::unique_ptr<sim::SimulatedWorld>> world = sim::SimulatedWorld::Create(WorldOptions(25U));
    ASSERT_TRUE(world.has_value());
    sim::SimulatedWorld& w = **world;
    const Session resume = ResumeFrom(path);
    AcquisitionOptions options;
    options.tracker_latency = WorldOptions(25U).tracker_latency;
    ProgressOperator person(w.Person(), prompts);
    SessionFile file(path);
    const AcquisitionReport report =
        Acquire(w.Arm(), w.Tracker(), person, file, PlanStations(w.Home(), PlanOptions{}), options, resume);
    EXPECT_EQ(KindOf(report), (prompts > 0U) ? std::optional(AcquisitionErrorKind::kStopped) : std::nullopt)
        << Why(report);
    ((prompts > 0U) ? first : second) = person.reports;
  }
  ASSERT_EQ(first.size(), 2U);  // hand-eye and pivot ended; tooth p1 did not
  EXPECT_EQ(first[0].name, "hand-eye");
  EXPECT_EQ(first[1].name, "pivot");
  EXPECT_EQ(first[1].phases, 5U);
  ASSERT_EQ(second.size(), 5U);
  EXPECT_EQ(second[0].detail, "resumed: 30 stations on file");
  EXPECT_EQ(second[1].detail.rfind("resumed: ", 0U), 0U) << second[1].detail;
  EXPECT_NE(second[1].detail.find(" samples on file"), std::string::npos) << second[1].detail;
  EXPECT_EQ(second[2].name, "tooth p1");
  EXPECT_EQ(second[2].detail.rfind("resumed: ", 0U), std::string::npos) << second[2].detail;  // ended in this run
  EXPECT_EQ(second[4].phase, 5U);
}

/// An arm held at one pose by hand (never moved): read only.
class HeldArm final : public hw::Arm {
 public:
  explicit HeldArm(const Pose& at) : at_(at) {}
  hw::DeviceResult<hw::FlangeSample> ReadFlange(hw::Timeout /*timeout*/) override {
    ++reads;
    if ((fail_from > 0U) && (reads >= fail_from)) {
      // A read that times out now and then, then the link gone for good.
      const bool gone = reads >= fail_from + kFlakyReads;
      return tl::make_unexpected(
          hw::DeviceError{gone ? hw::DeviceErrorKind::kDisconnected : hw::DeviceErrorKind::kTimeout,
                          gone ? "cable pulled" : "no answer"});
    }
    return hw::FlangeSample{at_, std::chrono::steady_clock::now()};
  }
  /// The read from which reads fail (0: never): kFlakyReads timeouts, then disconnected.
  std::size_t fail_from{0U};
  static constexpr std::size_t kFlakyReads = 3U;
  hw::DeviceResult<void> MoveTo(const Pose& /*p*/, hw::Timeout /*t*/) override {
    ++moves;
    return tl::make_unexpected(hw::DeviceError{hw::DeviceErrorKind::kDevice, "hand-guided"});
  }
  hw::DeviceResult<hw::ArmStatus> Status(hw::Timeout /*timeout*/) override { return hw::ArmStatus{}; }
  hw::DeviceIdentity Identity() const override { return {"held", "1"}; }
  std::size_t reads{0U};
  std::size_t moves{0U};

 private:
  Pose at_;
};

// [utest->req~acquire.hand-guided~1]
TEST(AcquisitionTest, GivenAnArmHeldAtOnePose_WhenAcquiringHandGuided_ThenTheSecondStationIsRefusedAsNotNewAndSkipped) {
  Trace("req~acquire.hand-guided~1");
  const ScratchDir dir;
  Result<std::unique_ptr<sim::SimulatedWorld>> world = sim::SimulatedWorld::Create(WorldOptions(22U));
  ASSERT_TRUE(world.has_value());
  sim::SimulatedWorld& w = **world;
  HeldArm arm(w.Home());
  AcquisitionOptions options;
  options.hand_guided = true;
  options.guided_max_reads = 50U;
  options.tracker_latency = std::chrono::microseconds{0};
  // The held arm's clock is the host's, the world's tracker's is virtual: pairing is not what is tested here.
  options.max_pair_skew = std::chrono::hours{24 * 365 * 10};
  SessionFile file(dir.Path("s.json"));
  PlanOptions plan;
  plan.hand_eye_stations = 4U;
  const AcquisitionReport report =
      Acquire(arm, w.Tracker(), w.Person(), file, PlanStations(w.Home(), plan), options, Session{});
  EXPECT_EQ(arm.moves, 0U);
  EXPECT_EQ(KindOf(report), AcquisitionErrorKind::kPlanExhausted) << Why(report);
  ASSERT_TRUE(report.session.hand_eye.has_value());
  EXPECT_EQ(report.session.hand_eye->size(), 1U);  // the pose it stands at, once
  // Stations 1 to 3: refused once each as not new (logged), then skipped after 50 reads.
  std::size_t not_new = 0U;
  std::size_t skipped = 0U;
  for (const Rejection& r : report.rejections) {
    not_new += (r.reason.rfind("not a new pose: ", 0U) == 0U) ? 1U : 0U;
    skipped += (r.reason == "no new still pose of the arm in 50 reads") ? 1U : 0U;
  }
  EXPECT_EQ(not_new, 3U);
  EXPECT_EQ(skipped, 3U);
  EXPECT_LT(arm.reads, 4U * (options.guided_max_reads + options.attempts_per_station));  // every wait bounded
}

// [utest->req~acquire.hand-guided~1] [utest->req~acquire.faults~1]
TEST(AcquisitionTest, GivenAHandGuidedArmWhoseReadsTimeOutThenFail_WhenWaitingForAPose_ThenTheRunEndsDeviceLost) {
  Trace("req~acquire.hand-guided~1,req~acquire.faults~1");
  const ScratchDir dir;
  Result<std::unique_ptr<sim::SimulatedWorld>> world = sim::SimulatedWorld::Create(WorldOptions(24U));
  ASSERT_TRUE(world.has_value());
  sim::SimulatedWorld& w = **world;
  HeldArm arm(w.Home());
  arm.fail_from = 1U;  // the very first read already
  AcquisitionOptions options;
  options.hand_guided = true;
  SessionFile file(dir.Path("s.json"));
  const AcquisitionReport report =
      Acquire(arm, w.Tracker(), w.Person(), file, PlanStations(w.Home(), PlanOptions{}), options, Session{});
  EXPECT_EQ(KindOf(report), AcquisitionErrorKind::kDeviceLost) << Why(report);
  EXPECT_EQ(Why(report), "arm: cable pulled");
  EXPECT_EQ(arm.reads, 1U + HeldArm::kFlakyReads);  // the timeouts waited through, then the loss
  EXPECT_EQ(arm.moves, 0U);
}

// [utest->req~acquire.faults~1] [utest->req~acquire.resume~1]
TEST(AcquisitionTest, GivenTheTrackerLostInEachPhase_WhenResuming_ThenEachPhaseContinuesFromTheFile) {
  Trace("req~acquire.faults~1,req~acquire.resume~1");
  for (const std::uint32_t frame : {20U, 70U, 400U, 900U}) {
    SCOPED_TRACE(frame);
    const ScratchDir dir;
    sim::SimWorldOptions w = WorldOptions(19U);
    w.faults.tracker = {{sim::TrackerFault::Kind::kDisconnect, "", frame, frame}};
    const Outcome lost = RunAcquisition(w, dir.Path("s.json"));
    EXPECT_EQ(lost.report.final_state, State::kFailed);
    EXPECT_EQ(Why(lost.report), "tracker: simulated tracker disconnected");
    EXPECT_EQ(KindOf(lost.report), AcquisitionErrorKind::kDeviceLost);
    EXPECT_TRUE(FileMatches(dir.Path("s.json"), lost.report));
    const Outcome resumed = RunAcquisition(WorldOptions(19U), dir.Path("s.json"));
    EXPECT_EQ(resumed.report.final_state, State::kDone) << Why(resumed.report);
    EXPECT_TRUE(CalibratesNearTruth(resumed.report.session, resumed.truth));
  }
  // A session that cannot be written stops the run at the first sample of any phase.
  const ScratchDir dir;
  const Outcome first = RunAcquisition(WorldOptions(19U), dir.Path("full.json"));
  ASSERT_EQ(first.report.final_state, State::kDone);
  for (const char* phase : {"pivot", "teeth"}) {
    Session partial = first.report.session;
    if (std::string(phase) == "pivot") {
      partial.pivot.reset();
      partial.teeth.reset();
    } else {
      partial.teeth.reset();
    }
    Result<std::unique_ptr<sim::SimulatedWorld>> world = sim::SimulatedWorld::Create(WorldOptions(19U));
    ASSERT_TRUE(world.has_value());
    AcquisitionOptions options;
    SessionFile nowhere(dir.Path("no/such/dir/s.json"));
    options.tracker_latency = WorldOptions(19U).tracker_latency;
    const AcquisitionReport r = Acquire((*world)->Arm(), (*world)->Tracker(), (*world)->Person(), nowhere,
                                        PlanStations((*world)->Home(), PlanOptions{}), options, partial);
    EXPECT_EQ(r.final_state, State::kFailed) << phase;
    EXPECT_EQ(KindOf(r), AcquisitionErrorKind::kSessionUnwritable) << phase;
    EXPECT_NE(Why(r).find("no/such/dir/s.json"), std::string::npos) << Why(r);
  }
}

// [utest->req~sim.world~1]
TEST(SimWorldTest, GivenAHomeConeNoPoseFits_WhenCreatingTheWorld_ThenItIsRefusedWithTheReason) {
  Trace("req~sim.world~1");
  sim::SimWorldOptions w = WorldOptions(20U);
  w.home_cone_deg = 1e-9;
  w.home_attempts = 3U;
  const Result<std::unique_ptr<sim::SimulatedWorld>> world = sim::SimulatedWorld::Create(w);
  ASSERT_FALSE(world.has_value());
  EXPECT_EQ(world.error().code, ErrorCode::kTooFewSamples);
  EXPECT_STREQ(world.error().reason, "no home pose facing the tracker found");
}

// [utest->req~sim.world~1]
TEST(SimWorldTest, GivenTheWorld_WhenTheArmMovesAndTheOperatorIsPrompted_ThenTheToolsFollowOnOneClock) {
  Trace("req~sim.world~1");
  Result<std::unique_ptr<sim::SimulatedWorld>> created = sim::SimulatedWorld::Create(WorldOptions(21U));
  ASSERT_TRUE(created.has_value());
  sim::SimulatedWorld& w = **created;
  const sim::WorldTruth& truth = w.Truth();
  const Pose tracker_T_base = truth.base_T_tracker.inverse(Eigen::Isometry);
  const auto tool = [](const hw::TrackerFrame& f, const char* name) {
    return *std::find_if(f.tools.begin(), f.tools.end(), [name](const hw::ToolPose& t) { return t.name == name; });
  };
  // Home: the marker where FK puts it (within the tracker's noise); the probe put away.
  const hw::DeviceResult<hw::TrackerFrame> f0 = w.Tracker().ReadFrame(std::chrono::milliseconds(10));
  ASSERT_TRUE(f0.has_value());
  EXPECT_TRUE(tool(*f0, "marker").visible);
  EXPECT_TRUE(test::PosesNear(tracker_T_base * w.Home() * truth.flange_T_marker, tool(*f0, "marker").tracker_T_tool,
                              1.0, ToRadians(0.6)));
  EXPECT_FALSE(tool(*f0, "probe").visible);
  // A move: the marker follows; the move takes the arm's time on the shared clock.
  const Pose target = PlanStations(w.Home(), PlanOptions{}).hand_eye[1];
  ASSERT_TRUE(w.Arm().MoveTo(target, std::chrono::seconds(1)).has_value());
  const hw::DeviceResult<hw::FlangeSample> flange = w.Arm().ReadFlange(std::chrono::milliseconds(10));
  ASSERT_TRUE(flange.has_value());
  const hw::DeviceResult<hw::TrackerFrame> f1 = w.Tracker().ReadFrame(std::chrono::milliseconds(10));
  ASSERT_TRUE(f1.has_value());
  EXPECT_GE(f1->received - f0->received, std::chrono::seconds(2));
  EXPECT_LE(f1->received - flange->stamp, std::chrono::milliseconds(25));
  EXPECT_TRUE(test::PosesNear(tracker_T_base * target * truth.flange_T_marker, tool(*f1, "marker").tracker_T_tool, 1.0,
                              ToRadians(0.6)));
  // Pivot: the tip stays in the dimple while the probe turns.
  w.Person().Show(hw::Prompt{hw::Instruction::kPivot, 0U, ""});
  std::vector<Pose> probe;
  for (int i = 0; i < 30; ++i) {
    const hw::DeviceResult<hw::TrackerFrame> f = w.Tracker().ReadFrame(std::chrono::milliseconds(10));
    ASSERT_TRUE(f.has_value());
    ASSERT_TRUE(tool(*f, "probe").visible);
    probe.push_back(tool(*f, "probe").tracker_T_tool);
    EXPECT_LT((probe.back() * truth.probe_p_tip - truth.tracker_p_pivot).norm(), 1.5);
  }
  EXPECT_GT(RotationAngle(probe.front().linear().transpose() * probe[15].linear()), ToRadians(5.0));
  // Touch a tooth: far at first, then resting on it.
  w.Person().Show(hw::Prompt{hw::Instruction::kTouchTooth, 1U, ""});
  const Vec3 tooth = tracker_T_base * (target * truth.flange_p[1]);
  const hw::DeviceResult<hw::TrackerFrame> first = w.Tracker().ReadFrame(std::chrono::milliseconds(10));
  ASSERT_TRUE(first.has_value());
  EXPECT_GT((tool(*first, "probe").tracker_T_tool * truth.probe_p_tip - tooth).norm(), 10.0);
  hw::TrackerFrame last;
  for (int i = 0; i < 20; ++i) {
    last = *w.Tracker().ReadFrame(std::chrono::milliseconds(10));
  }
  EXPECT_LT((tool(last, "probe").tracker_T_tool * truth.probe_p_tip - tooth).norm(), 1.5);
}

}  // namespace
}  // namespace sawcal::acquire
