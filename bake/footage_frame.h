#pragma once
// Where an environment baked from a `bake synth --cavity` sequence sits in that cavity's world
// (issue 16 §2): `bake cubemap --mapping sphere` writes the cube in its mosaic's reference camera
// (orientation.json); the sequence's poses.json gives that camera's rotation and centre, and its
// depth map how far the tissue it saw lies. bake scene turns these into the scene's environment
// "orientation" and, on request, its "proxy" sphere.
#include <filesystem>
#include <vector>

#include <glm/mat3x3.hpp>
#include <glm/vec3.hpp>

namespace envmap {

struct FootageFrame {
  glm::mat3 orientation{1.0f};  // the cube's axes in the world (scene.h EnvironmentDesc::orientation)
  glm::vec3 capture{0.0f};      // the reference camera's centre (world, m): where the cube is seen from
  std::vector<glm::vec3> seen;  // world points the frames' depth maps see (every 4th pixel and row)
};

// cube_dir holds orientation.json (naming the reference frame); cavity_dir is the sequence it was
// baked from (poses.json, depth_NNN.exr beside each frame_NNN.png). Errors name the file.
FootageFrame footage_frame(const std::filesystem::path& cube_dir, const std::filesystem::path& cavity_dir);

// The median distance from p to the points: the radius of a proxy sphere about p.
float median_distance(const std::vector<glm::vec3>& points, const glm::vec3& p);

}  // namespace envmap
