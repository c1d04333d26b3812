// The acquire command killed at any moment (fork and SIGKILL around RunCli): the
// session file is absent or valid, and a run left alone completes it. A test of
// the command line, in the CLI's test binary (tests/acquire/ links no CLI).
#include <chrono>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include "sawcal/cli.hpp"
#include "sawcal/io.hpp"
#include "support/cli_run.hpp"
#include "support/test_support.hpp"

namespace sawcal {
namespace {

using test::ScratchDir;
using test::Trace;

// [utest->req~acquire.resume~1]
TEST(AcquisitionTest,
     GivenTheProcessKilledAtAnyMoment_WhenLookingAtTheFile_ThenItIsAbsentOrAValidSessionAndResumeCompletes) {
  Trace("req~acquire.resume~1");
  const ScratchDir dir;
  const std::string path = dir.Path("s.json");
  const std::vector<std::string> args = {"acquire", "--simulated", "--seed", "15", "-o", path};
  // How long a whole run takes on this build (sanitizers and coverage are slower),
  // so that the kills land from its very start to its end.
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_EQ(
      test::RunSawcal({"acquire", "--simulated", "--seed", "15", "--quiet", "-o", dir.Path("timing.json")}).exit_code,
      kExitOk);
  const auto full = std::chrono::steady_clock::now() - t0;
  std::size_t absent = 0U;
  std::size_t valid = 0U;
  for (const double fraction : {0.0, 0.02, 0.1, 0.25, 0.4, 0.55, 0.7, 0.9}) {
    const auto delay = std::chrono::duration_cast<std::chrono::microseconds>(full * fraction);
    const pid_t child = fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
      std::ostringstream out;
      std::ostringstream err;
      _exit(RunCli(args, out, err));
    }
    std::this_thread::sleep_for(delay);
    (void)kill(child, SIGKILL);
    int status = 0;
    (void)waitpid(child, &status, 0);
    if (!std::filesystem::exists(path)) {
      ++absent;
      continue;
    }
    const InputResult<Session> parsed = ParseSession(test::ReadFile(path));
    ASSERT_TRUE(parsed.has_value()) << "after " << delay.count() << " us: " << parsed.error().path << ": "
                                    << parsed.error().reason;
    ++valid;
  }
  EXPECT_GT(valid, 0U);
  // Then a run that is left alone finishes from whatever was on disk. Which phase
  // that is depends on the timing of the kills, so it runs in a child process that
  // ends with _exit (no coverage counters written): the coverage figures come only
  // from deterministic tests (each resume path has one, e.g. GivenALostDevice…),
  // and cannot change from one run to the next.
  const auto run_in_child = [&dir](const std::vector<std::string>& child_args, const std::string& log) {
    const pid_t child = fork();
    if (child == 0) {
      std::ostringstream out;
      std::ostringstream err;
      const int code = RunCli(child_args, out, err);
      std::ofstream(dir.Path(log)) << err.str();
      _exit(code);
    }
    int status = 0;
    (void)waitpid(child, &status, 0);
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  };
  EXPECT_EQ(run_in_child(args, "done.err"), kExitOk) << test::ReadFile(dir.Path("done.err"));
  // Computed (the verdict on three close teeth is tested in cli_acceptance_test).
  EXPECT_EQ(run_in_child({"calibrate", path, "--accept", test::LenientAcceptance()}, "calibrated.err"), kExitOk)
      << test::ReadFile(dir.Path("calibrated.err"));
  (void)absent;
}

}  // namespace
}  // namespace sawcal
