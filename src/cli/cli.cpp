#include "sawcal/cli.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <iostream>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <poll.h>
#include <sys/stat.h>
#include <unistd.h>

#include <CLI/CLI.hpp>

#include "cli/device_uri.hpp"
#include "cli/devices.hpp"
#include "sawcal/acquire/acquisition.hpp"
#include "sawcal/calibration.hpp"
#include "sawcal/io.hpp"
#include "sawcal/sim/efficiency.hpp"
#include "sawcal/sim/experiment.hpp"
#include "sawcal/sim/fault_script_io.hpp"
#include "sawcal/sim/layout_experiment.hpp"
#include "sawcal/sim/outlier_experiment.hpp"
#include "sawcal/sim/session_generator.hpp"
#include "sawcal/sim/sim_world.hpp"
#include "sawcal/version.hpp"

namespace sawcal {

namespace {

// Bytes a message shows as they are (SafeMessageText, PrintableWord): printable
// ASCII from the space to the tilde; below it the C0 controls, above it DEL.
constexpr unsigned kFirstPrintable = 0x20U;
constexpr unsigned kLastPrintable = 0x7EU;
constexpr unsigned kDeleteByte = 0x7FU;
constexpr unsigned kLowNibble = 0x0FU;  // of a byte shown as two hex digits

// The ranges the options accept. A noise sigma: at least kMinSigma (a zero
// sigma would divide by zero where the option weighs residuals), mm and degrees
// up to the bounds below; beyond them a tracker is not what the model means.
constexpr double kMinSigma = 1e-6;
constexpr double kMaxSigmaMm = 100.0;
constexpr double kMaxSigmaDeg = 10.0;
constexpr double kMaxNoiseScale = 10.0;        // --tooth-noise-scale
constexpr double kMaxSimulatedSigmaMm = 5.0;   // acquire's simulated tracker
constexpr double kMaxSimulatedSigmaDeg = 2.0;  // acquire's simulated tracker
constexpr double kHalfTurnDeg = 180.0;         // --tooth-tilt-deg: its default (no limit) and largest value
constexpr double kMaxFaceOffsetMm = 10.0;      // |--face-offset-mm|
constexpr int kMaxCount = 100000;              // stations, samples and trials of the simulations
constexpr int kMaxThreads = 256;               // simulate --threads
constexpr int kMinSweepStations = 5;           // simulate's station counts
constexpr int kMaxSweepStations = 1000;
constexpr int kMinAcquireStations = 3;  // acquire's station counts
constexpr int kMaxAcquireHandEyeStations = 40;
constexpr int kMaxAcquireToothStations = 20;
constexpr int kMaxFaceSamples = static_cast<int>(kMaxBladePoints);  // --face-points, --face-touches each

// The blade experiment: the blade normal's error over the scale of the teeth's
// layout (a multiple of the paper's spacing) and the tooth points' noise (mm),
// with this many cheap draws per Monte Carlo trial.
constexpr std::array<double, 5> kBladeLayoutScales = {1.0, 2.0, 5.0, 10.0, 20.0};
constexpr std::array<double, 3> kBladePointSigmasMm = {0.05, 0.1, 0.25};
constexpr std::size_t kBladeDrawsPerTrial = 100U;

}  // namespace

std::string SafeMessageText(const std::string& text, std::size_t max_bytes) {
  // [impl->req~cli.message-text~1]
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out;
  std::size_t i = 0U;
  for (; (i < text.size()) && (out.size() < max_bytes); ++i) {
    const auto byte = static_cast<unsigned char>(text[i]);
    // C1 controls as UTF-8 (U+0080..U+009F, lead byte 0xC2) act like ESC on some terminals.
    const bool c1 = (byte == 0xC2U) && (i + 1U < text.size()) && (static_cast<unsigned char>(text[i + 1U]) >= 0x80U) &&
                    (static_cast<unsigned char>(text[i + 1U]) <= 0x9FU);
    if (byte == static_cast<unsigned char>('\n')) {
      out += "\\n";
    } else if (byte == static_cast<unsigned char>('\r')) {
      out += "\\r";
    } else if (byte == static_cast<unsigned char>('\t')) {
      out += "\\t";
    } else if ((byte < kFirstPrintable) || (byte == kDeleteByte) || c1) {
      const auto shown = c1 ? static_cast<unsigned char>(text[++i]) : byte;
      out += c1 ? "\\u00" : "\\x";
      out += kHex[shown >> 4U];
      out += kHex[shown & kLowNibble];
    } else {
      out += static_cast<char>(byte);
    }
  }
  if (i < text.size()) {
    out += "... (truncated: " + std::to_string(text.size()) + " bytes in all)";
  }
  return out;
}

int ExitCodeOf(InputErrorKind kind) noexcept {
  // [impl->req~cli.exit-codes~1]
  switch (kind) {
    case InputErrorKind::kInvalid:
      return kExitInvalidInput;
    case InputErrorKind::kUnreadable:
    case InputErrorKind::kUnwritable:
      break;
  }
  return kExitIoError;
}

int ExitCodeOf(acquire::AcquisitionErrorKind kind) noexcept {
  // [impl->req~cli.exit-codes~1]
  switch (kind) {
    case acquire::AcquisitionErrorKind::kSessionUnwritable:
      return kExitIoError;
    case acquire::AcquisitionErrorKind::kResumeRefused:
      return kExitInvalidInput;
    case acquire::AcquisitionErrorKind::kDeviceLost:
    case acquire::AcquisitionErrorKind::kPlanExhausted:
    case acquire::AcquisitionErrorKind::kCriteriaNotMet:
    case acquire::AcquisitionErrorKind::kInvalidTransition:
    case acquire::AcquisitionErrorKind::kStopped:
      break;
  }
  return kExitDeviceFailure;
}

namespace {

/// Where a command's result goes, and how a failure is reported. Every text
/// that reaches stderr passes SafeMessageText: one line, bounded, no control
/// characters, whatever the input held.
class Output {
 public:
  Output(std::ostream& out, std::ostream& err) : out_(out), err_(err) {}

  int InputFailure(const InputError& e) const {
    Error(Safe(e.path) + ": " + Safe(e.reason));
    return kExitInvalidInput;
  }

  int IoFailure(const std::string& what) const {
    Error(Safe(what));
    return kExitIoError;
  }

  /// A file read refused by ReadTextFile / ReadTextStream: exit 3 when it could
  /// not be opened or read, exit 2 (reported at `path`) when its bytes were
  /// refused (over the size limit). The exit code follows the error's kind.
  int ReadFailure(const InputError& e, const std::string& path) const {
    return (ExitCodeOf(e.kind) == kExitIoError) ? IoFailure(e.reason) : InputFailure(InputError{path, e.reason});
  }

  int UsageFailure(const std::string& what) const {
    Error(Safe(what) + " (run 'sawcal --help')");
    return kExitUsage;
  }

  /// The result was written; each failed check gets one line on stderr.
  int NotAccepted(const Verdict& verdict) const {
    // [impl->req~accept.exit~1]
    for (const AcceptanceCheck& c : verdict.checks) {
      if (!c.passed) {
        err_ << "sawcal: not accepted: " << Safe(DescribeFailedCheck(c)) << "\n";
      }
    }
    return kExitNotAccepted;
  }

  /// Delivers a judged result: exit 0 when accepted, kExitNotAccepted when
  /// written but not accepted, or the delivery's failure. Each rejected
  /// sample gets a warning line first.
  int DeliverJudged(const std::string& text, const std::string& path, const Verdict& verdict,
                    const OutlierScreening* screening) const {
    if (screening != nullptr) {
      // [impl->req~outlier.result~1]
      for (const Rejection& r : screening->rejected) {
        err_ << "sawcal: warning: rejected " << r.Path() << ": " << Safe(DescribeRejection(r, screening->options.alpha))
             << "\n";
      }
    }
    const int rc = Deliver(text, path);
    if ((rc != kExitOk) || verdict.accepted) {
      return rc;
    }
    return NotAccepted(verdict);
  }

  /// An acquisition that ended in the failed state, by the error's kind: exit 3
  /// when the session could not be written, exit 2 when the session on file is
  /// another recording's, else exit 4 (a device lost, a plan exhausted, the
  /// pivot criteria unmet, an internal error), the session holding what was
  /// accepted.
  int AcquisitionFailure(const acquire::AcquisitionError& e, const std::string& session_path,
                         std::size_t refusals) const {
    const int code = ExitCodeOf(e.kind);
    if (code == kExitIoError) {
      return IoFailure(e.reason);
    }
    if (code == kExitInvalidInput) {  // LCOV_EXCL_START checked before Acquire with the same devices; kept for safety
      return InputFailure(InputError{session_path + ": " + e.path, e.reason});
    }  // LCOV_EXCL_STOP
    Error("acquisition stopped: " + Safe(e.reason) + " (" + std::to_string(refusals) +
          " refusals logged; the session holds the samples accepted so far)");
    return code;
  }

  /// A device that could not be reached or set up, before any sample (exit 4).
  int DeviceFailure(const std::string& what) const {
    Error(Safe(what));
    return kExitDeviceFailure;
  }

