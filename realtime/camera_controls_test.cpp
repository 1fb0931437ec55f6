// The interactive camera's maths: orbit keeps the distance to the target, pan moves eye and target
// together, zoom shortens the distance, fly keeps the view direction, reset restores the scene's.
#include <gtest/gtest.h>

#include <glm/geometric.hpp>
#include <glm/trigonometric.hpp>

#include "camera_controls.h"

namespace envmap {
namespace {

Camera scene_camera() {
  Camera c;
  c.position = {0.0f, 0.06f, 0.32f};
  c.target = {0.0f, 0.0f, 0.0f};
  c.width = 512;
  c.height = 512;
  return c;
}

TEST(CameraControls, OrbitKeepsDistanceAndTarget) {
  CameraControls cc(scene_camera());
  float d0 = glm::length(cc.camera().position - cc.camera().target);
  cc.orbit(120.0f, -40.0f);
  EXPECT_NEAR(glm::length(cc.camera().position - cc.camera().target), d0, 1e-5f);
  EXPECT_EQ(cc.camera().target, glm::vec3(0.0f));
  EXPECT_GT(glm::length(cc.camera().position - scene_camera().position), 0.01f);
  // Far past the pole: the elevation stops short of it, so the view stays defined.
  cc.orbit(0.0f, 1e5f);
  glm::vec3 dir = glm::normalize(cc.camera().position - cc.camera().target);
  EXPECT_LT(std::abs(glm::dot(dir, glm::vec3(0, 1, 0))), std::cos(glm::radians(0.5f)));
  EXPECT_GT(glm::length(cc.camera().right()), 0.99f);
}

TEST(CameraControls, PanMovesEyeAndTargetTogether) {
  CameraControls cc(scene_camera());
  cc.pan(50.0f, 0.0f);
  glm::vec3 shift = cc.camera().target - scene_camera().target;
  EXPECT_NEAR(glm::length((cc.camera().position - scene_camera().position) - shift), 0.0f, 1e-6f);
  // Dragging right moves the scene right: the camera goes left.
  EXPECT_LT(glm::dot(shift, scene_camera().right()), 0.0f);
  EXPECT_NEAR(glm::dot(shift, scene_camera().forward()), 0.0f, 1e-6f);
}

TEST(CameraControls, ZoomFlyAndReset) {
  CameraControls cc(scene_camera());
  float d0 = glm::length(cc.camera().position - cc.camera().target);
  cc.zoom(1.0f);
  EXPECT_NEAR(glm::length(cc.camera().position - cc.camera().target), 0.9f * d0, 1e-5f);
  glm::vec3 fwd = cc.camera().forward();
  cc.fly({0.0f, 0.0f, 0.1f});
  EXPECT_NEAR(glm::dot(cc.camera().forward(), fwd), 1.0f, 1e-5f);
  cc.look(30.0f, 10.0f);
  EXPECT_LT(glm::dot(cc.camera().forward(), fwd), 0.999f);
  cc.reset();
  EXPECT_EQ(cc.camera().position, scene_camera().position);
  EXPECT_EQ(cc.camera().target, scene_camera().target);
}

}  // namespace
}  // namespace envmap
