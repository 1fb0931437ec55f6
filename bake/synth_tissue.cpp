// The tissue texture and camera degradations shared by the synthetic sequences (see synth_tissue.h).
#include "synth_tissue.h"

#include <algorithm>
#include <cmath>

#include <glm/geometric.hpp>

#include "color.h"
#include "synth_noise.h"

namespace envmap::synth {

using glm::vec3;

namespace {

float noise_of(uint32_t seed, int frame, int x, int y, int c) {
  uint32_t h1 = hash4(x, y, frame * 4 + c, seed ^ 0xA5A5A5A5U), h2 = hash_u32(h1 ^ 0x68E31DA4U);
  return gaussian(h1, h2);
}

}  // namespace

// Solid texture of the cavity wall: red tissue, yellowish fat, whitish fascia, vessels.
vec3 cavity_albedo(uint32_t seed, float contrast, const vec3& p) {
  const uint32_t s = seed * 131U;
  auto fbm = [&](const vec3& q, uint32_t k, int oct) { return fbm_rotated(q, s + k, oct); };
  vec3 tissue(0.42f, 0.065f, 0.05f);
  // Coarse mottling, then blotches and grain down to a few pixels (features for the registration).
  auto mottle = [&](float scale, uint32_t k, float amp) { return std::exp(amp * fbm(p * scale, k, 2)); };
  vec3 c = tissue * mottle(60.0f, 1U, 0.6f) * mottle(250.0f, 2U, 1.4f) * mottle(800.0f, 9U, 1.2f);
  float fat = smoothstep(0.22f, 0.4f, fbm(p * 22.0f, 3U, 3));
  vec3 fat_c = vec3(0.72f, 0.52f, 0.20f) * mottle(500.0f, 4U, 0.8f);
  // Fat is lobulated: thin reddish septa between its cells.
  Cells fc = voronoi(p * 220.0f, s + 11U);
  fat_c = glm::mix(fat_c, vec3(0.45f, 0.16f, 0.08f), 1.0f - smoothstep(0.0f, 0.08f, fc.f2 - fc.f1));
  c = glm::mix(c, fat_c, fat);
  float fascia = smoothstep(0.25f, 0.5f, fbm(vec3(p.x * 18.0f, p.y * 90.0f, p.z * 18.0f), 5U, 3));
  c = glm::mix(c, vec3(0.70f, 0.60f, 0.55f), 0.7f * fascia);
  // Vessels at three scales; the finer ones only in patches (capillary beds).
  float big = ridge_lines(p * 25.0f, s + 6U, 0.04f, true);
  float mid = ridge_lines(p * 90.0f, s + 7U, 0.05f, true);
  float fine = ridge_lines(p * 300.0f, s + 10U, 0.07f, true) * smoothstep(-0.2f, 0.2f, fbm(p * 40.0f, 8U, 2));
  c = glm::mix(c, vec3(0.16f, 0.015f, 0.02f), 0.9f * big);
  c = glm::mix(c, vec3(0.20f, 0.03f, 0.06f), 0.75f * mid);
  c = glm::mix(c, vec3(0.22f, 0.03f, 0.04f), 0.6f * fine);
  // Small dark spots (vessel ends, pigment) with crisp edges: distinctive keypoints.
  Cells dots = voronoi(p * 400.0f, s + 12U);
  c = glm::mix(c, c * 0.35f, 1.0f - smoothstep(0.12f, 0.2f, dots.f1));
  c = tissue + contrast * (c - tissue);
  return glm::clamp(c, vec3(0.0f), vec3(1.0f));
}

// Wet, gently undulating surface (shading only: the geometry stays exact): the geometric normal
// tilted by the gradients of a broad and a fine height field.
vec3 bumped_normal(uint32_t seed, const vec3& p, const vec3& n) {
  auto height = [&](const vec3& q) {
    return 3.0e-3f * value_noise(q * 40.0f, seed * 17U + 8U) + 4e-4f * fbm_rotated(q * 300.0f, seed * 17U + 9U, 2);
  };
  const float h = 5e-5f, h0 = height(p);
  vec3 g(height(p + vec3(h, 0, 0)) - h0, height(p + vec3(0, h, 0)) - h0, height(p + vec3(0, 0, h)) - h0);
  g /= h;
  g -= glm::dot(g, n) * n;
  return glm::normalize(n - g);
}

// Motion blur: a box filter of length `len` px along unit image direction (dx, dy).
Image blur_along(const Image& in, double len, double dx, double dy) {
  Image out(in.width, in.height, 3);
  int taps = std::max(2, int(std::ceil(len)) + 1);
  for (int y = 0; y < in.height; ++y)
    for (int x = 0; x < in.width; ++x) {
      vec3 s(0.0f);
      for (int i = 0; i < taps; ++i) {
        double f = (double(i) / (taps - 1) - 0.5) * len;
        s += in.bilinear_rgb(float(x + 0.5 + f * dx), float(y + 0.5 + f * dy));
      }
      out.set_rgb(x, y, s / float(taps));
    }
  return out;
}

void apply_sensor(Image& img, const Intrinsics& k, double rim, double exposure, double noise, uint32_t seed, int frame) {
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x)
      for (int c = 0; c < 3; ++c) {
        float v = linear_to_srgb(img.at(x, y, c) * float(exposure));
        if (noise > 0 && std::hypot(x - k.cx, y - k.cy) < rim + 0.5) v += float(noise) * noise_of(seed, frame, x, y, c);
        img.at(x, y, c) = srgb_to_linear(std::clamp(v, 0.0f, 1.0f));
      }
}

}  // namespace envmap::synth
