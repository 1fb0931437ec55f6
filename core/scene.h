#pragma once
// The scene description read by both renderers, and its one loader. Units are metres and linear
// radiance; paths in the file are relative to the file and are stored here resolved.
//
// Example (scenes/liver/scene.json):
// {
//   "camera": {"position": [0, 0.06, 0.32], "target": [0, 0, 0], "up": [0, 1, 0],
//              "fov_y_deg": 50, "resolution": [512, 512]},
//   "mesh": {"obj": "liver.obj", "translate": [0,0,0], "rotate_deg": [0,0,0], "scale": 1,
//            "ao": "liver.ao.json"},
//   "material": {"base_texture": "liver_albedo.png", "roughness": 0.15, "ior": 1.38,
//                "seed": {"ambient": 0.2, "diffuse": 0.4, "specular": 0.4, "phong_exponent": 80}},
//   "lights": [{"type": "scope", "intensity": [0.02, 0.02, 0.02]}],
//   "environment": {"cube": "env/cube", "intensity": 1, "rotation_deg": 0, "ibl": "env/ibl"},
//   "background": "skybox"
// }
// An optional "enclosure" (a cavity around the liver, the global-illumination truth of issue 16)
// is a second mesh with its own material, in one object: {"obj", "translate", "rotate_deg",
// "scale", "base_texture" | "base_color", "roughness", "ior"}.
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <glm/mat3x3.hpp>
#include <glm/mat4x4.hpp>
#include <glm/vec3.hpp>

#include "camera.h"
#include "cubemap.h"

namespace envmap {

struct MeshDesc {
  std::filesystem::path obj;
  glm::vec3 translate{0.0f};
  glm::vec3 rotate_deg{0.0f};  // applied as X, then Y, then Z
  float scale = 1.0f;
  std::filesystem::path ao;    // optional per-vertex ambient occlusion from `bake ibl`
  glm::mat4 transform() const;  // translate * Rz * Ry * Rx * scale
};

// The thesis's local-lighting weights (seed mode).
struct SeedWeights {
  float ambient = 0.2f, diffuse = 0.4f, specular = 0.4f, phong_exponent = 80.0f;
};

struct MaterialDesc {
  std::filesystem::path base_texture;       // empty: use base_color
  glm::vec3 base_color{0.5f, 0.2f, 0.15f};  // linear albedo
  float roughness = 0.15f;                  // GGX alpha (core/brdf.h)
  float ior = 1.38f;                        // coat index of refraction
  SeedWeights seed;
};

// A second mesh around the first, with its own material (no seed weights, no AO). The path tracer
// renders it as geometry; the real-time renderer does not draw it.
struct EnclosureDesc {
  MeshDesc mesh;
  MaterialDesc material;
};

enum class LightType { kPoint, kSpot, kScope };

struct LightDesc {
  LightType type = LightType::kPoint;
  glm::vec3 intensity{1.0f};  // radiant intensity, W/sr per channel; falls off as 1/d^2
  glm::vec3 position{0.0f};   // point, spot (the scope light sits at the camera)
  glm::vec3 direction{0.0f, -1.0f, 0.0f};  // spot (the scope looks along the camera)
  float inner_deg = 0.0f;     // spot/scope cone: full intensity inside inner,
  float outer_deg = 180.0f;   // smooth falloff to zero at outer; 180 = no cone
};

enum class EnvironmentKind { kCube, kEquirect, kConstant };

struct EnvironmentDesc {
  EnvironmentKind kind = EnvironmentKind::kConstant;
  std::filesystem::path path;  // cube folder or equirect image
  glm::vec3 constant{0.0f};    // radiance for kConstant
  float intensity = 1.0f;
  float rotation_deg = 0.0f;   // about +y
  // Optional "orientation": 9 numbers, row-major, a rotation: the map's axes in the world
  // (world = Ry(rotation_deg) * orientation * map direction). A map baked from footage is in its
  // reference camera's frame; this puts it in the scene's.
  glm::mat3 orientation{1.0f};
  std::filesystem::path ibl;   // optional `bake ibl` output folder
  // Optional "proxy": {"center": [x, y, z], "radius": r, "capture": [x, y, z]}: the map is what
  // the point `capture` (default: the centre) sees of a sphere of radius r (metres) about
  // `center`, not a view at infinity. Both renderers then look a ray up by the direction from the
  // capture point to where the ray leaves the sphere (a local reflection probe's parallax
  // correction). Without "proxy" (radius 0 here) the map is at infinity.
  glm::vec3 proxy_center{0.0f};
  glm::vec3 proxy_capture{0.0f};
  float proxy_radius = 0.0f;
  // Optional proxy "distance": a cube folder (px ... nz) whose first channel is the distance in
  // metres from `capture` to what it saw, per map direction. The proxy is then that surface, not
  // the sphere (core proxy_direction); the sphere stays its bound. Loaded with the scene.
  std::filesystem::path proxy_distance;
  std::shared_ptr<const CubeMap> proxy_distance_map;
};

enum class Background { kSkybox, kSkydome };

struct Scene {
  std::filesystem::path file;  // the scene file itself
  Camera camera;
  MeshDesc mesh;
  MaterialDesc material;
  std::optional<EnclosureDesc> enclosure;
  std::vector<LightDesc> lights;
  EnvironmentDesc environment;
  Background background = Background::kSkybox;

  // World-space position and direction of a light (the scope light follows the camera).
  glm::vec3 light_position(const LightDesc& l) const;
  glm::vec3 light_direction(const LightDesc& l) const;
};

class JsonObject;
// o[key]: 9 numbers, row-major, that make a rotation (orthonormal to 1e-4, determinant +1); an
// error names the file and the key (environment.orientation, a cube's orientation.json).
glm::mat3 read_rotation(const JsonObject& o, const std::string& key);

// Parses and validates a scene. Any problem throws Error("<file>", "<json.path>: <reason>").
Scene load_scene(const std::filesystem::path& file);
Scene parse_scene(const std::string& json_text, const std::filesystem::path& file);

// Cone attenuation of a spot/scope light for the cosine between its axis and the light-to-point
// direction: 1 inside inner_deg, 0 outside outer_deg, smoothstep between.
float cone_falloff(const LightDesc& l, float cos_angle);

const char* to_string(LightType t);
const char* to_string(Background b);

}  // namespace envmap
