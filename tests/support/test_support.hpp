// Shared test helpers: pose/point comparison with printed values, requirement
// tagging, in-process CLI runs, and scratch folders.
#ifndef SAWCAL_TESTS_SUPPORT_TEST_SUPPORT_HPP
#define SAWCAL_TESTS_SUPPORT_TEST_SUPPORT_HPP

#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "sawcal/geometry.hpp"
#include "sawcal/sim/session_generator.hpp"

namespace sawcal {
namespace test {

/// Records the requirement IDs a test verifies in the JUnit XML
/// (property "requirements", comma-separated).
void Trace(const char* requirement_ids);

/// Poses equal within tol_mm on translation and tol_rad on rotation angle.
::testing::AssertionResult PosesNear(const Pose& expected, const Pose& actual, double tol_mm,
                                     double tol_rad);
/// Points equal within tol_mm (Euclidean distance).
::testing::AssertionResult PointsNear(const Vec3& expected, const Vec3& actual, double tol_mm);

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

/// A fresh empty folder under the system temp dir, removed on destruction.
class ScratchDir {
 public:
  ScratchDir();
  ~ScratchDir();
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;
  [[nodiscard]] std::string Path(const std::string& name) const;
  /// Writes `text` to name and returns its path.
  [[nodiscard]] std::string Write(const std::string& name, const std::string& text) const;
  /// Names of the files in the folder.
  [[nodiscard]] std::vector<std::string> Files() const;

 private:
  std::string dir_;
};

[[nodiscard]] std::string ReadFile(const std::string& path);

/// An acceptance file (sawcal.acceptance.v1) that every computed result
/// passes: every "at most" limit 1e6 (1 for a fraction), every "at least" limit 0. For tests of
/// behaviour other than the verdict: `calibrate S --accept LenientAcceptance()`
/// exits 0 on any result it can compute. Written once per test process.
[[nodiscard]] const std::string& LenientAcceptance();

[[nodiscard]] bool FileExists(const std::string& path);

/// Rotation from integer-scaled angles (tenths of a degree about x, y, z).
[[nodiscard]] Mat3 RotationFromTenthsOfDegree(int rx, int ry, int rz);
[[nodiscard]] Pose MakePose(const Mat3& r, const Vec3& t);

}  // namespace test
}  // namespace sawcal

#endif  // SAWCAL_TESTS_SUPPORT_TEST_SUPPORT_HPP
