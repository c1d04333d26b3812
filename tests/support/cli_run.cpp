#include "support/cli_run.hpp"

#include <sys/wait.h>

#include <algorithm>
#include <cstdlib>
#include <sstream>

#include "sawcal/acceptance.hpp"
#include "sawcal/cli.hpp"
#include "support/test_support.hpp"

namespace sawcal {
namespace test {

const std::string& LenientAcceptance() {
  static const ScratchDir dir;
  static const std::string path = [] {
    std::string limits;
    for (const AcceptanceLimit& l : AcceptanceLimits{}.limits) {
      limits += std::string(limits.empty() ? "" : ", ") + "\"" + l.key + "\": {\"limit\": " +
                ((l.bound == Bound::kAtLeast)                                            ? "0"
                 : ((std::string(l.unit) == "p") || (std::string(l.unit) == "fraction")) ? "1"
                                                                                         : "1e6") +
                ", \"unit\": \"" + l.unit + "\"}";
    }
    return dir.Write("lenient.json",
                     std::string("{\"schema\": \"") + kAcceptanceSchema + "\", \"limits\": {" + limits + "}}");
  }();
  return path;
}

std::string ShellQuoted(const std::string& s) {
  std::string out = "'";
  for (const char c : s) {
    out += (c == '\'') ? std::string("'\\''") : std::string(1U, c);
  }
  return out + "'";
}

int RunShell(const std::string& command, const ScratchDir& dir) {
  const int status = std::system(
      (command + " >" + ShellQuoted(dir.Path("stdout.txt")) + " 2>" + ShellQuoted(dir.Path("stderr.txt"))).c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

CliRun RunSawcal(const std::vector<std::string>& args, const std::string& input) {
  std::istringstream in(input);
  std::ostringstream out;
  std::ostringstream err;
  CliRun run;
  run.exit_code = RunCli(args, in, out, err);
  run.out = out.str();
  run.err = err.str();
  return run;
}

CliRun RunLenient(std::vector<std::string> args, const std::string& input) {
  const bool judged = !args.empty() && ((args[0] == "calibrate") || (args[0] == "pivot") || (args[0] == "hand-eye") ||
                                        (args[0] == "frame"));
  const bool plain = std::none_of(args.begin(), args.end(), [](const std::string& a) {
    return (a == "--help") || (a == "-h") || (a == "--accept") || (a == "--print-acceptance");
  });
  if (judged && plain) {
    args.push_back("--accept");
    args.push_back(LenientAcceptance());
  }
  return RunSawcal(args, input);
}

}  // namespace test
}  // namespace sawcal
