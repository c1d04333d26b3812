// sawcal — the command line, callable in-process (the `sawcal` executable is a
// thin main around RunCli).
//
//   sawcal calibrate SESSION [-o RESULT] [--estimator joint|stepwise] [--tspp direct|elimination]
//                    [--tip-sigma-mm S] [hand-eye options] [--accept LIMITS]
//   sawcal calibrate --print-acceptance [--accept LIMITS]
//   sawcal pivot SESSION [-o RESULT] [--accept LIMITS]
//   sawcal hand-eye SESSION [-o RESULT] [hand-eye options] [--accept LIMITS]
//   sawcal frame --p1 X,Y,Z --p2 X,Y,Z --p3 X,Y,Z [--point-sigma-mm S] [-o RESULT] [--accept LIMITS]
//   sawcal simulate-session [--seed S] [noise and size options] -o SESSION --truth TRUTH
//   sawcal simulate --experiment NAME [options]   (the paper's experiments, blade, efficiency)
//   sawcal acquire --simulated [options] -o SESSION [--truth TRUTH]
// (the README's "The command line" has every option).
//
// Result JSON goes to stdout (or -o -), or to RESULT (written atomically) with -o.
// SESSION may be - : the session is read from standard input (its SHA-256 and
// "session_file": "-" are recorded in the provenance).
// Exit codes: 0 computed and accepted (every acceptance check passed); 2 invalid or degenerate input (one line on stderr,
// "sawcal: error: <json path>: <reason>", nothing on stdout, no file written);
// 3 a file could not be read or written (stdout included), or an output names
// something that is not a regular file; 4 acquisition stopped; 5 computed and
// written but not accepted (acceptance.hpp: one line per failed check,
// "sawcal: not accepted: <check>: <value> <unit> (limit <limit>)"); 64 command-line
// usage error (an output that is an input or another output included).
#ifndef SAWCAL_CLI_HPP
#define SAWCAL_CLI_HPP

#include <cstddef>
#include <istream>
#include <ostream>
#include <string>
#include <vector>

#include "sawcal/acquire/acquisition.hpp"
#include "sawcal/session.hpp"

namespace sawcal {

constexpr int kExitOk = 0;
constexpr int kExitInvalidInput = 2;
constexpr int kExitIoError = 3;
/// `acquire`: a device was lost or a phase could not be completed; the session
/// file holds the samples accepted so far (run again to resume).
constexpr int kExitDeviceFailure = 4;
/// The result was computed and written (with "accepted": false) but fails at
/// least one acceptance check; stderr names each failed check.
// [impl->req~accept.exit~1]
constexpr int kExitNotAccepted = 5;
constexpr int kExitUsage = 64;

/// The exit code of a refusal at the I/O boundary, from its kind (never from
/// its message): kExitInvalidInput for content that is wrong, kExitIoError for a
/// file that could not be read or written.
// [impl->req~cli.exit-codes~1]
[[nodiscard]] int ExitCodeOf(InputErrorKind kind) noexcept;

/// The exit code of an acquisition that failed, from its kind: kExitIoError
/// when the session could not be written, kExitInvalidInput when the session on
/// file is another recording's, kExitDeviceFailure otherwise (a device lost, a
/// plan exhausted, the pivot criteria unmet, an internal error).
// [impl->req~cli.exit-codes~1]
[[nodiscard]] int ExitCodeOf(acquire::AcquisitionErrorKind kind) noexcept;

/// `frame`: the per-axis σ of each point when --point-sigma-mm is not given.
constexpr double kDefaultFramePointSigmaMm = 0.1;

/// The result path that means standard output (`-o -`, and the default).
constexpr const char* kStdoutPath = "-";
/// The SESSION argument that means standard input.
constexpr const char* kStdinPath = "-";

/// Longest part of a message echoed from the input (a path, a value, a reason
/// quoting a file) before it is truncated.
constexpr std::size_t kMaxEchoedBytes = 512U;

/// Text from outside made fit for a one-line message: newline, carriage return
/// and tab as \n \r \t, other control bytes (ESC included) as \xHH, UTF-8 C1
/// controls as \u00HH; cut after max_bytes of output with "... (truncated: N
/// bytes in all)".
// [impl->req~cli.message-text~1]
[[nodiscard]] std::string SafeMessageText(const std::string& text, std::size_t max_bytes);

/// Runs the command line. `args` excludes the program name.
// [impl->req~cli.commands~1] [impl->req~cli.exit-codes~1]
[[nodiscard]] int RunCli(const std::vector<std::string>& args, std::ostream& out, std::ostream& err);
/// The same, reading a SESSION of "-" from `in` (the overload above passes std::cin).
[[nodiscard]] int RunCli(const std::vector<std::string>& args, std::istream& in, std::ostream& out, std::ostream& err);

}  // namespace sawcal

#endif  // SAWCAL_CLI_HPP
