// rt-reference/fidelity.sh end to end (issue 16 §2), small: every environment way gets its rows in
// fidelity.csv, and the measured claim the report makes holds: relighting the proxy's texels for
// the scene's lights brings the liver closer to the in-cavity truth than the sphere at infinity
// with the filmed radiance, in the reference and in the ibl mode; and the oracle (the cavity's own
// light, not from footage) is the ceiling: closer than any way baked from footage.
#include <fstream>
#include <map>
#include <sstream>

#include "e2e_util.h"

namespace {

using e2e::quote;

struct Row {
  double flip = 0, rmse = 0, seconds = 0;
};

// (environment, mode) -> figures; the header must be the issue's.
std::map<std::pair<std::string, std::string>, Row> read_csv(const e2e::fs::path& file) {
  std::ifstream in(file);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "environment,renderer,mode,flip_mean,rmse,seconds");
  std::map<std::pair<std::string, std::string>, Row> rows;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string env, renderer, mode, flip, rmse, seconds;
    std::getline(ss, env, ',');
    std::getline(ss, renderer, ',');
    std::getline(ss, mode, ',');
    std::getline(ss, flip, ',');
    std::getline(ss, rmse, ',');
    std::getline(ss, seconds, ',');
    rows[{env, mode}] = {std::stod(flip), std::stod(rmse), std::stod(seconds)};
  }
  return rows;
}

TEST(Fidelity, EveryWayIsMeasuredAndRelightingBeatsTheFilmedRadiance) {
  E2E_REQUIRE("bake", "synth");
  E2E_REQUIRE("bake", "scene");
  E2E_REQUIRE("rt-reference", "render");
  E2E_REQUIRE("realtime", "render");
  const e2e::fs::path dir = e2e::scratch();
  e2e::Result r = e2e::run(quote((e2e::kSource / "rt-reference" / "fidelity.sh").string()) + " " + quote(e2e::kBin.string()) + " " +
                               quote((dir / "f").string()) + " --size 96 --truth-spp 32 --spp 16 --modes 'seed ibl'",
                           600);
  ASSERT_EQ(r.code, 0) << r.output;
  const auto rows = read_csv(dir / "f" / "fidelity.csv");
  for (const char* way : {"seed-crop", "sphere", "sphere-complete", "distance", "relit", "relit-complete", "relit-depth", "oracle"})
    for (const char* mode : {"path-traced", "seed", "ibl"}) {
      auto it = rows.find({way, mode});
      ASSERT_NE(it, rows.end()) << way << " " << mode;
      EXPECT_GT(it->second.flip, 0.0) << way << " " << mode;
      EXPECT_GT(it->second.seconds, 0.0) << way << " " << mode;
    }
  // Measured at this test's 96 px: relit 0.092 / 0.098 against the sphere's 0.313 / 0.313
  // (reference / ibl); at 256 px 0.098 / 0.103 against 0.311 / 0.311.
  for (const char* mode : {"path-traced", "ibl"}) {
    const double relit = rows.at({"relit", mode}).flip, sphere = rows.at({"sphere", mode}).flip;
    EXPECT_LT(relit, 0.7 * sphere) << mode << ": relit " << relit << ", sphere " << sphere;
  }
  // Measured at 96 px: the oracle 0.046 / 0.063, the best way from footage (relit-depth)
  // 0.086 / 0.091; at 256 px 0.042 / 0.060 against 0.090 / 0.094.
  for (const char* mode : {"path-traced", "ibl"}) {
    const double oracle = rows.at({"oracle", mode}).flip;
    for (const char* way : {"relit", "relit-complete", "relit-depth"})
      EXPECT_LT(oracle, rows.at({way, mode}).flip) << mode << ": oracle " << oracle << ", " << way;
  }
  EXPECT_TRUE(e2e::fs::exists(dir / "f" / "fidelity.json"));
  e2e::fs::remove_all(dir);
}

}  // namespace
