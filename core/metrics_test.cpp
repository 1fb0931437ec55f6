// RMSE, relative RMSE, PSNR, SSIM and the error summary on cases with known answers.
#include "metrics.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "color.h"

namespace envmap {
namespace {

Image noise_image(int w, int h, unsigned seed) {
  Image img(w, h, 3);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> uni(0.0f, 1.0f);
  for (float& v : img.pixels) v = uni(rng);
  return img;
}

TEST(Metrics, IdenticalImagesHaveNoError) {
  Image a = noise_image(40, 30, 1);
  EXPECT_EQ(mse(a, a), 0.0);
  EXPECT_EQ(rmse(a, a), 0.0);
  EXPECT_EQ(relative_rmse(a, a), 0.0);
  EXPECT_TRUE(std::isinf(psnr(mse(a, a))));
  ErrorSummary s = summarize(ssim_map(a, a));
  EXPECT_NEAR(s.min, 1.0, 1e-5);
  EXPECT_NEAR(s.max, 1.0, 1e-5);
}

TEST(Metrics, ConstantOffsetGivesKnownRmseAndPsnr) {
  // Every channel off by 0.1: MSE = 0.01, RMSE = 0.1, PSNR = 10 log10(1 / 0.01) = 20 dB.
  Image a(20, 10, 3, 0.5f), b(20, 10, 3, 0.6f);
  EXPECT_NEAR(mse(a, b), 0.01, 1e-7);
  EXPECT_NEAR(rmse(a, b), 0.1, 1e-6);
  EXPECT_NEAR(psnr(mse(a, b)), 20.0, 1e-4);
  // Relative: (0.1)^2 / (0.5^2 + 0.01) per channel.
  EXPECT_NEAR(relative_rmse(a, b), std::sqrt(0.01 / 0.26), 1e-6);
}

TEST(Metrics, PsnrOfAKnownMse) {
  EXPECT_NEAR(psnr(1e-4), 40.0, 1e-9);
  EXPECT_NEAR(psnr(0.25, 2.0), 10 * std::log10(16.0), 1e-9);
}

TEST(Metrics, MaskLimitsTheStatistics) {
  Image a(4, 1, 3, 0.0f), b = a;
  b.set_rgb(0, 0, glm::vec3(1.0f));  // the only error is outside the mask
  b.set_rgb(2, 0, glm::vec3(0.5f));
  Mask mask = {0, 1, 1, 1};
  // Masked: 3 pixels, one off by 0.5 in 3 channels: MSE = 0.25 / 3.
  EXPECT_NEAR(mse(a, b, mask), 0.25 / 3, 1e-7);
  EXPECT_NEAR(mse(a, b), (1.0 + 0.25) / 4, 1e-7);
  EXPECT_THROW(mse(a, b, Mask(3, 1)), std::invalid_argument);
}

TEST(Metrics, SsimDropsWithNoiseAndWithLostContrast) {
  Image a = noise_image(64, 64, 2);
  double previous = 1.0;
  for (float sigma : {0.02f, 0.1f, 0.3f}) {
    Image b = a;
    std::mt19937 rng(3);
    std::normal_distribution<float> n(0.0f, sigma);
    for (float& v : b.pixels) v = std::clamp(v + n(rng), 0.0f, 1.0f);
    double m = summarize(ssim_map(a, b)).mean;
    EXPECT_LT(m, previous) << sigma;
    previous = m;
  }
  // A flat image of the mean has no structure in common with the noise: SSIM near 0.
  Image grey(64, 64, 3, 0.5f);
  EXPECT_LT(std::abs(summarize(ssim_map(a, grey)).mean), 0.05);
}

TEST(Metrics, SsimOfAFlatPairFollowsTheLuminanceTerm) {
  // Flat images have no variance: SSIM = (2 mx my + C1) / (mx^2 + my^2 + C1) on sRGB-encoded luminance.
  Image a(16, 16, 3, 0.2f), b(16, 16, 3, 0.4f);
  double x = linear_to_srgb(0.2f), y = linear_to_srgb(0.4f), c1 = 1e-4;
  double expected = (2 * x * y + c1) / (x * x + y * y + c1);
  EXPECT_NEAR(summarize(ssim_map(a, b)).mean, expected, 1e-4);
}

TEST(Metrics, SummaryQuantiles) {
  Image m(5, 1, 1);
  m.pixels = {4, 1, 3, 5, 2};
  ErrorSummary s = summarize(m);
  EXPECT_EQ(s.pixels, 5u);
  EXPECT_DOUBLE_EQ(s.mean, 3.0);
  EXPECT_DOUBLE_EQ(s.median, 3.0);
  EXPECT_DOUBLE_EQ(s.q1, 2.0);
  EXPECT_DOUBLE_EQ(s.q3, 4.0);
  EXPECT_DOUBLE_EQ(s.min, 1.0);
  EXPECT_DOUBLE_EQ(s.max, 5.0);
  EXPECT_EQ(summarize(m, Mask(5, 0)).pixels, 0u);
}

TEST(Metrics, ColourMapRunsFromBlackToBright) {
  Image m(3, 1, 1);
  m.pixels = {0.0f, 0.5f, 1.0f};
  Image c = error_color_map(m);
  EXPECT_EQ(c.rgb(0, 0), glm::vec3(0.0f));
  EXPECT_LT(luminance(c.rgb(0, 0)), luminance(c.rgb(1, 0)));
  EXPECT_LT(luminance(c.rgb(1, 0)), luminance(c.rgb(2, 0)));
}

TEST(Metrics, MismatchedImagesAreRejected) {
  Image a(4, 4, 3), b(4, 5, 3), c(4, 4, 1);
  EXPECT_THROW(mse(a, b), std::invalid_argument);
  EXPECT_THROW(flip_ldr(a, c), std::invalid_argument);
  EXPECT_THROW(ssim_map(a, b), std::invalid_argument);
}

}  // namespace
}  // namespace envmap
