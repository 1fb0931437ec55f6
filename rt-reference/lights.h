#pragma once
// The emitters: the environment as an infinitely distant light, importance-sampled by texel
// luminance times solid angle, and the delta lights (point, spot, scope) of the scene.
#include <vector>

#include <glm/vec3.hpp>

#include "cubemap.h"
#include "sampling.h"
#include "scene.h"

namespace envmap {

class EnvironmentLight {
 public:
  // `cube` already carries the scene's intensity (load_environment); desc gives the rotation.
  EnvironmentLight(CubeMap cube, const EnvironmentDesc& desc);

  glm::vec3 radiance(const glm::vec3& world_dir) const;
  // A world direction with probability density pdf (solid angle). False when the map is black.
  bool sample(float u_texel, float u1, float u2, glm::vec3& world_dir, float& pdf) const;
  float pdf(const glm::vec3& world_dir) const;
  const CubeMap& cube() const { return cube_; }

 private:
  CubeMap cube_;
  EnvironmentDesc to_env_, to_world_;  // rotations: world -> environment frame, and back
  Distribution texels_;                // face-major, then row, then column
};

// A delta light as seen from a surface point.
struct LightArrival {
  glm::vec3 dir{0.0f};        // unit, from the point towards the light
  float distance = 0.0f;
  glm::vec3 irradiance{0.0f};  // at normal incidence: I * cone / d^2
};

// A delta light with what every shading point needs worked out once per render: its position and
// axis (the scope's from the camera) and its cone's cosines.
struct DeltaLight {
  LightDesc desc;
  glm::vec3 position{0.0f}, axis{0.0f};
  bool has_cone = false;
  float cos_outer = -1.0f, cos_inner = -1.0f;
};
std::vector<DeltaLight> delta_lights(const Scene& scene);

// False when the light cannot reach p (coincident, or outside its cone). The cone weight is
// cone_falloff's, bit for bit.
bool arrive_from_light(const DeltaLight& light, const glm::vec3& p, LightArrival& a);

}  // namespace envmap
