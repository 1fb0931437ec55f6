#include "image.h"

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>

#include <gtest/gtest.h>

#include "color.h"
#include "error.h"

namespace fs = std::filesystem;

namespace envmap {
namespace {

fs::path temp_dir() {
  fs::path d = fs::temp_directory_path() / ("envmap_image_test_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

TEST(Image, ExrFloatRoundTripIsExact) {
  Image img(17, 9, 3);
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> uni(-2.0f, 100.0f);
  for (float& v : img.pixels) v = uni(rng);
  fs::path p = temp_dir() / "round.exr";
  write_image(p, img);
  Image back = read_image(p);
  ASSERT_EQ(back.width, 17);
  ASSERT_EQ(back.height, 9);
  ASSERT_EQ(back.channels, 3);
  EXPECT_EQ(back.pixels, img.pixels);
}

TEST(Image, ExrKeepsChannelNames) {
  Image img(4, 4, 4);
  img.channel_names = {"R", "G", "B", "depth.Z"};
  for (size_t i = 0; i < img.pixels.size(); ++i) img.pixels[i] = float(i);
  fs::path p = temp_dir() / "named.exr";
  write_image(p, img);
  Image back = read_image(p);
  EXPECT_EQ(back.channel_names, img.channel_names);
  EXPECT_EQ(back.pixels, img.pixels);
}

TEST(Image, PngStoresSrgbAndReadsLinear) {
  // Every 8-bit code value survives linear -> sRGB PNG -> linear.
  Image img(256, 1, 3);
  for (int x = 0; x < 256; ++x) img.set_rgb(x, 0, glm::vec3(srgb_to_linear(x / 255.0f)));
  fs::path p = temp_dir() / "ramp.png";
  write_image(p, img);
  Image back = read_image(p);
  for (int x = 0; x < 256; ++x) EXPECT_NEAR(back.at(x, 0, 0), img.at(x, 0, 0), 1e-6f) << x;
  // And the file itself holds sRGB codes: linear 0.5 is stored near code 188.
  Image mid(1, 1, 3, 0.5f);
  write_image(p, mid);
  Image raw = read_image(p, {false, 0});
  EXPECT_NEAR(raw.at(0, 0, 0) * 255.0f, 188.0f, 0.5f);
}

TEST(Image, GreyAlphaBecomesGreyRgb) {
  // A grey + alpha file read as RGB: every colour channel is the grey, never the alpha.
  Image ga(2, 1, 2);
  ga.at(0, 0, 0) = 0.25f; ga.at(0, 0, 1) = 1.0f;
  ga.at(1, 0, 0) = 0.75f; ga.at(1, 0, 1) = 0.0f;
  fs::path p = temp_dir() / "grey_alpha.exr";
  write_image(p, ga);
  Image rgb = read_image(p, {true, 3});
  for (int x = 0; x < 2; ++x)
    for (int c = 0; c < 3; ++c) EXPECT_FLOAT_EQ(rgb.at(x, 0, c), ga.at(x, 0, 0)) << x << " " << c;
  Image rgba = read_image(p, {true, 4});
  EXPECT_FLOAT_EQ(rgba.at(1, 0, 3), 0.0f);
}

TEST(Image, SrgbTransferIsInverse) {
  for (int i = 0; i <= 1000; ++i) {
    float v = i / 1000.0f;
    EXPECT_NEAR(linear_to_srgb(srgb_to_linear(v)), v, 1e-5f);
  }
  EXPECT_NEAR(srgb_to_linear(1.0f), 1.0f, 1e-7f);
  EXPECT_NEAR(srgb_to_linear(0.04045f), 0.04045f / 12.92f, 1e-7f);
}

TEST(Image, WriteIsAtomicAndLeavesNoTemporaries) {
  fs::path d = temp_dir() / "atomic";
  fs::create_directories(d);
  write_image(d / "a.exr", Image(8, 8, 3, 1.0f));
  int files = 0;
  for (auto& e : fs::directory_iterator(d)) {
    (void)e;
    ++files;
  }
  EXPECT_EQ(files, 1);
}

TEST(Image, ErrorsNameTheFile) {
  fs::path d = temp_dir();
  auto expect_error = [](const fs::path& p, const std::string& part) {
    try {
      read_image(p);
      ADD_FAILURE() << "no error for " << p;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(p.string()), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    }
  };
  expect_error(d / "missing.png", "no such file");
  std::ofstream(d / "empty.png").close();
  expect_error(d / "empty.png", "empty file");
  std::ofstream(d / "text.png") << "this is not a png\n";
  expect_error(d / "text.png", "cannot open image");
  expect_error(d, "is a directory");
  EXPECT_THROW(write_image(d / "no_such_dir" / "x.exr", Image(2, 2, 3)), Error);
  EXPECT_THROW(write_image(d / "x.tga", Image(2, 2, 3)), Error);
}

TEST(Image, BilinearInterpolatesBetweenCentres) {
  Image img(2, 1, 3);
  img.set_rgb(0, 0, glm::vec3(0.0f));
  img.set_rgb(1, 0, glm::vec3(1.0f));
  EXPECT_FLOAT_EQ(img.bilinear_rgb(0.5f, 0.5f).x, 0.0f);
  EXPECT_FLOAT_EQ(img.bilinear_rgb(1.0f, 0.5f).x, 0.5f);
  EXPECT_FLOAT_EQ(img.bilinear_rgb(1.5f, 0.5f).x, 1.0f);
  EXPECT_FLOAT_EQ(img.bilinear_rgb(5.0f, 0.5f).x, 1.0f);  // clamped
  EXPECT_TRUE(std::isfinite(img.bilinear_rgb(NAN, 0.5f).x));  // never an out-of-bounds read
}

}  // namespace
}  // namespace envmap