  /// Writes `text` to stdout when `path` is kStdoutPath, else atomically to
  /// `path`. A stdout that cannot take it (closed, a full disk, /dev/full) is
  /// an I/O failure, never a silent exit 0.
  int Deliver(const std::string& text, const std::string& path) const {
    // [impl->req~cli.stdout-failure~1]
    if (path == kStdoutPath) {
      out_ << text;
      out_.flush();
      if (!out_) {
        return IoFailure("cannot write the result to standard output (closed, or the disk is full)");
      }
      return kExitOk;
    }
    const InputResult<void> written = WriteFileAtomically(path, text);
    if (!written) {
      return IoFailure(written.error().reason);  // kUnwritable: the reason names the file
    }
    return kExitOk;
  }

 private:
  static std::string Safe(const std::string& text) { return SafeMessageText(text, kMaxEchoedBytes); }

  void Error(const std::string& line) const { err_ << "sawcal: error: " << line << "\n"; }

  std::ostream& out_;
  std::ostream& err_;
};

/// Reads and parses a session; a missing file is an I/O failure (exit 3),
/// anything wrong with its content is invalid input (exit 2).
/// A path of "-" reads `in` (standard input).
int LoadSession(const std::string& path, std::istream& in, const Output& output, Session& session,
                std::string* sha256 = nullptr) {
  const InputResult<std::string> text = (path == kStdinPath) ? ReadTextStream(in, "standard input", kMaxSessionBytes)
                                                             : ReadTextFile(path, kMaxSessionBytes);
  if (!text) {
    return output.ReadFailure(text.error(), text.error().path);
  }
  InputResult<Session> parsed = ParseSession(*text);
  if (!parsed) {
    return output.InputFailure(parsed.error());
  }
  session = std::move(*parsed);
  if (sha256 != nullptr) {
    *sha256 = Sha256Hex(*text);
  }
  return kExitOk;
}

/// Reads the limits of --accept, or keeps the built-in defaults when none is
/// named. A file that cannot be read is exit 3, bad content exit 2.
int LoadAcceptance(const std::string& path, const Output& output, AcceptanceLimits& limits) {
  // [impl->req~accept.file~1]
  if (path.empty()) {
    return kExitOk;
  }
  const InputResult<std::string> text = ReadTextFile(path, kMaxSessionBytes);
  if (!text) {
    return output.ReadFailure(text.error(), "--accept");
  }
  const InputResult<AcceptanceLimits> parsed = ParseAcceptance(*text, path);
  if (!parsed) {
    return output.InputFailure(InputError{"--accept " + parsed.error().path, parsed.error().reason});
  }
  limits = *parsed;
  return kExitOk;
}

/// A plain decimal number: [+-] digits [. digits] [e [+-] digits], at least one
/// digit before the exponent; no hexadecimal, inf, nan or white space (strtod
/// takes all of these).
bool IsDecimalNumber(const std::string& text) {
  // [impl->req~cli.option-values~1]
  std::size_t i = 0U;
  const auto digits = [&text, &i]() {
    const std::size_t from = i;
    while ((i < text.size()) && (text[i] >= '0') && (text[i] <= '9')) {
      ++i;
    }
    return i - from;
  };
  if ((i < text.size()) && ((text[i] == '+') || (text[i] == '-'))) {
    ++i;
  }
  std::size_t mantissa = digits();
  if ((i < text.size()) && (text[i] == '.')) {
    ++i;
    mantissa += digits();
  }
  if (mantissa == 0U) {
    return false;
  }
  if ((i < text.size()) && ((text[i] == 'e') || (text[i] == 'E'))) {
    ++i;
    if ((i < text.size()) && ((text[i] == '+') || (text[i] == '-'))) {
      ++i;
    }
    if (digits() == 0U) {
      return false;
    }
  }
  return i == text.size();
}

/// The check behind Real(): an empty string when `text` is a finite decimal
/// number within [lo, hi], else the reason.
struct RealCheck {
  double lo;
  double hi;
  std::string operator()(const std::string& text) const {
    char* end = nullptr;
    const double value = std::strtod(text.c_str(), &end);
    if (!IsDecimalNumber(text) || !std::isfinite(value)) {
      return "'" + text + "' is not a finite decimal number";
    }
    if ((value < lo) || (value > hi)) {
      return "'" + text + "' is outside [" + CLI::detail::to_string(lo) + ", " + CLI::detail::to_string(hi) + "]";
    }
    return std::string();
  }
};

/// A command-line real number within [lo, hi]: finite (CLI::Range alone lets
/// "nan" through, since NaN fails no comparison).
CLI::Validator Real(double lo, double hi) {
  const std::string description = "FLOAT in [" + CLI::detail::to_string(lo) + " - " + CLI::detail::to_string(hi) + "]";
  return CLI::Validator(RealCheck{lo, hi}, description);
}

/// A seed: digits only (CLI11 would wrap "-1" to 2^64 - 1).
const CLI::Validator kSeed(
    [](std::string& text) -> std::string {
      const bool digits =
          !text.empty() && std::all_of(text.begin(), text.end(), [](char c) { return (c >= '0') && (c <= '9'); });
      return digits ? std::string() : "'" + text + "' is not a non-negative whole number";
    },
    "UINT");

/// A file named on the command line, with the flag that named it.
struct NamedPath {
  std::string flag;
  std::string path;
};

const char* FileKind(mode_t mode) {
  if (S_ISDIR(mode)) {
    return "a directory";
  }
  if (S_ISLNK(mode)) {
    return "a symbolic link";
  }
  if (S_ISFIFO(mode)) {
    return "a FIFO";
  }
  if (S_ISCHR(mode) || S_ISBLK(mode)) {
    return "a device";
  }
  return "a socket or other special file";
}

/// Whether two names are one file: the same inode when both exist, else the
/// same normalised path.
bool SameFile(const std::string& a, const std::string& b) {
  struct stat sa {};
  struct stat sb {};
  if ((::stat(a.c_str(), &sa) == 0) && (::stat(b.c_str(), &sb) == 0)) {
    return (sa.st_dev == sb.st_dev) && (sa.st_ino == sb.st_ino);
  }
  std::error_code ea;
  std::error_code eb;
  const std::filesystem::path ca = std::filesystem::weakly_canonical(a, ea);
  const std::filesystem::path cb = std::filesystem::weakly_canonical(b, eb);
  return !ea && !eb && (ca == cb);
}

/// Refuses, before any work, outputs that would replace an input or each other
/// (exit 64) and outputs that exist but are not regular files (exit 3: a
/// device, FIFO, directory or symbolic link is never replaced by a file).
/// Returns the exit code of the refusal, or nothing.
std::optional<int> RefuseOutputs(const Output& output, const std::vector<NamedPath>& outputs,
                                 const std::vector<NamedPath>& inputs) {
  // [impl->req~cli.output-paths~1]
  for (std::size_t i = 0U; i < outputs.size(); ++i) {
    const NamedPath& o = outputs[i];
    if (o.path.empty()) {
      return output.UsageFailure(o.flag + ": the file name is empty (use - for standard output where it is offered)");
    }
    struct stat st {};
    if ((o.path != kStdoutPath) && (::lstat(o.path.c_str(), &st) == 0) && !S_ISREG(st.st_mode)) {
      return output.IoFailure(o.flag + " '" + o.path + "': not a regular file (" + FileKind(st.st_mode) +
                              "); sawcal writes only regular files or new names");
    }
    for (std::size_t j = 0U; j < i; ++j) {
      const bool both_stdout = (o.path == kStdoutPath) && (outputs[j].path == kStdoutPath);
      const bool both_files = (o.path != kStdoutPath) && (outputs[j].path != kStdoutPath);
      if (both_stdout || (both_files && SameFile(o.path, outputs[j].path))) {
        return output.UsageFailure(o.flag + " '" + o.path + "' and " + outputs[j].flag + " '" + outputs[j].path +
                                   "' are the same output");
      }
    }
    for (const NamedPath& in : inputs) {
      if ((o.path != kStdoutPath) && !in.path.empty() && (in.path != kStdinPath) && SameFile(o.path, in.path)) {
        return output.UsageFailure(o.flag + " '" + o.path + "' is the input " + in.flag + " '" + in.path +
                                   "': it would be overwritten");
      }
    }
  }
  return std::nullopt;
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
    // IsDecimalNumber has checked every character, so strtod reads the whole
    // field; a value too large is infinite (refused), one too small for a
    // double is its nearest double (0 or subnormal), as for the options.
    const double value = std::strtod(field.c_str(), nullptr);
    if (!IsDecimalNumber(field) || !std::isfinite(value)) {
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

/// What one experiment of `sawcal simulate` made: its table (for stdout), its
/// CSV, and what NAME.run.json says of it (the Monte Carlo count of a row, the
/// noise model and the other settings in words).
struct ExperimentOutput {
  std::string table;
  std::string csv;
  std::size_t trials{0U};
  std::string noise;
  std::string settings;
};

/// The sessions of the efficiency, layout and outlier experiments, in words.
std::string SessionStations() {
  return std::to_string(sim::kExperimentHandEyeStations) + " hand-eye stations, " +
         std::to_string(sim::kExperimentPivotSamples) + " pivot samples, " +
         std::to_string(sim::kExperimentToothStations) + " stations per tooth point a session";
}

/// `sawcal simulate`: each experiment's table on stdout, NAME.csv and NAME.run.json in `dir`
/// (tools/plot_experiments.py draws the figures).
/// One of the paper's experiments, its station sweep cut at (and ending with)
/// the phase's station count.
ExperimentOutput PaperExperiment(sim::Experiment e, const sim::ExperimentOptions& options) {
  sim::ExperimentOptions o = options;
  const std::size_t largest = (e == sim::Experiment::kFig6b) ? o.world.tooth_stations : o.world.hand_eye_stations;
  o.station_sweep.erase(
      std::remove_if(o.station_sweep.begin(), o.station_sweep.end(), [largest](std::size_t n) { return n > largest; }),
      o.station_sweep.end());
  if (o.station_sweep.empty() || (o.station_sweep.back() != largest)) {
    o.station_sweep.push_back(largest);
  }
  const sim::ExperimentResult result = sim::RunExperiment(e, o);
  return ExperimentOutput{sim::ExperimentTable(result), sim::ExperimentCsv(result), options.trials,
                          sim::NoiseDescription(o.noise, e == sim::Experiment::kFig7), sim::StationDescription(e, o)};
}

using ExperimentList = std::vector<std::pair<std::string, std::function<ExperimentOutput()>>>;

/// The experiments in the order `all` runs them, each by its name.
ExperimentList Experiments(const sim::ExperimentOptions& options, Estimator estimator) {
  const std::size_t trials = options.trials;
  ExperimentList experiments;
  experiments.reserve(sim::kAllExperiments.size() + 4U);  // and efficiency, layout, blade, outliers
  for (const sim::Experiment e : sim::kAllExperiments) {
    experiments.emplace_back(sim::ExperimentName(e), [&options, e]() { return PaperExperiment(e, options); });
  }
  std::ostringstream words;
  words << "on-manifold, tracker " << kDefaultTrackerSigmaMm << " mm / " << kDefaultTrackerSigmaDeg
        << " deg per axis, exact robot";
  const std::string default_tracker = words.str();
  experiments.emplace_back("efficiency", [&options, trials, default_tracker]() {
    // [impl->req~sim.efficiency~2]
    sim::EfficiencyOptions efficiency;
    efficiency.sessions = trials;
    efficiency.seed = options.seed;
    const std::vector<sim::EfficiencyRow> rows = sim::RunEfficiency(efficiency);
    return ExperimentOutput{sim::EfficiencyTable(rows), sim::EfficiencyCsv(rows), trials, default_tracker,
                            SessionStations()};
  });
  experiments.emplace_back("layout", [&options, trials]() {
    // [impl->req~sim.layout~2]
    sim::LayoutOptions layout;
    layout.sessions = trials;
    layout.seed = options.seed;
    const std::vector<sim::LayoutRow> rows = sim::RunLayout(layout);
    return ExperimentOutput{sim::LayoutTable(rows), sim::LayoutCsv(rows), trials,
                            "on-manifold, tracker sigma mm / sigma deg (the sigma column) per axis, exact robot",
                            "the stations of each layout in the stations column"};
  });
  experiments.emplace_back("blade", [&options, trials]() {
    const std::vector<sim::BladeRow> rows = sim::RunBladeSensitivity(
        {kBladeLayoutScales.begin(), kBladeLayoutScales.end()},
        {kBladePointSigmasMm.begin(), kBladePointSigmasMm.end()}, trials * kBladeDrawsPerTrial, options.seed);
    return ExperimentOutput{sim::BladeTable(rows), sim::BladeCsv(rows), trials * kBladeDrawsPerTrial,
                            "isotropic tooth-point noise, point_sigma_mm per axis",
                            "three tooth points a draw, no calibration"};
  });
  experiments.emplace_back("outliers", [&options, estimator, trials, default_tracker]() {
    // [impl->req~outlier.experiment~1]
    sim::OutlierExperimentOptions outliers;
    outliers.sessions = trials;
    outliers.seed = options.seed;
    outliers.estimator = estimator;
    const std::vector<sim::OutlierRow> rows = sim::RunOutlierExperiment(outliers);
    return ExperimentOutput{sim::OutlierTable(rows), sim::OutlierCsv(rows), trials,
                            default_tracker + ", planted gross errors",
                            std::string(EstimatorName(estimator)) + " estimate, " + SessionStations()};
  });
  return experiments;
}

int RunSimulation(const std::string& name, const sim::ExperimentOptions& options, Estimator estimator,
                  const std::string& dir, const Output& output, std::ostream& out) {
  // [impl->req~cli.simulate~2]
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) {
    return output.IoFailure("cannot create directory '" + dir + "': " + ec.message());
  }
  const ExperimentList experiments = Experiments(options, estimator);
  for (const auto& [e_name, run] : experiments) {
    if ((name != "all") && (name != e_name)) {
      continue;
    }
    const ExperimentOutput made = run();
    out << made.table << "\n";
    const std::string base = (std::filesystem::path(dir) / e_name).string();
    InputResult<void> written = WriteFileAtomically(base + ".csv", made.csv);
    if (written) {
      written = WriteFileAtomically(
          base + ".run.json", sim::RunDescriptionJson(e_name, made.trials, options.seed, made.noise, made.settings));
    }
    if (!written) {
      return output.IoFailure(written.error().reason);
    }
  }
  return kExitOk;
}

/// `sawcal acquire --simulated`: the workflow against a simulated world.
/// `--faults FILE` read into the world's fault script (nothing to do without one).
int LoadFaults(const std::string& faults_path, const Output& output, sim::SimWorldOptions& world) {
  if (faults_path.empty()) {
    return kExitOk;
  }
  const InputResult<std::string> text = ReadTextFile(faults_path, kMaxSessionBytes);
  if (!text) {
    return output.ReadFailure(text.error(), "--faults");  // as for a session
  }
  const InputResult<sim::FaultScript> script = ParseFaultScript(*text);
  if (!script) {
    return output.InputFailure(InputError{"--faults " + script.error().path, script.error().reason});
  }
  world.faults = *script;
  return kExitOk;
}

/// The end of an acquisition: its failure, or a summary line of what it recorded.
int Acquired(const acquire::AcquisitionReport& report, const std::string& session_path, const Output& output,
             std::ostream& out) {
  if (report.error) {
    return output.AcquisitionFailure(*report.error, session_path, report.rejections.size());
  }
  out << "acquired: " << report.session.hand_eye->size() << " hand-eye stations, " << report.session.pivot->size()
      << " pivot samples, " << (*report.session.teeth)[0].size() << "/" << (*report.session.teeth)[1].size() << "/"
      << (*report.session.teeth)[2].size() << " tooth stations; "
      << (report.session.blade_face ? report.session.blade_face->points.size() : 0U) << " blade face points; "
      << report.rejections.size() << " refusals logged; session in " << session_path << "\n";
  return kExitOk;
}

/// The session on file at `session_path`, when there is one, into `resume`
/// ("resuming from" said on `out`); the exit code of a file that cannot be
/// loaded, else kExitOk (nothing on file: nothing to resume).
int LoadResume(const std::string& session_path, const Output& output, std::ostream& out, Session& resume) {
  if (!std::filesystem::exists(session_path)) {
    return kExitOk;
  }
  const int load = LoadSession(session_path, std::cin, output, resume);
  if (load == kExitOk) {
    out << "resuming from " << session_path << "\n";
  }
  return load;
}

/// Before anything is written: exit 2 naming the file when the session on file
/// is of another recording than these devices' (acquire::CheckResume).
std::optional<int> RefuseOtherRecording(const Session& resume, const Recording& recording,
                                        const std::string& session_path, const Output& output) {
  const InputResult<void> ours = acquire::CheckResume(resume, recording);
  if (!ours) {
    return output.InputFailure(InputError{session_path + ": " + ours.error().path, ours.error().reason});
  }
  return std::nullopt;
}

/// The plan's blade-face counts: those the acquisition records.
acquire::PlanOptions PlanOf(const acquire::AcquisitionOptions& acquisition) {
  acquire::PlanOptions plan;
  plan.face_points = acquisition.face_points;
  plan.face_touches = acquisition.face_touches;
  return plan;
}

int RunAcquire(sim::SimWorldOptions world, const std::string& faults_path, const std::string& session_path,
               const acquire::AcquisitionOptions& acquisition, const std::string& truth_path, const Output& output,
               std::ostream& out) {
  // [impl->req~cli.acquire~2]
  const int faults = LoadFaults(faults_path, output, world);
  if (faults != kExitOk) {
    return faults;
  }
  Session resume;
  const int load = LoadResume(session_path, output, out, resume);
  if (load != kExitOk) {
    return load;
  }
  const Result<std::unique_ptr<sim::SimulatedWorld>> created = sim::SimulatedWorld::Create(world);
  if (!created) {
    // LCOV_EXCL_START only for home options the command line does not offer (SimWorldTest)
    return output.InputFailure(InputError{"--seed", Describe(created.error())});
    // LCOV_EXCL_STOP
  }
  sim::SimulatedWorld& w = **created;
  // Before anything is written (the truth included): is the file on disk this recording's?
  const std::optional<int> other =
      RefuseOtherRecording(resume, acquire::RecordingOf(w.Arm(), w.Tracker(), acquisition), session_path, output);
  if (other) {
    return *other;
  }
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
  SessionFile file(session_path);
  const acquire::AcquisitionReport report = acquire::Acquire(
      w.Arm(), w.Tracker(), w.Person(), file, acquire::PlanStations(w.Home(), PlanOf(acquisition)), options, resume);
  return Acquired(report, session_path, output, out);
}

/// A command-line word for a message: printable ASCII kept, any other byte as
/// '?', cut after 40 characters.
std::string PrintableWord(const std::string& word) {
  constexpr std::size_t kMaxShown = 40U;
  std::string out;
  for (const char ch : word) {
    if (out.size() == kMaxShown) {
      out += "...";
      break;
    }
    const auto byte = static_cast<unsigned char>(ch);
    out += ((byte >= kFirstPrintable) && (byte <= kLastPrintable)) ? ch : '?';
  }
  return out;
}

bool IsSubcommand(const CLI::App& app, const std::string& word) {
  const std::vector<const CLI::App*> subs = app.get_subcommands([](const CLI::App*) { return true; });
  return std::any_of(subs.begin(), subs.end(), [&word](const CLI::App* sub) { return sub->get_name() == word; });
}

/// "calibrate, pivot, ..." in the order the subcommands were declared.
std::string SubcommandNames(const CLI::App& app) {
  std::string names;
  for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; })) {
    names += (names.empty() ? "" : ", ") + sub->get_name();
  }
  return names;
}

