#pragma once
// The scene's environment as a cube map, whatever the file holds: both renderers light with the
// same texels. Intensity is applied here; rotation is applied by the renderers at lookup time
// (world direction -> environment direction).
#include <glm/vec3.hpp>

#include "cubemap.h"
#include "scene.h"

namespace envmap {

// Equirect files are resampled to a cube of face size `equirect_face` (0: width / 4).
CubeMap load_environment(const EnvironmentDesc& env, int equirect_face = 0, int constant_face = 8);

// World direction -> direction in the environment's own frame (undoes rotation_deg about +y).
glm::vec3 environment_lookup_direction(const EnvironmentDesc& env, const glm::vec3& world_dir);

}  // namespace envmap
