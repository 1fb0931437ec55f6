// The scrambled Sobol sampler: stratification that a flaw in the sequence, the scramble or the
// index shuffle would break, and independence between pixels and dimensions.
#include <gtest/gtest.h>

#include <set>

#include "sampling.h"

namespace envmap {
namespace {

// The first 2^m points of a pixel's 2D dimension form a (0, m, 2)-net: every box of 2^i x 2^(m-i)
// equal intervals holds exactly one point, for every i.
TEST(SobolSampler, EachPairOfDimensionsIsANetForEveryPixel) {
  const int m = 8, n = 1 << m;
  for (uint64_t pixel : {0ull, 1ull, 12345ull})
    for (int dims_before = 0; dims_before < 6; ++dims_before) {
      std::vector<float> a(n), b(n);
      for (int s = 0; s < n; ++s) {
        PathSampler p(SamplerKind::kSobol, 9, pixel, s);
        for (int d = 0; d < dims_before; ++d) p.next1d();
        p.next2d(a[s], b[s]);
      }
      for (int i = 0; i <= m; ++i) {
        std::set<std::pair<int, int>> boxes;
        for (int s = 0; s < n; ++s) boxes.insert({int(a[s] * (1 << i)), int(b[s] * (1 << (m - i)))});
        EXPECT_EQ(int(boxes.size()), n) << "pixel " << pixel << ", dimension " << dims_before << ", boxes 2^" << i << " x 2^" << (m - i);
      }
    }
}

// A 1D dimension's first 2^m values fall one into each of 2^m equal intervals.
TEST(SobolSampler, EachDimensionIsStratified) {
  const int n = 1 << 10;
  for (int dim = 0; dim < 4; ++dim) {
    std::set<int> cells;
    for (int s = 0; s < n; ++s) {
      PathSampler p(SamplerKind::kSobol, 4, 77, s);
      for (int d = 0; d < dim; ++d) p.next1d();
      cells.insert(int(p.next1d() * n));
    }
    EXPECT_EQ(int(cells.size()), n) << "dimension " << dim;
  }
}

// The scrambles differ between pixels, dimensions and seeds: the same point never repeats, and
// two dimensions of one sample are uncorrelated over many pixels (a shared scramble would make
// them equal, an unshuffled index would correlate them).
TEST(SobolSampler, PixelsDimensionsAndSeedsAreDecorrelated) {
  const int pixels = 20000;
  double sx = 0, sy = 0, sxy = 0, sxx = 0, syy = 0;
  int same_as_other_seed = 0;
  for (int px = 0; px < pixels; ++px) {
    PathSampler p(SamplerKind::kSobol, 1, px, 3), q(SamplerKind::kSobol, 2, px, 3);
    float a, b, c, d;
    p.next2d(a, b);
    q.next2d(c, d);
    same_as_other_seed += a == c;
    const double x = p.next1d(), y = p.next1d();
    sx += x;
    sy += y;
    sxy += x * y;
    sxx += x * x;
    syy += y * y;
  }
  const double cov = sxy / pixels - (sx / pixels) * (sy / pixels);
  const double corr = cov / std::sqrt((sxx / pixels - sx * sx / pixels / pixels) * (syy / pixels - sy * sy / pixels / pixels));
  // Independent uniforms give a correlation of about N(0, 1 / sqrt(20000)) = 0.007.
  EXPECT_LT(std::abs(corr), 0.03);
  EXPECT_NEAR(sx / pixels, 0.5, 0.01);
  EXPECT_LT(same_as_other_seed, 5);
}

// Values are in [0, 1) and a sample's numbers depend only on (seed, pixel, index, dimension).
TEST(SobolSampler, ValuesAreInTheUnitIntervalAndReproducible) {
  for (uint64_t s = 0; s < 5000; ++s) {
    PathSampler p(SamplerKind::kSobol, 3, s * 7919, s), q(SamplerKind::kSobol, 3, s * 7919, s);
    for (int d = 0; d < 20; ++d) {
      float a = p.next1d(), b = q.next1d();
      ASSERT_EQ(a, b);
      ASSERT_GE(a, 0.0f);
      ASSERT_LT(a, 1.0f);
    }
  }
}

}  // namespace
}  // namespace envmap
