#pragma once
// The environment proxy's distance cube from footage depth (issue 16 §2.3): how far the tissue lies
// from the capture point in each direction, so that both renderers place the wall, the floor and
// the organs the footage saw where they are (scene.h environment.proxy.distance), not on a sphere.
#include <vector>

#include <glm/mat3x3.hpp>
#include <glm/vec3.hpp>

#include "cubemap.h"

namespace envmap {

// A size x size cube in the map's frame (world_to_map: the environment's world -> map rotation):
// each texel the median distance from `capture` of the seen world points whose direction falls in
// it; a texel no point falls in takes its nearest seen texel's (by angle). Every channel holds the
// distance. Throws when no point is given.
CubeMap distance_cube(const std::vector<glm::vec3>& seen, const glm::vec3& capture, const glm::mat3& world_to_map, int size);

}  // namespace envmap
