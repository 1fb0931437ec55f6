// `rt-reference chart` end to end on the 128^2 scene with few samples: every output is written,
// rows carry figures, the path-tracer error falls with spp, and the goal is evaluated.
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "e2e_util.h"
#include "image.h"
#include "json_reader.h"

namespace {

using namespace e2e;

TEST(Chart, WritesTableJsonAndChartsWithFallingPathTracerError) {
  E2E_REQUIRE("rt-reference", "chart");
  E2E_REQUIRE("realtime", "bench");
  fs::path d = scratch();
  const fs::path scene = kSource / "scenes" / "small" / "scene.json";
  e2e::Result r = run(bin("rt-reference") + " chart " + quote(scene.string()) + " --out " + quote((d / "c").string()) +
                      " --truth-spp 64 --spp-list 1,16 --modes local,seed,ibl --bench-frames 3");
  ASSERT_EQ(r.code, 0) << r.output;
  for (const char* f : {"chart.csv", "chart.json", "chart.svg", "chart.png", "chart_rmse.svg", "chart_rmse.png", "truth.png",
                        "flip_ibl.png", "pt_1.png"})
    EXPECT_TRUE(fs::exists(d / "c" / f) && fs::file_size(d / "c" / f) > 0) << f;
  EXPECT_GT(envmap::read_image(d / "c" / "chart.png").width, 100);
  auto j = envmap::read_json_file(d / "c" / "chart.json");
  ASSERT_EQ(j["rows"].size(), 5u);
  std::map<std::string, nlohmann::json> rows;
  for (const auto& row : j["rows"]) {
    ASSERT_TRUE(row.contains("compare")) << row.dump();
    EXPECT_GT(row["seconds"].get<double>(), 0.0) << row.dump();
    EXPECT_TRUE(row["compare"]["masked"].get<bool>());
    rows[row["name"].get<std::string>()] = row;
  }
  // 16 spp has a quarter of 1 spp's variance: its error against the truth must be lower.
  EXPECT_LT(rows["pt_16"]["compare"]["flip"]["mean"].get<double>(), rows["pt_1"]["compare"]["flip"]["mean"].get<double>());
  EXPECT_LT(rows["pt_16"]["compare"]["rmse"].get<double>(), rows["pt_1"]["compare"]["rmse"].get<double>());
  EXPECT_TRUE(j["goal"]["met"].is_boolean()) << j["goal"].dump();
  std::ifstream csv(d / "c" / "chart.csv");
  std::string line;
  int lines = 0;
  while (std::getline(csv, line)) ++lines;
  EXPECT_EQ(lines, 6);  // header + 5 rows
}

TEST(Chart, BadListIsOneClearError) {
  E2E_REQUIRE("rt-reference", "chart");
  fs::path d = scratch();
  const fs::path scene = kSource / "scenes" / "small" / "scene.json";
  e2e::Result r = run(bin("rt-reference") + " chart " + quote(scene.string()) + " --out " + quote((d / "c").string()) +
                      " --spp-list 1,x");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("--spp-list"), std::string::npos) << r.output;
}

}  // namespace
