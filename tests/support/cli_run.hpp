// In-process runs of the command line for tests (sawcal_test_cli, linking
// sawcal_cli): only the binaries that test the command line, or use it to make
// their inputs, link it.
#ifndef SAWCAL_TESTS_SUPPORT_CLI_RUN_HPP
#define SAWCAL_TESTS_SUPPORT_CLI_RUN_HPP

#include <string>
#include <vector>

namespace sawcal {
namespace test {

struct CliRun {
  int exit_code{0};
  std::string out;
  std::string err;
};
/// Runs sawcal::RunCli in-process; `input` is its standard input (a SESSION of "-").
CliRun RunSawcal(const std::vector<std::string>& args, const std::string& input = std::string());
/// RunSawcal with `--accept LenientAcceptance()` added to a calibrate, pivot,
/// hand-eye or frame command (unless it asks for help or names --accept): for
/// tests of what a command computes or refuses, where exit 0 means "computed".
/// The verdict itself is tested with the built-in limits (cli_acceptance_test).
CliRun RunLenient(std::vector<std::string> args, const std::string& input = std::string());

/// An acceptance file (sawcal.acceptance.v1) that every computed result
/// passes: every "at most" limit 1e6 (1 for a fraction), every "at least" limit 0. For tests of
/// behaviour other than the verdict: `calibrate S --accept LenientAcceptance()`
/// exits 0 on any result it can compute. Written once per test process.
[[nodiscard]] const std::string& LenientAcceptance();

class ScratchDir;
/// A shell word: `s` single-quoted.
[[nodiscard]] std::string ShellQuoted(const std::string& s);
/// Runs a command line through the shell with its stdout and stderr to
/// stdout.txt and stderr.txt in `dir`; its exit status (-1 if it did not exit).
int RunShell(const std::string& command, const ScratchDir& dir);

}  // namespace test
}  // namespace sawcal

#endif  // SAWCAL_TESTS_SUPPORT_CLI_RUN_HPP