/// Every value the command line can set, with its default. One instance per
/// RunCli call; the subcommand declarations bind their options to its fields.
struct CliArgs {
  // Grouped by type (the struct's padding); the comment says which command sets each.
  sim::GeneratorOptions gen;                // simulate-session
  sim::ExperimentOptions experiment;        // simulate
  acquire::AcquisitionOptions acquisition;  // acquire
  std::vector<std::string> solver_names;    // the solvers' own names, in kAllHandEyeSolvers' order
  std::string session_path;                 // calibrate, pivot, hand-eye
  std::string result_path{kStdoutPath};     // every -o
  std::string accept_path;                  // calibrate, pivot, hand-eye, frame
  std::string tspp{"elimination"};          // calibrate
  std::string estimator{"joint"};           // calibrate, and simulate's outliers experiment
  std::string solver{"park"};               // calibrate, hand-eye
  std::string p1_text;                      // frame
  std::string p2_text;
  std::string p3_text;
  std::string truth_path;       // simulate-session
  std::string experiment_name;  // simulate
  std::string out_dir{"."};
  std::string dr_unit{"deg"};
  std::string noise_kind{"paper"};
  std::string faults_path;  // acquire
  std::string acquire_truth;
  std::string tracker_uri;  // acquire with devices
  std::string arm_uri;
  std::vector<std::string> tool_roms;  // NAME=FILE
  std::string igtl_marker{"MarkerToTracker"};
  std::string igtl_probe{"ProbeToTracker"};
  std::string igtl_flange{"FlangeToBase"};
  std::string igtl_target{"TargetFlangeToBase"};
  /// acquire: the options of the simulated world only, to refuse them with devices.
  std::vector<CLI::Option*> simulated_only;
  double tip_sigma_mm{kDefaultTipSigmaMm};  // calibrate
  double joint_robot_sigma_mm{0.0};
  double joint_robot_sigma_deg{0.0};
  double sigma_mm{RefineOptions{}.tracker_sigma_mm};  // calibrate, pivot, hand-eye
  double sigma_deg{ToDegrees(RefineOptions{}.tracker_sigma_rad)};
  double point_sigma_mm{kDefaultFramePointSigmaMm};  // frame
  double tracker_sigma_deg{0.0};                     // simulate-session
  double robot_sigma_deg{0.0};
  double exp_tracker_sigma_deg{kDefaultTrackerSigmaDeg};  // simulate
  double exp_robot_sigma_deg{0.0};
  double tooth_tilt_deg{kHalfTurnDeg};
  double acq_sigma_mm{kDefaultTrackerSigmaMm};  // acquire
  double acq_sigma_deg{kDefaultTrackerSigmaDeg};
  double face_offset_mm{0.0};
  CLI::Option* face_offset{nullptr};  // acquire: to tell "--face-offset-mm 0" from no option
  std::uint64_t acquire_seed{1U};     // acquire
  bool print_acceptance{false};       // calibrate
  bool no_refine{false};              // calibrate, hand-eye
  bool robust{false};
  bool no_outlier_rejection{false};  // calibrate, pivot, hand-eye
  bool robot_noise{false};           // simulate
  bool simulated{false};             // acquire
  bool hand_guided{false};           // acquire
  bool quiet{false};
};

