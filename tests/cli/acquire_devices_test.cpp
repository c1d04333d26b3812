// `sawcal acquire --tracker URI --arm URI` end to end against one simulated
// world served as real devices (sim/device_world.hpp): the NDI device on a
// loopback TCP port and on a pseudo-terminal, the OpenIGTLink tracker, the
// OpenIGTLink arm; the simulated person reads the acquisition's stderr as a
// person reads the terminal. Then the session is calibrated and compared with
// the world's truth. Device faults, unreachable devices and malformed URIs.
#include <array>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <memory>
#include <sstream>
#include <streambuf>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "sawcal/calibration.hpp"
#include "sawcal/cli.hpp"
#include "sawcal/io.hpp"
#include "sawcal/sim/device_links.hpp"
#include "sawcal/sim/device_world.hpp"
#include "support/cli_run.hpp"
#include "support/near_truth.hpp"
#include "support/test_support.hpp"

namespace sawcal {
namespace {

using test::ScratchDir;
using test::Trace;

/// The acquisition's stderr: kept, and each line heard by the world's person.
class Terminal final : public std::streambuf {
 public:
  explicit Terminal(sim::DeviceWorld& world) : world_(world) {}
  std::string text;

 protected:
  int overflow(int ch) override {
    if (ch == traits_type::eof()) {
      return traits_type::not_eof(ch);
    }
    text += static_cast<char>(ch);
    if (ch == '\n') {
      world_.Hear(line_);
      line_.clear();
    } else {
      line_ += static_cast<char>(ch);
    }
    return ch;
  }

