#include "lights.h"

#include <algorithm>
#include <cmath>

#include <glm/trigonometric.hpp>

#include "color.h"
#include "environment.h"

namespace envmap {

EnvironmentLight::EnvironmentLight(CubeMap cube, const EnvironmentDesc& desc) : cube_(std::move(cube)) {
  to_env_.rotation_deg = desc.rotation_deg;
  to_world_.rotation_deg = -desc.rotation_deg;
  const int n = cube_.size;
  // Negative texels (ringing in a resampled map) are not light: clamp them once here.
  for (auto& f : cube_.faces)
    for (float& v : f.pixels) v = std::max(v, 0.0f);
  std::vector<double> w(size_t(6) * n * n);
  for (int f = 0; f < 6; ++f)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x)
        w[(size_t(f) * n + y) * n + x] = double(luminance(cube_.texel(f, x, y))) * cube_texel_solid_angle(x, y, n);
  texels_ = Distribution(w);
}

glm::vec3 EnvironmentLight::radiance(const glm::vec3& world_dir) const {
  return cube_.sample(environment_lookup_direction(to_env_, world_dir));
}

bool EnvironmentLight::sample(float u_texel, float u1, float u2, glm::vec3& world_dir, float& pdf_out) const {
  if (texels_.empty()) return false;
  const int n = cube_.size;
  size_t i = texels_.sample(u_texel);
  int f = int(i / (size_t(n) * n)), y = int(i / n % n), x = int(i % n);
  // Uniform in the texel's (u, v) square; the Jacobian to solid angle is (1 + u^2 + v^2)^(3/2).
  float u = 2.0f * (x + u1) / n - 1.0f, v = 2.0f * (y + u2) / n - 1.0f;
  glm::vec3 d = glm::normalize(cube_direction(f, u, v));
  world_dir = environment_lookup_direction(to_world_, d);
  // The density of this very sample, from its texel and (u, v): pdf(world_dir)'s formula without
  // projecting the direction back onto the cube.
  double texel_area = 4.0 / (double(n) * n), r2 = 1.0 + double(u) * u + double(v) * v;
  pdf_out = float(texels_.probability(i) / texel_area * r2 * std::sqrt(r2));
  return pdf_out > 0.0f;
}

float EnvironmentLight::pdf(const glm::vec3& world_dir) const {
  if (texels_.empty()) return 0.0f;
  const int n = cube_.size;
  int f;
  float u, v;
  cube_face_uv(environment_lookup_direction(to_env_, world_dir), f, u, v);
  int x = std::clamp(int((u + 1.0f) * 0.5f * n), 0, n - 1), y = std::clamp(int((v + 1.0f) * 0.5f * n), 0, n - 1);
  double p = texels_.probability((size_t(f) * n + y) * n + x);
  double texel_area = 4.0 / (double(n) * n);
  double r2 = 1.0 + double(u) * u + double(v) * v;
  return float(p / texel_area * r2 * std::sqrt(r2));
}

std::vector<DeltaLight> delta_lights(const Scene& scene) {
  std::vector<DeltaLight> out;
  for (const LightDesc& l : scene.lights) {
    DeltaLight d;
    d.desc = l;
    d.position = scene.light_position(l);
    d.axis = scene.light_direction(l);
    d.has_cone = l.type != LightType::kPoint && l.outer_deg < 180.0f;
    if (d.has_cone) {  // the cosines cone_falloff works out at every call
      d.cos_outer = std::cos(glm::radians(l.outer_deg));
      d.cos_inner = std::cos(glm::radians(l.inner_deg));
    }
    out.push_back(d);
  }
  return out;
}

bool arrive_from_light(const DeltaLight& light, const glm::vec3& p, LightArrival& a) {
  glm::vec3 to = light.position - p;
  float d2 = glm::dot(to, to);
  if (!(d2 > 1e-20f)) return false;
  a.distance = std::sqrt(d2);
  a.dir = to / a.distance;
  float cone = 1.0f;
  if (light.has_cone) {
    // Outside the cone and inside the inner cone cone_falloff gives 0 and 1: only the band between
    // pays for its call (and its two cosines).
    float c = glm::dot(light.axis, -a.dir);
    if (c <= light.cos_outer) return false;
    if (c < light.cos_inner) cone = cone_falloff(light.desc, c);
  }
  if (cone <= 0.0f) return false;
  a.irradiance = light.desc.intensity * (cone / d2);
  return true;
}

}  // namespace envmap
