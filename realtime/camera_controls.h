#pragma once
// Interactive camera for `realtime view`: orbit, pan and zoom about the target, or fly (move the
// eye and target together, mouse-look). Pure maths on core's Camera, so it is unit-tested.
#include <glm/vec3.hpp>

#include "camera.h"

namespace envmap {

class CameraControls {
 public:
  explicit CameraControls(const Camera& initial) : initial_(initial), camera_(initial) {}
  const Camera& camera() const { return camera_; }
  void set_viewport(int width, int height);
  void reset();

  // Mouse deltas in pixels. Orbit turns the eye about the target around the scene's up vector
  // (elevation kept short of the poles); pan slides eye and target in the view plane by the
  // distance the drag covers at the target; zoom moves the eye towards the target, 10% a step.
  void orbit(float dx, float dy);
  void pan(float dx, float dy);
  void zoom(float steps);
  // Fly: move along (right, up, forward) by `move` times the target distance at the start of the
  // fly (so speed suits the scene's scale); look turns the view direction about the eye.
  void fly(const glm::vec3& move);
  void look(float dx, float dy);

 private:
  float distance() const;
  Camera initial_, camera_;
};

}  // namespace envmap