/// The subcommands, to ask which one was parsed.
struct Commands {
  CLI::App* calibrate{nullptr};
  CLI::App* pivot{nullptr};
  CLI::App* hand_eye{nullptr};
  CLI::App* frame{nullptr};
  CLI::App* simulate_session{nullptr};
  CLI::App* simulate{nullptr};
  CLI::App* acquire{nullptr};

  /// A command that reads a session: calibrate, pivot or hand-eye.
  [[nodiscard]] bool ReadsSession() const { return calibrate->parsed() || pivot->parsed() || hand_eye->parsed(); }
};

constexpr const char* kSessionHelp = "Session file (sawcal.session.v1), or - for standard input";
constexpr const char* kResultHelp = "Write the result here (atomically); - or none: standard output";

/// --tracker-sigma-mm and --tracker-sigma-deg, the tracker noise model of
/// `role` ("Refinement noise model", "Outlier test noise model").
void AddTrackerSigmaOptions(CLI::App* sub, CliArgs& a, const std::string& role) {
  sub->add_option("--tracker-sigma-mm", a.sigma_mm, role + ": tracker translation sigma, mm")
      ->check(Real(kMinSigma, kMaxSigmaMm))
      ->capture_default_str();
  sub->add_option("--tracker-sigma-deg", a.sigma_deg, role + ": tracker rotation sigma, degrees")
      ->check(Real(kMinSigma, kMaxSigmaDeg))
      ->capture_default_str();
}

/// Hand–eye options shared by `calibrate` and `hand-eye`.
void AddHandEyeOptions(CLI::App* sub, CliArgs& a) {
  sub->add_option("--solver", a.solver, "Closed-form hand-eye solver")
      ->check(CLI::IsMember(a.solver_names))
      ->capture_default_str();
  sub->add_flag("--no-refine", a.no_refine, "Skip the nonlinear refinement over all stations");
  AddTrackerSigmaOptions(sub, a, "Refinement noise model");
  sub->add_flag("--robust", a.robust, "Huber loss (at 3 sigma) in the refinement");
}

void AddOutlierOption(CLI::App* sub, CliArgs& a) {
  sub->add_flag(
      "--no-outlier-rejection", a.no_outlier_rejection,
      "Keep every sample (default: reject samples whose normalised residual fails at p < 0.01 / samples tested)");
}

void AddAcceptOption(CLI::App* sub, CliArgs& a) {
  sub->add_option("--accept", a.accept_path,
                  "Acceptance limits (sawcal.acceptance.v1; default: the built-in limits, see --print-acceptance)");
}

CLI::App* AddCalibrate(CLI::App& app, CliArgs& a) {
  CLI::App* calibrate = app.add_subcommand("calibrate", "Whole pipeline: hand-eye, pivot, tooth points, saw frame");
  calibrate->add_option("session", a.session_path, kSessionHelp);
  AddAcceptOption(calibrate, a);
  calibrate->add_flag("--print-acceptance", a.print_acceptance,
                      "Print the acceptance limits in force (the built-in ones, or --accept's) as a file, and exit");
  calibrate->add_option("-o,--output", a.result_path, kResultHelp);
  calibrate->add_option("--tspp", a.tspp, "Tooth-point method of the stepwise estimate (the joint's initial value)")
      ->check(CLI::IsMember({"direct", "elimination"}))
      ->capture_default_str();
  calibrate
      ->add_option("--estimator", a.estimator,
                   "joint: one maximum-likelihood estimate over all the data; stepwise: the method's steps in turn")
      ->check(CLI::IsMember({"joint", "stepwise"}))
      ->capture_default_str();
  calibrate
      ->add_option("--tip-sigma-mm", a.tip_sigma_mm,
                   "Joint noise model: sigma of a tooth sample given as tracker_p_tip, mm per axis")
      ->check(Real(kMinSigma, kMaxSigmaMm))
      ->capture_default_str();
  calibrate
      ->add_option("--robot-sigma-mm", a.joint_robot_sigma_mm,
                   "Joint noise model: robot translation sigma, mm per axis (0: exact; with --robot-sigma-deg)")
      ->check(Real(0.0, kMaxSigmaMm))
      ->capture_default_str();
  calibrate
      ->add_option("--robot-sigma-deg", a.joint_robot_sigma_deg,
                   "Joint noise model: robot rotation sigma, degrees per axis (0: exact; with --robot-sigma-mm)")
      ->check(Real(0.0, kMaxSigmaDeg))
      ->capture_default_str();
  AddHandEyeOptions(calibrate, a);
  AddOutlierOption(calibrate, a);
  return calibrate;
}

