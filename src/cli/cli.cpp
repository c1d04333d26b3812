#include "sawcal/cli.hpp"

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstdlib>
#include <functional>
#include <optional>
#include <sstream>

#include <CLI/CLI.hpp>

#include "sawcal/calibration.hpp"
#include "sawcal/io.hpp"
#include "sawcal/sim/session_generator.hpp"

namespace sawcal {
namespace {

/// Where a command's result goes, and how a failure is reported.
class Output {
 public:
  Output(std::ostream& out, std::ostream& err) : out_(out), err_(err) {}

  int InputFailure(const InputError& e) const {
    err_ << "sawcal: error: " << e.path << ": " << e.reason << "\n";
    return kExitInvalidInput;
  }

  int IoFailure(const std::string& what) const {
    err_ << "sawcal: error: " << what << "\n";
    return kExitIoError;
  }

  /// Writes `text` to stdout, or atomically to `path` when it is non-empty.
  int Deliver(const std::string& text, const std::string& path) const {
    if (path.empty()) {
      out_ << text;
      return kExitOk;
    }
    const std::optional<std::string> failure = WriteFileAtomically(path, text);
    if (failure) {
      return IoFailure(*failure);
    }
    return kExitOk;
  }

 private:
  std::ostream& out_;
  std::ostream& err_;
};

/// Reads and parses a session; a missing file is an I/O failure (exit 3),
/// anything wrong with its content is invalid input (exit 2).
int LoadSession(const std::string& path, const Output& output, Session& session) {
  const InputResult<std::string> text = ReadTextFile(path, kMaxSessionBytes);
  if (!text) {
    if (text.error().reason.rfind("cannot", 0) == 0) {
      return output.IoFailure(text.error().reason);
    }
    return output.InputFailure(text.error());
  }
  InputResult<Session> parsed = ParseSession(*text);
  if (!parsed) {
    return output.InputFailure(parsed.error());
  }
  session = std::move(*parsed);
  return kExitOk;
}

/// "X,Y,Z" → point; every character must belong to one of three numbers.
InputResult<Vec3> ParsePointArgument(const std::string& text, const std::string& flag) {
  Vec3 p;
  std::size_t start = 0U;
  for (Eigen::Index i = 0; i < 3; ++i) {
    const std::size_t comma = text.find(',', start);
    const bool last = (i == 2);
    if ((comma == std::string::npos) != last) {
      return tl::make_unexpected(InputError{flag, "expected three comma-separated numbers X,Y,Z, got '" + text + "'"});
    }
    const std::string field = text.substr(start, last ? std::string::npos : comma - start);
    char* end = nullptr;
    errno = 0;
    const double value = std::strtod(field.c_str(), &end);
    if (field.empty() || (end == nullptr) || (*end != '\0') || (errno == ERANGE)) {
      return tl::make_unexpected(InputError{flag, "'" + field + "' is not a number"});
    }
    p(i) = value;
    start = comma + 1U;
  }
  const Result<Vec3> valid = ValidatePoint(p);
  if (!valid) {
    return tl::make_unexpected(InputError{flag, Describe(valid.error())});
  }
  return p;
}

}  // namespace

int RunCli(const std::vector<std::string>& args, std::ostream& out, std::ostream& err) {
  // [impl->req~cli.commands~1] [impl->req~cli.exit-codes~1]
  const Output output(out, err);
  CLI::App app{"sawcal: saw-blade calibration for surgical robots (pivot, hand-eye, tooth points, saw frame)",
               "sawcal"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "sawcal 0.1.0");
  app.set_help_all_flag("--help-all", "Print the help of every subcommand and exit");

  std::string session_path;
  std::string result_path;
  std::string tspp = "elimination";
  std::string solver = "park";
  bool no_refine = false;
  bool robust = false;
  double sigma_mm = RefineOptions{}.tracker_sigma_mm;
  double sigma_deg = ToDegrees(RefineOptions{}.tracker_sigma_rad);
  // Hand–eye options shared by `calibrate` and `hand-eye`.
  const auto add_hand_eye_options = [&](CLI::App* sub) {
    sub->add_option("--solver", solver, "Closed-form hand-eye solver")
        ->check(CLI::IsMember({"tsai", "park", "horaud", "daniilidis", "andreff", "shah"}))
        ->capture_default_str();
    sub->add_flag("--no-refine", no_refine, "Skip the nonlinear refinement over all stations");
    sub->add_option("--tracker-sigma-mm", sigma_mm, "Refinement noise model: tracker translation sigma, mm")
        ->check(CLI::Range(1e-6, 100.0))
        ->capture_default_str();
    sub->add_option("--tracker-sigma-deg", sigma_deg, "Refinement noise model: tracker rotation sigma, degrees")
        ->check(CLI::Range(1e-6, 10.0))
        ->capture_default_str();
    sub->add_flag("--robust", robust, "Huber loss (at 3 sigma) in the refinement");
  };

  CLI::App* calibrate = app.add_subcommand("calibrate", "Whole pipeline: hand-eye, pivot, tooth points, saw frame");
  calibrate->add_option("session", session_path, "Session file (sawcal.session.v1)")->required();
  calibrate->add_option("-o,--output", result_path, "Write the result here (atomically) instead of stdout");
  calibrate->add_option("--tspp", tspp, "Tooth-point method")
      ->check(CLI::IsMember({"direct", "elimination"}))
      ->capture_default_str();
  add_hand_eye_options(calibrate);

  CLI::App* pivot = app.add_subcommand("pivot", "Pivot calibration of the probe");
  pivot->add_option("session", session_path, "Session file (sawcal.session.v1)")->required();
  pivot->add_option("-o,--output", result_path, "Write the result here (atomically) instead of stdout");

  CLI::App* hand_eye = app.add_subcommand("hand-eye", "Hand-eye calibration: base_T_tracker and flange_T_marker");
  hand_eye->add_option("session", session_path, "Session file (sawcal.session.v1)")->required();
  hand_eye->add_option("-o,--output", result_path, "Write the result here (atomically) instead of stdout");
  add_hand_eye_options(hand_eye);

  std::string p1_text;
  std::string p2_text;
  std::string p3_text;
  CLI::App* frame = app.add_subcommand("frame", "Saw frame flange_T_saw from three tooth points");
  frame->add_option("--p1", p1_text, "Tool centre point X,Y,Z (mm, flange frame)")->required();
  frame->add_option("--p2", p2_text, "Second tooth point X,Y,Z")->required();
  frame->add_option("--p3", p3_text, "Third tooth point X,Y,Z")->required();
  frame->add_option("-o,--output", result_path, "Write the result here (atomically) instead of stdout");

  sim::GeneratorOptions gen;
  std::string truth_path;
  double tracker_sigma_deg = 0.0;
  double robot_sigma_deg = 0.0;
  CLI::App* simulate = app.add_subcommand("simulate-session", "Write a synthetic session and its truth");
  simulate->add_option("--seed", gen.seed, "Random seed")->capture_default_str();
  simulate->add_option("--hand-eye-stations", gen.hand_eye_stations, "Hand-eye stations")
      ->check(CLI::Range(1, 100000))->capture_default_str();
  simulate->add_option("--pivot-samples", gen.pivot_samples, "Pivot samples")
      ->check(CLI::Range(1, 100000))->capture_default_str();
  simulate->add_option("--tooth-stations", gen.tooth_stations, "Stations per tooth point")
      ->check(CLI::Range(1, 100000))->capture_default_str();
  simulate->add_option("--tracker-sigma-mm", gen.noise.tracker_sigma_mm, "Tracker translation noise, mm per axis")
      ->check(CLI::Range(0.0, 100.0));
  simulate->add_option("--tracker-sigma-deg", tracker_sigma_deg, "Tracker rotation noise, degrees per axis")
      ->check(CLI::Range(0.0, 10.0));
  simulate->add_option("--robot-sigma-mm", gen.noise.robot_sigma_mm, "Robot translation noise, mm per axis")
      ->check(CLI::Range(0.0, 100.0));
  simulate->add_option("--robot-sigma-deg", robot_sigma_deg, "Robot rotation noise, degrees per axis")
      ->check(CLI::Range(0.0, 10.0));
  simulate->add_flag("--tip-in-tracker", gen.tooth_tip_in_tracker, "Tooth samples give tracker_p_tip");
  simulate->add_option("-o,--output", result_path, "Session file to write")->required();
  simulate->add_option("--truth", truth_path, "Truth file to write")->required();

  std::vector<std::string> reversed(args.rbegin(), args.rend());
  try {
    app.parse(reversed);
  } catch (const CLI::CallForHelp& e) {
    out << app.help();
    (void)e;
    return kExitOk;
  } catch (const CLI::CallForAllHelp& e) {
    out << app.help("", CLI::AppFormatMode::All);
    (void)e;
    return kExitOk;
  } catch (const CLI::CallForVersion& e) {
    out << e.what() << "\n";
    return kExitOk;
  } catch (const CLI::ParseError& e) {
    err << "sawcal: error: " << e.what() << " (run 'sawcal --help')\n";
    return kExitUsage;
  }

  CalibrationOptions options;
  options.tspp = (tspp == "direct") ? ToothMethod::kDirect : ToothMethod::kElimination;
  for (const HandEyeSolver s : kAllHandEyeSolvers) {
    if (solver == HandEyeSolverName(s)) {
      options.solver = s;
    }
  }
  options.refine = !no_refine;
  options.refine_options.tracker_sigma_mm = sigma_mm;
  options.refine_options.tracker_sigma_rad = ToRadians(sigma_deg);
  options.refine_options.robust = robust;

  if (frame->parsed()) {
    const InputResult<Vec3> p1 = ParsePointArgument(p1_text, "--p1");
    const InputResult<Vec3> p2 = ParsePointArgument(p2_text, "--p2");
    const InputResult<Vec3> p3 = ParsePointArgument(p3_text, "--p3");
    const std::array<const InputResult<Vec3>*, 3> points = {&p1, &p2, &p3};
    const auto bad = std::find_if(points.begin(), points.end(),
                                  [](const InputResult<Vec3>* p) { return !p->has_value(); });
    if (bad != points.end()) {
      return output.InputFailure((*bad)->error());
    }
    const Result<Pose> saw = SawFrameFromPoints(*p1, *p2, *p3);
    if (!saw) {
      return output.InputFailure(InputError{"--p1/--p2/--p3", Describe(saw.error())});
    }
    return output.Deliver(SawFrameToJson(*p1, *p2, *p3, *saw), result_path);
  }

  if (simulate->parsed()) {
    gen.noise.tracker_sigma_rad = ToRadians(tracker_sigma_deg);
    gen.noise.robot_sigma_rad = ToRadians(robot_sigma_deg);
    const sim::GeneratedSession generated = sim::GenerateSession(gen);
    const int rc = output.Deliver(SerializeSession(generated.session), result_path);
    if (rc != kExitOk) {
      return rc;
    }
    return output.Deliver(sim::TruthToJson(generated.truth, gen), truth_path);
  }

  Session session;
  const int load = LoadSession(session_path, output, session);
  if (load != kExitOk) {
    return load;
  }
  if (pivot->parsed()) {
    const InputResult<PivotReport> r = RunPivot(session);
    return r ? output.Deliver(PivotReportToJson(*r), result_path) : output.InputFailure(r.error());
  }
  if (hand_eye->parsed()) {
    const InputResult<HandEyeReport> r = RunHandEye(session, options);
    return r ? output.Deliver(HandEyeReportToJson(*r), result_path) : output.InputFailure(r.error());
  }
  const InputResult<CalibrationReport> r = Calibrate(session, options);
  return r ? output.Deliver(CalibrationReportToJson(*r), result_path) : output.InputFailure(r.error());
}

}  // namespace sawcal