 private:
  sim::DeviceWorld& world_;
  std::string line_;
};

struct AcquireRun {
  int exit_code{0};
  std::string out;
  std::string err;
};

/// `sawcal acquire` in-process against `world`, with `extra` options and `typed` on stdin.
AcquireRun Acquire(sim::DeviceWorld& world, const std::vector<std::string>& extra, const std::string& typed = "") {
  Terminal terminal(world);
  std::ostream err(&terminal);
  std::ostringstream out;
  std::istringstream in(typed);
  std::vector<std::string> args = {"acquire", "--tracker", world.TrackerUri(), "--arm", world.ArmUri()};
  args.insert(args.end(), extra.begin(), extra.end());
  AcquireRun run;
  run.exit_code = RunCli(args, in, out, err);
  run.out = out.str();
  run.err = terminal.text;
  return run;
}

/// The two tool definition files the simulated NDI device knows, written to `dir`.
std::vector<std::string> RomOptions(const ScratchDir& dir) {
  std::vector<std::string> options;
  for (const std::string tool : {"marker", "probe"}) {
    const std::vector<std::uint8_t> rom = sim::DeviceWorld::RomOf(tool);
    const std::string path = dir.Path(tool + ".rom");
    std::ofstream(path, std::ios::binary)
        .write(reinterpret_cast<const char*>(rom.data()), static_cast<std::streamsize>(rom.size()));
    options.insert(options.end(), {"--tool-rom", tool + "=" + path});
  }
  return options;
}

/// Fewer stations than the defaults, to keep the runs short: still enough for
/// the accuracy below.
const std::vector<std::string> kShort = {"--hand-eye-stations", "15", "--tooth-stations", "8", "--quiet"};

/// The options of a short acquisition into `dir`/s.json: the tool files (an
/// NDI tracker's), kShort, then `extra`.
std::vector<std::string> ShortOptions(const ScratchDir& dir, bool ndi, const std::vector<std::string>& extra = {}) {
  std::vector<std::string> options = ndi ? RomOptions(dir) : std::vector<std::string>{};
  options.insert(options.end(), kShort.begin(), kShort.end());
  options.insert(options.end(), extra.begin(), extra.end());
  options.insert(options.end(), {"-o", dir.Path("s.json")});
  return options;
}

std::unique_ptr<sim::DeviceWorld> Serve(std::uint64_t seed, sim::TrackerLink link, bool hand_guided = false) {
  sim::DeviceWorldOptions o;
  o.world.seed = seed;
  o.world.hand_guided = hand_guided;
  o.tracker = link;
  hw::DeviceResult<std::unique_ptr<sim::DeviceWorld>> world = sim::DeviceWorld::Start(o);
  EXPECT_TRUE(world.has_value()) << (world ? "" : world.error().reason);
  return world ? std::move(*world) : nullptr;
}

/// The session at `path` calibrates near the world's truth (test::CalibratesNearTruth).
::testing::AssertionResult CalibratesNearTruth(const std::string& path, const sim::WorldTruth& truth) {
  const InputResult<Session> session = ParseSession(test::ReadFile(path));
  if (!session) {
    return ::testing::AssertionFailure() << session.error().path << ": " << session.error().reason;
  }
  return test::CalibratesNearTruth(*session, truth);
}

// [utest->req~cli.acquire-devices~2] [utest->req~hw.tcp-transport~1] [utest->req~hw.ndi-session~1]
// [utest->req~sim.device-world~1] [utest->req~igtl.arm~1] [utest->req~acquire.phase-progress~1]
TEST(AcquireDevicesTest, GivenAnNdiTrackerOnTcpAndAnIgtlArm_WhenAcquiring_ThenTheSessionCalibratesNearTheTruth) {
  Trace(
      "req~cli.acquire-devices~2,req~hw.tcp-transport~1,req~hw.ndi-session~1,req~sim.device-world~1,"
      "req~igtl.arm~1,req~acquire.phase-progress~1");
  const ScratchDir dir;
  const std::unique_ptr<sim::DeviceWorld> world = Serve(31U, sim::TrackerLink::kNdiTcp);
  ASSERT_NE(world, nullptr);
  const std::vector<std::string> options = ShortOptions(dir, true);
  const AcquireRun run = Acquire(*world, options);
  ASSERT_EQ(run.exit_code, kExitOk) << run.err;
  EXPECT_TRUE(CalibratesNearTruth(dir.Path("s.json"), world->Truth()));
  // The prompts reached the terminal in their one line form.
  EXPECT_NE(run.err.find("sawcal: operator: pivot 0: "), std::string::npos) << run.err;
  EXPECT_NE(run.err.find("sawcal: operator: touch-tooth 2: "), std::string::npos);
  // One progress line per phase, in order, after the phase's last prompt.
  const std::array<const char*, 5> phases = {"hand-eye", "pivot", "tooth p1", "tooth p2", "tooth p3"};
  std::size_t from = 0U;
  for (std::size_t k = 0U; k < phases.size(); ++k) {
    const std::string line = "\nsawcal: progress: phase " + std::to_string(k + 1U) + " of 5 done: " + phases[k] + " (";
    const std::size_t at = run.err.find(line, from);
    ASSERT_NE(at, std::string::npos) << line << "\n" << run.err;
    from = at + line.size();
  }
  EXPECT_EQ(run.err.find("sawcal: progress: ", from), std::string::npos) << run.err;
  EXPECT_EQ(run.err.find("sawcal: operator: touch-tooth", from), std::string::npos) << run.err;
  // The session names the devices it was recorded with.
  const InputResult<Session> session = ParseSession(test::ReadFile(dir.Path("s.json")));
  ASSERT_TRUE(session.has_value());
  ASSERT_TRUE(session->recording.has_value());
  EXPECT_EQ(session->recording->tracker_model, "NDI Combined API tracker");
  EXPECT_EQ(session->recording->arm_model, "OpenIGTLink arm");
}

// [utest->req~cli.acquire-devices~2] [utest->req~hw.serial-transport~1] [utest->req~hw.ndi-session~1]
// [utest->req~sim.device-world~1]
TEST(AcquireDevicesTest, GivenAnNdiTrackerOnASerialLine_WhenAcquiring_ThenTheSessionCalibratesNearTheTruth) {
  Trace("req~cli.acquire-devices~2,req~hw.serial-transport~1,req~hw.ndi-session~1,req~sim.device-world~1");
  const ScratchDir dir;
  const std::unique_ptr<sim::DeviceWorld> world = Serve(32U, sim::TrackerLink::kNdiPty);
  ASSERT_NE(world, nullptr);
  EXPECT_EQ(world->TrackerUri().rfind("ndi-serial:///dev/pts/", 0U), 0U) << world->TrackerUri();
  const std::vector<std::string> options = ShortOptions(dir, true);
  const AcquireRun run = Acquire(*world, options);
  ASSERT_EQ(run.exit_code, kExitOk) << run.err;
  EXPECT_TRUE(CalibratesNearTruth(dir.Path("s.json"), world->Truth()));
}

// [utest->req~cli.acquire-devices~2] [utest->req~igtl.tracker~1] [utest->req~sim.device-world~1]
TEST(AcquireDevicesTest, GivenAnIgtlTrackerAndArm_WhenAcquiring_ThenTheSessionCalibratesNearTheTruth) {
  Trace("req~cli.acquire-devices~2,req~igtl.tracker~1,req~sim.device-world~1");
  const ScratchDir dir;
  const std::unique_ptr<sim::DeviceWorld> world = Serve(33U, sim::TrackerLink::kIgtl);
  ASSERT_NE(world, nullptr);
  const std::vector<std::string> options = ShortOptions(dir, false);
  const AcquireRun run = Acquire(*world, options);
  ASSERT_EQ(run.exit_code, kExitOk) << run.err;
  EXPECT_TRUE(CalibratesNearTruth(dir.Path("s.json"), world->Truth()));
}

// [utest->req~cli.acquire-devices~2] [utest->req~acquire.hand-guided~1] [utest->req~sim.device-world~1]
TEST(AcquireDevicesTest, GivenAHandGuidedArm_WhenAcquiringWithDevices_ThenNoTargetIsSentAndTheSessionCalibrates) {
  Trace("req~cli.acquire-devices~2,req~acquire.hand-guided~1,req~sim.device-world~1");
  const ScratchDir dir;
  const std::unique_ptr<sim::DeviceWorld> world = Serve(34U, sim::TrackerLink::kNdiTcp, true);
  ASSERT_NE(world, nullptr);
  const std::vector<std::string> options = ShortOptions(dir, true, {"--hand-guided"});
  const AcquireRun run = Acquire(*world, options);
  ASSERT_EQ(run.exit_code, kExitOk) << run.err;
  EXPECT_NE(run.err.find("sawcal: operator: move-arm 0: move the arm by hand"), std::string::npos) << run.err;
  EXPECT_TRUE(CalibratesNearTruth(dir.Path("s.json"), world->Truth()));
}

// [utest->req~cli.acquire-devices~2] [utest->req~acquire.phase-progress~1]
TEST(AcquireDevicesTest, GivenQTypedOnTheTerminal_WhenAcquiring_ThenItStopsWithExit4AndAValidSessionThatResumes) {
  Trace("req~cli.acquire-devices~2,req~acquire.phase-progress~1");
  const ScratchDir dir;
  const std::unique_ptr<sim::DeviceWorld> world = Serve(35U, sim::TrackerLink::kNdiTcp);
  ASSERT_NE(world, nullptr);
  const std::vector<std::string> options = ShortOptions(dir, true);
  // An empty line shows the prompt again; q stops at the first question.
  const AcquireRun stopped = Acquire(*world, options, "\nq\n");
  EXPECT_EQ(stopped.exit_code, kExitDeviceFailure) << stopped.err;
  EXPECT_NE(stopped.err.find("stopped by the operator"), std::string::npos) << stopped.err;
  EXPECT_EQ(stopped.err.find("sawcal: progress: "), std::string::npos) << stopped.err;  // no phase ended
  const AcquireRun resumed = Acquire(*world, options);
  ASSERT_EQ(resumed.exit_code, kExitOk) << resumed.err;
  EXPECT_NE(resumed.err.find("sawcal: progress: phase 5 of 5 done: tooth p3 ("), std::string::npos) << resumed.err;
  EXPECT_TRUE(CalibratesNearTruth(dir.Path("s.json"), world->Truth()));
}

// [utest->req~cli.acquire-devices~2] [utest->req~sim.device-world~1]
TEST(AcquireDevicesTest, GivenTheArmLinkDroppedMidRun_WhenAcquiring_ThenExit4AndTheSessionOnFileIsValid) {
  Trace("req~cli.acquire-devices~2,req~sim.device-world~1");
  const ScratchDir dir;
  sim::DeviceWorldOptions o;
  o.world.seed = 36U;
  o.arm_faults.drop_after = 100U;  // a few hand–eye stations in (100 flange poses a second)
  hw::DeviceResult<std::unique_ptr<sim::DeviceWorld>> world = sim::DeviceWorld::Start(o);
  ASSERT_TRUE(world.has_value()) << world.error().reason;
  const std::vector<std::string> options = ShortOptions(dir, true);
  const AcquireRun run = Acquire(**world, options);
  EXPECT_EQ(run.exit_code, kExitDeviceFailure) << run.err;
  EXPECT_NE(run.err.find("acquisition stopped: arm: "), std::string::npos) << run.err;
  const InputResult<Session> session = ParseSession(test::ReadFile(dir.Path("s.json")));
  ASSERT_TRUE(session.has_value()) << session.error().reason;
  ASSERT_TRUE(session->hand_eye.has_value());
  EXPECT_GE(session->hand_eye->size(), 1U);
}

// [utest->req~cli.acquire-devices~2] [utest->req~acquire.recording~1]
TEST(AcquireDevicesTest, GivenASessionOfAnotherRecordingOrAMalformedOne_WhenAcquiring_ThenExit2AndTheFileUntouched) {
  Trace("req~cli.acquire-devices~2,req~acquire.recording~1");
  const ScratchDir dir;
  const std::unique_ptr<sim::DeviceWorld> world = Serve(37U, sim::TrackerLink::kNdiTcp);
  ASSERT_NE(world, nullptr);
  std::vector<std::string> options = RomOptions(dir);
  options.insert(options.end(), kShort.begin(), kShort.end());
  // A session recorded with the simulated devices: another recording.
  std::ostringstream o;
  std::ostringstream e;
  std::istringstream none;
  ASSERT_EQ(RunCli({"acquire", "--simulated", "--seed", "37", "--quiet", "--hand-eye-stations", "15",
                    "--tooth-stations", "8", "-o", dir.Path("other.json")},
                   none, o, e),
            kExitOk)
      << e.str();
  const std::string before = test::ReadFile(dir.Path("other.json"));
  std::vector<std::string> other = options;
  other.insert(other.end(), {"-o", dir.Path("other.json")});
  const AcquireRun refused = Acquire(*world, other);
  EXPECT_EQ(refused.exit_code, kExitInvalidInput) << refused.err;
  EXPECT_NE(refused.err.find("recording"), std::string::npos) << refused.err;
  EXPECT_EQ(test::ReadFile(dir.Path("other.json")), before);
  // A file that is not a session.
  const std::string broken = dir.Write("broken.json", "{\"schema\": \"sawcal.session.v1\"");
  std::vector<std::string> bad = options;
  bad.insert(bad.end(), {"-o", broken});
  const AcquireRun malformed = Acquire(*world, bad);
  EXPECT_EQ(malformed.exit_code, kExitInvalidInput) << malformed.err;
  EXPECT_EQ(test::ReadFile(broken), "{\"schema\": \"sawcal.session.v1\"");
}

// [utest->req~cli.acquire-devices~2] [utest->req~sim.device-world~1]
TEST(AcquireDevicesTest, GivenAnArmBridgeThatSendsNoFlangePose_WhenAcquiring_ThenExit4NamingTheArmAndNoFile) {
  Trace("req~cli.acquire-devices~2,req~sim.device-world~1");
  const ScratchDir dir;
  sim::DeviceWorldOptions o;
  o.world.seed = 38U;
  // The bridge accepts the connection and sends nothing for longer than the 5 s a flange pose may take.
  o.arm_faults.pause_at = 0U;
  o.arm_faults.pause = std::chrono::milliseconds(6000);
  hw::DeviceResult<std::unique_ptr<sim::DeviceWorld>> world = sim::DeviceWorld::Start(o);
  ASSERT_TRUE(world.has_value()) << world.error().reason;
  std::vector<std::string> options = RomOptions(dir);
  options.insert(options.end(), {"--quiet", "-o", dir.Path("s.json")});
  const AcquireRun run = Acquire(**world, options);
  EXPECT_EQ(run.exit_code, kExitDeviceFailure) << run.err;
  EXPECT_NE(run.err.find("--arm " + (*world)->ArmUri() + ": no flange pose: "), std::string::npos) << run.err;
  EXPECT_FALSE(test::FileExists(dir.Path("s.json")));
}

// [utest->req~sim.device-world~1] [utest->req~cli.acquire-devices~2]
TEST(AcquireDevicesTest, GivenTheDeviceSimulatorProgram_WhenTheRealSawcalAcquiresFromIt_ThenTheSessionCalibrates) {
  Trace("req~sim.device-world~1,req~cli.acquire-devices~2");
  const ScratchDir dir;
  // sawcal-devsim follows the acquisition's stderr (RunShell writes it to stderr.txt).
  const std::string devsim = std::string(SAWCAL_DEVSIM_EXECUTABLE) + " --seed 39 --max-seconds 300 --terminal " +
                             test::ShellQuoted(dir.Path("stderr.txt")) + " --rom-dir " +
                             test::ShellQuoted(dir.Path(""));
  FILE* served = popen(devsim.c_str(), "r");
  ASSERT_NE(served, nullptr);
  std::vector<std::string> said;
  std::array<char, 512> line{};
  while ((said.size() < 5U) && (std::fgets(line.data(), static_cast<int>(line.size()), served) != nullptr)) {
    std::string text(line.data());
    said.push_back(text.substr(0U, text.find('\n')));
  }
  ASSERT_EQ(said.size(), 5U);
  ASSERT_EQ(said[0].rfind("pid ", 0U), 0U) << said[0];
  const pid_t pid = static_cast<pid_t>(std::stol(said[0].substr(4U)));
  const auto value = [&said](std::size_t i, const std::string& key) {
    EXPECT_EQ(said[i].rfind(key + " ", 0U), 0U) << said[i];
    return said[i].substr(key.size() + 1U);
  };
  const std::string tracker = value(1U, "tracker");
  const std::string arm = value(2U, "arm");
  const std::string marker = value(3U, "marker-rom");
  const std::string probe = value(4U, "probe-rom");
  EXPECT_EQ(tracker.rfind("ndi-tcp://127.0.0.1:", 0U), 0U) << tracker;
  const int code = test::RunShell(
      std::string(SAWCAL_EXECUTABLE) + " acquire --quiet --hand-eye-stations 15 " + "--tooth-stations 8 --tracker " +
          tracker + " --arm " + arm + " --tool-rom marker=" + test::ShellQuoted(marker) + " --tool-rom probe=" +
          test::ShellQuoted(probe) + " -o " + test::ShellQuoted(dir.Path("s.json")) + " < /dev/null",
      dir);
  (void)kill(pid, SIGTERM);
  EXPECT_EQ(pclose(served), 0);  // it stopped on SIGTERM, exit 0
  ASSERT_EQ(code, kExitOk) << test::ReadFile(dir.Path("stderr.txt"));
  // The world is drawn from the seed: the same truth as a DeviceWorld of seed 39.
  sim::DeviceWorldOptions o;
  o.world.seed = 39U;
  hw::DeviceResult<std::unique_ptr<sim::DeviceWorld>> same = sim::DeviceWorld::Start(o);
  ASSERT_TRUE(same.has_value());
  EXPECT_TRUE(CalibratesNearTruth(dir.Path("s.json"), (*same)->Truth()));
}

// [utest->req~cli.acquire-devices~2] [utest->req~sim.device-world~1]
TEST(AcquireDevicesTest, GivenATrackerUpAndAnArmThatRefusesTheConnection_WhenAcquiring_ThenExit4NamingTheArmsUri) {
  Trace("req~cli.acquire-devices~2,req~sim.device-world~1");
  const ScratchDir dir;
  const std::unique_ptr<sim::DeviceWorld> world = Serve(40U, sim::TrackerLink::kNdiTcp);
  ASSERT_NE(world, nullptr);
  std::uint16_t closed = 0U;
  {
    hw::DeviceResult<std::unique_ptr<sim::TcpListener>> gone = sim::TcpListener::Listen();
    ASSERT_TRUE(gone.has_value());
    closed = (*gone)->Port();
  }
  const std::string arm = "igtl://127.0.0.1:" + std::to_string(closed);
  std::vector<std::string> args = {"acquire", "--tracker", world->TrackerUri(), "--arm", arm};
  const std::vector<std::string> roms = RomOptions(dir);
  args.insert(args.end(), roms.begin(), roms.end());
  args.insert(args.end(), {"-o", dir.Path("s.json")});
  std::ostringstream o;
  std::ostringstream e;
  std::istringstream in;
  EXPECT_EQ(RunCli(args, in, o, e), kExitDeviceFailure) << e.str();
  EXPECT_NE(e.str().find("--arm " + arm + ": cannot connect: "), std::string::npos) << e.str();
  EXPECT_FALSE(test::FileExists(dir.Path("s.json")));
}

// [utest->req~sim.device-world~1]
TEST(AcquireDevicesTest, GivenAWorldThatCannotBeDrawn_WhenServingIt_ThenRefusedWithTheReason) {
  Trace("req~sim.device-world~1");
  sim::DeviceWorldOptions o;
  o.world.home_cone_deg = 0.0;  // no home pose faces the tracker exactly
  o.world.home_attempts = 1U;
  const hw::DeviceResult<std::unique_ptr<sim::DeviceWorld>> world = sim::DeviceWorld::Start(o);
  ASSERT_FALSE(world.has_value());
  EXPECT_EQ(world.error().kind, hw::DeviceErrorKind::kDevice);
  EXPECT_EQ(world.error().reason.rfind("world: ", 0U), 0U) << world.error().reason;
}

// [utest->req~cli.acquire-devices~2] [utest->req~cli.device-uri~1]
TEST(AcquireDevicesTest, GivenUnreachableDevicesOrBadOptions_WhenAcquiring_ThenExit4NamingTheUriOr64AndNoFile) {
  Trace("req~cli.acquire-devices~2,req~cli.device-uri~1");
  const ScratchDir dir;
  const std::string out = dir.Path("s.json");
  std::uint16_t closed = 0U;
  {
    hw::DeviceResult<std::unique_ptr<sim::TcpListener>> gone = sim::TcpListener::Listen();
    ASSERT_TRUE(gone.has_value());
    closed = (*gone)->Port();
  }  // now nothing listens there
  const std::string refused = "ndi-tcp://127.0.0.1:" + std::to_string(closed);
  // A device that accepts the connection and never answers: INIT times out.
  hw::DeviceResult<std::unique_ptr<sim::TcpListener>> mute = sim::TcpListener::Listen();
  ASSERT_TRUE(mute.has_value());
  const std::string silent = "ndi-tcp://127.0.0.1:" + std::to_string((*mute)->Port());
  const std::vector<std::string> roms = RomOptions(dir);
  struct Case {
    std::vector<std::string> args;
    int code;
    std::string message;
  };
  const auto with_roms = [&roms](std::vector<std::string> args) {
    args.insert(args.end(), roms.begin(), roms.end());
    return args;
  };
  const std::vector<Case> cases = {
      {with_roms({"--tracker", refused, "--arm", "igtl://127.0.0.1:1"}), kExitDeviceFailure,
       "--tracker " + refused + ": cannot connect: "},
      {with_roms({"--tracker", silent, "--arm", "igtl://127.0.0.1:1"}), kExitDeviceFailure,
       "--tracker " + silent + ": set-up failed: "},
      {{"--tracker", "igtl://127.0.0.1:" + std::to_string(closed), "--arm", "igtl://127.0.0.1:1"},
       kExitDeviceFailure,
       "--tracker igtl://127.0.0.1:"},
      {with_roms({"--tracker", "ndi-serial:///dev/null", "--arm", "igtl://127.0.0.1:1"}), kExitDeviceFailure,
       "--tracker ndi-serial:///dev/null: cannot open: "},
      {{"--tracker", "ndi-tcp://host:99999", "--arm", "igtl://x"}, kExitUsage, "the port must be 1 to 65535"},
      {{"--tracker", "ndi-serial://dev/ttyUSB0", "--arm", "igtl://x"}, kExitUsage, "absolute path"},
      {{"--tracker", "igtl://x", "--arm", "ndi-tcp://x"}, kExitUsage, "--arm ndi-tcp://x: an arm is reached over"},
      {{"--tracker", "igtl://x"}, kExitUsage, "need both --tracker URI and --arm URI"},
      {{"--simulated", "--tracker", "igtl://x", "--arm", "igtl://y"}, kExitUsage, "not both"},
      {{}, kExitUsage, "give --simulated, or --tracker URI and --arm URI"},
      {{"--tracker", "ndi-tcp://x", "--arm", "igtl://y"}, kExitUsage, "needs marker=FILE and probe=FILE"},
      {{"--tracker", "ndi-tcp://x", "--arm", "igtl://y", "--tool-rom", "saw=/x"}, kExitUsage, "expected marker=FILE"},
      {{"--tracker", "igtl://x", "--arm", "igtl://y", "--tool-rom", "marker=/x"}, kExitUsage, "NDI tracker only"},
      {{"--tracker", "ndi-tcp://x", "--arm", "igtl://y", "--tool-rom", roms[1], "--tool-rom", roms[1]},
       kExitUsage,
       "the tool is given twice"},
      {{"--tracker", "igtl://x", "--arm", "igtl://y", "--seed", "3"}, kExitUsage, "--seed: an option of the simulated"},
      {{"--tracker", "igtl://x", "--arm", "igtl://y", "--truth", dir.Path("t.json")}, kExitUsage, "--truth: "},
      {{"--tracker", "ndi-tcp://x", "--arm", "igtl://y", "--tool-rom", "marker=" + dir.Path("none.rom"), "--tool-rom",
        roms[3]},
       kExitIoError,
       "none.rom"},
  };
  for (const Case& c : cases) {
    std::vector<std::string> args = {"acquire"};
    args.insert(args.end(), c.args.begin(), c.args.end());
    args.insert(args.end(), {"-o", out});
    std::ostringstream o;
    std::ostringstream e;
    std::istringstream in;
    const auto t0 = std::chrono::steady_clock::now();
    const int code = RunCli(args, in, o, e);
    const auto took = std::chrono::steady_clock::now() - t0;
    EXPECT_EQ(code, c.code) << c.args.size() << ": " << e.str();
    EXPECT_NE(e.str().find(c.message), std::string::npos) << e.str();
    EXPECT_LT(took, std::chrono::seconds(30));  // the pinned bound for an unreachable device
    EXPECT_FALSE(test::FileExists(out)) << e.str();
  }
}

}  // namespace
}  // namespace sawcal
