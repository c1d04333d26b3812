// Tests of the package as a user takes it: a repository that needs nothing
// beside it, one version from project(VERSION) to every output, and JSON
// Schemas that every file sawcal writes validates against.
#include <algorithm>
#include <cstddef>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>
#include <string>
#include <vector>

#include <sys/wait.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "sawcal/version.hpp"
#include "support/test_support.hpp"

namespace sawcal {
namespace {

namespace fs = std::filesystem;

std::string Slurp(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// Every file of the source tree but the build trees and git's own store.
std::vector<fs::path> SourceFiles(const fs::path& root) {
  std::vector<fs::path> files;
  fs::recursive_directory_iterator it(root, fs::directory_options::skip_permission_denied);
  for (; it != fs::recursive_directory_iterator(); ++it) {
    const std::string name = it->path().filename().string();
    if (it->is_directory() && it.depth() == 0 && (name == "build" || name == ".git")) {
      it.disable_recursion_pending();
      continue;
    }
    if (it->is_regular_file()) {
      files.push_back(it->path());
    }
  }
  return files;
}

// [utest->req~package.self-contained~1]
TEST(PackageTest, GivenTheSourceTree_WhenSearched_ThenNothingRefersOutsideItAndEveryDataSetNamesItsSource) {
  test::Trace("req~package.self-contained~1");
  const fs::path root(SAWCAL_SOURCE_DIR);
  // The folder that once sat beside the project root; spelled in two parts so
  // that this file does not find itself.
  const std::string outside = std::string("../") + "shared";
  const std::vector<fs::path> files = SourceFiles(root);
  ASSERT_GT(files.size(), 100U);
  std::vector<std::string> offenders;
  for (const fs::path& file : files) {
    if (Slurp(file).find(outside) != std::string::npos) {
      offenders.push_back(fs::relative(file, root).string());
    }
  }
  EXPECT_TRUE(offenders.empty()) << "refers outside the repository: " << ::testing::PrintToString(offenders);

  for (const char* doc : {"docs/method.md", "docs/joint-estimate.md", "docs/conventions.md"}) {
    EXPECT_TRUE(fs::is_regular_file(root / doc)) << doc;
  }
  // Every data set is a JSON object with a non-empty source and a row in the index.
  const fs::path data = root / "tests" / "data" / "external";
  const std::string index = Slurp(data / "README.md");
  std::size_t sets = 0U;
  for (const fs::directory_entry& entry : fs::directory_iterator(data)) {
    if (entry.path().extension() != ".json") {
      continue;
    }
    ++sets;
    const std::string name = entry.path().filename().string();
    const nlohmann::json set = nlohmann::json::parse(Slurp(entry.path()), nullptr, false);
    ASSERT_TRUE(set.is_object()) << name;
    ASSERT_TRUE(set.contains("source")) << name;
    EXPECT_FALSE(set["source"].empty()) << name;
    EXPECT_NE(index.find("`" + name + "`"), std::string::npos) << name << " is not listed in README.md";
  }
  EXPECT_GE(sets, 11U);
}

// [utest->req~package.version~1]
TEST(PackageTest, GivenTheTopLevelProject_WhenItsVersionIsRead_ThenTheGeneratedHeaderCarriesTheSameOne) {
  test::Trace("req~package.version~1");
  const std::string cmake = Slurp(fs::path(SAWCAL_SOURCE_DIR) / "CMakeLists.txt");
  const std::string key = "project(sawcal VERSION ";
  const std::size_t at = cmake.find(key);
  ASSERT_NE(at, std::string::npos);
  const std::size_t from = at + key.size();
  const std::string declared = cmake.substr(from, cmake.find(' ', from) - from);
  EXPECT_EQ(declared, kVersion);
  EXPECT_EQ(std::string(kVersion),
            std::to_string(kVersionMajor) + "." + std::to_string(kVersionMinor) + "." + std::to_string(kVersionPatch));
  // The changelog and the citation name the same version.
  EXPECT_NE(Slurp(fs::path(SAWCAL_SOURCE_DIR) / "CITATION.cff").find(std::string("version: ") + kVersion),
            std::string::npos);
  EXPECT_NE(Slurp(fs::path(SAWCAL_SOURCE_DIR) / "CHANGELOG.md").find(kVersion), std::string::npos);
}

/// How many lines of `text` contain `part`.
std::size_t LinesWith(const std::string& text, const std::string& part) {
  std::size_t n = 0U;
  std::size_t from = 0U;
  while (from < text.size()) {
    const std::size_t end = std::min(text.find('\n', from), text.size());
    if (text.substr(from, end - from).find(part) != std::string::npos) {
      ++n;
    }
    from = end + 1U;
  }
  return n;
}

// [utest->req~package.schemas~1]
TEST(PackageTest, GivenTheSchemas_WhenEveryKindOfFileSawcalWritesIsValidated_ThenEachValidatesAndRefusalsAreRefused) {
  test::Trace("req~package.schemas~1");
  const test::ScratchDir dir;
  const std::string command = std::string("'") + SAWCAL_DEBIAN_PYTHON + "' '" + SAWCAL_SOURCE_DIR +
                              "/tools/validate_schemas.py' '" + SAWCAL_EXECUTABLE + "' '" + dir.Path("out") + "' >'" +
                              dir.Path("stdout.txt") + "' 2>'" + dir.Path("stderr.txt") + "'";
  const int status = std::system(command.c_str());
  const std::string out = Slurp(dir.Path("stdout.txt"));
  ASSERT_TRUE(WIFEXITED(status)) << command;
  ASSERT_EQ(WEXITSTATUS(status), 0) << out << Slurp(dir.Path("stderr.txt"));
  // Five valid schemas; the two examples; results of calibrate (four ways), pivot, hand-eye and
  // frame; an acceptance file; sessions and truths from simulate-session and acquire; a fault
  // script the acquisition read; and seven files the readers refuse, refused (with " refuses ").
  EXPECT_EQ(LinesWith(out, "schemas: OK schema "), 5U) << out;
  EXPECT_EQ(LinesWith(out, "schemas: OK faults "), 2U) << out;  // 1 written, 1 refused
  EXPECT_EQ(LinesWith(out, "examples/session.json"), 1U) << out;
  EXPECT_EQ(LinesWith(out, "examples/truth.json"), 1U) << out;
  EXPECT_EQ(LinesWith(out, "schemas: OK result "), 10U) << out;     // 7 written, 3 refused
  EXPECT_EQ(LinesWith(out, "schemas: OK acceptance "), 2U) << out;  // 1 printed, 1 refused
  // the example, simulated, acquired, one with an extra key; 2 refused
  EXPECT_EQ(LinesWith(out, "schemas: OK session "), 6U) << out;
  EXPECT_EQ(LinesWith(out, "schemas: OK sawcal acquire accepts "), 1U) << out;
  EXPECT_EQ(LinesWith(out, " refuses "), 7U) << out;
}

}  // namespace
}  // namespace sawcal
