#pragma once
// The one pinhole camera type. rt-reference and realtime both derive their view from it, so a
// pixel means the same ray in both renderers: pixel (x, y), y down from the top row, looks along
// ray_direction(x + 0.5, y + 0.5).
#include <glm/geometric.hpp>
#include <glm/mat4x4.hpp>
#include <glm/vec3.hpp>

namespace envmap {

struct Camera {
  glm::vec3 position{0.0f, 0.0f, 1.0f};
  glm::vec3 target{0.0f};
  glm::vec3 up{0.0f, 1.0f, 0.0f};
  float fov_y_deg = 45.0f;
  int width = 512, height = 512;

  glm::vec3 forward() const { return glm::normalize(target - position); }
  glm::vec3 right() const { return glm::normalize(glm::cross(forward(), up)); }
  glm::vec3 true_up() const { return glm::cross(right(), forward()); }
  float aspect() const { return float(width) / float(height); }

  // Unit direction through continuous film position (px, py) in pixels.
  glm::vec3 ray_direction(float px, float py) const;
  glm::mat4 view_matrix() const;
  glm::mat4 projection_matrix(float z_near, float z_far) const;  // OpenGL clip space
};

}  // namespace envmap
