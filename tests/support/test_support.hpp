// Shared test helpers of every layer's test binary: pose/point comparison with
// printed values, requirement tagging and scratch folders. They use the core only
// (sawcal_test_base); in-process CLI runs are in cli_run.hpp (sawcal_test_cli).
#ifndef SAWCAL_TESTS_SUPPORT_TEST_SUPPORT_HPP
#define SAWCAL_TESTS_SUPPORT_TEST_SUPPORT_HPP

#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "sawcal/geometry.hpp"

namespace sawcal {
namespace test {

/// Records the requirement IDs a test verifies in the JUnit XML
/// (property "requirements", comma-separated).
void Trace(const char* requirement_ids);

/// Poses equal within tol_mm on translation and tol_rad on rotation angle.
::testing::AssertionResult PosesNear(const Pose& expected, const Pose& actual, double tol_mm, double tol_rad);
/// Points equal within tol_mm (Euclidean distance).
::testing::AssertionResult PointsNear(const Vec3& expected, const Vec3& actual, double tol_mm);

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

[[nodiscard]] bool FileExists(const std::string& path);

/// Rotation from integer-scaled angles (tenths of a degree about x, y, z).
[[nodiscard]] Mat3 RotationFromTenthsOfDegree(int rx, int ry, int rz);
using sawcal::MakePose;  // geometry.hpp

}  // namespace test
}  // namespace sawcal

#endif  // SAWCAL_TESTS_SUPPORT_TEST_SUPPORT_HPP
