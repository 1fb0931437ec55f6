#include "environment.h"

#include <cmath>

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

glm::vec3 environment_lookup_direction(const EnvironmentDesc& env, const glm::vec3& d) {
  if (env.rotation_deg == 0.0f) return d;
  float a = glm::radians(-env.rotation_deg), c = std::cos(a), s = std::sin(a);
  return {c * d.x + s * d.z, d.y, -s * d.x + c * d.z};
}

}  // namespace envmap
