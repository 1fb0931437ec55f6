#include "camera.h"

#include <cmath>

#include <glm/gtc/matrix_transform.hpp>

namespace envmap {

glm::vec3 Camera::ray_direction(float px, float py) const {
  float t = std::tan(glm::radians(fov_y_deg) * 0.5f);
  float sx = (2.0f * px / width - 1.0f) * t * aspect();
  float sy = (1.0f - 2.0f * py / height) * t;
  return glm::normalize(forward() + sx * right() + sy * true_up());
}

glm::mat4 Camera::view_matrix() const { return glm::lookAt(position, target, up); }

glm::mat4 Camera::projection_matrix(float z_near, float z_far) const {
  return glm::perspective(glm::radians(fov_y_deg), aspect(), z_near, z_far);
}

}  // namespace envmap
