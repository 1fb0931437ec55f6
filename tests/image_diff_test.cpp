// Image-diff regression tests on the 128^2 scene scenes/small (issue 6):
//  - every realtime mode, rendered headless, against its stored golden with tight FLIP and RMSE bounds;
//  - the path tracer at a fixed spp and seed against its 4096-spp golden through a per-pixel z-test
//    with the golden's variance channel, passing when >= 99.75% of pixels pass (as Mitsuba does).
// Goldens: tests/golden/regenerate.sh (see tests/golden/README.md). A failure writes the test image,
// the golden and the error map to <build>/Testing/image_diff/<case>/ and prints that path.
#include <cmath>
#include <iostream>

#include <gtest/gtest.h>

#include "e2e_util.h"
#include "image.h"
#include "json_reader.h"
#include "metrics.h"

namespace {

using namespace e2e;
using envmap::Image;

const fs::path kScene = kSource / "scenes" / "small" / "scene.json";
const fs::path kGolden = kSource / "tests" / "golden";

// Named channels of an image, in the order asked; empty when one is missing.
Image channels(const Image& img, const std::vector<std::string>& names) {
  std::vector<int> idx;
  for (const auto& n : names) {
    int k = -1;
    for (size_t i = 0; i < img.channel_names.size(); ++i)
      if (img.channel_names[i] == n) k = int(i);
    if (k < 0 && img.channel_names.empty() && idx.size() < size_t(img.channels)) k = int(idx.size());
    if (k < 0) return Image();
    idx.push_back(k);
  }
  Image out(img.width, img.height, int(names.size()));
  for (size_t p = 0; p < size_t(img.width) * img.height; ++p)
    for (size_t c = 0; c < idx.size(); ++c) out.pixels[p * idx.size() + c] = img.pixels[p * img.channels + idx[c]];
  return out;
}

Image rgb(const Image& img) { return channels(img, {"R", "G", "B"}); }

// Keeps the evidence of a failure next to the test log.
fs::path keep_failure(const std::string& name, const fs::path& test, const fs::path& golden, const Image& map) {
  fs::path dir = kBin.parent_path() / "Testing" / "image_diff" / name;
  fs::create_directories(dir);
  fs::copy_file(test, dir / ("test" + test.extension().string()), fs::copy_options::overwrite_existing);
  fs::copy_file(golden, dir / ("golden" + golden.extension().string()), fs::copy_options::overwrite_existing);
  envmap::write_image(dir / "error_map.png", envmap::error_color_map(map));
  return dir;
}

class RealtimeGolden : public ::testing::TestWithParam<std::string> {};

TEST_P(RealtimeGolden, MatchesTheStoredGolden) {
  E2E_REQUIRE("realtime", "render");
  const std::string mode = GetParam();
  const fs::path golden = kGolden / ("realtime_" + mode + ".exr");
  ASSERT_TRUE(fs::exists(golden)) << golden << " is missing: run tests/golden/regenerate.sh";
  fs::path d = scratch();
  const fs::path out = d / ("realtime_" + mode + ".exr");
  e2e::Result r = run(bin("realtime") + " render " + quote(kScene.string()) + " --mode " + mode + " --out " + quote(out.string()));
  ASSERT_EQ(r.code, 0) << r.output;
  Image g = rgb(envmap::read_image(golden)), t = rgb(envmap::read_image(out));
  ASSERT_FALSE(g.empty());
  ASSERT_FALSE(t.empty());
  ASSERT_EQ(t.width, g.width);
  ASSERT_EQ(t.height, g.height);
  Image map = envmap::flip_hdr(g, t, envmap::flip_exposure_range(g));
  const double flip = envmap::summarize(map).mean, rmse = envmap::rmse(g, t);
  // Same renderer, same scene: only rasteriser or driver rounding may differ. Measured on this scene,
  // an image 1% brighter gives mean FLIP 0.020 and RMSE 0.0030, 0.3% brighter 0.0085 and 0.0009:
  // the bounds catch any change larger than about 0.1%.
  const bool ok = flip <= 0.002 && rmse <= 0.001;
  EXPECT_TRUE(ok) << "mode " << mode << ": mean HDR-FLIP " << flip << " (bound 0.002), RMSE " << rmse
                  << " (bound 0.001); images kept in " << keep_failure("realtime_" + mode, out, golden, map);
}

INSTANTIATE_TEST_SUITE_P(Modes, RealtimeGolden, ::testing::Values("local", "seed", "ibl", "ibl-noao", "ibl-sampled"),
                         [](const auto& info) {
                           std::string n = info.param;
                           for (char& c : n)
                             if (c == '-') c = '_';
                           return n;
                         });

// Fraction of pixels whose R, G and B all pass a two-sided z-test of test - golden against the
// expected spread: the golden's variance of the mean scaled to the test's spp, plus the golden's
// own. Per channel the bound is z = 3.59 (two-sided p = 3.3e-4, so a pixel's three channels
// together reject a correct pixel with p ~ 1e-3, well below the 0.25% of pixels allowed to fail).
double z_test_pass_fraction(const Image& golden_rgb, const Image& golden_var, const Image& test_rgb, double spp_ratio,
                            Image* z_map) {
  size_t pass = 0, n = size_t(golden_rgb.width) * golden_rgb.height;
  if (z_map) *z_map = Image(golden_rgb.width, golden_rgb.height, 1);
  for (size_t p = 0; p < n; ++p) {
    double zmax = 0;
    for (int c = 0; c < 3; ++c) {
      double var = golden_var.pixels[3 * p + c] * (1.0 + spp_ratio) + 1e-12;
      zmax = std::max(zmax, std::abs(test_rgb.pixels[3 * p + c] - golden_rgb.pixels[3 * p + c]) / std::sqrt(var));
    }
    pass += zmax <= 3.59;
    if (z_map) z_map->pixels[p] = float(std::min(1.0, zmax / 7.18));  // 0.5 at the bound
  }
  return double(pass) / double(n);
}

struct Reference {
  fs::path file;
  Image rgb;
};

class ReferenceGolden : public ::testing::Test {
 protected:
  static constexpr int kTestSpp = 64;
  void load(Image& g_rgb, Image& g_var, double& spp_ratio) {
    const fs::path golden = kGolden / "reference.exr";
    ASSERT_TRUE(fs::exists(golden)) << golden << " is missing: run tests/golden/regenerate.sh";
    Image g = envmap::read_image(golden);
    g_rgb = rgb(g);
    g_var = channels(g, {"variance.R", "variance.G", "variance.B"});
    ASSERT_FALSE(g_var.empty()) << golden << " has no variance.R/G/B channels";
    const double golden_spp = envmap::read_json_file(kGolden / "reference.json").at("spp").get<double>();
    spp_ratio = golden_spp / kTestSpp;
  }
  Reference render(const fs::path& dir) {
    Reference r{dir / "reference.exr", {}};
    e2e::Result run_result = run(bin("rt-reference") + " render " + quote(kScene.string()) + " --spp " + std::to_string(kTestSpp) +
                                 " --seed 3 --out " + quote(r.file.string()));
    EXPECT_EQ(run_result.code, 0) << run_result.output;
    if (run_result.code == 0) r.rgb = rgb(envmap::read_image(r.file));
    return r;
  }
};

TEST_F(ReferenceGolden, PassesTheZTestAgainstTheHighSppGolden) {
  E2E_REQUIRE("rt-reference", "render");
  Image g_rgb, g_var;
  double spp_ratio = 0;
  ASSERT_NO_FATAL_FAILURE(load(g_rgb, g_var, spp_ratio));
  fs::path d = scratch();
  Reference t = render(d);
  ASSERT_FALSE(t.rgb.empty());
  ASSERT_EQ(t.rgb.width, g_rgb.width);
  Image z;
  double fraction = z_test_pass_fraction(g_rgb, g_var, t.rgb, spp_ratio, &z);
  std::cout << "z-test: " << 100 * fraction << "% of pixels pass\n";
  EXPECT_GE(fraction, 0.9975) << "z-test: " << 100 * fraction << "% of pixels pass (need 99.75%); images kept in "
                              << keep_failure("reference", t.file, kGolden / "reference.exr", z);

  // The test has power: the same render with its radiance 20% too high (a wrong light intensity or
  // a lost normalisation) must fail it.
  for (float& v : t.rgb.pixels) v *= 1.2f;
  EXPECT_LT(z_test_pass_fraction(g_rgb, g_var, t.rgb, spp_ratio, nullptr), 0.9975) << "a 20% error passed the z-test";
}

}  // namespace
