// `rt-reference compare` end to end: figures, masks, thresholds and idiff's exit codes.
#include <fstream>

#include <gtest/gtest.h>

#include "e2e_util.h"
#include "image.h"
#include "json_reader.h"

namespace {

using namespace e2e;
using envmap::Image;

// A render-like EXR: R G B plus depth.Z, the object (depth 1) in the left half.
Image render_like(int w, int h, float value) {
  Image img(w, h, 4);
  img.channel_names = {"R", "G", "B", "depth.Z"};
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      for (int c = 0; c < 3; ++c) img.at(x, y, c) = value * (0.5f + 0.5f * float(x + y) / float(w + h));
      img.at(x, y, 3) = x < w / 2 ? 1.0f : 0.0f;
    }
  return img;
}

std::string compare(const fs::path& a, const fs::path& b, const std::string& extra = "") {
  return bin("rt-reference") + " compare " + quote(a.string()) + " " + quote(b.string()) + " " + extra;
}

TEST(Compare, IdenticalImagesAreOkWithZeroError) {
  E2E_REQUIRE("rt-reference", "compare");
  fs::path d = scratch();
  envmap::write_image(d / "a.exr", render_like(32, 32, 0.5f));
  e2e::Result r = run(compare(d / "a.exr", d / "a.exr", "--json " + quote((d / "r.json").string()) + " --map " +
                                                    quote((d / "map.png").string()) + " --fail-flip 0"));
  ASSERT_EQ(r.code, 0) << r.output;
  auto j = envmap::read_json_file(d / "r.json");
  EXPECT_EQ(j["flip"]["max"].get<double>(), 0.0);
  EXPECT_EQ(j["rmse"].get<double>(), 0.0);
  EXPECT_TRUE(j["psnr_db"].is_null());
  EXPECT_NEAR(j["ssim"].get<double>(), 1.0, 1e-6);
  EXPECT_EQ(envmap::read_image(d / "map.png").width, 32);
}

TEST(Compare, ThresholdsGiveWarnAndFailExitCodes) {
  E2E_REQUIRE("rt-reference", "compare");
  fs::path d = scratch();
  envmap::write_image(d / "a.exr", render_like(32, 32, 0.5f));
  envmap::write_image(d / "b.exr", render_like(32, 32, 0.8f));
  e2e::Result ok = run(compare(d / "a.exr", d / "b.exr"));
  ASSERT_EQ(ok.code, 0) << ok.output;
  EXPECT_EQ(run(compare(d / "a.exr", d / "b.exr", "--warn-flip 0.001")).code, 1);
  EXPECT_EQ(run(compare(d / "a.exr", d / "b.exr", "--warn-flip 0.001 --fail-flip 0.002")).code, 2);
  EXPECT_EQ(run(compare(d / "a.exr", d / "b.exr", "--fail-flip 0.99")).code, 0);
}

TEST(Compare, MaskCountsOnlyTheObject) {
  E2E_REQUIRE("rt-reference", "compare");
  fs::path d = scratch();
  Image a = render_like(32, 32, 0.5f), b = a;
  for (int y = 0; y < 32; ++y)
    for (int x = 16; x < 32; ++x) b.at(x, y, 0) = 5.0f;  // error only in the background half
  envmap::write_image(d / "a.exr", a);
  envmap::write_image(d / "b.exr", b);
  e2e::Result r = run(compare(d / "a.exr", d / "b.exr", "--mask --json " + quote((d / "m.json").string())));
  ASSERT_EQ(r.code, 0) << r.output;
  auto m = envmap::read_json_file(d / "m.json");
  EXPECT_EQ(m["pixels"].get<int>(), 16 * 32);
  // The object's pixels are identical; the FLIP filters may carry a little error across the
  // border, but RMSE is per pixel and must be exactly 0.
  EXPECT_EQ(m["rmse"].get<double>(), 0.0);
  ASSERT_EQ(run(compare(d / "a.exr", d / "b.exr", "--json " + quote((d / "u.json").string()))).code, 0);
  auto u = envmap::read_json_file(d / "u.json");
  EXPECT_GT(u["rmse"].get<double>(), 1.0);
  EXPECT_GT(u["flip"]["mean"].get<double>(), m["flip"]["mean"].get<double>());
}

// --mask-from: the object is another image's depth.Z > 0 (a reference inside an enclosure sees a
// surface everywhere): here REF has depth everywhere, the mask image only in the left half.
TEST(Compare, MaskFromAnotherImage) {
  E2E_REQUIRE("rt-reference", "compare");
  fs::path d = scratch();
  Image a = render_like(32, 32, 0.5f), b = a, m = a;
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x) {
      a.at(x, y, 3) = 1.0f;
      if (x >= 16) b.at(x, y, 0) = 5.0f;
    }
  envmap::write_image(d / "a.exr", a);
  envmap::write_image(d / "b.exr", b);
  envmap::write_image(d / "m.exr", m);
  e2e::Result r = run(compare(d / "a.exr", d / "b.exr", "--mask-from " + quote((d / "m.exr").string()) + " --json " +
                                                    quote((d / "j.json").string())));
  ASSERT_EQ(r.code, 0) << r.output;
  auto j = envmap::read_json_file(d / "j.json");
  EXPECT_EQ(j["pixels"].get<int>(), 16 * 32);
  EXPECT_EQ(j["rmse"].get<double>(), 0.0);
  // REF's own mask is every pixel, so --mask sees the error.
  ASSERT_EQ(run(compare(d / "a.exr", d / "b.exr", "--mask --json " + quote((d / "k.json").string()))).code, 0);
  EXPECT_GT(envmap::read_json_file(d / "k.json")["rmse"].get<double>(), 1.0);
  // Both options, or a mask image of another size: one line, non-zero.
  e2e::Result both = run(compare(d / "a.exr", d / "b.exr", "--mask --mask-from " + quote((d / "m.exr").string())));
  EXPECT_NE(both.code, 0);
  envmap::write_image(d / "small.exr", render_like(16, 16, 0.5f));
  e2e::Result size = run(compare(d / "a.exr", d / "b.exr", "--mask-from " + quote((d / "small.exr").string())));
  EXPECT_EQ(size.code, 3) << size.output;
}

