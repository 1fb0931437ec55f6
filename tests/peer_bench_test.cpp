// rt-reference bench --peer cycles (issue 17 §3): the matched scenes' converged images must agree
// with Blender Cycles within the noise the two renderers' own references predict, on a tiny
// version of the bench (32 x 32, about 30 s); without blender the bench skips with exit 0.
#include <cmath>

#include <nlohmann/json.hpp>

#include "e2e_util.h"

namespace {

using e2e::quote;

const std::string kScene = quote((e2e::kSource / "scenes" / "liver" / "scene.json").string());

std::string peer_bench(const std::string& options) { return e2e::bin("rt-reference") + " bench --peer cycles " + kScene + " " + options; }

TEST(PeerBench, SkipsWithExitZeroWhereBlenderIsAbsent) {
  E2E_REQUIRE("rt-reference", "bench");
  const e2e::Result r = e2e::run("env PATH=/nonexistent " + peer_bench("--throughput-rounds 0"), 60);
  ASSERT_EQ(r.code, 0) << r.output;
  const auto j = nlohmann::json::parse(r.output);
  EXPECT_EQ(j["skipped"], "blender not found");
}

TEST(PeerBench, BadOptionsFailWithOneLineNamingThem) {
  E2E_REQUIRE("rt-reference", "bench");
  for (const std::string bad : {"--spp 16,x", "--scenes s1,s9", "--resolution 32", "--spp 64 --ref-spp 64"}) {
    const e2e::Result r = e2e::run(peer_bench(bad), 60);
    EXPECT_NE(r.code, 0) << bad;
    const std::string option = bad.substr(bad.rfind("--"), bad.find(' ', bad.rfind("--")) - bad.rfind("--"));
    EXPECT_NE(r.output.find(option), std::string::npos) << bad << ": " << r.output;
    EXPECT_EQ(r.output.find('\n'), r.output.size() - 1) << bad << ": " << r.output;
  }
  const e2e::Result r = e2e::run(e2e::bin("rt-reference") + " bench --peer mitsuba " + kScene, 60);
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("--peer"), std::string::npos) << r.output;
}

TEST(PeerBench, MatchedScenesAgreeWithCyclesWithinTheirNoise) {
  E2E_REQUIRE("rt-reference", "bench");
  if (e2e::run("sh -c 'command -v blender'", 10).code != 0) GTEST_SKIP() << "blender is not installed (Debian package blender)";
  const e2e::Result r =
      e2e::run(peer_bench("--scenes s1,s2 --resolution 32x32 --spp 4,16 --ref-spp 256 --rounds 1 --throughput-rounds 0"), 240);
  ASSERT_EQ(r.code, 0) << r.output;
  const auto j = nlohmann::json::parse(r.output);
  for (const char* name : {"s1", "s2"}) {
    const auto& s = j["scenes"][name];
    // The converged difference's MSE is the two references' noise plus any real difference; its
    // estimate over ~200 pixels x RGB spreads by ~10%, so 1.5x the predicted noise leaves room
    // for chance and fails once a real difference exceeds ~1.1x the noise (a wrong camera,
    // normal, texture or depth does, by far).
    const double noise = s["object"]["predicted_rel_noise"];
    EXPECT_LT(s["object"]["rel_rmse"].get<double>(), 1.5 * noise) << name << ": " << s.dump();
    // The object's mean: the noise of a mean over N pixels is about noise / sqrt(3 N); 4 of those,
    // plus 0.3% for what does not average out at 32 x 32.
    const double n = s["object"]["pixels"];
    EXPECT_LT(std::abs(s["object"]["mean_ratio"].get<double>()), 4 * noise / std::sqrt(3 * n) + 0.003) << name;
    // The environment seen directly: a wrong rotation of Cycles' equirect is far beyond this.
    EXPECT_LT(s["background"]["rel_rmse"].get<double>(), 1.5 * s["background"]["predicted_rel_noise"].get<double>() + 1e-4)
        << name << ": " << s.dump();
    for (const char* who : {"ours", "cycles"}) EXPECT_GT(s[who]["seconds_to_target"].get<double>(), 0.0) << name << " " << who;
  }
}

}  // namespace
