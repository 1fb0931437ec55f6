#include "environment.h"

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

bool proxy_exit(const EnvironmentDesc& env, const glm::vec3& origin, const glm::vec3& dir, glm::vec3& exit) {
  if (!(env.proxy_radius > 0.0f)) return false;
  const glm::vec3 o = origin - env.proxy_center;
  const float b = glm::dot(o, dir), c = glm::dot(o, o) - env.proxy_radius * env.proxy_radius;
  const float disc = b * b - c;
  if (disc < 0.0f) return false;
  const float t = -b + std::sqrt(disc);  // the far root: where the ray leaves the sphere
  if (!(t > 0.0f)) return false;
  exit = origin + t * dir;
  return true;
}

glm::vec3 proxy_direction(const EnvironmentDesc& env, const glm::vec3& origin, const glm::vec3& dir) {
  glm::vec3 q;
  if (!proxy_exit(env, origin, dir, q)) return dir;
  q -= env.proxy_capture;
  const float len = glm::length(q);
  return len > 0.0f ? q / len : dir;
}

}  // namespace envmap