CLI::App* AddPivot(CLI::App& app, CliArgs& a) {
  CLI::App* pivot = app.add_subcommand("pivot", "Pivot calibration of the probe");
  pivot->add_option("session", a.session_path, kSessionHelp)->required();
  AddAcceptOption(pivot, a);
  pivot->add_option("-o,--output", a.result_path, kResultHelp);
  AddTrackerSigmaOptions(pivot, a, "Outlier test noise model");
  AddOutlierOption(pivot, a);
  return pivot;
}

CLI::App* AddHandEye(CLI::App& app, CliArgs& a) {
  CLI::App* hand_eye = app.add_subcommand("hand-eye", "Hand-eye calibration: base_T_tracker and flange_T_marker");
  hand_eye->add_option("session", a.session_path, kSessionHelp)->required();
  AddAcceptOption(hand_eye, a);
  hand_eye->add_option("-o,--output", a.result_path, kResultHelp);
  AddHandEyeOptions(hand_eye, a);
  AddOutlierOption(hand_eye, a);
  return hand_eye;
}

CLI::App* AddFrame(CLI::App& app, CliArgs& a) {
  CLI::App* frame = app.add_subcommand("frame", "Saw frame flange_T_saw from three tooth points");
  frame->add_option("--p1", a.p1_text, "Tool centre point X,Y,Z (mm, flange frame)")->required();
  frame->add_option("--p2", a.p2_text, "Second tooth point X,Y,Z")->required();
  frame->add_option("--p3", a.p3_text, "Third tooth point X,Y,Z")->required();
  frame->add_option("-o,--output", a.result_path, kResultHelp);
  frame
      ->add_option("--point-sigma-mm", a.point_sigma_mm,
                   "Uncertainty of each point, mm per axis (the checks' radii and blade-normal cone)")
      ->check(Real(kMinSigma, kMaxSigmaMm))
      ->capture_default_str();
  AddAcceptOption(frame, a);
  return frame;
}

CLI::App* AddSimulateSession(CLI::App& app, CliArgs& a) {
  CLI::App* simulate = app.add_subcommand("simulate-session", "Write a synthetic session and its truth");
  simulate->add_option("--seed", a.gen.seed, "Random seed")->check(kSeed)->capture_default_str();
  simulate->add_option("--hand-eye-stations", a.gen.hand_eye_stations, "Hand-eye stations")
      ->check(CLI::Range(1, kMaxCount))
      ->capture_default_str();
  simulate->add_option("--pivot-samples", a.gen.pivot_samples, "Pivot samples")
      ->check(CLI::Range(1, kMaxCount))
      ->capture_default_str();
  simulate->add_option("--tooth-stations", a.gen.tooth_stations, "Stations per tooth point")
      ->check(CLI::Range(1, kMaxCount))
      ->capture_default_str();
  simulate->add_option("--tracker-sigma-mm", a.gen.noise.tracker_sigma_mm, "Tracker translation noise, mm per axis")
      ->check(Real(0.0, kMaxSigmaMm));
  simulate->add_option("--tracker-sigma-deg", a.tracker_sigma_deg, "Tracker rotation noise, degrees per axis")
      ->check(Real(0.0, kMaxSigmaDeg));
  simulate->add_option("--robot-sigma-mm", a.gen.noise.robot_sigma_mm, "Robot translation noise, mm per axis")
      ->check(Real(0.0, kMaxSigmaMm));
  simulate->add_option("--robot-sigma-deg", a.robot_sigma_deg, "Robot rotation noise, degrees per axis")
      ->check(Real(0.0, kMaxSigmaDeg));
  simulate->add_flag("--tip-in-tracker", a.gen.tooth_tip_in_tracker, "Tooth samples give tracker_p_tip");
  simulate->add_option("-o,--output", a.result_path, "Session file to write")->required();
  simulate->add_option("--truth", a.truth_path, "Truth file to write")->required();
  return simulate;
}

/// `simulate`'s noise-model options.
void AddSimulateNoise(CLI::App* sim_cmd, CliArgs& a) {
  sim::ExperimentOptions& e = a.experiment;
  sim_cmd->add_option("--noise", a.noise_kind, "Noise model: the paper's (gain d) or on-manifold (sigmas)")
      ->check(CLI::IsMember({"paper", "manifold"}))
      ->capture_default_str();
  sim_cmd->add_option("--gain", e.noise.gain, "Noise gain d (tables, fig6a, fig6b)")
      ->check(Real(0.0, 1.0))
      ->capture_default_str();
  sim_cmd->add_option("--dr-unit", a.dr_unit, "Paper model: unit of the rotation perturbation dr")
      ->check(CLI::IsMember({"deg", "rad"}))
      ->capture_default_str();
  sim_cmd
      ->add_option("--tracker-sigma-mm", e.noise.manifold.tracker_sigma_mm,
                   "On-manifold model at d = 0.05: tracker translation sigma, mm per axis")
      ->check(Real(0.0, kMaxSigmaMm))
      ->capture_default_str();
  sim_cmd
      ->add_option("--tracker-sigma-deg", a.exp_tracker_sigma_deg,
                   "On-manifold model at d = 0.05: tracker rotation sigma, degrees per axis")
      ->check(Real(0.0, kMaxSigmaDeg))
      ->capture_default_str();
  sim_cmd
      ->add_option("--robot-sigma-mm", e.noise.manifold.robot_sigma_mm,
                   "On-manifold model at d = 0.05: robot translation sigma, mm per axis")
      ->check(Real(0.0, kMaxSigmaMm))
      ->capture_default_str();
  sim_cmd
      ->add_option("--robot-sigma-deg", a.exp_robot_sigma_deg,
                   "On-manifold model at d = 0.05: robot rotation sigma, degrees per axis")
      ->check(Real(0.0, kMaxSigmaDeg))
      ->capture_default_str();
  sim_cmd
      ->add_option("--tooth-noise-scale", e.noise.tooth_scale,
                   "Noise of the tooth samples' probe poses relative to the marker poses' (0: none)")
      ->check(Real(0.0, kMaxNoiseScale))
      ->capture_default_str();
  sim_cmd->add_flag("--robot-noise", a.robot_noise, "Paper model: perturb the robot's flange poses too");
}

CLI::App* AddSimulate(CLI::App& app, CliArgs& a) {
  sim::ExperimentOptions& e = a.experiment;
  e.noise.manifold.tracker_sigma_mm = kDefaultTrackerSigmaMm;
  CLI::App* sim_cmd = app.add_subcommand(
      "simulate", "Run the paper's simulation experiments: tables and CSV (tools/plot_experiments.py draws them)");
  sim_cmd->add_option("--experiment", a.experiment_name, "Experiment to run")
      ->check(CLI::IsMember(
          {"table1", "table2", "fig6a", "fig6b", "fig7", "blade", "efficiency", "outliers", "layout", "all"}))
      ->required();
  sim_cmd->add_option("--trials", e.trials, "Monte Carlo trials")
      ->check(CLI::Range(1, kMaxCount))
      ->capture_default_str();
  sim_cmd->add_option("--estimator", a.estimator, "The outliers experiment's estimator (joint or stepwise)")
      ->check(CLI::IsMember({"joint", "stepwise"}))
      ->capture_default_str();
  sim_cmd->add_option("--seed", e.seed, "Random seed")->check(kSeed)->capture_default_str();
  sim_cmd->add_option("--out", a.out_dir, "Directory for NAME.csv and NAME.run.json (created if missing)")
      ->capture_default_str();
  sim_cmd->add_option("--threads", e.threads, "Worker threads (0: one per core)")
      ->check(CLI::Range(0, kMaxThreads))
      ->capture_default_str();
  AddSimulateNoise(sim_cmd, a);
  sim_cmd
      ->add_option("--hand-eye-stations", e.world.hand_eye_stations,
                   "Hand-eye stations (and the largest of fig6a's sweep)")
      ->check(CLI::Range(kMinSweepStations, kMaxSweepStations))
      ->capture_default_str();
  sim_cmd
      ->add_option("--tooth-stations", e.world.tooth_stations,
                   "Stations per tooth point (and the largest of fig6b's sweep)")
      ->check(CLI::Range(kMinSweepStations, kMaxSweepStations))
      ->capture_default_str();
  sim_cmd
      ->add_option("--tooth-tilt-deg", a.tooth_tilt_deg,
                   "Largest turn of the flange between the stations of one tooth point, degrees")
      ->check(Real(1.0, kHalfTurnDeg))
      ->capture_default_str();
  return sim_cmd;
}

