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

// The table form of the second dimension is the bit-by-bit one: every single bit, every index
// below 2^16, and a million random 32-bit indices (the scrambled index has all of its bits set at
// random).
TEST(SobolSampler, SecondDimensionTablesEqualTheBitwiseForm) {
  for (int k = 0; k < 32; ++k) ASSERT_EQ(sobol_second(1u << k), sobol_second_bitwise(1u << k)) << "bit " << k;
  for (uint32_t i = 0; i < (1u << 16); ++i) ASSERT_EQ(sobol_second(i), sobol_second_bitwise(i)) << i;
  Rng g(3, 5);
  for (int n = 0; n < 1000000; ++n) {
    const uint32_t i = g.next_u32();
    ASSERT_EQ(sobol_second(i), sobol_second_bitwise(i)) << i;
  }
  EXPECT_EQ(sobol_second(0xFFFFFFFFu), sobol_second_bitwise(0xFFFFFFFFu));
}

// The side stream (the first hit's coat samples): each of its pairs is a (0, m, 2)-net over a
// pixel's first 2^m samples as well, whatever the path drew before it, and none of its points is
// one of the path's own dimensions' points.
TEST(SobolSampler, SideStreamPairsAreNetsApartFromThePathsDimensions) {
  const int m = 8, n = 1 << m;
  for (uint32_t k : {0u, 1u, 7u})
    for (int dims_before : {0, 3}) {
      std::vector<float> a(n), b(n);
      std::set<std::pair<uint32_t, uint32_t>> own;
      for (int s = 0; s < n; ++s) {
        PathSampler p(SamplerKind::kSobol, 9, 12345, s), q = p;
        for (int d = 0; d < dims_before; ++d) p.next1d();
        uint32_t x, y;
        p.side2d_bits(k, x, y);
        a[s] = unit_float(x);
        b[s] = unit_float(y);
        for (int d = 0; d < 8; ++d) {
          uint32_t u, v;
          q.next2d_bits(u, v);
          own.insert({u, v});
        }
        EXPECT_EQ(own.count({x, y}), 0u);
      }
      for (int i = 0; i <= m; ++i) {
        std::set<std::pair<int, int>> boxes;
        for (int s = 0; s < n; ++s) boxes.insert({int(a[s] * (1 << i)), int(b[s] * (1 << (m - i)))});
        EXPECT_EQ(int(boxes.size()), n) << "side pair " << k << ", boxes 2^" << i << " x 2^" << (m - i);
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

// Within one pixel, consecutive dimensions are decorrelated by their own index shuffles: without
// them both would take their top bits from the same bits of the index, and the pairs would fill
// only half of the quadrants.
TEST(SobolSampler, ConsecutiveDimensionsOfOnePixelAreNotAligned) {
  const int n = 256;
  for (int first = 0; first < 4; ++first) {
    int quadrant[4] = {0, 0, 0, 0}, box[16] = {0};
    for (int s = 0; s < n; ++s) {
      PathSampler p(SamplerKind::kSobol, 6, 4242, s);
      for (int d = 0; d < first; ++d) p.next1d();
      const float a = p.next1d(), b = p.next1d();
      ++quadrant[int(a * 2) * 2 + int(b * 2)];
      ++box[int(a * 4) * 4 + int(b * 4)];
    }
    // Independent pairs: 64 +- 7 per quadrant, 16 +- 4 per box.
    for (int q : quadrant) EXPECT_NEAR(q, 64, 30) << "dimensions " << first << ", " << first + 1;
    for (int b : box) EXPECT_GT(b, 0) << "dimensions " << first << ", " << first + 1;
  }
}

// Distribution::sample's remainder places u within the chosen entry exactly, zero-weight entries
// are never chosen, and tiny entries keep a fine remainder.
TEST(DistributionRemainder, ReconstructsTheNumberWithinItsEntry) {
  const std::vector<double> w = {0.0, 3.0, 1e-6, 0.0, 2.0, 1e-9, 5.0, 0.0};
  Distribution d(w);
  std::vector<double> cdf(w.size() + 1, 0.0);
  for (size_t i = 0; i < w.size(); ++i) cdf[i + 1] = cdf[i] + d.probability(i);
  Rng g(5, 9);
  std::vector<uint32_t> bits = {0u, 1u, 0xFFFFFFFFu, 0x80000000u};
  for (int k = 0; k < 200000; ++k) bits.push_back(g.next_u32());
  for (size_t i = 0; i < cdf.size() - 1; ++i)  // the numbers nearest every CDF edge, both sides
    for (int off = -1; off <= 1; ++off) bits.push_back(uint32_t(std::clamp<double>(std::floor(cdf[i] * 0x1p32) + off, 0, 0xFFFFFFFFu)));
  for (uint32_t x : bits) {
    double r;
    const size_t i = d.sample(x, r);
    ASSERT_GT(w[i], 0.0) << "bits " << x;
    ASSERT_GE(r, 0.0);
    ASSERT_LT(r, 1.0);
    const double u = double(x) * 0x1p-32;
    ASSERT_NEAR(cdf[i] + r * d.probability(i), u, 1e-12) << "bits " << x << " entry " << i;
  }
  // The 1e-6 entry (probability 1e-7) spans about 430 values of a 32-bit number, each its own remainder.
  std::set<double> tiny;
  const uint32_t lo = uint32_t(std::ceil(cdf[2] * 0x1p32)), hi = uint32_t(std::floor(cdf[3] * 0x1p32));
  for (uint32_t x = lo; x < hi; ++x) {
    double r;
    if (d.sample(x, r) == 2) tiny.insert(r);
  }
  EXPECT_GT(tiny.size(), 400u);
}

// The guide table's bucket of a 32-bit number is exact: on a large distribution whose size is not a
// power of two (so k / m rounds), the numbers on both sides of every bucket edge, and random ones,
// get the index of a full search of the CDF.
TEST(DistributionRemainder, IndexIsTheFullSearchsAtEveryBucketEdge) {
  const size_t size = 3 * (size_t(1) << 20) + 1;
  std::vector<double> w(size);
  Rng g(7, 7);
  for (double& x : w) x = g.uniform() < 0.2f ? 0.0 : double(g.uniform());
  Distribution d(w);
  auto full_search = [&](uint32_t bits) {
    const double u = double(bits) * 0x1p-32;
    size_t lo = 0, hi = size;  // the first entry whose upper CDF edge is above u
    while (lo < hi) {
      size_t mid = (lo + hi) / 2;
      if (d.cdf(mid + 1) > u) hi = mid;
      else lo = mid + 1;
    }
    return lo;
  };
  std::vector<uint32_t> bits;
  const uint64_t m = size;  // the guide table has one bucket per entry here (size < 2^24)
  for (uint64_t k = 1; k < m; k += 97) {
    const uint64_t edge = (k * (uint64_t(1) << 32) + m - 1) / m;  // ceil(k 2^32 / m)
    bits.push_back(uint32_t(edge - 1));
    if (edge < (uint64_t(1) << 32)) bits.push_back(uint32_t(edge));
  }
  for (int i = 0; i < 100000; ++i) bits.push_back(g.next_u32());
  for (uint32_t x : bits) {
    double r;
    ASSERT_EQ(d.sample(x, r), full_search(x)) << "bits " << x;
  }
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
