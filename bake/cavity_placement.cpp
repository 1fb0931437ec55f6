#include "cavity_placement.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <glm/geometric.hpp>
#include <glm/trigonometric.hpp>

#include "error.h"
#include "json_reader.h"
#include "raytrace.h"

namespace fs = std::filesystem;

namespace envmap {

namespace {

// What poses.json says about the cavity (bake/synth_cavity.cpp writes it).
struct CavityInfo {
  glm::vec3 env_point{0.0f}, trocar{0.0f};
  float coat_alpha = 0.06f, coat_ior = 1.38f, light_intensity = 0.012f, cone_inner = 25.0f, cone_outer = 50.0f;
};

CavityInfo read_cavity_info(const fs::path& poses_file) {
  nlohmann::json j = read_json_file(poses_file);
  const std::string name = poses_file.string();
  JsonObject root(j, name, "");
  CavityInfo c;
  c.env_point = root.object("environment").vec3("point");
  c.trocar = root.vec3("trocar");
  JsonObject scene = root.object("scene");
  c.coat_alpha = float(scene.number("coat_alpha", 0.0, 1.0, true, false));
  c.coat_ior = float(scene.number("coat_ior", 1.0, 3.0));
  c.light_intensity = float(scene.number("light_intensity_w_sr", 0.0, 1e6));
  const nlohmann::json& cone = scene.raw("light_cone_deg");
  if (!cone.is_array() || cone.size() != 2 || !cone[0].is_number() || !cone[1].is_number() || cone[0].get<double>() < 0 ||
      cone[0].get<double>() > cone[1].get<double>() || cone[1].get<double>() > 180)
    scene.fail("light_cone_deg", "expected [inner, outer] degrees, 0 <= inner <= outer <= 180");
  c.cone_inner = cone[0].get<float>();
  c.cone_outer = cone[1].get<float>();
  if (glm::length(c.trocar - c.env_point) < 1e-6f) root.fail("trocar", "coincides with environment.point");
  return c;
}

glm::vec3 box_centre(const Mesh& m) {
  glm::vec3 lo(std::numeric_limits<float>::max()), hi(-std::numeric_limits<float>::max());
  for (const glm::vec3& p : m.positions) {
    lo = glm::min(lo, p);
    hi = glm::max(hi, p);
  }
  return 0.5f * (lo + hi);
}

}  // namespace

CavityPlacement place_in_cavity(const fs::path& dir, const Mesh& liver, float fov_y_deg, float fill) {
  const fs::path poses = dir / "poses.json", obj = dir / "cavity.obj", albedo = dir / "cavity_albedo.png";
  for (const fs::path& p : {poses, obj, albedo})
    if (!fs::is_regular_file(p)) throw Error(dir.string(), "not a `bake synth --cavity` output: no " + p.filename().string());
  const CavityInfo info = read_cavity_info(poses);
  const Mesh cavity = load_obj(obj);
  const RayTracer tracer(cavity);

  // The largest scale at which every vertex, moved with the liver's centre to the environment
  // point, still lies before the first cavity surface along the ray from that point: the liver is
  // then star-shaped-free of the wall and organs at its vertices (fill leaves room between them).
  const glm::vec3 c = box_centre(liver);
  float max_scale = std::numeric_limits<float>::infinity();
  for (const glm::vec3& v : liver.positions) {
    const glm::vec3 r = v - c;
    const float len = glm::length(r);
    if (len < 1e-9f) continue;
    Hit hit;
    if (!tracer.intersect(info.env_point, r / len, 0.0f, std::numeric_limits<float>::infinity(), hit))
      throw Error(obj.string(), "a ray from the environment point escapes the cavity: the wall is not closed");
    max_scale = std::min(max_scale, hit.t / len);
  }
  if (!std::isfinite(max_scale) || !(fill > 0.0f && fill <= 1.0f)) throw Error(obj.string(), "cannot fit the liver in the cavity");

  CavityPlacement out;
  out.scale = fill * max_scale;
  out.translate = info.env_point - out.scale * c;
  float radius = 0.0f;
  for (const glm::vec3& v : liver.positions) {
    const glm::vec3 r = out.scale * (v - c);
    radius = std::max(radius, glm::length(r));
  }

  // The camera on the way from the liver to the trocar, far enough for the liver's bounding sphere
  // to fill the view, but no further than 85 % of the free path (it must stay inside the cavity).
  const glm::vec3 toward = glm::normalize(info.trocar - info.env_point);
  Hit hit;
  float free_path = glm::length(info.trocar - info.env_point);
  if (tracer.intersect(info.env_point, toward, radius, free_path, hit)) free_path = hit.t;
  const float framed = 1.15f * radius / std::sin(glm::radians(0.5f * fov_y_deg));
  const float distance = std::min(framed, 0.85f * free_path);
  if (distance <= 1.05f * radius) throw Error(obj.string(), "no room for the camera between the liver and the trocar");
  out.camera.position = info.env_point + distance * toward;
  out.camera.target = info.env_point;
  out.camera.fov_y_deg = fov_y_deg;

  out.scope.type = LightType::kScope;
  out.scope.intensity = glm::vec3(info.light_intensity);
  out.scope.inner_deg = info.cone_inner;
  out.scope.outer_deg = info.cone_outer;

  out.enclosure.mesh.obj = fs::weakly_canonical(obj);
  out.enclosure.material.base_texture = fs::weakly_canonical(albedo);
  out.enclosure.material.roughness = info.coat_alpha;
  out.enclosure.material.ior = info.coat_ior;
  return out;
}

}  // namespace envmap