/// acquire's real devices: their URIs (device_uri.hpp), the NDI tool
/// definition files and the OpenIGTLink device names.
void AddDeviceOptions(CLI::App* sub, CliArgs& a) {
  sub->add_option("--tracker", a.tracker_uri,
                  "The tracker: ndi-tcp://HOST[:PORT], ndi-serial://DEVICE[?baud=N] or igtl://HOST[:PORT]");
  sub->add_option("--arm", a.arm_uri, "The arm's OpenIGTLink bridge: igtl://HOST[:PORT]");
  sub->add_option("--tool-rom", a.tool_roms,
                  "NDI tracker: a passive tool's definition file, NAME=FILE (marker and probe; repeat the option)");
  sub->add_option("--marker", a.igtl_marker, "OpenIGTLink tracker: the marker's device name")->capture_default_str();
  sub->add_option("--probe", a.igtl_probe, "OpenIGTLink tracker: the probe's device name")->capture_default_str();
  sub->add_option("--flange", a.igtl_flange, "OpenIGTLink arm: the flange pose's device name")->capture_default_str();
  sub->add_option("--target", a.igtl_target, "OpenIGTLink arm: the motion target's device name")->capture_default_str();
}

CLI::App* AddAcquire(CLI::App& app, CliArgs& a) {
  acquire::AcquisitionOptions& q = a.acquisition;
  CLI::App* acquire_cmd =
      app.add_subcommand("acquire", "Record a session with the guided workflow (simulated or real devices)");
  acquire_cmd->add_flag("--simulated", a.simulated, "Use the simulated arm, tracker and operator");
  AddDeviceOptions(acquire_cmd, a);
  a.simulated_only.push_back(acquire_cmd->add_option("--seed", a.acquire_seed, "Seed of the simulated world")
                                 ->check(kSeed)
                                 ->capture_default_str());
  a.simulated_only.push_back(
      acquire_cmd->add_option("--faults", a.faults_path, "Fault script (sawcal.faults.v1) for the simulated devices"));
  acquire_cmd
      ->add_option("-o,--output", a.result_path,
                   "Session file (written after each accepted sample; resumed when it exists)")
      ->required();
  a.simulated_only.push_back(
      acquire_cmd->add_option("--truth", a.acquire_truth, "Also write the simulated world's truth here"));
  acquire_cmd->add_option("--hand-eye-stations", q.hand_eye_stations, "Hand-eye stations to record")
      ->check(CLI::Range(kMinAcquireStations, kMaxAcquireHandEyeStations))
      ->capture_default_str();
  acquire_cmd->add_option("--tooth-stations", q.tooth_stations, "Stations per tooth point to record")
      ->check(CLI::Range(kMinAcquireStations, kMaxAcquireToothStations))
      ->capture_default_str();
  acquire_cmd
      ->add_option("--face-points", q.face_points,
                   "Fixed points on the blade's face to record, --tooth-stations stations each")
      ->check(CLI::Range(0, kMaxFaceSamples))
      ->capture_default_str();
  acquire_cmd
      ->add_option("--face-touches", q.face_touches,
                   "Single touches of the blade's face to record (anywhere on it), one station each")
      ->check(CLI::Range(0, kMaxFaceSamples))
      ->capture_default_str();
  a.face_offset =
      acquire_cmd
          ->add_option("--face-offset-mm", a.face_offset_mm,
                       "The touched face's offset from the blade's mid-plane, written to the session (else estimated)")
          ->check(Real(-kMaxFaceOffsetMm, kMaxFaceOffsetMm));
  a.simulated_only.push_back(
      acquire_cmd->add_option("--tracker-sigma-mm", a.acq_sigma_mm, "Simulated tracker noise, mm per axis")
          ->check(Real(0.0, kMaxSimulatedSigmaMm))
          ->capture_default_str());
  a.simulated_only.push_back(
      acquire_cmd->add_option("--tracker-sigma-deg", a.acq_sigma_deg, "Simulated tracker noise, degrees per axis")
          ->check(Real(0.0, kMaxSimulatedSigmaDeg))
          ->capture_default_str());
  acquire_cmd->add_flag("--hand-guided", a.hand_guided,
                        "The arm is only read: the operator moves it by hand to each station (free-drive)");
  acquire_cmd->add_flag("--quiet", a.quiet, "No progress lines");
  return acquire_cmd;
}

/// Declares every subcommand, in the order the help lists them.
Commands DeclareCommands(CLI::App& app, CliArgs& a) {
  for (const HandEyeSolver s : kAllHandEyeSolvers) {
    a.solver_names.emplace_back(HandEyeSolverName(s));
  }
  Commands c;
  c.calibrate = AddCalibrate(app, a);
  c.pivot = AddPivot(app, a);
  c.hand_eye = AddHandEye(app, a);
  c.frame = AddFrame(app, a);
  c.simulate_session = AddSimulateSession(app, a);
  c.simulate = AddSimulate(app, a);
  c.acquire = AddAcquire(app, a);
  return c;
}

/// CLI11 reports an unknown first word as "A subcommand is required", and an
/// unknown option before any subcommand vaguely: name either.
std::optional<int> RefuseUnknownFirstWord(const CLI::App& app, const std::vector<std::string>& args,
                                          const Output& output) {
  if (args.empty()) {
    return std::nullopt;
  }
  const std::string& first = args.front();
  if (!first.empty() && (first.front() != '-') && !IsSubcommand(app, first)) {
    return output.UsageFailure("unknown subcommand '" + PrintableWord(first) + "' (one of " + SubcommandNames(app) +
                               ")");
  }
  if ((first.size() > 1U) && (first.front() == '-') &&
      (app.get_option_no_throw(first.substr(0U, first.find('='))) == nullptr)) {
    return output.UsageFailure("unknown option '" + PrintableWord(first) +
                               "' (before a subcommand only --help, --help-all and --version; one of " +
                               SubcommandNames(app) + ", then its options)");
  }
  return std::nullopt;
}

/// Parses `args` into the bound fields; the exit code when parsing ends the
/// run (help, version, a usage error), else nothing.
std::optional<int> ParseArguments(CLI::App& app, const std::vector<std::string>& args, const Output& output,
                                  std::ostream& out) {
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
    return output.UsageFailure(e.what());
  }
  return std::nullopt;
}

/// The parsed command's outputs and inputs, refused before any work when one
/// would replace another (RefuseOutputs).
std::optional<int> CheckPaths(const Commands& c, const CliArgs& a, const Output& output) {
  std::vector<NamedPath> outputs = {{"-o", a.result_path}};
  std::vector<NamedPath> inputs;
  if (c.ReadsSession()) {
    inputs.push_back({"SESSION", a.session_path});
    inputs.push_back({"--accept", a.accept_path});
  } else if (c.simulate_session->parsed()) {
    outputs.push_back({"--truth", a.truth_path});
  } else if (c.acquire->parsed()) {
    if (a.result_path == kStdoutPath) {
      return output.UsageFailure("-o: the session must be a file (it is written after each sample and resumed from)");
    }
    if (!a.acquire_truth.empty()) {
      outputs.push_back({"--truth", a.acquire_truth});
    }
    inputs.push_back({"--faults", a.faults_path});
    for (const std::string& rom : a.tool_roms) {
      const std::size_t eq = rom.find('=');
      if (eq != std::string::npos) {
        inputs.push_back({"--tool-rom", rom.substr(eq + 1U)});
      }
    }
  } else if (c.simulate->parsed()) {
    outputs.clear();  // a directory of its own files
  } else {
    inputs.push_back({"--accept", a.accept_path});  // frame
  }
  return RefuseOutputs(output, outputs, inputs);
}

Estimator EstimatorOf(const std::string& name) {
  return (name == "stepwise") ? Estimator::kStepwise : Estimator::kJoint;
}

/// The pipeline's options from the command line; a usage refusal when
/// calibrate's robot noise model is half given or given to the stepwise
/// estimate.
std::optional<int> CalibrationOptionsOf(const Commands& c, const CliArgs& a, const Output& output,
                                        CalibrationOptions& options) {
  options.tspp = (a.tspp == "direct") ? ToothMethod::kDirect : ToothMethod::kElimination;
  options.estimator = EstimatorOf(a.estimator);
  options.tip_sigma_mm = a.tip_sigma_mm;
  options.robot_sigma_mm = a.joint_robot_sigma_mm;
  options.robot_sigma_rad = ToRadians(a.joint_robot_sigma_deg);
  if (c.calibrate->parsed() && ((a.joint_robot_sigma_mm > 0.0) != (a.joint_robot_sigma_deg > 0.0))) {
    return output.UsageFailure("--robot-sigma-mm and --robot-sigma-deg: give both, or neither (an exact robot)");
  }
  if (c.calibrate->parsed() && (a.joint_robot_sigma_mm > 0.0) && (options.estimator == Estimator::kStepwise)) {
    return output.UsageFailure("--robot-sigma-mm/--robot-sigma-deg: only the joint estimate models robot noise");
  }
  for (const HandEyeSolver s : kAllHandEyeSolvers) {
    if (a.solver == HandEyeSolverName(s)) {
      options.solver = s;
    }
  }
  options.refine = !a.no_refine;
  options.refine_options.tracker_sigma_mm = a.sigma_mm;
  options.refine_options.tracker_sigma_rad = ToRadians(a.sigma_deg);
  options.refine_options.robust = a.robust;
  options.outliers.enabled = !a.no_outlier_rejection;
  return std::nullopt;
}

