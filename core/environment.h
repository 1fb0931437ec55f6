#pragma once
// The scene's environment as a cube map, whatever the file holds: both renderers light with the
// same texels. Intensity is applied here; rotation is applied by the renderers at lookup time
// (world direction -> environment direction).
#include <glm/mat3x3.hpp>
#include <glm/vec3.hpp>

#include "cubemap.h"
#include "scene.h"

namespace envmap {

// Equirect files are resampled to a cube of face size `equirect_face` (0: width / 4).
CubeMap load_environment(const EnvironmentDesc& env, int equirect_face = 0, int constant_face = 8);

// World direction -> direction in the environment's own frame (undoes rotation_deg about +y, then
// the orientation).
glm::vec3 environment_lookup_direction(const EnvironmentDesc& env, const glm::vec3& world_dir);
// The same as a matrix (world -> map); its transpose takes map directions to the world.
glm::mat3 environment_to_map(const EnvironmentDesc& env);

// The world direction to look the map up by, for a ray from `origin` along unit `dir`: `dir`
// itself at infinity; with a proxy sphere, the direction from its capture point to where the ray
// leaves it (for an origin inside; outside, where it leaves after crossing it, or `dir` when it
// misses).
// With the proxy's distance cube, the direction from the capture point to where the ray meets that
// surface instead (distance_proxy_point).
glm::vec3 proxy_direction(const EnvironmentDesc& env, const glm::vec3& origin, const glm::vec3& dir);
// The distance cube's surface, capture + D(w) w: where a ray from `origin` (inside it; from
// outside, the search still ends on the ray within the bounding sphere, not on a defined crossing)
// along unit `dir` meets it, in kProxyDistanceSteps steps (two fixed-point, then secant; shaders/brdf.glsl
// takes the same).
constexpr int kProxyDistanceSteps = 6;
glm::vec3 distance_proxy_point(const EnvironmentDesc& env, const glm::vec3& origin, const glm::vec3& dir);
// The distance D(w) the proxy's cube holds for world direction w.
float proxy_distance_at(const EnvironmentDesc& env, const glm::vec3& world_dir);
// Where a ray from `origin` along unit `dir` leaves the proxy sphere (the far root, t > 0); false
// when there is no proxy or the ray misses it.
bool proxy_exit(const EnvironmentDesc& env, const glm::vec3& origin, const glm::vec3& dir, glm::vec3& exit);

}  // namespace envmap
