// The small degradation study (ctest label "study"): runs `bake study --quick` and checks the
// CSV it writes. The tool's own methods (seed, global) must never report a wrong success, every
// failure must be named, and the global method must register the easiest level of every factor.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

std::vector<std::string> split_csv(const std::string& line) {
  std::vector<std::string> out;
  std::string cur;
  bool quoted = false;
  for (size_t i = 0; i < line.size(); ++i) {
    char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') cur += '"', ++i;
      else if (c == '"') quoted = false;
      else cur += c;
    } else if (c == '"') quoted = true;
    else if (c == ',') out.push_back(cur), cur.clear();
    else cur += c;
  }
  out.push_back(cur);
  return out;
}

TEST(Study, QuickStudyNamesEveryFailureAndNeverReportsAWrongSuccess) {
  const fs::path bin = fs::path(ENVMAP_BIN_DIR) / "bake";
  std::string help;
  {
    std::string cmd = "'" + bin.string() + "' --help";
    if (FILE* p = popen(cmd.c_str(), "r")) {
      char buf[4096];
      size_t n;
      while ((n = fread(buf, 1, sizeof buf, p)) > 0) help.append(buf, n);
      pclose(p);
    }
  }
  for (const char* c : {"\n  study ", "\n  synth ", "\n  mosaic "})
    if (help.find(c) == std::string::npos) GTEST_SKIP() << "bake" << std::string(c).substr(2) << "is not built yet";

  const fs::path out = fs::temp_directory_path() / ("envmap_study_" + std::to_string(getpid()));
  fs::remove_all(out);
  const std::string cmd = "timeout 550 '" + bin.string() + "' study --quick --threads 2 --out '" + out.string() + "' 2>'" +
                          (fs::temp_directory_path() / ("envmap_study_" + std::to_string(getpid()) + ".log")).string() + "'";
  int status = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << cmd;

  std::ifstream f(out / "study.csv");
  std::string line;
  ASSERT_TRUE(std::getline(f, line));
  EXPECT_EQ(line, "factor,level,seed,method,success,failure,registered,frames,mean_corner_error_px,wrong_success,seconds");
  std::set<std::string> factors, methods;
  std::map<std::string, std::string> first_level;  // factor -> its easiest level
  int rows = 0;
  while (std::getline(f, line)) {
    auto c = split_csv(line);
    ASSERT_EQ(c.size(), 11u) << line;
    ++rows;
    const std::string &factor = c[0], &level = c[1], &method = c[3];
    const bool ok = c[4] == "1";
    const double err = std::stod(c[8]);
    factors.insert(factor);
    methods.insert(method);
    if (!first_level.count(factor)) first_level[factor] = level;
    SCOPED_TRACE(line);
    if (!ok) {
      EXPECT_FALSE(c[5].empty()) << "a failure must be named";
    }
    EXPECT_EQ(c[9] == "1", ok && (err < 0 || err > 5.0)) << "wrong_success column inconsistent";
    if (method == "seed" || method == "global") {
      EXPECT_FALSE(c[9] == "1") << "the tool's own method reported a wrong success";
      // The better method must handle the easiest level, or the study measures nothing. (The seed
      // method is not held to it: at these 320x240 frames it fails by design, named.)
      if (method == "global" && level == first_level[factor]) {
        EXPECT_TRUE(ok) << "the easiest level must register";
      }
    }
  }
  EXPECT_EQ(factors.size(), 10u);
  EXPECT_EQ(methods, (std::set<std::string>{"seed", "global", "stitcher-scans", "stitcher-panorama"}));
  EXPECT_EQ(rows, 10 * 2 * 4);
  for (const auto& fa : factors) EXPECT_TRUE(fs::exists(out / (fa + ".svg"))) << fa;
  fs::remove_all(out);
}

}  // namespace
