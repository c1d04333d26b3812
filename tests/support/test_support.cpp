#include "support/test_support.hpp"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <sstream>

namespace sawcal {
namespace test {

void Trace(const char* requirement_ids) { ::testing::Test::RecordProperty("requirements", requirement_ids); }

::testing::AssertionResult PosesNear(const Pose& expected, const Pose& actual, double tol_mm, double tol_rad) {
  const double dt = (expected.translation() - actual.translation()).norm();
  const double dr = RotationAngle(expected.linear().transpose() * actual.linear());
  if ((dt <= tol_mm) && (dr <= tol_rad)) {
    return ::testing::AssertionSuccess();
  }
  std::ostringstream os;
  os.precision(12);
  os << "poses differ by " << dt << " mm (tol " << tol_mm << ") and " << dr << " rad (tol " << tol_rad
     << ")\nexpected:\n"
     << expected.matrix() << "\nactual:\n"
     << actual.matrix();
  return ::testing::AssertionFailure() << os.str();
}

::testing::AssertionResult PointsNear(const Vec3& expected, const Vec3& actual, double tol_mm) {
  const double d = (expected - actual).norm();
  if (d <= tol_mm) {
    return ::testing::AssertionSuccess();
  }
  std::ostringstream os;
  os.precision(12);
  os << "points differ by " << d << " mm (tol " << tol_mm << "): expected " << expected.transpose() << ", actual "
     << actual.transpose();
  return ::testing::AssertionFailure() << os.str();
}

ScratchDir::ScratchDir() {
  std::random_device rd;
  const auto base = std::filesystem::temp_directory_path();
  for (;;) {
    const auto candidate = base / ("sawcal-test-" + std::to_string(rd()));
    if (std::filesystem::create_directory(candidate)) {
      dir_ = candidate.string();
      break;
    }
  }
}

ScratchDir::~ScratchDir() {
  std::error_code ec;
  std::filesystem::remove_all(dir_, ec);
}

std::string ScratchDir::Path(const std::string& name) const { return dir_ + "/" + name; }

std::string ScratchDir::Write(const std::string& name, const std::string& text) const {
  const std::string path = Path(name);
  std::ofstream(path, std::ios::binary) << text;
  return path;
}

std::vector<std::string> ScratchDir::Files() const {
  std::vector<std::string> names;
  for (const auto& entry : std::filesystem::directory_iterator(dir_)) {
    names.push_back(entry.path().filename().string());
  }
  return names;
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

bool FileExists(const std::string& path) { return std::filesystem::exists(path); }

Mat3 RotationFromTenthsOfDegree(int rx, int ry, int rz) {
  const double k = ToRadians(0.1);
  return (Eigen::AngleAxisd(k * rz, Vec3::UnitZ()) * Eigen::AngleAxisd(k * ry, Vec3::UnitY()) *
          Eigen::AngleAxisd(k * rx, Vec3::UnitX()))
      .toRotationMatrix();
}

}  // namespace test
}  // namespace sawcal