// The object's pixels are equal, the background is not: with --object-only no figure sees the
// background (FLIP's filters reach across the outline otherwise); without a mask it is refused.
TEST(Compare, ObjectOnlyKeepsTheBackgroundOutOfTheFigures) {
  E2E_REQUIRE("rt-reference", "compare");
  fs::path d = scratch();
  Image a = render_like(32, 32, 0.5f), b = a, m = a;
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x)
      if (x >= 16) b.at(x, y, 0) = 5.0f;  // m's depth marks x < 16 (render_like's object)
  envmap::write_image(d / "a.exr", a);
  envmap::write_image(d / "b.exr", b);
  envmap::write_image(d / "m.exr", m);
  const std::string mask = " --mask-from " + quote((d / "m.exr").string());
  ASSERT_EQ(run(compare(d / "a.exr", d / "b.exr", mask + " --json " + quote((d / "bleed.json").string()))).code, 0);
  ASSERT_EQ(run(compare(d / "a.exr", d / "b.exr", mask + " --object-only --json " + quote((d / "own.json").string()))).code, 0);
  const auto bleed = envmap::read_json_file(d / "bleed.json"), own = envmap::read_json_file(d / "own.json");
  EXPECT_EQ(bleed["rmse"].get<double>(), 0.0);
  EXPECT_GT(bleed["flip"]["mean"].get<double>(), 0.01);  // the background's step, seen through the filter
  EXPECT_EQ(own["flip"]["mean"].get<double>(), 0.0);
  EXPECT_EQ(own["pixels"].get<int>(), 16 * 32);
  e2e::Result no_mask = run(compare(d / "a.exr", d / "b.exr", "--object-only"));
  EXPECT_NE(no_mask.code, 0);
  EXPECT_NE(no_mask.output.find("--object-only"), std::string::npos) << no_mask.output;
}

TEST(Compare, SizeAndChannelMismatchesExit3) {
  E2E_REQUIRE("rt-reference", "compare");
  fs::path d = scratch();
  envmap::write_image(d / "a.exr", render_like(32, 32, 0.5f));
  envmap::write_image(d / "small.exr", render_like(32, 16, 0.5f));
  envmap::write_image(d / "grey.png", Image(32, 32, 1, 0.5f));
  envmap::write_image(d / "rgb.png", Image(32, 32, 3, 0.5f));
  e2e::Result size = run(compare(d / "a.exr", d / "small.exr"));
  EXPECT_EQ(size.code, 3) << size.output;
  EXPECT_NE(size.output.find("small.exr"), std::string::npos) << size.output;
  e2e::Result grey = run(compare(d / "rgb.png", d / "grey.png"));
  EXPECT_EQ(grey.code, 3) << grey.output;
  EXPECT_NE(grey.output.find("channel"), std::string::npos) << grey.output;
}

TEST(Compare, FileProblemsExit4WithOneLine) {
  E2E_REQUIRE("rt-reference", "compare");
  fs::path d = scratch();
  envmap::write_image(d / "a.exr", render_like(32, 32, 0.5f));
  std::ofstream(d / "junk.exr") << "not an image";
  envmap::write_image(d / "rgb.png", Image(32, 32, 3, 0.5f));
  for (const fs::path& bad : {d / "missing.exr", d / "junk.exr"}) {
    e2e::Result r = run(compare(d / "a.exr", bad));
    EXPECT_EQ(r.code, 4) << r.output;
    EXPECT_NE(r.output.find(bad.filename().string()), std::string::npos) << r.output;
    EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << r.output;
  }
  // --mask needs the reference's depth.Z.
  e2e::Result m = run(compare(d / "rgb.png", d / "rgb.png", "--mask"));
  EXPECT_EQ(m.code, 4) << m.output;
  EXPECT_NE(m.output.find("depth.Z"), std::string::npos) << m.output;
}

TEST(Compare, NeverOverwritesAnInput) {
  E2E_REQUIRE("rt-reference", "compare");
  fs::path d = scratch();
  envmap::write_image(d / "a.png", Image(8, 8, 3, 0.5f));
  e2e::Result r = run(compare(d / "a.png", d / "a.png", "--map " + quote((d / "a.png").string())));
  EXPECT_NE(r.code, 0) << r.output;
  EXPECT_EQ(envmap::read_image(d / "a.png").width, 8);
}

}  // namespace
