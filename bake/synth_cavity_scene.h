#pragma once
// The cavity scene of `bake synth --cavity` (see synth_cavity.h): its meshes, the ray cast and the
// shading. Internal to the generator and its tests.
#include <cstdint>
#include <memory>
#include <vector>

#include <glm/vec3.hpp>

#include "mesh.h"
#include "raytrace.h"

namespace envmap::cavity {

// Object ids, one per triangle: the wall, the organs, then the instruments.
constexpr int kWall = 0;
constexpr int kOrgans = 3;
constexpr int kFirstInstrument = 16;
constexpr int kMaxInstruments = 4;

// The material (core/brdf.h): a wet coat sharper than the liver scene's (alpha 0.15), so that the
// highlights are small and bright as on real tissue.
constexpr float kCoatAlpha = 0.06f;
constexpr float kCoatIor = 1.38f;
constexpr float kLightIntensity = 0.012f;  // W/sr of the scope light (and of the truth cube's light)
constexpr float kConeInnerDeg = 25.0f, kConeOuterDeg = 50.0f;

struct Organ {
  glm::vec3 centre, semi_axes, tint;  // tint: the organ's own colour
};

struct Scene {
  uint32_t seed = 1;
  Mesh mesh;                    // the wall (object 0, wound and shaded inwards) then the organs
  std::vector<uint8_t> object;  // per triangle of mesh
  std::unique_ptr<RayTracer> tracer;
  std::vector<Organ> organs;
  glm::vec3 trocar{0.0f};       // the scope's pivot, on the wall
  glm::vec3 env_point{0.0f};    // where the truth cube is seen from: the organs' ring centre
  glm::vec3 aim{0.0f};          // the scope's axis at yaw = pitch = 0 (unit, from the trocar)
  std::vector<glm::vec3> ports; // the instruments' entry points, on the wall
};

// The wall's surface along unit direction d from the origin, and organ k's along d from its centre.
glm::vec3 wall_surface(uint32_t seed, const glm::vec3& d);
glm::vec3 organ_surface(uint32_t seed, const Organ& o, int k, const glm::vec3& d);
// grid: quads per cube-face edge of the wall (the organs get 5/8 of it).
Scene make_scene(uint32_t seed, int grid);
// True when p is inside organ k's displaced ellipsoid.
bool inside_organ(const Scene& s, int k, const glm::vec3& p);

// Grey metal shafts (radius 2.5 mm, a conical jaw) from each port to its tip, object ids
// kFirstInstrument + k.
struct Tools {
  Mesh mesh;
  std::vector<uint8_t> object;
  std::unique_ptr<RayTracer> tracer;  // null when there are none
};
Tools make_tools(const std::vector<glm::vec3>& ports, const std::vector<glm::vec3>& tips);

struct SurfacePoint {
  float t = 0.0f;         // ray distance (unit direction)
  glm::vec3 p{0.0f}, n{0.0f};  // point and shading normal (facing the ray's origin)
  int object = -1;
};
// The first surface along the ray (the cavity, then the tools if given). False only for a ray
// that leaves the closed wall (never, from inside).
bool trace(const Scene& s, const Tools* tools, const glm::vec3& origin, const glm::vec3& dir, SurfacePoint& hit);

glm::vec3 albedo(const Scene& s, const SurfacePoint& hit);
struct Shading {
  glm::vec3 diffuse{0.0f}, specular{0.0f};
};
// Radiance towards `eye` from the hit, lit by an isotropic point light of kLightIntensity at the
// eye (inverse-square, no cone: the caller applies the scope's beam).
Shading shade(const Scene& s, const SurfacePoint& hit, const glm::vec3& eye);

}  // namespace envmap::cavity
