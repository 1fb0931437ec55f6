#pragma once
// Embree 3 wrapper: one static triangle BVH over a Mesh, used by the path tracer and by the
// per-vertex ambient-occlusion bake.
#include <cstdint>

#include <embree3/rtcore.h>
#include <glm/vec3.hpp>

#include "mesh.h"

namespace envmap {

struct Hit {
  float t = 0.0f;
  uint32_t triangle = 0;
  float u = 0.0f, v = 0.0f;  // barycentrics of vertices 1 and 2
};

class RayTracer {
 public:
  // robust: Embree's watertight mode (RTC_SCENE_FLAG_ROBUST). The fast default lets about one path
  // in a million through the shared edges of a closed mesh (measured: a closed sphere furnace in an
  // environment of 1e6 read 2.2 instead of 1.0); a closed enclosure needs it, open scenes do not.
  explicit RayTracer(const Mesh& mesh, bool robust = false);
  ~RayTracer();
  RayTracer(const RayTracer&) = delete;
  RayTracer& operator=(const RayTracer&) = delete;

  // Nearest hit in (t_near, t_far); false when the ray escapes.
  bool intersect(const glm::vec3& origin, const glm::vec3& dir, float t_near, float t_far, Hit& hit) const;
  bool occluded(const glm::vec3& origin, const glm::vec3& dir, float t_near, float t_far) const;

  RTCDevice device() const { return device_; }
  RTCScene scene() const { return scene_; }

 private:
  RTCDevice device_ = nullptr;
  RTCScene scene_ = nullptr;
};

}  // namespace envmap
