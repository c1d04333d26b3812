// Fuzz target: the command-line parser. The input is split at NUL bytes into
// arguments and handed to RunCli in-process, inside an empty scratch folder.
// Arguments holding '/' and the simulate-session, simulate and acquire commands
// are skipped, so the fuzzer never writes outside the scratch folder nor asks for
// a large world, a Monte Carlo run or a whole acquisition (seconds each; their
// options are range-checked by CLI11 and covered by the unit tests).
// Invariant: a known exit code; exit 2 and 64 always print "sawcal: error: ",
// exit 5 (not accepted) "sawcal: not accepted: ".
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <sstream>
#include <string>
#include <system_error>
#include <vector>

#include "sawcal/cli.hpp"

namespace {

void Require(bool condition) {
  if (!condition) {
    std::abort();
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const bool in_scratch = [] {
    static char pattern[] = "/tmp/sawcal-fuzz-cli-XXXXXX";
    const char* dir = ::mkdtemp(pattern);
    // Remove the folder and whatever a run wrote into it when the fuzzer exits.
    (void)std::atexit([] {
      std::error_code ec;
      std::filesystem::remove_all(pattern, ec);
    });
    return (dir != nullptr) && (::chdir(dir) == 0);
  }();
  Require(in_scratch);
  std::vector<std::string> args(1);
  for (std::size_t i = 0U; i < size; ++i) {
    const char c = static_cast<char>(data[i]);
    if (c == '\0') {
      args.emplace_back();
    } else {
      args.back().push_back(c);
    }
  }
  for (const std::string& a : args) {
    if ((a.find('/') != std::string::npos) || (a == "simulate-session") || (a == "simulate") || (a == "acquire") ||
        (args.size() > 32U)) {
      return 0;
    }
  }
  std::ostringstream out;
  std::ostringstream err;
  const int rc = sawcal::RunCli(args, out, err);
  Require((rc == sawcal::kExitOk) || (rc == sawcal::kExitInvalidInput) || (rc == sawcal::kExitIoError) ||
          (rc == sawcal::kExitDeviceFailure) || (rc == sawcal::kExitUsage) || (rc == sawcal::kExitNotAccepted));
  if (rc == sawcal::kExitNotAccepted) {
    Require(err.str().rfind("sawcal: not accepted: ", 0) == 0U);
  }
  if ((rc == sawcal::kExitInvalidInput) || (rc == sawcal::kExitUsage)) {
    Require(err.str().rfind("sawcal: error: ", 0) == 0U);
    Require(out.str().empty());
  }
  return 0;
}
