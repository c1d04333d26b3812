#include "sawcal/cli.hpp"

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <optional>
#include <sstream>

#include <CLI/CLI.hpp>

#include "sawcal/acquire/acquisition.hpp"
#include "sawcal/calibration.hpp"
#include "sawcal/io.hpp"
#include "sawcal/sim/experiment.hpp"
#include "sawcal/sim/session_generator.hpp"
#include "sawcal/sim/sim_world.hpp"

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

  int DeviceFailure(const std::string& what, std::size_t refusals) const {
    err_ << "sawcal: error: acquisition stopped: " << what << " (" << refusals
         << " refusals logged; the session holds the samples accepted so far)\n";
    return kExitDeviceFailure;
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

/// `sawcal simulate`: each experiment's table on stdout, NAME.csv and NAME.png in `dir`.
int RunSimulation(const std::string& name, const sim::ExperimentOptions& options, const std::string& dir,
                  const Output& output, std::ostream& out) {
  // [impl->req~cli.simulate~1]
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) {
    return output.IoFailure("cannot create directory '" + dir + "': " + ec.message());
  }
  for (const sim::Experiment e : sim::kAllExperiments) {
    const std::string e_name = sim::ExperimentName(e);
    if ((name != "all") && (name != e_name)) {
      continue;
    }
    sim::ExperimentOptions o = options;
    const std::size_t largest =
        (e == sim::Experiment::kFig6b) ? o.world.tooth_stations : o.world.hand_eye_stations;
    o.station_sweep.erase(std::remove_if(o.station_sweep.begin(), o.station_sweep.end(),
                                         [largest](std::size_t n) { return n > largest; }),
                          o.station_sweep.end());
    if (o.station_sweep.empty() || (o.station_sweep.back() != largest)) {
      o.station_sweep.push_back(largest);
    }
    const sim::ExperimentResult result = sim::RunExperiment(e, o);
    out << sim::ExperimentTable(result) << "\n";
    const std::string base = (std::filesystem::path(dir) / e_name).string();
    for (const auto& [path, text] : {std::pair<std::string, std::string>{base + ".csv", sim::ExperimentCsv(result)},
                                     std::pair<std::string, std::string>{base + ".png", sim::ExperimentPlot(result)}}) {
      const std::optional<std::string> failure = WriteFileAtomically(path, text);
      if (failure) {
        return output.IoFailure(*failure);
      }
    }
  }
  if ((name == "all") || (name == "blade")) {
    // Cheap draws: 100 per Monte Carlo trial.
    const std::vector<sim::BladeRow> rows =
        sim::RunBladeSensitivity({1.0, 2.0, 5.0, 10.0, 20.0}, {0.05, 0.1, 0.25}, options.trials * 100U, options.seed);
    out << sim::BladeTable(rows) << "\n";
    const std::string base = (std::filesystem::path(dir) / "blade").string();
    for (const auto& [path, text] : {std::pair<std::string, std::string>{base + ".csv", sim::BladeCsv(rows)},
                                     std::pair<std::string, std::string>{base + ".png", sim::BladePlot(rows)}}) {
      const std::optional<std::string> failure = WriteFileAtomically(path, text);
      if (failure) {
        return output.IoFailure(*failure);
      }
    }
  }
  return kExitOk;
}

