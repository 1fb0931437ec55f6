#pragma once
// Deterministic procedural noise for the synthetic generators: integer hashing only, so a value
// depends on its arguments and the seed, never on thread count or call order.
#include <cmath>
#include <cstdint>

#include <glm/vec3.hpp>

namespace envmap::synth {

inline uint32_t hash_u32(uint32_t x) {
  x ^= x >> 16; x *= 0x7feb352dU;
  x ^= x >> 15; x *= 0x846ca68bU;
  x ^= x >> 16;
  return x;
}

inline uint32_t hash4(int a, int b, int c, uint32_t seed) {
  uint32_t h = hash_u32(seed ^ 0x9e3779b9U);
  h = hash_u32(h ^ uint32_t(a));
  h = hash_u32(h ^ uint32_t(b) * 0x85ebca6bU);
  return hash_u32(h ^ uint32_t(c) * 0xc2b2ae35U);
}

// Uniform in [0, 1).
inline float to_unit(uint32_t h) { return float(h >> 8) * (1.0f / 16777216.0f); }

// Standard normal from two hashes (Box-Muller).
inline float gaussian(uint32_t h1, uint32_t h2) {
  float u1 = (float(h1 >> 8) + 1.0f) * (1.0f / 16777217.0f), u2 = to_unit(h2);
  return std::sqrt(-2.0f * std::log(u1)) * std::cos(6.2831853f * u2);
}

// Value noise in [-1, 1], quintic interpolation between hashed lattice values.
inline float value_noise(const glm::vec3& p, uint32_t seed) {
  float fx = std::floor(p.x), fy = std::floor(p.y), fz = std::floor(p.z);
  int ix = int(fx), iy = int(fy), iz = int(fz);
  float tx = p.x - fx, ty = p.y - fy, tz = p.z - fz;
  auto fade = [](float t) { return t * t * t * (t * (t * 6.0f - 15.0f) + 10.0f); };
  float ux = fade(tx), uy = fade(ty), uz = fade(tz);
  auto v = [&](int dx, int dy, int dz) { return to_unit(hash4(ix + dx, iy + dy, iz + dz, seed)) * 2.0f - 1.0f; };
  auto lerp = [](float a, float b, float t) { return a + (b - a) * t; };
  float x00 = lerp(v(0, 0, 0), v(1, 0, 0), ux), x10 = lerp(v(0, 1, 0), v(1, 1, 0), ux);
  float x01 = lerp(v(0, 0, 1), v(1, 0, 1), ux), x11 = lerp(v(0, 1, 1), v(1, 1, 1), ux);
  return lerp(lerp(x00, x10, uy), lerp(x01, x11, uy), uz);
}

// Fractal sum of value noise, roughly in [-1, 1].
inline float fbm(glm::vec3 p, uint32_t seed, int octaves) {
  float sum = 0.0f, amp = 0.5f, norm = 0.0f;
  for (int i = 0; i < octaves; ++i) {
    sum += amp * value_noise(p, seed + uint32_t(i) * 1013U);
    norm += amp;
    amp *= 0.5f;
    p = p * 2.03f + glm::vec3(17.1f, 5.3f, 11.7f);
  }
  return sum / norm;
}

// fbm with every octave's domain rotated (no lattice-aligned streaks on axis-aligned planes).
inline float fbm_rotated(glm::vec3 p, uint32_t seed, int octaves) {
  float sum = 0.0f, amp = 0.5f, norm = 0.0f;
  for (int i = 0; i < octaves; ++i) {
    // A fixed rotation (about (1, 1, 1)-ish, ~50 degrees), applied before each octave.
    p = glm::vec3(0.60f * p.x - 0.48f * p.y + 0.64f * p.z, 0.80f * p.x + 0.36f * p.y - 0.48f * p.z,
                  0.00f * p.x + 0.80f * p.y + 0.60f * p.z);
    sum += amp * value_noise(p, seed + uint32_t(i) * 1013U);
    norm += amp;
    amp *= 0.5f;
    p = p * 2.03f + glm::vec3(17.1f, 5.3f, 11.7f);
  }
  return sum / norm;
}

// Thin branching lines: 1 on the ridge where the noise crosses zero, falling to 0 at `width`.
inline float ridge_lines(const glm::vec3& p, uint32_t seed, float width, bool rotated = false) {
  float n = std::abs(rotated ? fbm_rotated(p, seed, 3) : fbm(p, seed, 3));
  float t = 1.0f - n / width;
  return t > 0.0f ? t * t : 0.0f;
}

// Cellular (Voronoi) distances: f1, f2 to the nearest two jittered cell points, in cell units.
struct Cells { float f1, f2; };
inline Cells voronoi(const glm::vec3& p, uint32_t seed) {
  int ix = int(std::floor(p.x)), iy = int(std::floor(p.y)), iz = int(std::floor(p.z));
  float f1 = 1e9f, f2 = 1e9f;
  for (int dz = -1; dz <= 1; ++dz)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        int cx = ix + dx, cy = iy + dy, cz = iz + dz;
        uint32_t h = hash4(cx, cy, cz, seed);
        glm::vec3 q(float(cx) + 0.15f + 0.7f * to_unit(h), float(cy) + 0.15f + 0.7f * to_unit(hash_u32(h)),
                    float(cz) + 0.15f + 0.7f * to_unit(hash_u32(h ^ 0x51ed270bU)));
        glm::vec3 d = q - p;
        float dd = d.x * d.x + d.y * d.y + d.z * d.z;
        if (dd < f1) { f2 = f1; f1 = dd; }
        else if (dd < f2) f2 = dd;
      }
  return {std::sqrt(f1), std::sqrt(f2)};
}

inline float smoothstep(float a, float b, float x) {
  float t = (x - a) / (b - a);
  t = t < 0.0f ? 0.0f : (t > 1.0f ? 1.0f : t);
  return t * t * (3.0f - 2.0f * t);
}

}  // namespace envmap::synth
