// sawcal-report (tools/sawcal-report, Python 3): the page from a real result,
// rendered by a real headless browser, and its refusals.
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "sawcal/cli.hpp"
#include "sawcal/io.hpp"
#include "sawcal/sim/session_generator.hpp"
#include "support/cli_run.hpp"
#include "support/test_support.hpp"

namespace sawcal {
namespace {

using test::CliRun;
using test::RunSawcal;
using test::RunShell;
using test::ScratchDir;
using test::ShellQuoted;
using test::Trace;

int Report(const std::string& result, const std::string& html, const ScratchDir& dir) {
  // Run as an integrator would: the script itself, whose first line names Debian's Python (with matplotlib).
  return RunShell(ShellQuoted(std::string(SAWCAL_SOURCE_DIR) + "/tools/sawcal-report") + " " + ShellQuoted(result) +
                      " -o " + ShellQuoted(html),
                  dir);
}

/// The share of the top band of a browser screenshot of `html` that is the
/// colour #rrggbb (within a small tolerance), read by Pillow.
double ShareOfColourOnScreen(const std::string& html, const char* rgb, const ScratchDir& dir) {
  const std::string shot = dir.Path("shot.png");
  const int rc =
      RunShell(ShellQuoted(SAWCAL_CHROMIUM) +
                   " --headless --no-sandbox --disable-gpu --disable-dev-shm-usage "
                   "--hide-scrollbars --user-data-dir=" +
                   ShellQuoted(dir.Path("profile")) + " --window-size=1280,900 --screenshot=" + ShellQuoted(shot) +
                   " " + ShellQuoted("file://" + html),
               dir);
  if ((rc != 0) || !test::FileExists(shot)) {
    ADD_FAILURE() << "chromium exit " << rc << ": " << test::ReadFile(dir.Path("stderr.txt"));
    return 0.0;
  }
  const std::string script =
      "import sys\nfrom PIL import Image\nim = Image.open(sys.argv[1]).convert('RGB')\n"
      "w, h = im.size\nband = im.crop((0, 0, w, min(h, 300)))\nc = tuple(int(sys.argv[2][i:i+2], 16) for i in (0, 2, "
      "4))\n"
      "px = list(band.getdata())\nn = sum(1 for p in px if all(abs(p[i] - c[i]) <= 12 for i in range(3)))\n"
      "print(n / len(px))\n";
  const std::string py = dir.Write("share.py", script);
  if (RunShell(ShellQuoted(SAWCAL_DEBIAN_PYTHON) + " " + ShellQuoted(py) + " " + ShellQuoted(shot) + " " + rgb, dir) !=
      0) {
    ADD_FAILURE() << test::ReadFile(dir.Path("stderr.txt"));
    return 0.0;
  }
  return std::stod(test::ReadFile(dir.Path("stdout.txt")));
}

std::size_t Count(const std::string& text, const std::string& part) {
  std::size_t n = 0U;
  for (std::size_t at = text.find(part); at != std::string::npos; at = text.find(part, at + 1U)) {
    ++n;
  }
  return n;
}

std::string SessionText() {
  sim::GeneratorOptions o;
  o.seed = 41U;
  o.tooth_stations = 8U;
  o.noise.tracker_sigma_mm = 0.1;
  o.noise.tracker_sigma_rad = ToRadians(0.1);
  return SerializeSession(sim::GenerateSession(o).session);
}

TEST(ReportTest, GivenACalibrationNotAccepted_WhenReported_ThenTheBrowserShowsTheVerdictFirstWithEveryPart) {
  // [utest->req~report.page~1] [utest->req~accept.provenance~1]
  Trace("req~report.page~1,req~accept.provenance~1");
  const ScratchDir dir;
  const std::string text = SessionText();
  const std::string session = dir.Write("session.json", text);
  const std::string result = dir.Path("result.json");
  const CliRun run = RunSawcal({"calibrate", session, "-o", result});
  ASSERT_EQ(run.exit_code, kExitNotAccepted) << run.err;
  const std::string html = dir.Path("report.html");
  ASSERT_EQ(Report(result, html, dir), 0) << test::ReadFile(dir.Path("stderr.txt"));
  const std::string page = test::ReadFile(html);
  // The verdict comes before everything else in the body.
  const std::size_t verdict = page.find("id=\"verdict\"");
  ASSERT_NE(verdict, std::string::npos);
  EXPECT_LT(verdict, page.find("<h2>"));
  EXPECT_NE(page.find("NOT ACCEPTED"), std::string::npos);
  EXPECT_NE(page.find("fails blade_normal_r95"), std::string::npos);
  // Every check, the pose, the session's hash, the version and the arguments.
  for (const char* part :
       {"tcp_r95", "tooth_p3_r95", "fit_chi2_p", "pivot_samples", "flange_T_saw", "SHA-256", "0.1.0", "calibrate "}) {
    EXPECT_NE(page.find(part), std::string::npos) << part;
  }
  EXPECT_NE(page.find(Sha256Hex(text)), std::string::npos);
  // Residual plots as inline SVG: hand-eye, pivot and the three tooth points.
  EXPECT_EQ(Count(page, "<svg"), 5U);
  // Self-contained: no script, nothing fetched.
  EXPECT_EQ(page.find("<script"), std::string::npos);
  EXPECT_EQ(page.find("src=\"http"), std::string::npos);
  EXPECT_EQ(page.find("href=\"http"), std::string::npos);
  EXPECT_EQ(page.find("url(http"), std::string::npos);
  // Rendered: the red banner fills a good part of the top of the first screen.
  EXPECT_GT(ShareOfColourOnScreen(html, "c62828", dir), 0.15);
  EXPECT_LT(ShareOfColourOnScreen(html, "2e7d32", dir), 0.01);
}

TEST(ReportTest, GivenAnAcceptedResultOfEachKind_WhenReported_ThenTheBannerIsGreenAndSaysAccepted) {
  // [utest->req~report.page~1]
  Trace("req~report.page~1");
  const ScratchDir dir;
  const std::string session = dir.Write("session.json", SessionText());
  const std::string result = dir.Path("result.json");
  ASSERT_EQ(RunSawcal({"calibrate", session, "-o", result, "--accept", test::LenientAcceptance()}).exit_code, kExitOk);
  const std::string html = dir.Path("report.html");
  ASSERT_EQ(Report(result, html, dir), 0) << test::ReadFile(dir.Path("stderr.txt"));
  const std::string page = test::ReadFile(html);
  EXPECT_NE(page.find(">ACCEPTED<"), std::string::npos);
  EXPECT_EQ(page.find("NOT ACCEPTED"), std::string::npos);
  EXPECT_GT(ShareOfColourOnScreen(html, "2e7d32", dir), 0.15);
  // pivot, hand-eye and frame results are reported too.
  const std::vector<std::pair<std::vector<std::string>, std::size_t>> kinds = {
      {{"pivot", session}, 1U},
      {{"hand-eye", session}, 1U},
      {{"frame", "--p1", "0,0,100", "--p2", "-60,0,20", "--p3", "60,0,20"}, 0U}};
  for (const auto& [args, plots] : kinds) {
    std::vector<std::string> with_output = args;
    with_output.insert(with_output.end(), {"-o", result});
    ASSERT_EQ(RunSawcal(with_output).exit_code, kExitOk) << args[0];
    ASSERT_EQ(Report(result, html, dir), 0) << args[0] << ": " << test::ReadFile(dir.Path("stderr.txt"));
    const std::string p = test::ReadFile(html);
    EXPECT_EQ(Count(p, "<svg"), plots) << args[0];
    EXPECT_NE(p.find(">ACCEPTED<"), std::string::npos) << args[0];
  }
}

TEST(ReportTest, GivenAFileThatIsNotAJudgedResult_WhenReported_ThenExit2OneLineAndNothingWritten) {
  // [utest->req~report.page~1]
  Trace("req~report.page~1");
  const ScratchDir dir;
  const std::string session = dir.Write("session.json", SessionText());
  const std::string html = dir.Path("report.html");
  struct Case {
    const char* name;
    std::string text;
    const char* line_start;
  };
  const std::vector<Case> cases = {
      {"a session", test::ReadFile(session), "sawcal-report: error: schema: "},
      {"not JSON", "{\"schema\": ", "sawcal-report: error: $: not a JSON document"},
      {"an array", "[1, 2]", "sawcal-report: error: $: expected an object"},
      {"NaN", "{\"schema\": NaN}", "sawcal-report: error: $: "},
      {"no verdict", "{\"schema\": \"sawcal.result.v1\"}", "sawcal-report: error: accepted: missing"},
      {"a check without a name",
       R"({"schema": "sawcal.result.v1", "accepted": true, "acceptance": {"limits_source": "x", "checks": [{}]}})",
       "sawcal-report: error: acceptance.checks[0].name: missing"},
      {"a verdict against its checks",
       R"({"schema": "sawcal.result.v1", "accepted": true, "acceptance": {"limits_source": "x", "checks":
          [{"name": "a", "unit": "mm", "limit": 1, "bound": "at_most", "value": 2, "passed": false}]},
          "provenance": {"sawcal_version": "0.1.0", "arguments": []}})",
       "sawcal-report: error: accepted: disagrees with the checks"},
  };
  // A real result, edited by hand in the ways a page must never pass on.
  const std::string result = dir.Path("real.json");
  ASSERT_EQ(RunSawcal({"calibrate", session, "-o", result}).exit_code, kExitNotAccepted);
  const std::string real = test::ReadFile(result);
  const auto edited = [&real](const std::string& from, const std::string& to) {
    std::string t = real;
    const std::size_t at = t.find(from);
    return (at == std::string::npos) ? std::string("edit not found: ") + from : t.replace(at, from.size(), to);
  };
  const std::vector<Case> edits = {
      {"a failed check marked passed", edited("\"passed\": false", "\"passed\": true"),
       "sawcal-report: error: acceptance.checks[4].passed: says true"},
      {"an infinite value", edited("\"value\": 8.0", "\"value\": 1e400"),
       "sawcal-report: error: acceptance.checks[9].value: expected a finite number"},
      {"a residual that is not a number", edited("\"residuals_mm\": [", "\"residuals_mm\": [\"x\", "),
       "sawcal-report: error: pivot.residuals_mm[0]: expected a finite number"},
  };
  for (const Case& c : edits) {
    SCOPED_TRACE(c.name);
    const std::string input = dir.Write("input.json", c.text);
    EXPECT_EQ(Report(input, html, dir), 2);
    const std::string err = test::ReadFile(dir.Path("stderr.txt"));
    EXPECT_EQ(err.rfind(c.line_start, 0), 0U) << err;
    EXPECT_FALSE(test::FileExists(html));
  }
  // Text where a figure belongs is shown escaped, never as markup; a lone surrogate is no traceback.
  const std::string injected =
      dir.Write("injected.json", edited("\"chi2\": ", "\"chi2\": \"<script>alert(1)</script>\", \"x\": ")
                                     .replace(real.find("\"limits_source\": \"") + 18U, 0U, "\\ud800"));
  ASSERT_EQ(Report(injected, html, dir), 0) << test::ReadFile(dir.Path("stderr.txt"));
  const std::string page = test::ReadFile(html);
  EXPECT_EQ(page.find("<script"), std::string::npos);
  EXPECT_NE(page.find("&lt;script&gt;"), std::string::npos);
  std::filesystem::remove(html);
  // The page never replaces its own input.
  EXPECT_EQ(Report(result, result, dir), 64);
  EXPECT_EQ(test::ReadFile(result), real);
  ASSERT_EQ(std::size(cases), 7U);  // the table's size: an emptied or cut table fails
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const std::string input = dir.Write("input.json", c.text);
    EXPECT_EQ(Report(input, html, dir), 2);
    const std::string err = test::ReadFile(dir.Path("stderr.txt"));
    EXPECT_EQ(err.rfind(c.line_start, 0), 0U) << err;
    EXPECT_EQ(Count(err, "\n"), 1U) << err;
    EXPECT_FALSE(test::FileExists(html));
  }
  EXPECT_EQ(Report(dir.Path("absent.json"), html, dir), 3);
  EXPECT_FALSE(test::FileExists(html));
}

}  // namespace
}  // namespace sawcal