/// The acceptance limits of a judged command (calibrate, pivot, hand-eye,
/// frame), and `calibrate --print-acceptance`: the exit code when that ends
/// the run, else nothing.
std::optional<int> AcceptanceOf(const Commands& c, const CliArgs& a, const Output& output, std::ostream& out,
                                AcceptanceLimits& limits) {
  if (c.ReadsSession() || c.frame->parsed()) {
    const int loaded = LoadAcceptance(a.accept_path, output, limits);
    if (loaded != kExitOk) {
      return loaded;
    }
  }
  if (a.print_acceptance && (!a.session_path.empty() || (a.result_path != kStdoutPath))) {
    return output.UsageFailure(
        "--print-acceptance prints the limits to standard output and computes nothing: "
        "give it without SESSION and -o");
  }
  if (a.print_acceptance) {
    out << AcceptanceToJson(limits);
    return out ? kExitOk : output.IoFailure("cannot write to standard output");
  }
  if (c.calibrate->parsed() && a.session_path.empty()) {
    return output.UsageFailure("calibrate: the SESSION file is required (or --print-acceptance)");
  }
  return std::nullopt;
}

/// `sawcal frame`: the saw frame of three points given on the command line.
int RunFrame(const CliArgs& a, const AcceptanceLimits& limits, const Provenance& provenance, const Output& output) {
  const InputResult<Vec3> p1 = ParsePointArgument(a.p1_text, "--p1");
  const InputResult<Vec3> p2 = ParsePointArgument(a.p2_text, "--p2");
  const InputResult<Vec3> p3 = ParsePointArgument(a.p3_text, "--p3");
  const std::array<const InputResult<Vec3>*, 3> points = {&p1, &p2, &p3};
  const auto bad =
      std::find_if(points.begin(), points.end(), [](const InputResult<Vec3>* p) { return !p->has_value(); });
  if (bad != points.end()) {
    return output.InputFailure((*bad)->error());
  }
  const Result<Pose> saw = SawFrameFromPoints(*p1, *p2, *p3);
  if (!saw) {
    return output.InputFailure(InputError{"--p1/--p2/--p3", Describe(saw.error())});
  }
  const Verdict verdict = JudgeFrame({*p1, *p2, *p3}, *saw, a.point_sigma_mm, limits);
  return output.DeliverJudged(SawFrameToJson(*p1, *p2, *p3, *saw, a.point_sigma_mm, verdict, provenance), a.result_path,
                              verdict, nullptr);
}

/// `sawcal simulate-session`: a synthetic session and its truth.
int RunSimulateSession(CliArgs a, const Output& output) {
  a.gen.noise.tracker_sigma_rad = ToRadians(a.tracker_sigma_deg);
  a.gen.noise.robot_sigma_rad = ToRadians(a.robot_sigma_deg);
  const sim::GeneratedSession generated = sim::GenerateSession(a.gen);
  const int rc = output.Deliver(SerializeSession(generated.session), a.result_path);
  if (rc != kExitOk) {
    return rc;
  }
  return output.Deliver(sim::TruthToJson(generated.truth, a.gen), a.truth_path);
}

/// `sawcal simulate`: the experiments with the noise model the options name.
int RunSimulate(const CliArgs& a, const Output& output, std::ostream& out) {
  sim::ExperimentOptions experiment = a.experiment;
  experiment.noise.kind = (a.noise_kind == "manifold") ? sim::NoiseKind::kManifold : sim::NoiseKind::kPaper;
  experiment.noise.rotation_unit_rad = (a.dr_unit == "rad") ? 1.0 : ToRadians(1.0);
  experiment.noise.manifold.tracker_sigma_rad = ToRadians(a.exp_tracker_sigma_deg);
  experiment.noise.manifold.robot_sigma_rad = ToRadians(a.exp_robot_sigma_deg);
  experiment.world.tooth_tilt_max_rad = ToRadians(a.tooth_tilt_deg);
  experiment.noise.robot =
      (experiment.noise.kind == sim::NoiseKind::kPaper)
          ? a.robot_noise
          : ((experiment.noise.manifold.robot_sigma_mm > 0.0) || (experiment.noise.manifold.robot_sigma_rad > 0.0));
  return RunSimulation(a.experiment_name, experiment, EstimatorOf(a.estimator), a.out_dir, output, out);
}

/// The person at the robot, on a terminal: each prompt as one line on the
/// error stream, "sawcal: operator: KEYWORD INDEX: TEXT" (hw::PromptLine), and
/// at the end of each phase a line "sawcal: progress: phase I of N done: …"
/// (hw::ProgressLine) there too; lines typed on the input stream, read without waiting: "q" asks to stop, an
/// empty line (Enter) shows the last prompt again, anything else is ignored.
class TerminalOperator final : public hw::Operator {
 public:
  TerminalOperator(std::istream& in, std::ostream& err) : in_(in), err_(err) {}
  void Show(const hw::Prompt& prompt) override {
    // [impl->req~cli.acquire-devices~2]
    last_ = prompt;
    err_ << "sawcal: " << SafeMessageText(hw::PromptLine(prompt), kMaxEchoedBytes) << "\n";
    err_.flush();
  }
  void Progress(const hw::PhaseProgress& progress) override {
    // [impl->req~acquire.phase-progress~1]
    err_ << "sawcal: " << SafeMessageText(hw::ProgressLine(progress), kMaxEchoedBytes) << "\n";
    err_.flush();
  }
  bool StopRequested() override {
    // [impl->req~cli.acquire-devices~2]
    Take();
    for (std::size_t end = typed_.find('\n'); end != std::string::npos; end = typed_.find('\n')) {
      const std::string line = typed_.substr(0U, end);
      typed_.erase(0U, end + 1U);
      if (line == "q") {
        stop_ = true;
      } else if (line.empty() && last_) {
        Show(*last_);
      }
    }
    return stop_;
  }

 private:
  /// What has been typed and not yet taken, without waiting: the standard
  /// input's descriptor polled, or another stream's buffered characters.
  void Take() {
    constexpr std::size_t kChunk = 256U;
    if (&in_ != &std::cin) {
      while (in_.rdbuf()->in_avail() > 0) {
        typed_ += static_cast<char>(in_.get());
      }
      return;
    }
    pollfd ready{STDIN_FILENO, POLLIN, 0};
    while (!ended_ && (typed_.size() < kMaxEchoedBytes) && (poll(&ready, 1U, 0) > 0)) {
      std::array<char, kChunk> chunk{};
      const ssize_t got = read(STDIN_FILENO, chunk.data(), chunk.size());
      ended_ = got <= 0;  // the end of the input, or an error: nothing more to take
      typed_.append(chunk.data(), ended_ ? 0U : static_cast<std::size_t>(got));
    }
  }
  std::istream& in_;
  std::ostream& err_;
  std::optional<hw::Prompt> last_;
  std::string typed_;
  bool stop_{false};
  bool ended_{false};
};

/// The acquisition's tool names, which --tool-rom must name.
bool IsToolName(const std::string& name, const acquire::AcquisitionOptions& options) {
  return (name == options.marker_tool) || (name == options.probe_tool);
}

/// --tool-rom NAME=FILE, each read whole: required (marker and probe, once
/// each) for an NDI tracker, refused for any other.
std::optional<int> ToolRomsOf(const CliArgs& a, const acquire::AcquisitionOptions& acq, const Output& output,
                              cli::DeviceSetup& setup) {
  const bool ndi = setup.tracker.scheme != cli::DeviceScheme::kIgtl;
  if (!ndi && !a.tool_roms.empty()) {
    return output.UsageFailure("--tool-rom: for an NDI tracker only (an OpenIGTLink server names its tools)");
  }
  for (const std::string& item : a.tool_roms) {
    const std::size_t eq = item.find('=');
    const std::string name = item.substr(0U, eq);
    if ((eq == std::string::npos) || !IsToolName(name, acq) || (eq + 1U == item.size())) {
      return output.UsageFailure("--tool-rom " + item + ": expected marker=FILE or probe=FILE");
    }
    for (const hw::NdiToolRom& known : setup.roms) {
      if (known.name == name) {
        return output.UsageFailure("--tool-rom " + item + ": the tool is given twice");
      }
    }
    const InputResult<std::string> bytes = ReadTextFile(item.substr(eq + 1U), hw::kNdiMaxRomBytes);
    if (!bytes) {
      return output.ReadFailure(bytes.error(), "--tool-rom " + name);
    }
    setup.roms.push_back(hw::NdiToolRom{name, std::vector<std::uint8_t>(bytes->begin(), bytes->end())});
  }
  if (ndi && (setup.roms.size() != 2U)) {
    return output.UsageFailure("--tool-rom: an NDI tracker needs marker=FILE and probe=FILE");
  }
  return std::nullopt;
}

