#include "camera_controls.h"

#include <algorithm>
#include <cmath>

#include <glm/geometric.hpp>
#include <glm/gtc/matrix_transform.hpp>

namespace envmap {

static constexpr float kRadiansPerPixel = 0.005f;

void CameraControls::set_viewport(int width, int height) {
  camera_.width = initial_.width = std::max(width, 1);
  camera_.height = initial_.height = std::max(height, 1);
}

void CameraControls::reset() { camera_ = initial_; }

float CameraControls::distance() const { return glm::length(camera_.target - camera_.position); }

static glm::vec3 rotate(const glm::vec3& v, const glm::vec3& axis, float angle) {
  return glm::vec3(glm::rotate(glm::mat4(1.0f), angle, axis) * glm::vec4(v, 0.0f));
}

// Turns `offset` (a vector from a pivot) by yaw about `up` and pitch about the view's right axis,
// stopping 1 degree short of the poles so lookAt stays defined.
static glm::vec3 yaw_pitch(glm::vec3 offset, const glm::vec3& up, float yaw, float pitch) {
  glm::vec3 u = glm::normalize(up);
  offset = rotate(offset, u, yaw);
  glm::vec3 right = glm::cross(offset, u);
  if (glm::length(right) < 1e-9f) return offset;
  float len = glm::length(offset);
  float elevation = std::asin(std::clamp(glm::dot(offset / len, u), -1.0f, 1.0f));
  const float limit = glm::radians(89.0f);
  float target = std::clamp(elevation + pitch, -limit, limit);
  return rotate(offset, glm::normalize(right), target - elevation);
}

void CameraControls::orbit(float dx, float dy) {
  glm::vec3 offset = camera_.position - camera_.target;
  camera_.position = camera_.target + yaw_pitch(offset, camera_.up, -dx * kRadiansPerPixel, dy * kRadiansPerPixel);
}

void CameraControls::pan(float dx, float dy) {
  // A pixel at the target's depth spans 2 d tan(fov/2) / height.
  float scale = 2.0f * distance() * std::tan(glm::radians(camera_.fov_y_deg) * 0.5f) / float(camera_.height);
  glm::vec3 shift = (-dx * camera_.right() + dy * camera_.true_up()) * scale;
  camera_.position += shift;
  camera_.target += shift;
}

void CameraControls::zoom(float steps) {
  float d = distance() * std::pow(0.9f, steps);
  d = std::max(d, 1e-4f);
  camera_.position = camera_.target - camera_.forward() * d;
}

void CameraControls::fly(const glm::vec3& move) {
  float scale = glm::length(initial_.target - initial_.position);
  glm::vec3 shift = (move.x * camera_.right() + move.y * camera_.true_up() + move.z * camera_.forward()) * scale;
  camera_.position += shift;
  camera_.target += shift;
}

void CameraControls::look(float dx, float dy) {
  glm::vec3 offset = camera_.target - camera_.position;
  camera_.target = camera_.position + yaw_pitch(offset, camera_.up, -dx * kRadiansPerPixel, -dy * kRadiansPerPixel);
}

}  // namespace envmap
