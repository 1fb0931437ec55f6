// FLIP on cases whose answer is known, and pinned to values derived by hand from the papers.
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "metrics.h"

namespace envmap {
namespace {

Image flat(int w, int h, float r, float g, float b) {
  Image img(w, h, 3);
  for (size_t i = 0; i < img.pixels.size(); i += 3) {
    img.pixels[i] = r;
    img.pixels[i + 1] = g;
    img.pixels[i + 2] = b;
  }
  return img;
}

// A test picture with structure at several scales: colour blocks and a soft gradient.
Image blocks(int w, int h, unsigned seed) {
  Image img(w, h, 3);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> uni(0.0f, 1.0f);
  const int cell = 16;
  std::vector<float> colours(size_t((w / cell + 1) * (h / cell + 1) * 3));
  for (float& c : colours) c = uni(rng);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c)
        img.at(x, y, c) = 0.8f * colours[size_t(((y / cell) * (w / cell + 1) + x / cell) * 3 + c)] + 0.2f * float(x) / w;
  return img;
}

// Textbook CIELAB of a linear sRGB colour (D65 white = XYZ of RGB white), written out here
// independently of metrics.cpp.
struct Lab {
  double L, a, b;
};
Lab lab_of(double r, double g, double b) {
  double X = 0.4124564 * r + 0.3575761 * g + 0.1804375 * b;
  double Y = 0.2126729 * r + 0.7151522 * g + 0.0721750 * b;
  double Z = 0.0193339 * r + 0.1191920 * g + 0.9503041 * b;
  double Xn = 0.4124564 + 0.3575761 + 0.1804375, Yn = 0.2126729 + 0.7151522 + 0.0721750,
         Zn = 0.0193339 + 0.1191920 + 0.9503041;
  auto f = [](double t) { return t > std::pow(6.0 / 29, 3) ? std::cbrt(t) : t * 841.0 / 108.0 + 4.0 / 29; };
  double fx = f(X / Xn), fy = f(Y / Yn), fz = f(Z / Zn);
  return {116 * fy - 16, 500 * (fx - fy), 200 * (fy - fz)};
}
// HyAB distance of the Hunt-adjusted colours (a, b scaled by L/100).
double hyab_hunt(Lab p, Lab q) {
  return std::abs(p.L - q.L) + std::hypot(p.L / 100 * p.a - q.L / 100 * q.a, p.L / 100 * p.b - q.L / 100 * q.b);
}
// LDR-FLIP of two flat images, derived by hand: a flat image is unchanged by the CSF filters (they
// sum to 1 and borders are clamped) and gives zero edge and point responses (the feature kernels
// sum to 0), so the feature term is 0 and FLIP = the colour term: HyAB^0.7 mapped to [0, 1] with
// cmax = HyAB(green, blue)^0.7, the lower 40% of [0, cmax] onto [0, 0.95], the rest onto [0.95, 1].
double flat_flip(Lab p, Lab q) {
  double cmax = std::pow(hyab_hunt(lab_of(0, 1, 0), lab_of(0, 0, 1)), 0.7);
  double e = std::pow(hyab_hunt(p, q), 0.7);
  return e < 0.4 * cmax ? 0.95 / (0.4 * cmax) * e : 0.95 + (e - 0.4 * cmax) / (0.6 * cmax) * 0.05;
}

TEST(Flip, IdenticalImagesGiveZero) {
  Image a = blocks(96, 80, 1);
  ErrorSummary s = summarize(flip_ldr(a, a));
  EXPECT_EQ(s.max, 0.0);
  ExposureRange r = flip_exposure_range(a);
  EXPECT_EQ(summarize(flip_hdr(a, a, r)).max, 0.0);
}

TEST(Flip, BlackAgainstWhiteMatchesTheHandDerivation) {
  // Black L* = 0, white L* = 100, no chroma: HyAB = 100, 100^0.7 = 25.1 > 0.4 cmax (cmax = 41.3),
  // so FLIP = 0.95 + (25.1 - 16.5) / 24.8 * 0.05 = 0.967 at every pixel.
  double expected = flat_flip(lab_of(0, 0, 0), lab_of(1, 1, 1));
  EXPECT_NEAR(expected, 0.967, 0.001);
  ErrorSummary s = summarize(flip_ldr(flat(48, 48, 0, 0, 0), flat(48, 48, 1, 1, 1)));
  EXPECT_NEAR(s.min, expected, 1e-4);
  EXPECT_NEAR(s.max, expected, 1e-4);
}

TEST(Flip, GreenAgainstBlueIsTheMaximum) {
  // The mapping is built so that the green-blue pair is exactly cmax: FLIP = 1.
  ErrorSummary s = summarize(flip_ldr(flat(48, 48, 0, 1, 0), flat(48, 48, 0, 0, 1)));
  EXPECT_NEAR(s.min, 1.0, 1e-4);
  EXPECT_LE(s.max, 1.0);
}

TEST(Flip, SmallGreyStepIsInTheLinearPartOfTheMapping) {
  // Linear 0.2 vs 0.25: L* 51.8 vs 57.1, HyAB 5.24, ^0.7 = 3.19 < 16.5: FLIP = 0.95 / 16.5 * 3.19 = 0.184.
  double expected = flat_flip(lab_of(0.2, 0.2, 0.2), lab_of(0.25, 0.25, 0.25));
  EXPECT_NEAR(expected, 0.184, 0.002);
  ErrorSummary s = summarize(flip_ldr(flat(48, 48, 0.2f, 0.2f, 0.2f), flat(48, 48, 0.25f, 0.25f, 0.25f)));
  EXPECT_NEAR(s.mean, expected, 1e-4);
  EXPECT_NEAR(s.max - s.min, 0.0, 1e-5);
}

TEST(Flip, ChromaticPairMatchesTheHandDerivation) {
  // A pure chroma difference: the Hunt-scaled a*b* distance dominates.
  Lab p = lab_of(0.5, 0.1, 0.1), q = lab_of(0.1, 0.1, 0.5);
  double expected = flat_flip(p, q);
  ErrorSummary s = summarize(flip_ldr(flat(48, 48, 0.5f, 0.1f, 0.1f), flat(48, 48, 0.1f, 0.1f, 0.5f)));
  EXPECT_NEAR(s.mean, expected, 1e-4);
}

TEST(Flip, InvertedImageGivesAHighError) {
  Image a = blocks(128, 128, 2), inv = a;
  for (float& v : inv.pixels) v = 1.0f - v;
  ErrorSummary s = summarize(flip_ldr(a, inv));
  // Inversion changes almost every pixel by a large colour step; a small grey step (0.2 vs 0.25)
  // already scores 0.18, so an inversion must score far above it.
  EXPECT_GT(s.mean, 0.5);
  EXPECT_GT(s.median, 0.5);
}

TEST(Flip, BlurErrorIsConcentratedAtEdges) {
  // A white square on grey, and the same blurred by a 5x5 box: far from the square's edges both
  // images are flat and equal, so the error there is 0; it peaks near the edges.
  const int n = 128, lo = 40, hi = 88;
  Image sharp = flat(n, n, 0.1f, 0.1f, 0.1f);
  for (int y = lo; y < hi; ++y)
    for (int x = lo; x < hi; ++x) sharp.set_rgb(x, y, glm::vec3(0.9f));
  Image blurred = sharp;
  for (int y = 2; y < n - 2; ++y)
    for (int x = 2; x < n - 2; ++x) {
      glm::vec3 s(0.0f);
      bool uniform = true;
      for (int dy = -2; dy <= 2; ++dy)
        for (int dx = -2; dx <= 2; ++dx) {
          s += sharp.rgb(x + dx, y + dy);
          uniform = uniform && sharp.rgb(x + dx, y + dy) == sharp.rgb(x, y);
        }
      // Flat windows keep their exact value (a float average of 25 equal values may round).
      if (!uniform) blurred.set_rgb(x, y, s / 25.0f);
    }
  Image map = flip_ldr(sharp, blurred);
  auto edge_distance = [&](int x, int y) {
    int dx = std::max({lo - x, x - (hi - 1), 0}), dy = std::max({lo - y, y - (hi - 1), 0});
    int outside = std::max(dx, dy);
    int inside = std::min({x - lo, hi - 1 - x, y - lo, hi - 1 - y});
    return outside > 0 ? outside : inside;
  };
  double near_sum = 0, far_max = 0;
  int near_count = 0;
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      float v = map.at(x, y);
      int d = edge_distance(x, y);
      if (d <= 2) {
        near_sum += v;
        ++near_count;
      }
      // Beyond blur radius + CSF radius (10 px at 67 ppd) + feature radius (9 px) nothing differs.
      if (d >= 22) far_max = std::max(far_max, double(v));
    }
  EXPECT_GT(near_sum / near_count, 0.1);
  EXPECT_LT(far_max, 1e-6);
}