/// `sawcal acquire --simulated`: the workflow against a simulated world.
int RunAcquire(sim::SimWorldOptions world, const std::string& faults_path,
               const acquire::AcquisitionOptions& acquisition, const std::string& truth_path, const Output& output,
               std::ostream& out) {
  // [impl->req~cli.acquire~1]
  if (!faults_path.empty()) {
    const InputResult<std::string> text = ReadTextFile(faults_path, kMaxSessionBytes);
    if (!text) {
      return output.IoFailure(text.error().reason);
    }
    const InputResult<sim::FaultScript> script = ParseFaultScript(*text);
    if (!script) {
      return output.InputFailure(InputError{"--faults " + script.error().path, script.error().reason});
    }
    world.faults = *script;
  }
  Session resume;
  if (std::filesystem::exists(acquisition.session_path)) {
    const int load = LoadSession(acquisition.session_path, output, resume);
    if (load != kExitOk) {
      return load;
    }
    out << "resuming from " << acquisition.session_path << "\n";
  }
  const Result<std::unique_ptr<sim::SimulatedWorld>> created = sim::SimulatedWorld::Create(world);
  if (!created) {
    return output.InputFailure(InputError{"--seed", Describe(created.error())});  // LCOV_EXCL_LINE only for home options the command line does not offer (SimWorldTest)
  }
  sim::SimulatedWorld& w = **created;
  if (!truth_path.empty()) {
    sim::GeneratorOptions described;
    described.seed = world.seed;
    described.noise.tracker_sigma_mm = world.tracker_sigma_mm;
    described.noise.tracker_sigma_rad = world.tracker_sigma_rad;
    const int rc = output.Deliver(sim::TruthToJson(w.Truth(), described), truth_path);
    if (rc != kExitOk) {
      return rc;
    }
  }
  acquire::AcquisitionOptions options = acquisition;
  options.tracker_latency = world.tracker_latency;
  const acquire::AcquisitionReport report =
      acquire::Acquire(w.Arm(), w.Tracker(), w.Person(), acquire::PlanStations(w.Home(), acquire::PlanOptions{}),
                       options, resume);
  if (report.write_failed) {
    return output.IoFailure(report.error);
  }
  if (report.final_state != acquire::State::kDone) {
    return output.DeviceFailure(report.error, report.rejections.size());
  }
  out << "acquired: " << report.session.hand_eye->size() << " hand-eye stations, " << report.session.pivot->size()
      << " pivot samples, " << (*report.session.teeth)[0].size() << "/" << (*report.session.teeth)[1].size() << "/"
      << (*report.session.teeth)[2].size() << " tooth stations; " << report.rejections.size()
      << " refusals logged; session in " << options.session_path << "\n";
  return kExitOk;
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

  std::string experiment_name;
  std::string out_dir = ".";
  std::string dr_unit = "deg";
  std::string noise_kind = "paper";
  sim::ExperimentOptions experiment;
  double exp_tracker_sigma_deg = 0.1;
  double exp_robot_sigma_deg = 0.0;
  bool robot_noise = false;
  experiment.noise.manifold.tracker_sigma_mm = 0.1;
  CLI::App* sim_cmd = app.add_subcommand("simulate", "Run the paper's simulation experiments: tables, CSV and PNG plots");
  sim_cmd->add_option("--experiment", experiment_name, "Experiment to run")
      ->check(CLI::IsMember({"table1", "table2", "fig6a", "fig6b", "fig7", "blade", "all"}))
      ->required();
  sim_cmd->add_option("--trials", experiment.trials, "Monte Carlo trials")
      ->check(CLI::Range(1, 100000))->capture_default_str();
  sim_cmd->add_option("--seed", experiment.seed, "Random seed")->capture_default_str();
  sim_cmd->add_option("--out", out_dir, "Directory for NAME.csv and NAME.png (created if missing)")
      ->capture_default_str();
  sim_cmd->add_option("--threads", experiment.threads, "Worker threads (0: one per core)")
      ->check(CLI::Range(0, 256))->capture_default_str();
  sim_cmd->add_option("--noise", noise_kind, "Noise model: the paper's (gain d) or on-manifold (sigmas)")
      ->check(CLI::IsMember({"paper", "manifold"}))->capture_default_str();
  sim_cmd->add_option("--gain", experiment.noise.gain, "Noise gain d (tables, fig6a, fig6b)")
      ->check(CLI::Range(0.0, 1.0))->capture_default_str();
  sim_cmd->add_option("--dr-unit", dr_unit, "Paper model: unit of the rotation perturbation dr")
      ->check(CLI::IsMember({"deg", "rad"}))->capture_default_str();
  sim_cmd->add_option("--tracker-sigma-mm", experiment.noise.manifold.tracker_sigma_mm,
                      "On-manifold model at d = 0.05: tracker translation sigma, mm per axis")
      ->check(CLI::Range(0.0, 100.0))->capture_default_str();
  sim_cmd->add_option("--tracker-sigma-deg", exp_tracker_sigma_deg,
                      "On-manifold model at d = 0.05: tracker rotation sigma, degrees per axis")
      ->check(CLI::Range(0.0, 10.0))->capture_default_str();
  sim_cmd->add_option("--robot-sigma-mm", experiment.noise.manifold.robot_sigma_mm,
                      "On-manifold model at d = 0.05: robot translation sigma, mm per axis")
      ->check(CLI::Range(0.0, 100.0))->capture_default_str();
  sim_cmd->add_option("--robot-sigma-deg", exp_robot_sigma_deg,
                      "On-manifold model at d = 0.05: robot rotation sigma, degrees per axis")
      ->check(CLI::Range(0.0, 10.0))->capture_default_str();
  sim_cmd->add_option("--tooth-noise-scale", experiment.noise.tooth_scale,
                      "Noise of the tooth samples' probe poses relative to the marker poses' (0: none)")
      ->check(CLI::Range(0.0, 10.0))->capture_default_str();
  sim_cmd->add_flag("--robot-noise", robot_noise, "Paper model: perturb the robot's flange poses too");
  sim_cmd->add_option("--hand-eye-stations", experiment.world.hand_eye_stations,
                      "Hand-eye stations (and the largest of fig6a's sweep)")
      ->check(CLI::Range(5, 1000))->capture_default_str();
  sim_cmd->add_option("--tooth-stations", experiment.world.tooth_stations,
                      "Stations per tooth point (and the largest of fig6b's sweep)")
      ->check(CLI::Range(5, 1000))->capture_default_str();

  double tooth_tilt_deg = 180.0;
  sim_cmd->add_option("--tooth-tilt-deg", tooth_tilt_deg,
                      "Largest turn of the flange between the stations of one tooth point, degrees")
      ->check(CLI::Range(1.0, 180.0))->capture_default_str();

  bool simulated = false;
  std::string faults_path;
  std::string acquire_truth;
  std::uint64_t acquire_seed = 1U;
  acquire::AcquisitionOptions acquisition;
  double acq_sigma_mm = 0.1;
  double acq_sigma_deg = 0.1;
  bool quiet = false;
  CLI::App* acquire_cmd = app.add_subcommand("acquire", "Record a session with the guided workflow (simulated devices)");
  acquire_cmd->add_flag("--simulated", simulated, "Use the simulated arm, tracker and operator")->required();
  acquire_cmd->add_option("--seed", acquire_seed, "Seed of the simulated world")->capture_default_str();
  acquire_cmd->add_option("--faults", faults_path, "Fault script (sawcal.faults.v1) for the simulated devices");
  acquire_cmd->add_option("-o,--output", result_path, "Session file (written after each accepted sample; resumed "
                                                      "when it exists)")
      ->required();
  acquire_cmd->add_option("--truth", acquire_truth, "Also write the simulated world's truth here");
  acquire_cmd->add_option("--hand-eye-stations", acquisition.hand_eye_stations, "Hand-eye stations to record")
      ->check(CLI::Range(3, 40))->capture_default_str();
  acquire_cmd->add_option("--tooth-stations", acquisition.tooth_stations, "Stations per tooth point to record")
      ->check(CLI::Range(3, 20))->capture_default_str();
  acquire_cmd->add_option("--tracker-sigma-mm", acq_sigma_mm, "Simulated tracker noise, mm per axis")
      ->check(CLI::Range(0.0, 5.0))->capture_default_str();
  acquire_cmd->add_option("--tracker-sigma-deg", acq_sigma_deg, "Simulated tracker noise, degrees per axis")
      ->check(CLI::Range(0.0, 2.0))->capture_default_str();
  acquire_cmd->add_flag("--quiet", quiet, "No progress lines");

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

  if (sim_cmd->parsed()) {
    experiment.noise.kind = (noise_kind == "manifold") ? sim::NoiseKind::kManifold : sim::NoiseKind::kPaper;
    experiment.noise.rotation_unit_rad = (dr_unit == "rad") ? 1.0 : ToRadians(1.0);
    experiment.noise.manifold.tracker_sigma_rad = ToRadians(exp_tracker_sigma_deg);
    experiment.noise.manifold.robot_sigma_rad = ToRadians(exp_robot_sigma_deg);
    experiment.world.tooth_tilt_max_rad = ToRadians(tooth_tilt_deg);
    experiment.noise.robot =
        (experiment.noise.kind == sim::NoiseKind::kPaper)
            ? robot_noise
            : ((experiment.noise.manifold.robot_sigma_mm > 0.0) || (experiment.noise.manifold.robot_sigma_rad > 0.0));
    return RunSimulation(experiment_name, experiment, out_dir, output, out);
  }

  if (acquire_cmd->parsed()) {
    (void)simulated;  // required: real devices are integrated through the library's hw interfaces
    sim::SimWorldOptions world;
    world.seed = acquire_seed;
    world.tracker_sigma_mm = acq_sigma_mm;
    world.tracker_sigma_rad = ToRadians(acq_sigma_deg);
    acquisition.session_path = result_path;
    if (!quiet) {
      acquisition.progress = [&out](const std::string& line) {
        if (!line.empty()) {
          out << line << "\n";
        }
      };
    }
    return RunAcquire(world, faults_path, acquisition, acquire_truth, output, out);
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
