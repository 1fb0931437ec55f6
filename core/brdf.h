#pragma once
// The wet-tissue material shared by rt-reference and the realtime `ibl` mode (shaders/brdf.glsl
// must implement the same formulas; a test checks both agree on sample values).
//
//   f(l, v) = D(h) G(l, v) F(v.h) / (4 |n.l| |n.v|)                 GGX coat, Smith height-correlated G
//           + (1 - F(n.l)) (1 - F(n.v)) albedo / pi                   diffuse base under the coat
//
// The diffuse term sees light that crossed the coat twice; the specular lobe's albedo never exceeds
// the Fresnel reflectance, so the sum stays below 1 for every view (a test checks it).
// F is the exact unpolarised dielectric Fresnel at the scene's IOR. The scene's "roughness" is
// the GGX alpha itself (not squared), so that the thesis's Phong exponent 80 maps to 0.15.
#include <algorithm>
#include <cmath>

#include <glm/geometric.hpp>
#include <glm/vec3.hpp>

namespace envmap {

constexpr float kPi = 3.14159265358979323846f;

// Clamped away from 0 so that D stays finite for a mirror-like coat.
inline float roughness_to_alpha(float roughness) { return std::max(roughness, 1e-3f); }

// Phong exponent n -> GGX alpha with the same lobe width: alpha^2 = 2 / (n + 2) (Walter et al.
// 2007, the Beckmann-Phong correspondence). Exponent 80 -> alpha 0.156.
inline float phong_exponent_to_alpha(float n) { return std::sqrt(2.0f / (n + 2.0f)); }

// Unpolarised Fresnel reflectance of a dielectric for light arriving from outside (n = 1) into
// a medium of index eta, at cos_i = cosine to the normal.
inline float fresnel_dielectric(float cos_i, float eta) {
  cos_i = std::clamp(cos_i, 0.0f, 1.0f);
  float sin2_t = (1.0f - cos_i * cos_i) / (eta * eta);
  if (sin2_t >= 1.0f) return 1.0f;
  float cos_t = std::sqrt(1.0f - sin2_t);
  float rs = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
  float rp = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
  return 0.5f * (rs * rs + rp * rp);
}

inline float ggx_d(float n_dot_h, float alpha) {
  float a2 = alpha * alpha;
  float d = n_dot_h * n_dot_h * (a2 - 1.0f) + 1.0f;
  return a2 / (kPi * d * d);
}

// Smith Lambda for GGX.
inline float ggx_lambda(float cos_theta, float alpha) {
  float c2 = cos_theta * cos_theta;
  if (c2 <= 0.0f) return 1e30f;
  float t2 = (1.0f - c2) / c2;
  return 0.5f * (std::sqrt(1.0f + alpha * alpha * t2) - 1.0f);
}

inline float ggx_g1(float cos_theta, float alpha) { return 1.0f / (1.0f + ggx_lambda(cos_theta, alpha)); }

// Height-correlated masking-shadowing.
inline float ggx_g2(float n_dot_l, float n_dot_v, float alpha) {
  return 1.0f / (1.0f + ggx_lambda(n_dot_l, alpha) + ggx_lambda(n_dot_v, alpha));
}

// GGX visible normals for a view v in the frame where n = +z (Heitz 2018): pdf G1(v) max(v.h, 0) D(h) / v.z.
// Stretch the view to the hemisphere configuration, sample the projected disk, unstretch. What
// depends on the view alone is worked out once (a path vertex draws several coat samples).
struct GgxVisibleNormals {
  GgxVisibleNormals() = default;
  GgxVisibleNormals(const glm::vec3& v, float alpha) : alpha(alpha) {
    vh = glm::normalize(glm::vec3(alpha * v.x, alpha * v.y, v.z));
    float lensq = vh.x * vh.x + vh.y * vh.y;
    t1 = lensq > 0.0f ? glm::vec3(-vh.y, vh.x, 0.0f) / std::sqrt(lensq) : glm::vec3(1.0f, 0.0f, 0.0f);
    t2 = glm::cross(vh, t1);
    s = 0.5f * (1.0f + vh.z);
  }
  glm::vec3 sample(float u1, float u2) const {
    float r = std::sqrt(u1), phi = 2.0f * kPi * u2;
    float p1 = r * std::cos(phi), p2 = r * std::sin(phi);
    p2 = (1.0f - s) * std::sqrt(std::max(0.0f, 1.0f - p1 * p1)) + s * p2;
    glm::vec3 nh = p1 * t1 + p2 * t2 + std::sqrt(std::max(0.0f, 1.0f - p1 * p1 - p2 * p2)) * vh;
    return glm::normalize(glm::vec3(alpha * nh.x, alpha * nh.y, std::max(1e-7f, nh.z)));
  }
  glm::vec3 vh{0.0f, 0.0f, 1.0f}, t1{1.0f, 0.0f, 0.0f}, t2{0.0f, 1.0f, 0.0f};
  float s = 1.0f, alpha = 1.0f;
};
inline glm::vec3 sample_ggx_vndf(const glm::vec3& v, float alpha, float u1, float u2) {
  return GgxVisibleNormals(v, alpha).sample(u1, u2);
}

// Hemispherical average of the coat's transmission for diffuse light: 1 - 2 * int F(mu) mu dmu.
inline float coat_diffuse_transmission(float eta) {
  const int n = 256;
  double sum = 0.0;
  for (int i = 0; i < n; ++i) {
    double mu = (i + 0.5) / n;
    sum += fresnel_dielectric(float(mu), eta) * mu;
  }
  return float(1.0 - 2.0 * sum / n);
}

// The coat's specular term D G2 F(v.h) / (4 |n.l| |n.v|) for unit l, v and h = normalize(l + v).
inline float coat_specular(float n_dot_l, float n_dot_v, float n_dot_h, float v_dot_h, float alpha, float eta) {
  if (n_dot_l <= 0.0f || n_dot_v <= 0.0f) return 0.0f;
  return ggx_d(n_dot_h, alpha) * ggx_g2(n_dot_l, n_dot_v, alpha) * fresnel_dielectric(v_dot_h, eta) /
         (4.0f * n_dot_l * n_dot_v);
}

// The factor that multiplies the base albedo: (1 - F(n.l)) (1 - F(n.v)) / pi.
inline float base_diffuse_weight(float n_dot_l, float n_dot_v, float eta) {
  if (n_dot_l <= 0.0f || n_dot_v <= 0.0f) return 0.0f;
  return (1.0f - fresnel_dielectric(n_dot_l, eta)) * (1.0f - fresnel_dielectric(n_dot_v, eta)) / kPi;
}

}  // namespace envmap
