#pragma once
// Random numbers and the direction samplers of the path tracer. Every sample of every pixel draws
// its numbers from (seed, pixel, sample index) alone (a PCG32 generator seeded from them, or
// scrambled Sobol points indexed by them), so an image does not depend on the thread count, the
// shard split or the order in which samples are taken.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <optional>
#include <vector>

#include <glm/geometric.hpp>
#include <glm/vec3.hpp>

#include "brdf.h"

namespace envmap {

inline uint64_t mix64(uint64_t x) {  // splitmix64 finaliser: a bijective avalanche
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

constexpr float kOneMinusEpsilon = 0x1.fffffep-1f;  // the largest float below 1
// Uniform in [0, 1) from 32 random bits: the top 24, so the value is exact in float and never 1.
inline float unit_float(uint32_t x) { return float(x >> 8) * 0x1p-24f; }

// PCG32 (O'Neill 2014): 64-bit LCG state, xorshift-rotate output.
class Rng {
 public:
  Rng() : inc_(1) {}  // a placeholder, to be assigned
  Rng(uint64_t seed, uint64_t stream) : inc_((stream << 1u) | 1u) {
    next_u32();
    state_ += seed;
    next_u32();
  }
  uint32_t next_u32() {
    uint64_t old = state_;
    state_ = old * 6364136223846793005ull + inc_;
    uint32_t xorshifted = uint32_t(((old >> 18u) ^ old) >> 27u);
    uint32_t rot = uint32_t(old >> 59u);
    return (xorshifted >> rot) | (xorshifted << ((32u - rot) & 31u));
  }
  float uniform() { return unit_float(next_u32()); }

 private:
  uint64_t state_ = 0, inc_;
};

// A pixel's key under a seed: both samplers derive everything else from it.
inline uint64_t pixel_key(uint64_t seed, uint64_t pixel) { return mix64(seed ^ mix64(pixel * 0x100000001B3ull + 0x632BE59BD9B4E019ull)); }

inline Rng sample_rng(uint64_t seed, uint64_t pixel, uint64_t sample_index) {
  const uint64_t a = pixel_key(seed, pixel);
  return Rng(mix64(a ^ mix64(sample_index)), mix64(a + sample_index * 0x9E3779B97F4A7C15ull));
}

// Owen-style scrambled Sobol points, hash-based (Burley 2020, "Practical Hash-based Owen
// Scrambling"). A Laine-Karras style permutation on the reversed bits flips each bit of a value
// depending only on the bits above it: a nested scramble, so scrambled nets stay nets, and with a
// uniform seed each point is uniform (unbiased). It is not a fully random Owen scramble (a hash
// reaches only some of the flip patterns), so Owen's variance bounds are not claimed.
inline uint32_t reverse_bits(uint32_t x) {
  x = ((x >> 1) & 0x55555555u) | ((x & 0x55555555u) << 1);
  x = ((x >> 2) & 0x33333333u) | ((x & 0x33333333u) << 2);
  x = ((x >> 4) & 0x0F0F0F0Fu) | ((x & 0x0F0F0F0Fu) << 4);
  x = ((x >> 8) & 0x00FF00FFu) | ((x & 0x00FF00FFu) << 8);
  return (x >> 16) | (x << 16);
}
inline uint32_t owen_scramble(uint32_t x, uint32_t seed) {
  x = reverse_bits(x);
  x += seed;  // carries and products by even constants only move information to higher bits
  x ^= x * 0x6c50b47cu;
  x ^= x * 0xb82f1e52u;
  x ^= x * 0xc7afe638u;
  x ^= x * 0x8d22f6e6u;
  return reverse_bits(x);
}
// The second Sobol dimension (primitive polynomial x + 1); the first is reverse_bits(i). Together
// they are a (0, 2)-sequence: every 2^m consecutive aligned points form a (0, m, 2)-net.
// Bit k of i contributes column v_k (v_0 = 2^31, v_k+1 = v_k ^ v_k >> 1), XORed: the reference form.
inline uint32_t sobol_second_bitwise(uint32_t i) {
  uint32_t x = 0;
  for (uint32_t v = 0x80000000u; i; i >>= 1, v ^= v >> 1)
    if (i & 1u) x ^= v;
  return x;
}
// The same map is linear over GF(2), so it is the XOR of its values on the index's four bytes,
// looked up: the scrambled index has all 32 bits in play, and the loop above ran 32 times per pair.
struct SobolSecondTables {
  uint32_t byte[4][256];
  constexpr SobolSecondTables() : byte{} {
    uint32_t column[32] = {};
    for (uint32_t k = 0, v = 0x80000000u; k < 32; ++k, v ^= v >> 1) column[k] = v;
    for (int j = 0; j < 4; ++j)
      for (uint32_t b = 0; b < 256; ++b)
        for (int bit = 0; bit < 8; ++bit)
          if (b >> bit & 1u) byte[j][b] ^= column[8 * j + bit];
  }
};
inline constexpr SobolSecondTables kSobolSecond{};
inline uint32_t sobol_second(uint32_t i) {
  const auto& t = kSobolSecond.byte;
  return t[0][i & 0xFFu] ^ t[1][i >> 8 & 0xFFu] ^ t[2][i >> 16 & 0xFFu] ^ t[3][i >> 24];
}

// The random numbers of one path (one sample of one pixel), dimension after dimension. kSobol:
// every dimension, or pair of dimensions, is a scrambled (0, 2)-sequence over the pixel's sample
// indices, with its own scramble and its own shuffle of the index (Burley's padding), so that a
// pixel's first 2^m samples stratify each pair; image noise then falls faster than 1 / sqrt(spp)
// where the integrand is smooth, as pbrt-v4's and Mitsuba's default samplers do. kIndependent:
// PCG32 numbers, independent samples (their per-pixel variance is an unbiased estimate of the
// error of the pixel mean).
// Both depend only on (seed, pixel, sample index): no thread count or shard split changes a value.
enum class SamplerKind { kSobol, kIndependent };

class PathSampler {
 public:
  PathSampler() = default;
  PathSampler(SamplerKind kind, uint64_t seed, uint64_t pixel, uint64_t sample_index)
      : kind_(kind), index_(uint32_t(sample_index)), key_(pixel_key(seed, pixel)) {
    if (kind == SamplerKind::kIndependent) rng_ = sample_rng(seed, pixel, sample_index);
  }
  // 32-bit fixed-point numbers in [0, 1) (value = bits / 2^32), one dimension or a pair.
  uint32_t next1d_bits() {
    if (kind_ == SamplerKind::kIndependent) return rng_.next_u32();
    const uint64_t h = mix64(key_ + dim_++);
    return owen_scramble(reverse_bits(owen_scramble(index_, uint32_t(h))), uint32_t(h >> 32));
  }
  void next2d_bits(uint32_t& a, uint32_t& b) {
    if (kind_ == SamplerKind::kIndependent) {
      a = rng_.next_u32();
      b = rng_.next_u32();
      return;
    }
    sobol_pair(dim_++, a, b);
  }
  // The k-th pair of a side stream, apart from the path's own dimensions: numbers a vertex takes a
  // varying count of (the first hit's coat samples) come from here, so that the dimensions of the
  // path's later choices do not move with that count (which would break their stratification
  // across a pixel's samples wherever the count changes). Each k is its own scrambled (0, 2)-sequence.
  void side2d_bits(uint32_t k, uint32_t& a, uint32_t& b) {
    if (kind_ == SamplerKind::kIndependent) {
      // Its own PCG stream (sample_rng's stream argument with a constant mixed in), not the main one's.
      if (!side_) side_ = Rng(mix64(key_ ^ mix64(index_ + 0x5D1E57AE5EEDull)), mix64(key_ + index_ * 0x9E3779B97F4A7C15ull) ^ 0x51DE51DE51DE51DEull);
      a = side_->next_u32();
      b = side_->next_u32();
      return;
    }
    sobol_pair(kSideDimension + k, a, b);
  }
  float next1d() { return unit_float(next1d_bits()); }
  void next2d(float& a, float& b) {
    uint32_t x, y;
    next2d_bits(x, y);
    a = unit_float(x);
    b = unit_float(y);
  }

 private:
  SamplerKind kind_ = SamplerKind::kSobol;
  uint32_t index_ = 0;
  // Dimension `dim`'s point for this path: its own scramble and its own shuffle of the index.
  void sobol_pair(uint64_t dim, uint32_t& a, uint32_t& b) const {
    const uint64_t h = mix64(key_ + dim), h2 = mix64(h);
    const uint32_t i = owen_scramble(index_, uint32_t(h));
    a = owen_scramble(reverse_bits(i), uint32_t(h >> 32));
    b = owen_scramble(sobol_second(i), uint32_t(h2));
  }
  uint64_t key_ = 0;
  uint64_t dim_ = 0;
  Rng rng_;
  std::optional<Rng> side_;  // kIndependent: the side stream, seeded on first use
  static constexpr uint64_t kSideDimension = 1ull << 40;  // far beyond any path's own dimensions
};

// Orthonormal basis around a unit normal (Duff et al. 2017); local z is the normal.
struct Frame {
  glm::vec3 t, b, n;
  explicit Frame(const glm::vec3& normal) : n(normal) {
    float sign = std::copysign(1.0f, n.z);
    float a = -1.0f / (sign + n.z);
    float c = n.x * n.y * a;
    t = {1.0f + sign * n.x * n.x * a, sign * c, -sign * n.x};
    b = {c, sign + n.y * n.y * a, -n.y};
  }
  glm::vec3 to_local(const glm::vec3& v) const { return {glm::dot(v, t), glm::dot(v, b), glm::dot(v, n)}; }
  glm::vec3 to_world(const glm::vec3& v) const { return v.x * t + v.y * b + v.z * n; }
};

// Cosine-weighted hemisphere about +z: pdf = cos(theta) / pi.
inline glm::vec3 sample_cosine_hemisphere(float u1, float u2) {
  float r = std::sqrt(u1), phi = 2.0f * kPi * u2;
  return {r * std::cos(phi), r * std::sin(phi), std::sqrt(std::max(0.0f, 1.0f - u1))};
}
inline float cosine_hemisphere_pdf(float cos_theta) { return cos_theta > 0.0f ? cos_theta / kPi : 0.0f; }

// GGX visible normals come from core/brdf.h's sample_ggx_vndf (shared with bake ibl's DFG table).
// Solid-angle pdf of l = reflect(v about h) when h comes from sample_ggx_vndf.
float ggx_reflection_pdf(const glm::vec3& v, const glm::vec3& l, float alpha);

// A discrete distribution over non-negative weights, sampled by inverting its CDF. A guide table
// (Chen and Wang 1991) narrows the CDF search to the entries that one bucket of u can reach, so a
// sample costs a few comparisons in a few cache lines instead of a binary search over the whole
// CDF; the index is exactly the full search's.
class Distribution {
 public:
  Distribution() = default;
  explicit Distribution(const std::vector<double>& weights);
  bool empty() const { return total_ <= 0.0; }
  size_t size() const { return cdf_.empty() ? 0 : cdf_.size() - 1; }
  // The index for u = bits / 2^32 (never an entry of zero weight), and where u fell within the
  // entry's interval, stretched to
  // [0, 1): a second uniform number, so that one number can choose and then place (a 2D point
  // stays one 2D point). 32 bits leave the remainder 2^-32 / P(entry) apart: about 4300 steps for
  // an entry of probability 1e-6.
  size_t sample(uint32_t bits, double& remainder) const;
  double probability(size_t i) const { return (cdf_[i + 1] - cdf_[i]); }
  double cdf(size_t i) const { return cdf_[i]; }  // normalised, i in [0, size()]
  double total() const { return total_; }
  size_t memory_bytes() const { return cdf_.capacity() * sizeof(double) + guide_.capacity() * sizeof(uint32_t); }

 private:
  size_t search(double u, size_t lo, size_t hi) const;  // the index for u, known to be in [lo, hi]

  std::vector<double> cdf_;  // normalised, cdf_[0] = 0, cdf_.back() = 1
  std::vector<uint32_t> guide_;  // guide_[k]: the index for u = k / (guide_.size() - 1)
  double total_ = 0.0;
};

// MIS weights (Veach 1997) for the strategy with pdf a against one with pdf b, one sample each.
// Balance: a / (a + b). Power, beta = 2: a^2 / (a^2 + b^2), sharper: in theory it pays where one
// strategy is far better than the other, and it costs where both follow the integrand about as
// well, as on the low-contrast real maps (the rt-reference README has the measurements; on none of
// the measured maps, a synthetic bright opening included, did power win).
inline float balance_heuristic(float a, float b) {
  if (!(a > 0.0f)) return 0.0f;
  if (std::isinf(a)) return 1.0f;
  return 1.0f / (1.0f + b / a);
}
inline float power_heuristic(float a, float b) {
  if (!(a > 0.0f)) return 0.0f;
  if (std::isinf(a)) return 1.0f;
  float ratio = b / a;
  return 1.0f / (1.0f + ratio * ratio);
}
enum class MisHeuristic { kBalance, kPower };
inline float mis_weight(MisHeuristic h, float a, float b) {
  return h == MisHeuristic::kPower ? power_heuristic(a, b) : balance_heuristic(a, b);
}
// Veach's multi-sample form: the weight of a sample whose technique has n p = a (its sample count
// times its pdf there) beside two others with n p = b and c (0 for one not taken). With c = 0 it is
// mis_weight(h, a, b) bit for bit.
inline float mis_weight(MisHeuristic h, float a, float b, float c) {
  if (!(a > 0.0f)) return 0.0f;
  if (std::isinf(a)) return 1.0f;
  if (h == MisHeuristic::kBalance) return 1.0f / (1.0f + (b + c) / a);
  const float rb = b / a, rc = c / a;
  return 1.0f / (1.0f + rb * rb + rc * rc);
}

}  // namespace envmap