TEST(Flip, NoiseRaisesTheErrorMonotonically) {
  Image base = flat(128, 128, 0.3f, 0.3f, 0.3f);
  double previous = 0;
  for (float sigma : {0.01f, 0.03f, 0.1f, 0.3f}) {
    Image noisy = base;
    std::mt19937 rng(7);
    std::normal_distribution<float> noise(0.0f, sigma);
    for (float& v : noisy.pixels) v = std::clamp(v + noise(rng), 0.0f, 1.0f);
    double mean = summarize(flip_ldr(base, noisy)).mean;
    EXPECT_GT(mean, previous) << "sigma " << sigma;
    previous = mean;
  }
}

TEST(Flip, ExposureRangeFollowsThePaper) {
  // Luminance 1 everywhere but one pixel of 16: start maps 16 to 0.85, stop maps the median (1)
  // to 0.85, so stop - start = log2(16) = 4 exposures.
  Image img = flat(16, 16, 1, 1, 1);
  img.set_rgb(3, 3, glm::vec3(16.0f));
  ExposureRange r = flip_exposure_range(img);
  EXPECT_NEAR(r.stop - r.start, 4.0, 1e-6);
  EXPECT_EQ(r.count, 4);
  EXPECT_NEAR(flip_tone_map(float(std::exp2(r.stop))), 0.85, 1e-4);
}

