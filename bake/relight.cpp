#include "relight.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <glm/geometric.hpp>
#include <glm/matrix.hpp>

#include "brdf.h"
#include "environment.h"
#include "error.h"

namespace envmap {
namespace {

// Irradiance per unit intensity at surface point q (unit normal n) from a light at l: the cosine
// and inverse-square falloff, without the cone.
float point_irradiance(const glm::vec3& q, const glm::vec3& n, const glm::vec3& l) {
  const glm::vec3 d = l - q;
  const float d2 = std::max(glm::dot(d, d), 1e-8f);
  return std::max(0.0f, glm::dot(n, d) / std::sqrt(d2)) / d2;
}

// Where the texel seen along world direction w from the capture point lies, and its normal (unit,
// towards the capture point's side): on the proxy sphere; or with the proxy's distance cube, on
// that surface, its normal from the surface points half a texel to either side in two directions.
bool texel_surface(const EnvironmentDesc& e, const glm::vec3& w, float step, glm::vec3& q, glm::vec3& n) {
  const glm::vec3 c = e.proxy_capture;
  if (!e.proxy_distance_map) {
    if (!proxy_exit(e, c, w, q)) return false;  // never: the capture point lies inside
    n = -glm::normalize(q - e.proxy_center);
    return true;
  }
  auto at = [&](const glm::vec3& d) { const glm::vec3 u = glm::normalize(d); return c + proxy_distance_at(e, u) * u; };
  q = at(w);
  const glm::vec3 t1 = glm::normalize(glm::cross(std::abs(w.y) < 0.9f ? glm::vec3(0, 1, 0) : glm::vec3(1, 0, 0), w)), t2 = glm::cross(w, t1);
  const glm::vec3 g = glm::cross(at(w + step * t1) - at(w - step * t1), at(w + step * t2) - at(w - step * t2));
  const float len = glm::length(g);
  n = len > 0.0f ? g / len : -w;
  if (glm::dot(n, c - q) < 0.0f) n = -n;
  return true;
}

// One texel of the proxy as the footage filmed it and as the scene's lights light it.
struct TexelLight {
  float filmed = 0.0f;  // irradiance per unit intensity from the capturing scope
  float lit = 0.0f;     // irradiance from the scene's lights (their intensities' grey mean)
  float area = 0.0f;    // the proxy's area the texel covers, per steradian it subtends
};

// The texel seen along world direction w from the capture point.
TexelLight texel_light(const Scene& s, const glm::vec3& w, float step) {
  const EnvironmentDesc& e = s.environment;
  glm::vec3 q, n;
  if (!texel_surface(e, w, step, q, n)) return {};
  const float t = glm::length(q - e.proxy_capture);
  TexelLight out;
  // As filmed: the scope at the capturing camera. Its cone and vignetting are in the footage
  // already; a floor on the cosine keeps grazing texels from blowing up.
  out.filmed = std::max(point_irradiance(q, n, e.proxy_capture), 0.2f / std::max(t * t, 1e-8f));
  out.area = t * t / std::max(glm::dot(n, -w), 0.2f);  // the same floor, for the same grazing texels
  for (const LightDesc& l : s.lights) {
    const glm::vec3 p = s.light_position(l);
    const glm::vec3 to_q = glm::normalize(q - p);
    const float cone = cone_falloff(l, glm::dot(glm::normalize(s.light_direction(l)), to_q));
    const float luminance = (l.intensity.x + l.intensity.y + l.intensity.z) / 3.0f;
    out.lit += luminance * cone * point_irradiance(q, n, p);
  }
  return out;
}

}  // namespace

CubeMap relight_for_scene(const CubeMap& cube, const Scene& scene, const RelightOptions& options) {
  if (!(scene.environment.proxy_radius > 0.0f)) throw Error(scene.file.string(), "environment: relighting needs a proxy sphere");
  // The footage's scope: the scene's scope light, whose intensity (its channels' mean: the gain is
  // grey) therefore cancels.
  const auto scope = std::find_if(scene.lights.begin(), scene.lights.end(), [](const LightDesc& l) { return l.type == LightType::kScope; });
  if (scope == scene.lights.end()) throw Error(scene.file.string(), "lights: relighting needs the scope light (the footage's own)");
  const float filmed_intensity = (scope->intensity.x + scope->intensity.y + scope->intensity.z) / 3.0f;
  if (!(filmed_intensity > 0.0f)) throw Error(scene.file.string(), "lights: the scope light has no intensity (the footage's own light)");
  const glm::mat3 to_world = glm::transpose(environment_to_map(scene.environment));
  const int n = cube.size;
  // Half a texel of the distance cube (its faces span 2 units of the tangent plane).
  const float step = scene.environment.proxy_distance_map ? 1.0f / float(scene.environment.proxy_distance_map->size) : 0.0f;
  std::vector<TexelLight> light(size_t(6) * n * n);
  glm::dvec3 albedo_area(0.0), bounce_area(0.0);
  double area = 0.0;
  for (int f = 0; f < 6; ++f)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        TexelLight& l = light[(size_t(f) * n + y) * n + x];
        l = texel_light(scene, glm::normalize(to_world * cube_texel_direction(f, x, y, n)), step);
        if (!(l.filmed > 0.0f)) continue;
        // The texel's albedo; a texel the fill copied from brighter tissue could exceed 1, and an
        // albedo of 1 would make the bounce diverge.
        const glm::dvec3 rho = glm::clamp(glm::dvec3(cube.faces[f].rgb(x, y)) * double(kPi / (l.filmed * filmed_intensity)), 0.0, 0.95);
        // glm::clamp passes NaN: one bad texel would reach every texel through the bounce.
        if (!std::isfinite(rho.x + rho.y + rho.z)) continue;
        const double da = double(l.area) * cube_texel_solid_angle(x, y, n);
        albedo_area += da * rho;
        bounce_area += da * rho * double(l.lit);
        area += da;
      }
  // The integrating sphere's bounced irradiance, alike at every wall point (relight.h).
  const glm::vec3 bounced = options.interreflection && area > 0.0 ? glm::vec3((bounce_area / area) / (1.0 - albedo_area / area)) : glm::vec3(0.0f);
  CubeMap out = cube;
  for (int f = 0; f < 6; ++f)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        const TexelLight& l = light[(size_t(f) * n + y) * n + x];
        const glm::vec3 v = cube.faces[f].rgb(x, y);
        out.faces[f].set_rgb(x, y, l.filmed > 0.0f ? v * (glm::vec3(l.lit) + bounced) / (l.filmed * filmed_intensity) : glm::vec3(0.0f));
      }
  return out;
}

}  // namespace envmap
