#include "environment.h"

#include <algorithm>
#include <cmath>

#include <glm/geometric.hpp>
#include <glm/matrix.hpp>
#include <glm/trigonometric.hpp>

namespace envmap {

CubeMap load_environment(const EnvironmentDesc& env, int equirect_face, int constant_face) {
  CubeMap cube;
  if (env.kind == EnvironmentKind::kCube) {
    cube = load_cubemap(env.path);
  } else if (env.kind == EnvironmentKind::kEquirect) {
    Image eq = read_image(env.path, {true, 3});
    cube = cubemap_from_equirect(eq, equirect_face > 0 ? equirect_face : std::max(8, eq.width / 4));
  } else {
    cube = constant_cubemap(env.constant, constant_face);
  }
  if (env.intensity != 1.0f)
    for (auto& f : cube.faces)
      for (float& v : f.pixels) v *= env.intensity;
  return cube;
}

glm::vec3 environment_lookup_direction(const EnvironmentDesc& env, const glm::vec3& world_dir) {
  glm::vec3 d = world_dir;
  if (env.rotation_deg != 0.0f) {
    float a = glm::radians(-env.rotation_deg), c = std::cos(a), s = std::sin(a);
    d = {c * d.x + s * d.z, d.y, -s * d.x + c * d.z};
  }
  return glm::transpose(env.orientation) * d;
}

glm::mat3 environment_to_map(const EnvironmentDesc& env) {
  return glm::mat3(environment_lookup_direction(env, {1, 0, 0}), environment_lookup_direction(env, {0, 1, 0}),
                   environment_lookup_direction(env, {0, 0, 1}));
}

namespace {

bool sphere_exit(const glm::vec3& center, float radius, const glm::vec3& origin, const glm::vec3& dir, glm::vec3& exit) {
  const glm::vec3 o = origin - center;
  const float b = glm::dot(o, dir), c = glm::dot(o, o) - radius * radius;
  const float disc = b * b - c;
  if (disc < 0.0f) return false;
  const float t = -b + std::sqrt(disc);  // the far root: where the ray leaves the sphere
  if (!(t > 0.0f)) return false;
  exit = origin + t * dir;
  return true;
}

}  // namespace

bool proxy_exit(const EnvironmentDesc& env, const glm::vec3& origin, const glm::vec3& dir, glm::vec3& exit) {
  if (!(env.proxy_radius > 0.0f)) return false;
  return sphere_exit(env.proxy_center, env.proxy_radius, origin, dir, exit);
}

float proxy_distance_at(const EnvironmentDesc& env, const glm::vec3& world_dir) {
  return env.proxy_distance_map->sample(environment_lookup_direction(env, world_dir)).x;
}

glm::vec3 distance_proxy_point(const EnvironmentDesc& env, const glm::vec3& origin, const glm::vec3& dir) {
  // The root in t of g(t) = |x - c| - D(x - c), x = origin + t dir: two fixed-point steps (each
  // leaves the sphere about c of the distance last looked up, from the ray's own direction), then
  // secant steps on g, which converge where the fixed point crawls (an origin far from c:
  // 0.0072 of the radius off after 6 fixed-point steps against the texels' own 0.0027).
  const glm::vec3 c = env.proxy_capture;
  auto g = [&](float t) {
    const glm::vec3 q = origin + t * dir - c;
    const float len = glm::length(q);
    return len > 0.0f ? len - proxy_distance_at(env, q / len) : -proxy_distance_at(env, dir);
  };
  auto exit_t = [&](const glm::vec3& w, float& t) {
    glm::vec3 x;
    if (!sphere_exit(c, proxy_distance_at(env, w), origin, dir, x)) return false;
    t = glm::dot(x - origin, dir);
    return true;
  };
  // The bounding sphere caps every step: a surface that is not star-convex from the origin (an
  // organ before the wall) can send the secant past it.
  glm::vec3 bound;
  if (!proxy_exit(env, origin, dir, bound)) return c + proxy_distance_at(env, dir) * dir;  // as the sphere: dir
  const float t_max = glm::dot(bound - origin, dir);
  float t0 = 0.0f, t1 = 0.0f;
  if (!exit_t(dir, t0)) return c + proxy_distance_at(env, dir) * dir;
  t0 = std::min(t0, t_max);
  const glm::vec3 x0 = origin + t0 * dir - c;
  if (!exit_t(glm::normalize(x0), t1)) t1 = t0;
  t1 = std::min(t1, t_max);
  float g0 = g(t0), g1 = g(t1);
  for (int k = 2; k < kProxyDistanceSteps && g1 != g0 && std::abs(g1) > 1e-7f; ++k) {
    const float t2 = std::clamp(t1 - g1 * (t1 - t0) / (g1 - g0), 0.0f, t_max);
    t0 = t1;
    g0 = g1;
    t1 = t2;
    g1 = g(t1);
  }
  const glm::vec3 q = origin + t1 * dir - c;
  const float len = glm::length(q);
  const glm::vec3 w = len > 0.0f ? q / len : dir;
  return c + proxy_distance_at(env, w) * w;
}

glm::vec3 proxy_direction(const EnvironmentDesc& env, const glm::vec3& origin, const glm::vec3& dir) {
  if (env.proxy_distance_map && env.proxy_radius > 0.0f) {
    const glm::vec3 q = distance_proxy_point(env, origin, dir) - env.proxy_capture;
    const float len = glm::length(q);
    return len > 0.0f ? q / len : dir;
  }
  glm::vec3 q;
  if (!proxy_exit(env, origin, dir, q)) return dir;
  q -= env.proxy_capture;
  const float len = glm::length(q);
  return len > 0.0f ? q / len : dir;
}

}  // namespace envmap
