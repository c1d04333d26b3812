// The command line against hostile but plausible use: outputs onto inputs and
// special files, a stdout that cannot be written, untrusted text in messages,
// odd option values, and a computed hand-eye out of range. Each case is one an
// adversarial pass found (issue 19) and fails on the code before the fix.
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "sawcal/cli.hpp"
#include "sawcal/io.hpp"
#include "support/cli_run.hpp"
#include "support/session_fixture.hpp"
#include "support/test_support.hpp"

namespace sawcal {
namespace {

using test::CliRun;
using test::RunLenient;
using test::ScratchDir;
using test::Trace;

const std::vector<std::string> kFrameArgs = {"frame", "--p1", "1,3,0", "--p2", "5,0,0", "--p3", "-2,0,0"};

std::vector<std::string> Frame(std::vector<std::string> extra) {
  std::vector<std::string> args = kFrameArgs;
  args.insert(args.end(), extra.begin(), extra.end());
  return args;
}

/// Runs the real `sawcal` executable through the shell (for redirections that
/// an in-process run cannot have); returns its exit status.
int Shell(const std::string& command) {
  const int status = std::system(command.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string FrameCommand() {
  // Computed and accepted under lenient limits: exit 0 is the delivery's success (the verdict is tested elsewhere).
  return std::string("'") + SAWCAL_EXECUTABLE + "' frame --p1 1,3,0 --p2 5,0,0 --p3 -2,0,0 --accept '" +
         test::LenientAcceptance() + "'";
}

// [utest->req~cli.stdout-failure~1]
TEST(CliHardeningTest, GivenAStdoutThatCannotBeWritten_WhenDeliveringAResult_ThenExit3NeverExit0) {
  Trace("req~cli.stdout-failure~1");
  {
    std::ostream broken(nullptr);  // every write fails, as on a closed descriptor
    std::ostringstream err;
    EXPECT_EQ(RunCli(kFrameArgs, broken, err), kExitIoError);
    EXPECT_EQ(err.str(), "sawcal: error: cannot write the result to standard output (closed, or the disk is full)\n");
  }
  const ScratchDir dir;
  const std::string err = dir.Path("err.txt");
  EXPECT_EQ(Shell(FrameCommand() + " > /dev/full 2> '" + err + "'"), kExitIoError);
  EXPECT_NE(test::ReadFile(err).find("cannot write the result to standard output"), std::string::npos);
  EXPECT_EQ(Shell(FrameCommand() + " >&- 2> '" + err + "'"), kExitIoError);
  EXPECT_NE(test::ReadFile(err).find("cannot write the result to standard output"), std::string::npos);
  // The same command with a working stdout succeeds (the check can pass too).
  EXPECT_EQ(Shell(FrameCommand() + " > '" + dir.Path("ok.json") + "'"), kExitOk);
  EXPECT_NE(test::ReadFile(dir.Path("ok.json")).find("flange_T_saw"), std::string::npos);
}

// [utest->req~cli.output-paths~1]
TEST(CliHardeningTest, GivenAnOutputThatIsAnInputOrAnotherOutput_WhenRunning_ThenExit64AndNothingTouched) {
  Trace("req~cli.output-paths~1");
  const ScratchDir dir;
  const std::string session = dir.Write("s.json", test::SmallSessionJson().dump());
  const std::string before = test::ReadFile(session);
  const std::string link = dir.Path("hard.json");
  ASSERT_EQ(::link(session.c_str(), link.c_str()), 0);
  struct Case {
    const char* name;
    std::vector<std::string> args;
    const char* message;
  };
  const std::vector<Case> cases = {
      {"calibrate onto its session", {"calibrate", session, "-o", session}, "is the input SESSION"},
      {"the session by another path", {"calibrate", session, "-o", dir.Path("./s.json")}, "is the input SESSION"},
      {"a hard link to the session", {"pivot", session, "-o", link}, "is the input SESSION"},
      {"hand-eye onto its session", {"hand-eye", session, "-o", session}, "is the input SESSION"},
      {"session and truth one file",
       {"simulate-session", "-o", dir.Path("x.json"), "--truth", dir.Path("x.json")},
       "are the same output"},
      {"both on stdout", {"simulate-session", "-o", "-", "--truth", "-"}, "are the same output"},
      {"acquire session and truth",
       {"acquire", "--simulated", "-o", dir.Path("a.json"), "--truth", dir.Path("a.json")},
       "are the same output"},
      {"acquire faults as session",
       {"acquire", "--simulated", "--faults", session, "-o", session},
       "is the input --faults"},
      {"acquire onto stdout", {"acquire", "--simulated", "-o", "-"}, "the session must be a file"},
      {"an empty name", Frame({"-o", ""}), "the file name is empty"},
  };
  ASSERT_EQ(std::size(cases), 10U);  // the table's size: an emptied or cut table fails
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const CliRun run = RunLenient(c.args);
    EXPECT_EQ(run.exit_code, kExitUsage) << run.err;
    EXPECT_NE(run.err.find(c.message), std::string::npos) << run.err;
    EXPECT_TRUE(run.out.empty());
  }
  EXPECT_EQ(test::ReadFile(session), before);
  EXPECT_FALSE(test::FileExists(dir.Path("x.json")));
  EXPECT_FALSE(test::FileExists(dir.Path("a.json")));
  EXPECT_EQ(dir.Files().size(), 2U);  // s.json and its hard link, nothing else
  // Distinct outputs still work, and -o - is standard output.
  const CliRun to_stdout = RunLenient(Frame({"-o", "-"}));
  ASSERT_EQ(to_stdout.exit_code, kExitOk) << to_stdout.err;
  EXPECT_NE(to_stdout.out.find("flange_T_saw"), std::string::npos);
  EXPECT_FALSE(test::FileExists("-"));
  const CliRun sim = RunLenient({"simulate-session", "-o", "-", "--truth", dir.Path("t.json")});
  ASSERT_EQ(sim.exit_code, kExitOk) << sim.err;
  EXPECT_TRUE(ParseSession(sim.out).has_value());
}

// [utest->req~cli.output-paths~1]
TEST(CliHardeningTest, GivenAnOutputThatIsNotARegularFile_WhenRunning_ThenExit3AndItIsLeftAsItWas) {
  Trace("req~cli.output-paths~1");
  const ScratchDir dir;
  const std::string fifo = dir.Path("pipe");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  const std::string folder = dir.Path("folder");
  std::filesystem::create_directory(folder);
  const std::string target = dir.Write("target.json", "keep me");
  const std::string symlink = dir.Path("link.json");
  std::filesystem::create_symlink(target, symlink);
  const std::string socket_path = dir.Path("sock");
  const int sock = ::socket(AF_UNIX, SOCK_STREAM, 0);
  ASSERT_GE(sock, 0);
  sockaddr_un address{};
  address.sun_family = AF_UNIX;
  ASSERT_LT(socket_path.size(), sizeof(address.sun_path));
  std::copy(socket_path.begin(), socket_path.end(), address.sun_path);
  ASSERT_EQ(::bind(sock, reinterpret_cast<const sockaddr*>(&address), sizeof(address)), 0);
  struct Case {
    std::string path;
    const char* kind;
  };
  const std::vector<Case> cases = {
      {"/dev/null", "a device"},
      {fifo, "a FIFO"},
      {folder, "a directory"},
      {symlink, "a symbolic link"},
      {"/dev/stdout", "a symbolic link"},
      {socket_path, "a socket or other special file"},
  };
  ASSERT_EQ(std::size(cases), 6U);  // the table's size: an emptied or cut table fails
  for (const Case& c : cases) {
    SCOPED_TRACE(c.path);
    const CliRun run = RunLenient(Frame({"-o", c.path}));
    EXPECT_EQ(run.exit_code, kExitIoError) << run.err;
    EXPECT_NE(run.err.find(std::string("not a regular file (") + c.kind + ")"), std::string::npos) << run.err;
    EXPECT_TRUE(run.out.empty());
  }
  struct stat st {};
  ASSERT_EQ(::stat("/dev/null", &st), 0);
  EXPECT_TRUE(S_ISCHR(st.st_mode));
  ASSERT_EQ(::lstat(fifo.c_str(), &st), 0);
  EXPECT_TRUE(S_ISFIFO(st.st_mode));
  ASSERT_EQ(::lstat(symlink.c_str(), &st), 0);
  EXPECT_TRUE(S_ISLNK(st.st_mode));
  ASSERT_EQ(::lstat(socket_path.c_str(), &st), 0);
  EXPECT_TRUE(S_ISSOCK(st.st_mode));
  (void)::close(sock);
  EXPECT_EQ(test::ReadFile(target), "keep me");
  // A regular file is replaced as before.
  EXPECT_EQ(RunLenient(Frame({"-o", target})).exit_code, kExitOk);
  EXPECT_NE(test::ReadFile(target).find("flange_T_saw"), std::string::npos);
}

// [utest->req~cli.stdout-failure~1]
TEST(CliHardeningTest, GivenAStdoutThatCannotBeWritten_WhenPrintingTheAcceptanceLimits_ThenExit3NeverExit0) {
  Trace("req~cli.stdout-failure~1");
  std::ostream broken(nullptr);  // every write fails
  std::ostringstream err;
  EXPECT_EQ(RunCli({"calibrate", "--print-acceptance"}, broken, err), kExitIoError);
  EXPECT_EQ(err.str(), "sawcal: error: cannot write to standard output\n");
  // The same command on a working stream prints the limits and exits 0.
  std::ostringstream out;
  std::ostringstream quiet;
  EXPECT_EQ(RunCli({"calibrate", "--print-acceptance"}, out, quiet), kExitOk);
  EXPECT_EQ(out.str(), AcceptanceToJson(AcceptanceLimits{}));
  EXPECT_TRUE(quiet.str().empty()) << quiet.str();
}

// [utest->req~cli.output-paths~1]
TEST(CliHardeningTest, GivenABlockDeviceAsOutput_WhenRunning_ThenExit3NamingADevice) {
  Trace("req~cli.output-paths~1");
  const ScratchDir dir;
  // A block device node of our own (loop device 7:0), so that nothing on the
  // machine could be touched if the refusal failed. Creating one needs
  // CAP_MKNOD; where that is missing the test still runs (a test that skips
  // fails the traceability check) on the character device /dev/null, which the
  // same refusal covers, and says so.
  const std::string made = dir.Path("block");
  const bool block = ::mknod(made.c_str(), S_IFBLK | 0600, makedev(7U, 0U)) == 0;
  const std::string node = block ? made : std::string("/dev/null");
  if (!block) {
    std::cerr << "note: no CAP_MKNOD here; refusing the character device /dev/null instead\n";
  }
  struct stat st {};
  ASSERT_EQ(::lstat(node.c_str(), &st), 0);
  ASSERT_TRUE(block ? S_ISBLK(st.st_mode) : S_ISCHR(st.st_mode));
  const CliRun run = RunLenient(Frame({"-o", node}));
  EXPECT_EQ(run.exit_code, kExitIoError) << run.err;
  EXPECT_NE(run.err.find("-o '" + node + "': not a regular file (a device)"), std::string::npos) << run.err;
  EXPECT_TRUE(run.out.empty());
  ASSERT_EQ(::lstat(node.c_str(), &st), 0);
  EXPECT_TRUE(block ? S_ISBLK(st.st_mode) : S_ISCHR(st.st_mode));  // left as it was
}

// [utest->req~cli.output-paths~1]
TEST(CliHardeningTest, GivenOutputsThatAreDistinctFiles_WhenRunning_ThenNeitherIsRefusedAsTheSameOutput) {
  Trace("req~cli.output-paths~1");
  const ScratchDir dir;
  // One output on standard output, the other in a file.
  const CliRun split = RunLenient({"simulate-session", "-o", dir.Path("s.json"), "--truth", "-"});
  ASSERT_EQ(split.exit_code, kExitOk) << split.err;
  EXPECT_TRUE(ParseSession(test::ReadFile(dir.Path("s.json"))).has_value());
  EXPECT_FALSE(split.out.empty());
  EXPECT_FALSE(ParseSession(split.out).has_value());  // the truth, not a session
  EXPECT_NE(split.out.find("\"base_T_tracker\""), std::string::npos) << split.out;
  // A new name and an existing file.
  const std::string existing = dir.Write("truth.json", "old");
  const CliRun beside = RunLenient({"simulate-session", "-o", dir.Path("new.json"), "--truth", existing});
  ASSERT_EQ(beside.exit_code, kExitOk) << beside.err;
  EXPECT_TRUE(ParseSession(test::ReadFile(dir.Path("new.json"))).has_value());
  EXPECT_NE(test::ReadFile(existing).find("\"base_T_tracker\""), std::string::npos);
  // An existing output and an input on another file system (/dev/null): not the
  // same file, so the run goes on to read the input (an empty document).
  const std::string result = dir.Write("result.json", "keep");
  const CliRun other_fs = RunLenient({"calibrate", "/dev/null", "-o", result});
  EXPECT_EQ(other_fs.exit_code, kExitInvalidInput) << other_fs.err;
  EXPECT_EQ(other_fs.err.find("is the input"), std::string::npos) << other_fs.err;
  EXPECT_EQ(test::ReadFile(result), "keep");
}

// [utest->req~cli.output-paths~1]
TEST(CliHardeningTest, GivenAnOutputNameTooLongForTheFileSystem_WhenRunning_ThenExit3AndTheOtherOutputIsNotConfused) {
  Trace("req~cli.output-paths~1");
  const ScratchDir dir;
  const std::string too_long = dir.Path(std::string(300U, 'n') + ".json");  // a name is at most 255 bytes
  const std::string fine = dir.Path("truth.json");
  // The long name first: nothing can be written, the truth is not written either.
  const CliRun first = RunLenient({"simulate-session", "-o", too_long, "--truth", fine});
  EXPECT_EQ(first.exit_code, kExitIoError) << first.err;
  EXPECT_NE(first.err.find("File name too long"), std::string::npos) << first.err;
  EXPECT_TRUE(dir.Files().empty());
  // The long name second: the session is written, the truth fails.
  const std::string session = dir.Path("s.json");
  const CliRun second = RunLenient({"simulate-session", "-o", session, "--truth", too_long});
  EXPECT_EQ(second.exit_code, kExitIoError) << second.err;
  EXPECT_NE(second.err.find("File name too long"), std::string::npos) << second.err;
  EXPECT_TRUE(ParseSession(test::ReadFile(session)).has_value());
  EXPECT_EQ(dir.Files().size(), 1U);
}

// [utest->req~cli.option-values~1]
TEST(CliHardeningTest,
     GivenExponentsSignsOrAnEmptyOrLetteredSeed_WhenParsingOptions_ThenDecimalsMeanTheirValueAndBadSeedsAreRefused) {
  Trace("req~cli.option-values~1");
  const ScratchDir dir;
  const std::string session = dir.Write("s.json", test::SmallSessionJson().dump());
  const auto without_provenance = [](const CliRun& run) {
    nlohmann::json j = nlohmann::json::parse(run.out);
    j.erase("provenance");
    return j;
  };
  // 2.5E-1 and 1e+0 are 0.25 and 1: the same result as the plain decimals.
  const CliRun exponents =
      RunLenient({"hand-eye", session, "--tracker-sigma-mm", "2.5E-1", "--tracker-sigma-deg", "1e+0"});
  const CliRun plain = RunLenient({"hand-eye", session, "--tracker-sigma-mm", "0.25", "--tracker-sigma-deg", "1"});
  ASSERT_EQ(exponents.exit_code, kExitOk) << exponents.err;
  ASSERT_EQ(plain.exit_code, kExitOk) << plain.err;
  EXPECT_EQ(without_provenance(exponents), without_provenance(plain));
  const CliRun other = RunLenient({"hand-eye", session, "--tracker-sigma-mm", "0.5", "--tracker-sigma-deg", "1"});
  ASSERT_EQ(other.exit_code, kExitOk) << other.err;
  EXPECT_NE(without_provenance(other), without_provenance(plain));  // the comparison can fail
  // A decimal that overflows a double is not finite.
  const CliRun huge = RunLenient({"hand-eye", session, "--tracker-sigma-mm", "1e999"});
  EXPECT_EQ(huge.exit_code, kExitUsage);
  EXPECT_NE(huge.err.find("'1e999' is not a finite decimal number"), std::string::npos) << huge.err;
  // Coordinates with an upper-case exponent and explicit signs.
  const CliRun frame = RunLenient({"frame", "--p1", "+1E+0,3E0,-0", "--p2", "5e+0,0,0", "--p3", "-2E-0,0,0"});
  ASSERT_EQ(frame.exit_code, kExitOk) << frame.err;
  const CliRun frame_plain = RunLenient(kFrameArgs);
  ASSERT_EQ(frame_plain.exit_code, kExitOk) << frame_plain.err;
  EXPECT_EQ(without_provenance(frame), without_provenance(frame_plain));
  // A seed is digits only: not empty, no letters, no character just below '0' or just above '9' at
  // any of the first five places of an eight-character seed, nor last in a short one.
  std::vector<std::string> bad_seeds = {"", "12a", "1e3"};
  for (const char neighbour : {'/', ':'}) {
    for (std::size_t place = 0U; place < 5U; ++place) {
      bad_seeds.push_back(std::string(place, '7') + neighbour + std::string(7U - place, '1'));
    }
    for (std::size_t place = 0U; place < 3U; ++place) {
      bad_seeds.push_back(std::string(place, '7') + neighbour);
    }
  }
  ASSERT_EQ(bad_seeds.size(), 19U);
  for (const std::string& bad : bad_seeds) {
    SCOPED_TRACE("'" + bad + "'");
    const CliRun run =
        RunLenient({"simulate-session", "--seed", bad, "-o", dir.Path("n.json"), "--truth", dir.Path("nt.json")});
    EXPECT_EQ(run.exit_code, kExitUsage) << run.err;
    EXPECT_NE(run.err.find("'" + bad + "' is not a non-negative whole number"), std::string::npos) << run.err;
  }
  EXPECT_EQ(dir.Files().size(), 1U);  // nothing written
  EXPECT_EQ(RunLenient({"simulate-session", "--seed", "12", "-o", dir.Path("n.json"), "--truth", dir.Path("nt.json")})
                .exit_code,
            kExitOk);
}

// [utest->req~cli.message-text~1]
TEST(CliHardeningTest, GivenControlCharactersOrHugeText_WhenMakingItFitForAMessage_ThenOneBoundedLine) {
  Trace("req~cli.message-text~1");
  EXPECT_EQ(SafeMessageText("plain, unchanged: café", 100U), "plain, unchanged: café");
  EXPECT_EQ(SafeMessageText("a\nb\rc\td", 100U), "a\\nb\\rc\\td");
  EXPECT_EQ(SafeMessageText("\x1b[31mred\x1b[0m\x7f", 100U), "\\x1b[31mred\\x1b[0m\\x7f");
  EXPECT_EQ(SafeMessageText(std::string("nul\0end", 7), 100U), "nul\\x00end");
  EXPECT_EQ(SafeMessageText("c1 \xc2\x9b"
                            "2J",
                            100U),
            "c1 \\u009b2J");
  const std::string huge(10U * 1024U * 1024U, 'x');
  const std::string cut = SafeMessageText(huge, 512U);
  EXPECT_EQ(cut, std::string(512U, 'x') + "... (truncated: 10485760 bytes in all)");
}

// [utest->req~cli.message-text~1]
TEST(CliHardeningTest, GivenUntrustedTextInArgumentsAndFiles_WhenRefusing_ThenTheMessageStaysOneSafeLine) {
  Trace("req~cli.message-text~1");
  const ScratchDir dir;
  const auto one_safe_line = [](const CliRun& run, std::size_t max_bytes) {
    return (run.err.find('\n') == run.err.size() - 1U) && (run.err.find('\x1b') == std::string::npos) &&
           (run.err.size() <= max_bytes);
  };
  const CliRun newline = RunLenient({"calibrate", dir.Path("a\nb.json")});
  EXPECT_EQ(newline.exit_code, kExitIoError);
  EXPECT_TRUE(one_safe_line(newline, 2000U)) << newline.err;
  EXPECT_NE(newline.err.find("a\\nb.json"), std::string::npos) << newline.err;
  const CliRun escape = RunLenient({"calibrate", "s.json", "--tspp", "\x1b[2J\x1b[31mdirect"});
  EXPECT_EQ(escape.exit_code, kExitUsage);
  EXPECT_TRUE(one_safe_line(escape, 2000U)) << escape.err;
  const CliRun huge = RunLenient({"calibrate", "s.json", "--tspp", std::string(10U * 1024U * 1024U, 'y')});
  EXPECT_EQ(huge.exit_code, kExitUsage);
  EXPECT_TRUE(one_safe_line(huge, 2000U)) << huge.err.size();
  EXPECT_NE(huge.err.find("(truncated: "), std::string::npos);
  // A 10 MB string inside a session: the refusal that quotes it is bounded too.
  nlohmann::json j = test::SmallSessionJson();
  j["schema"] = std::string(10U * 1024U * 1024U, 'z') + "\n\x1b[0m";
  const std::string session = dir.Write("s.json", j.dump());
  const CliRun quoted = RunLenient({"calibrate", session});
  EXPECT_EQ(quoted.exit_code, kExitInvalidInput);
  EXPECT_TRUE(one_safe_line(quoted, 2000U)) << quoted.err.size();
  EXPECT_EQ(quoted.err.rfind("sawcal: error: schema: ", 0), 0U);
}

// [utest->req~cli.option-values~1]
TEST(CliHardeningTest, GivenNonFiniteNegativeOrHexadecimalValues_WhenParsingOptions_ThenRefusedNeverUsed) {
  Trace("req~cli.option-values~1");
  const ScratchDir dir;
  const std::string session = dir.Write("s.json", test::SmallSessionJson().dump());
  const std::vector<std::vector<std::string>> usage = {
      {"calibrate", session, "--tracker-sigma-mm", "nan"},
      {"hand-eye", session, "--tracker-sigma-deg", "inf"},
      {"hand-eye", session, "--tracker-sigma-mm", "0x1p-3"},
      {"simulate-session", "--tracker-sigma-mm", "nan", "-o", dir.Path("n.json"), "--truth", dir.Path("nt.json")},
      {"simulate-session", "--seed", "-1", "-o", dir.Path("n.json"), "--truth", dir.Path("nt.json")},
      {"simulate", "--experiment", "blade", "--seed", "-1", "--out", dir.Path("sim")},
      {"simulate", "--experiment", "blade", "--gain", "nan", "--out", dir.Path("sim")},
      {"acquire", "--simulated", "--seed", "-1", "-o", dir.Path("a.json")},
      {"acquire", "--simulated", "--tracker-sigma-mm", "-nan", "-o", dir.Path("a.json")},
  };
  ASSERT_EQ(std::size(usage), 9U);  // the table's size: an emptied or cut table fails
  for (const std::vector<std::string>& args : usage) {
    SCOPED_TRACE(args[0] + " " + args[args.size() > 3U ? 3U : 1U]);
    const CliRun run = RunLenient(args);
    EXPECT_EQ(run.exit_code, kExitUsage) << run.err;
    EXPECT_TRUE(run.out.empty());
  }
  EXPECT_EQ(dir.Files().size(), 1U);  // nothing written, no folder made
  const CliRun nan_message = RunLenient(usage[0]);
  EXPECT_NE(nan_message.err.find("'nan' is not a finite decimal number"), std::string::npos) << nan_message.err;
  const CliRun range = RunLenient({"hand-eye", session, "--tracker-sigma-mm", "1000"});
  EXPECT_EQ(range.exit_code, kExitUsage);
  EXPECT_NE(range.err.find("'1000' is outside ["), std::string::npos) << range.err;
  const CliRun seed_message = RunLenient(usage[4]);
  EXPECT_NE(seed_message.err.find("'-1' is not a non-negative whole number"), std::string::npos) << seed_message.err;
  // Plain decimals still pass, in every form.
  EXPECT_EQ(RunLenient({"hand-eye", session, "--tracker-sigma-mm", "0.25", "--tracker-sigma-deg", "1e-1"}).exit_code,
            kExitOk);
  EXPECT_EQ(RunLenient({"hand-eye", session, "--tracker-sigma-mm", "2", "--tracker-sigma-deg", ".5"}).exit_code,
            kExitOk);
  // frame: hexadecimal, inf and nan are not coordinates.
  for (const char* bad : {"0x10", "inf", "nan", " 1", "1e", "+", "."}) {
    const CliRun run = RunLenient({"frame", "--p1", std::string("1,3,") + bad, "--p2", "5,0,0", "--p3", "-2,0,0"});
    EXPECT_EQ(run.exit_code, kExitInvalidInput) << bad;
    EXPECT_NE(run.err.find("is not a number"), std::string::npos) << run.err;
  }
  EXPECT_EQ(RunLenient({"frame", "--p1", "+1.,3e0,-0.0", "--p2", "5,0,0", "--p3", "-2,0,0"}).exit_code, kExitOk);
  // A coordinate too small for a double is its nearest double, as an option's
  // value is (it was refused as "not a number" while 1e-400 passed as an option).
  const CliRun tiny = RunLenient({"frame", "--p1", "1,3,1e-400", "--p2", "5,0,0", "--p3", "-2,0,0"});
  const CliRun zero = RunLenient({"frame", "--p1", "1,3,0", "--p2", "5,0,0", "--p3", "-2,0,0"});
  ASSERT_EQ(tiny.exit_code, kExitOk) << tiny.err;
  ASSERT_EQ(zero.exit_code, kExitOk) << zero.err;
  EXPECT_EQ(nlohmann::json::parse(tiny.out).at("flange_T_saw"), nlohmann::json::parse(zero.out).at("flange_T_saw"));
}

// [utest->req~cli.option-values~1]
TEST(CliHardeningTest, GivenQuiet_WhenAcquiringAndResuming_ThenNothingOnStdout) {
  Trace("req~cli.option-values~1");
  const ScratchDir dir;
  const std::string faults =
      dir.Write("faults.json", R"({"schema": "sawcal.faults.v1", "arm": {"disconnect_at_move": 20}})");
  const CliRun lost =
      RunLenient({"acquire", "--simulated", "--seed", "24", "--quiet", "--faults", faults, "-o", dir.Path("s.json")});
  EXPECT_EQ(lost.exit_code, kExitDeviceFailure);
  EXPECT_TRUE(lost.out.empty()) << lost.out;
  EXPECT_FALSE(lost.err.empty());  // the failure is still reported
  const CliRun resumed = RunLenient({"acquire", "--simulated", "--seed", "24", "--quiet", "-o", dir.Path("s.json")});
  EXPECT_EQ(resumed.exit_code, kExitOk) << resumed.err;
  EXPECT_TRUE(resumed.out.empty()) << resumed.out;
  EXPECT_TRUE(resumed.err.empty()) << resumed.err;
}

// [utest->req~acquire.recording~1]
TEST(CliHardeningTest, GivenARunStoppedInOneWorld_WhenResumingInAnother_ThenExit2NamingTheDifferenceAndNothingWritten) {
  Trace("req~acquire.recording~1");
  const ScratchDir dir;
  const std::string session = dir.Path("s.json");
  const std::string faults =
      dir.Write("faults.json", R"({"schema": "sawcal.faults.v1", "arm": {"disconnect_at_move": 20}})");
  ASSERT_EQ(
      RunLenient({"acquire", "--simulated", "--seed", "3", "--quiet", "--faults", faults, "-o", session}).exit_code,
      kExitDeviceFailure);
  const std::string before = test::ReadFile(session);
  const CliRun mixed =
      RunLenient({"acquire", "--simulated", "--seed", "4", "-o", session, "--truth", dir.Path("t.json")});
  EXPECT_EQ(mixed.exit_code, kExitInvalidInput);
  EXPECT_EQ(mixed.err.rfind("sawcal: error: " + session +
                                ": recording.tracker.serial: on file 'world seed 3', now "
                                "'world seed 4'",
                            0),
            0U)
      << mixed.err;
  EXPECT_EQ(test::ReadFile(session), before);
  EXPECT_FALSE(test::FileExists(dir.Path("t.json")));  // no truth of another world beside it
  // A session written by hand (no recording) is not resumed either.
  const std::string handmade = dir.Write("hand.json", test::SmallSessionJson().dump());
  const CliRun anonymous = RunLenient({"acquire", "--simulated", "-o", handmade});
  EXPECT_EQ(anonymous.exit_code, kExitInvalidInput);
  EXPECT_NE(anonymous.err.find(": recording: missing"), std::string::npos) << anonymous.err;
  // The world it belongs to finishes it.
  EXPECT_EQ(RunLenient({"acquire", "--simulated", "--seed", "3", "--quiet", "-o", session}).exit_code, kExitOk);
}

// [utest->req~session.one-recording~1]
TEST(CliHardeningTest, GivenSamplesSplicedFromAnotherRecording_WhenCalibrating_ThenExit2NamingTheSample) {
  Trace("req~session.one-recording~1");
  const ScratchDir dir;
  const std::string three = dir.Path("three.json");
  const std::string four = dir.Path("four.json");
  ASSERT_EQ(RunLenient({"acquire", "--simulated", "--seed", "3", "--quiet", "-o", three}).exit_code, kExitOk);
  ASSERT_EQ(RunLenient({"acquire", "--simulated", "--seed", "4", "--quiet", "-o", four}).exit_code, kExitOk);
  ASSERT_EQ(RunLenient({"calibrate", three}).exit_code, kExitOk);
  nlohmann::json mixed = nlohmann::json::parse(test::ReadFile(three));
  const nlohmann::json other = nlohmann::json::parse(test::ReadFile(four));
  mixed["teeth"]["p2"][4] = other["teeth"]["p2"][4];
  const std::string spliced = dir.Write("mixed.json", mixed.dump());
  const std::string out = dir.Path("result.json");
  const CliRun run = RunLenient({"calibrate", spliced, "-o", out});
  EXPECT_EQ(run.exit_code, kExitInvalidInput);
  EXPECT_EQ(run.err.rfind("sawcal: error: teeth.p2[4].recording: a sample of recording '" +
                              other["recording"]["id"].get<std::string>() + "' in the session of recording '" +
                              mixed["recording"]["id"].get<std::string>() + "'",
                          0),
            0U)
      << run.err;
  EXPECT_FALSE(test::FileExists(out));
}

/// Noise-free stations of a tracker x_mm from the base along its x axis. At
/// 12 m every input pose is within the ±10 m of the input check (the tracker
/// looks along its diagonal), but the base_T_tracker they determine is not.
Session TrackerAt(double x_mm) {
  const Eigen::Vector3d diagonal = Eigen::Vector3d::Ones().normalized();
  const Mat3 tracker_T_base_rotation =
      Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitX(), diagonal).toRotationMatrix();
  const Pose base_T_tracker = test::MakePose(tracker_T_base_rotation.transpose(), Vec3(x_mm, 0.0, 0.0));
  const Pose flange_T_marker = test::MakePose(test::RotationFromTenthsOfDegree(100, -200, 300), Vec3(10.0, 20.0, 80.0));
  Session s;
  s.hand_eye = std::vector<HandEyeStation>{};
  for (int i = 0; i < 10; ++i) {
    const Pose base_T_flange = test::MakePose(
        test::RotationFromTenthsOfDegree((i * 137) % 600 - 300, (i * 251) % 600 - 300, (i * 71) % 600 - 300),
        Vec3(400.0 + 10.0 * i, -200.0 + 30.0 * i, 500.0 - 20.0 * i));
    s.hand_eye->push_back(
        HandEyeStation{base_T_flange, base_T_tracker.inverse(Eigen::Isometry) * base_T_flange * flange_T_marker});
  }
  std::array<std::vector<RecordedToothSample>, 3> teeth;
  for (std::vector<RecordedToothSample>& t : teeth) {
    for (int i = 0; i < 3; ++i) {
      RecordedToothSample sample;
      sample.base_T_flange = (*s.hand_eye)[static_cast<std::size_t>(i)].base_T_flange;
      sample.tracker_p_tip = Vec3(0.0, 0.0, 1000.0 + i);
      t.push_back(sample);
    }
  }
  s.teeth = teeth;
  return s;
}

// [utest->req~pipeline.hand-eye-range~1]
TEST(CliHardeningTest, GivenStationsThatPutTheTrackerBeyondTenMetres_WhenRunningEitherCommand_ThenRefusedUnderHandEye) {
  Trace("req~pipeline.hand-eye-range~1");
  const ScratchDir dir;
  const Session far = TrackerAt(12000.0);
  for (const HandEyeStation& s : *far.hand_eye) {  // the inputs themselves are acceptable
    ASSERT_TRUE(ValidatePose(s.tracker_T_marker.matrix()).has_value());
  }
  const std::string session = dir.Write("far.json", SerializeSession(far));
  for (const std::vector<std::string>& args :
       std::vector<std::vector<std::string>>{{"hand-eye", session, "--no-refine"},
                                             {"hand-eye", session},
                                             {"calibrate", session, "--no-refine"},
                                             {"calibrate", session}}) {
    SCOPED_TRACE(args[0] + (args.size() > 2U ? " --no-refine" : ""));
    const CliRun run = RunLenient(args);
    EXPECT_EQ(run.exit_code, kExitInvalidInput);
    EXPECT_EQ(run.err.rfind("sawcal: error: hand_eye: the computed base_T_tracker is not a pose sawcal accepts (", 0),
              0U)
        << run.err;
    EXPECT_NE(run.err.find("12000"), std::string::npos) << run.err;
    EXPECT_TRUE(run.out.empty());
  }
  // The same stations with the tracker 3 m away are accepted.
  const std::string near = dir.Write("near.json", SerializeSession(TrackerAt(3000.0)));
  const CliRun accepted = RunLenient({"hand-eye", near, "--no-refine"});
  ASSERT_EQ(accepted.exit_code, kExitOk) << accepted.err;
  EXPECT_NEAR(nlohmann::json::parse(accepted.out)["base_T_tracker"][0][3].get<double>(), 3000.0, 1e-6);
}

// [utest->req~cli.stdio~1]
TEST(CliHardeningTest, GivenTheExecutableReadingStandardInput_WhenASessionIsPiped_ThenItCalibratesAndRecordsIt) {
  Trace("req~cli.stdio~1");
  const test::ScratchDir dir;
  const std::string text = test::SmallSessionJson().dump();
  const std::string session = dir.Write("session.json", text);
  const std::string command = std::string("'") + SAWCAL_EXECUTABLE + "' pivot - --accept '" +
                              test::LenientAcceptance() + "' < '" + session + "' > '" + dir.Path("out.json") +
                              "' 2> '" + dir.Path("err.txt") + "'";
  ASSERT_EQ(Shell(command), kExitOk) << test::ReadFile(dir.Path("err.txt"));
  const nlohmann::json result = nlohmann::json::parse(test::ReadFile(dir.Path("out.json")));
  EXPECT_EQ(result["provenance"]["session_file"], "-");
  EXPECT_EQ(result["provenance"]["session_sha256"], Sha256Hex(text));
  EXPECT_TRUE(result["accepted"].get<bool>());
  // Nothing on standard input (/dev/null) is an empty document: invalid input, nothing written.
  const std::string empty = std::string("'") + SAWCAL_EXECUTABLE + "' calibrate - < /dev/null > '" +
                            dir.Path("empty.json") + "' 2> '" + dir.Path("empty.txt") + "'";
  EXPECT_EQ(Shell(empty), kExitInvalidInput);
  EXPECT_TRUE(test::ReadFile(dir.Path("empty.json")).empty());
}

}  // namespace
}  // namespace sawcal