TEST(Flip, HdrOfFlatImagesIsLdrFlipOfTheToneMappedColours) {
  // Flat luminance 1 against 2: the range collapses to one exposure c with t(2^c) = 0.85 (counted
  // twice, count = 2); the test pixel tone maps to t(2^(c+1)). Both tone-mapped values are flat
  // linear greys, so the LDR hand derivation applies.
  ExposureRange r = flip_exposure_range(flat(32, 32, 1, 1, 1));
  EXPECT_EQ(r.count, 2);
  EXPECT_NEAR(r.start, r.stop, 1e-9);
  double a = flip_tone_map(float(std::exp2(r.start))), b = flip_tone_map(float(std::exp2(r.start + 1)));
  EXPECT_NEAR(a, 0.85, 1e-4);
  double expected = flat_flip(lab_of(a, a, a), lab_of(b, b, b));
  ErrorSummary s = summarize(flip_hdr(flat(32, 32, 1, 1, 1), flat(32, 32, 2, 2, 2), r));
  EXPECT_NEAR(s.mean, expected, 1e-4);
}

TEST(Flip, HdrSeesErrorsInBrightRegionsThatLdrClampsAway) {
  // Radiance 4 against 8 are both white after LDR clamping, but not after exposure-bracketed tone mapping.
  Image a = flat(32, 32, 4, 4, 4), b = flat(32, 32, 8, 8, 8);
  EXPECT_EQ(summarize(flip_ldr(a, b)).max, 0.0);
  EXPECT_GT(summarize(flip_hdr(a, b, flip_exposure_range(a))).mean, 0.1);
}

TEST(Flip, ToneMapIsTheAcesFit) {
  // 0.6 x = 1: (2.51 + 0.03) / (2.43 + 0.59 + 0.14) = 0.8038.
  EXPECT_NEAR(flip_tone_map(1.0f / 0.6f), 2.54 / 3.16, 1e-5);
  EXPECT_EQ(flip_tone_map(0.0f), 0.0f);
  EXPECT_EQ(flip_tone_map(1e6f), 1.0f);
}

TEST(Flip, MaskSelectsPixelsWithoutChangingThem) {
  Image a = blocks(64, 64, 3), b = blocks(64, 64, 4);
  Image map = flip_ldr(a, b);
  Mask mask(64 * 64, 0);
  mask[100] = 1;
  ErrorSummary s = summarize(map, mask);
  EXPECT_EQ(s.pixels, 1u);
  EXPECT_FLOAT_EQ(float(s.mean), map.pixels[100]);
}

}  // namespace
}  // namespace envmap
