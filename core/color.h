#pragma once
// sRGB transfer function (IEC 61966-2-1) and Rec.709 luminance. Everything inside the tools is
// linear; 8-bit files are sRGB-encoded.
#include <algorithm>
#include <cmath>

#include <glm/vec3.hpp>

namespace envmap {

inline float srgb_to_linear(float v) {
  return v <= 0.04045f ? v / 12.92f : std::pow((v + 0.055f) / 1.055f, 2.4f);
}

inline float linear_to_srgb(float v) {
  v = std::clamp(v, 0.0f, 1.0f);
  return v <= 0.0031308f ? v * 12.92f : 1.055f * std::pow(v, 1.0f / 2.4f) - 0.055f;
}

inline float luminance(const glm::vec3& c) { return 0.2126f * c.r + 0.7152f * c.g + 0.0722f * c.b; }

}  // namespace envmap