/// What --tracker, --arm and the device options name: the URIs parsed, the
/// NDI tool definition files read (one each for the marker and the probe).
/// A usage refusal (exit 64) for a malformed URI or option, an I/O one (exit
/// 3) for a file that cannot be read, before any device is reached.
std::optional<int> DeviceSetupOf(const CliArgs& a, const acquire::AcquisitionOptions& acq, const Output& output,
                                 cli::DeviceSetup& setup) {
  for (const CLI::Option* o : a.simulated_only) {
    if (o->count() > 0U) {
      return output.UsageFailure(o->get_name() + ": an option of the simulated world (with --simulated only)");
    }
  }
  if (a.tracker_uri.empty() || a.arm_uri.empty()) {
    return output.UsageFailure("acquire: real devices need both --tracker URI and --arm URI");
  }
  const auto tracker = cli::ParseDeviceUri(a.tracker_uri, cli::DeviceRole::kTracker);
  if (!tracker) {
    return output.UsageFailure("--tracker " + a.tracker_uri + ": " + tracker.error());
  }
  const auto arm = cli::ParseDeviceUri(a.arm_uri, cli::DeviceRole::kArm);
  if (!arm) {
    return output.UsageFailure("--arm " + a.arm_uri + ": " + arm.error());
  }
  setup.tracker = *tracker;
  setup.arm = *arm;
  setup.igtl_tools = {{acq.marker_tool, a.igtl_marker}, {acq.probe_tool, a.igtl_probe}};
  setup.flange = a.igtl_flange;
  setup.target = a.igtl_target;
  return ToolRomsOf(a, acq, output, setup);
}

/// `sawcal acquire --tracker URI --arm URI`: the devices opened (exit 4 naming
/// the URI when one cannot be reached), the session on file checked against
/// them, the stations planned around the arm's pose at the start, then the
/// workflow with the terminal operator; the devices closed at the end.
int RunAcquireDevices(const CliArgs& a, acquire::AcquisitionOptions acquisition, const Output& output, std::istream& in,
                      std::ostream& out, std::ostream& err) {
  cli::DeviceSetup setup;
  const std::optional<int> refused = DeviceSetupOf(a, acquisition, output, setup);
  if (refused) {
    return *refused;
  }
  Session resume;
  const int load = LoadResume(a.result_path, output, out, resume);
  if (load != kExitOk) {
    return load;
  }
  auto devices = cli::Devices::Open(setup);
  if (!devices) {
    return output.DeviceFailure(devices.error());
  }
  hw::Arm& arm = (*devices)->Arm();
  hw::Tracker& tracker = (*devices)->Tracker();
  const std::optional<int> other =
      RefuseOtherRecording(resume, acquire::RecordingOf(arm, tracker, acquisition), a.result_path, output);
  if (other) {
    return *other;
  }
  const hw::DeviceResult<hw::FlangeSample> home = arm.ReadFlange(cli::kConnectTimeout);
  if (!home) {
    return output.DeviceFailure("--arm " + setup.arm.text + ": no flange pose: " + home.error().reason);
  }
  std::random_device entropy;  // 32 bits a draw: two make the 64-bit nonce
  constexpr unsigned kDrawBits = 32U;
  acquisition.recording_nonce = (static_cast<std::uint64_t>(entropy()) << kDrawBits) ^ entropy();
  TerminalOperator person(in, err);
  SessionFile file(a.result_path);
  const acquire::AcquisitionReport report = acquire::Acquire(
      arm, tracker, person, file, acquire::PlanStations(home->base_T_flange, PlanOf(acquisition)), acquisition, resume);
  return Acquired(report, a.result_path, output, out);
}

/// `sawcal acquire --simulated`: the face-sample counts checked, the
/// simulated world set up from the options, then RunAcquire.
int RunAcquireCommand(const CliArgs& a, const Output& output, std::istream& in, std::ostream& out, std::ostream& err) {
  // [impl->req~cli.acquire-devices~2]
  const bool devices = !a.tracker_uri.empty() || !a.arm_uri.empty();
  if (a.simulated == devices) {
    return output.UsageFailure(a.simulated ? "acquire: --simulated or devices (--tracker, --arm), not both"
                                           : "acquire: give --simulated, or --tracker URI and --arm URI");
  }
  std::ostringstream silent;  // --quiet
  acquire::AcquisitionOptions acquisition = a.acquisition;
  // [impl->req~acquire.face~1]
  const std::size_t face_total = acquisition.face_points + acquisition.face_touches;
  if ((face_total > kMaxBladePoints) || ((face_total > 0U) && (face_total < acquire::kMinFacePoints))) {
    return output.UsageFailure("--face-points and --face-touches: " + std::to_string(face_total) +
                               " face points in all; 0, or " + std::to_string(acquire::kMinFacePoints) + " to " +
                               std::to_string(kMaxBladePoints) + " (fewer cannot span the blade plane)");
  }
  if (a.face_offset->count() > 0U) {
    acquisition.face_offset_mm = a.face_offset_mm;
  }
  acquisition.hand_guided = a.hand_guided;
  if (!a.quiet) {
    acquisition.progress = [&out](const std::string& line) {
      if (!line.empty()) {
        out << line << "\n";
      }
    };
  }
  if (devices) {
    return RunAcquireDevices(a, acquisition, output, in, a.quiet ? silent : out, err);
  }
  sim::SimWorldOptions world;
  world.seed = a.acquire_seed;
  world.face_marks = acquisition.face_points;
  world.hand_guided = a.hand_guided;
  world.tracker_sigma_mm = a.acq_sigma_mm;
  world.tracker_sigma_rad = ToRadians(a.acq_sigma_deg);
  return RunAcquire(world, a.faults_path, a.result_path, acquisition, a.acquire_truth, output, a.quiet ? silent : out);
}

/// `sawcal calibrate`, `pivot` or `hand-eye` on a session read from a file or
/// standard input: the result written, judged against the limits.
int RunSessionCommand(const Commands& c, const CliArgs& a, const CalibrationOptions& options,
                      const AcceptanceLimits& limits, Provenance provenance, std::istream& in, const Output& output) {
  Session session;
  const int load = LoadSession(a.session_path, in, output, session, &provenance.session_sha256);
  if (load != kExitOk) {
    return load;
  }
  provenance.session_file = a.session_path;
  // [impl->req~accept.exit~1]
  if (c.pivot->parsed()) {
    const InputResult<PivotReport> r = RunPivot(session, options);
    if (!r) {
      return output.InputFailure(r.error());
    }
    const Verdict verdict = JudgePivot(*r, limits);
    return output.DeliverJudged(PivotReportToJson(*r, verdict, provenance), a.result_path, verdict, &r->outliers);
  }
  if (c.hand_eye->parsed()) {
    const InputResult<HandEyeReport> r = RunHandEye(session, options);
    if (!r) {
      return output.InputFailure(r.error());
    }
    const Verdict verdict = JudgeHandEye(session, *r, options, limits);
    return output.DeliverJudged(HandEyeReportToJson(*r, verdict, provenance), a.result_path, verdict, &r->outliers);
  }
  const InputResult<CalibrationReport> r = Calibrate(session, options);
  if (!r) {
    return output.InputFailure(r.error());
  }
  const Verdict verdict = JudgeCalibration(session, *r, options, limits);
  return output.DeliverJudged(CalibrationReportToJson(*r, verdict, provenance), a.result_path, verdict, &r->outliers);
}

}  // namespace

int RunCli(const std::vector<std::string>& args, std::ostream& out, std::ostream& err) {
  return RunCli(args, std::cin, out, err);
}

int RunCli(const std::vector<std::string>& args, std::istream& in, std::ostream& out, std::ostream& err) {
  // [impl->req~cli.commands~1] [impl->req~cli.exit-codes~1] [impl->req~cli.stdio~1]
  const Output output(out, err);
  CLI::App app{"sawcal: saw-blade calibration for surgical robots (pivot, hand-eye, tooth points, saw frame)",
               "sawcal"};
  app.require_subcommand(1);
  // [impl->req~package.version~1]
  app.set_version_flag("--version", std::string("sawcal ") + kVersion);
  app.set_help_all_flag("--help-all", "Print the help of every subcommand and exit");
  CliArgs a;
  const Commands c = DeclareCommands(app, a);

  std::optional<int> ended = RefuseUnknownFirstWord(app, args, output);
  if (!ended) {
    ended = ParseArguments(app, args, output, out);
  }
  if (!ended) {
    ended = CheckPaths(c, a, output);
  }
  CalibrationOptions options;
  if (!ended) {
    ended = CalibrationOptionsOf(c, a, output, options);
  }
  AcceptanceLimits limits;
  if (!ended) {
    ended = AcceptanceOf(c, a, output, out, limits);
  }
  if (ended) {
    return *ended;
  }
  Provenance provenance;
  provenance.sawcal_version = kVersion;
  provenance.arguments = args;
  if (c.frame->parsed()) {
    return RunFrame(a, limits, provenance, output);
  }
  if (c.simulate_session->parsed()) {
    return RunSimulateSession(a, output);
  }
  if (c.simulate->parsed()) {
    return RunSimulate(a, output, out);
  }
  if (c.acquire->parsed()) {
    return RunAcquireCommand(a, output, in, out, err);
  }
  return RunSessionCommand(c, a, options, limits, provenance, in, output);
}

}  // namespace sawcal
