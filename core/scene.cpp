#include "scene.h"

#include <cmath>
#include <fstream>
#include <sstream>
#include <system_error>

#include <glm/gtc/matrix_transform.hpp>
#include <glm/matrix.hpp>

#include "error.h"
#include "json_reader.h"

namespace fs = std::filesystem;

namespace envmap {

glm::mat4 MeshDesc::transform() const {
  glm::mat4 m = glm::translate(glm::mat4(1.0f), translate);
  m = glm::rotate(m, glm::radians(rotate_deg.z), {0, 0, 1});
  m = glm::rotate(m, glm::radians(rotate_deg.y), {0, 1, 0});
  m = glm::rotate(m, glm::radians(rotate_deg.x), {1, 0, 0});
  return glm::scale(m, glm::vec3(scale));
}

glm::vec3 Scene::light_position(const LightDesc& l) const {
  return l.type == LightType::kScope ? camera.position : l.position;
}

glm::vec3 Scene::light_direction(const LightDesc& l) const {
  return l.type == LightType::kScope ? camera.forward() : l.direction;
}

float cone_falloff(const LightDesc& l, float cos_angle) {
  if (l.outer_deg >= 180.0f) return 1.0f;
  float cos_outer = std::cos(glm::radians(l.outer_deg)), cos_inner = std::cos(glm::radians(l.inner_deg));
  if (cos_angle <= cos_outer) return 0.0f;
  if (cos_angle >= cos_inner) return 1.0f;
  float t = (cos_angle - cos_outer) / (cos_inner - cos_outer);
  return t * t * (3.0f - 2.0f * t);
}

const char* to_string(LightType t) {
  switch (t) {
    case LightType::kPoint: return "point";
    case LightType::kSpot: return "spot";
    default: return "scope";
  }
}

const char* to_string(Background b) { return b == Background::kSkybox ? "skybox" : "skydome"; }

namespace {

// Resolves a path relative to the scene file and checks what it names.
enum class Expect { kFile, kDir };

fs::path resolve(const JsonObject& o, const std::string& key, const fs::path& base, const fs::path& scene_file, Expect expect) {
  fs::path p = o.string(key);
  if (p.is_relative()) p = base / p;
  std::error_code ec;
  fs::path canon = fs::weakly_canonical(p, ec);
  if (ec) o.fail(key, "cannot resolve " + p.string() + ": " + ec.message());
  fs::file_status st = fs::status(canon, ec);
  if (ec && ec.value() == ELOOP) o.fail(key, p.string() + " is a symbolic-link cycle");
  if (!fs::exists(st)) o.fail(key, "no such " + std::string(expect == Expect::kDir ? "folder" : "file") + " " + p.string());
  if (expect == Expect::kDir && !fs::is_directory(st)) o.fail(key, p.string() + " is not a folder");
  if (expect == Expect::kFile && fs::is_directory(st)) o.fail(key, p.string() + " is a folder, expected a file");
  if (expect == Expect::kFile && !fs::is_regular_file(st)) o.fail(key, p.string() + " is not a regular file (a device or a pipe)");
  if (!scene_file.empty() && fs::equivalent(canon, scene_file, ec)) o.fail(key, "refers to the scene file itself");
  return canon;
}

Camera parse_camera(const JsonObject& o) {
  Camera c;
  c.position = o.vec3("position");
  c.target = o.vec3("target");
  c.up = o.vec3_or("up", {0, 1, 0});
  c.fov_y_deg = float(o.number("fov_y_deg", 0, 180, true, true));
  const auto& res = o.raw("resolution");
  if (!res.is_array() || res.size() != 2 || !res[0].is_number_integer() || !res[1].is_number_integer() ||
      res[0].get<long long>() < 1 || res[1].get<long long>() < 1 || res[0].get<long long>() > 16384 || res[1].get<long long>() > 16384)
    o.fail("resolution", "expected [width, height], integers in [1, 16384]");
  c.width = res[0].get<int>();
  c.height = res[1].get<int>();
  glm::vec3 d = c.target - c.position;
  if (glm::length(d) < 1e-9f) o.fail("target", "must differ from camera.position");
  if (!std::isfinite(glm::length(d))) o.fail("target", "too far from camera.position (float overflow)");
  if (glm::length(glm::cross(glm::normalize(d), c.up)) < 1e-6f) o.fail("up", "must not be parallel to the view direction");
  o.finish();
  return c;
}

LightDesc parse_light(const JsonObject& o) {
  LightDesc l;
  std::string type = o.string("type");
  if (type == "point") l.type = LightType::kPoint;
  else if (type == "spot") l.type = LightType::kSpot;
  else if (type == "scope") l.type = LightType::kScope;
  else o.fail("type", "expected \"point\", \"spot\" or \"scope\", got \"" + type + "\"");
  l.intensity = o.nonnegative_vec3("intensity");
  if (l.type != LightType::kScope) l.position = o.vec3("position");
  if (l.type == LightType::kSpot) {
    l.direction = o.vec3("direction");
    if (glm::length(l.direction) < 1e-9f) o.fail("direction", "must not be zero");
    l.direction = glm::normalize(l.direction);
  }
  if (l.type != LightType::kPoint) {
    l.outer_deg = float(o.number_or("outer_deg", l.type == LightType::kSpot ? 30.0 : 180.0, 0, 180, true, false));
    l.inner_deg = float(o.number_or("inner_deg", 0.8 * l.outer_deg, 0, 180));
    if (l.inner_deg > l.outer_deg) o.fail("inner_deg", "must not exceed outer_deg");
  }
  o.finish();
  return l;
}

}  // namespace

glm::mat3 read_rotation(const JsonObject& o, const std::string& key) {
  const auto& a = o.array(key);
  if (a.size() != 9) o.fail(key, "expected 9 numbers (a row-major 3x3 rotation)");
  glm::mat3 m;
  for (int i = 0; i < 9; ++i) {
    if (!a[i].is_number() || !std::isfinite(a[i].get<double>())) o.fail(key, "expected 9 finite numbers");
    m[i % 3][i / 3] = a[i].get<float>();  // glm is column-major: m[column][row]
  }
  const glm::mat3 e = glm::transpose(m) * m - glm::mat3(1.0f);
  float worst = 0.0f;
  for (int c = 0; c < 3; ++c)
    for (int r = 0; r < 3; ++r) worst = std::max(worst, std::abs(e[c][r]));
  if (worst > 1e-4f || glm::determinant(m) < 0.0f) o.fail(key, "not a rotation (orthonormal, determinant +1)");
  return m;
}

namespace {

// The placement keys of a mesh object (the mesh's own, or the enclosure's).
MeshDesc parse_mesh(const JsonObject& o, const fs::path& base, const fs::path& scene_file) {
  MeshDesc m;
  m.obj = resolve(o, "obj", base, scene_file, Expect::kFile);
  m.translate = o.vec3_or("translate", glm::vec3(0.0f));
  m.rotate_deg = o.vec3_or("rotate_deg", glm::vec3(0.0f));
  m.scale = float(o.number_or("scale", 1.0, 0.0, 1e6, true, false));
  return m;
}

// The coat keys of a material object (the liver's, or the enclosure's); seed weights are the caller's.
MaterialDesc parse_material(const JsonObject& o, const fs::path& base, const fs::path& scene_file) {
  MaterialDesc m;
  if (o.has("base_texture") && o.has("base_color")) o.fail("base_color", "give base_texture or base_color, not both");
  if (o.has("base_texture")) m.base_texture = resolve(o, "base_texture", base, scene_file, Expect::kFile);
  else if (o.has("base_color")) {
    m.base_color = o.nonnegative_vec3("base_color");
    if (m.base_color.x > 1 || m.base_color.y > 1 || m.base_color.z > 1) o.fail("base_color", "albedo must lie in [0, 1]");
  } else o.fail("base_color", "missing (give base_texture or base_color)");
  m.roughness = float(o.number_or("roughness", 0.15, 0.0, 1.0, true, false));
  m.ior = float(o.number_or("ior", 1.38, 1.0, 3.0));
  return m;
}

}  // namespace

Scene parse_scene(const std::string& text, const fs::path& file) {
  const std::string name = file.string();
  nlohmann::json j = parse_json_text(text, name);
  JsonObject root(j, name, "");
  std::error_code ec;
  fs::path scene_file = file.empty() ? fs::path() : fs::weakly_canonical(file, ec);
  fs::path base = file.empty() ? fs::current_path() : scene_file.parent_path();

  Scene s;
  s.file = scene_file;
  s.camera = parse_camera(root.object("camera"));

  JsonObject mesh = root.object("mesh");
  s.mesh = parse_mesh(mesh, base, scene_file);
  if (mesh.has("ao")) s.mesh.ao = resolve(mesh, "ao", base, scene_file, Expect::kFile);
  mesh.finish();

  JsonObject mat = root.object("material");
  s.material = parse_material(mat, base, scene_file);
  if (mat.has("seed")) {
    JsonObject seed = mat.object("seed");
    s.material.seed.ambient = float(seed.number_or("ambient", 0.2, 0, 10));
    s.material.seed.diffuse = float(seed.number_or("diffuse", 0.4, 0, 10));
    s.material.seed.specular = float(seed.number_or("specular", 0.4, 0, 10));
    s.material.seed.phong_exponent = float(seed.number_or("phong_exponent", 80, 0, 1e5, true, false));
    seed.finish();
  }
  mat.finish();

  if (root.has("enclosure")) {
    JsonObject enc = root.object("enclosure");
    s.enclosure = EnclosureDesc{parse_mesh(enc, base, scene_file), parse_material(enc, base, scene_file)};
    enc.finish();
  }

  const auto& lights = root.array("lights");
  for (size_t i = 0; i < lights.size(); ++i) {
    std::string p = "lights[" + std::to_string(i) + "]";
    if (!lights[i].is_object()) throw Error(name, p + ": expected an object");
    s.lights.push_back(parse_light(JsonObject(lights[i], name, p)));
  }

  JsonObject env = root.object("environment");
  int kinds = env.has("cube") + env.has("equirect") + env.has("constant");
  if (kinds != 1) env.fail("cube", "give exactly one of cube, equirect or constant");
  if (env.has("cube")) {
    s.environment.kind = EnvironmentKind::kCube;
    s.environment.path = resolve(env, "cube", base, scene_file, Expect::kDir);
  } else if (env.has("equirect")) {
    s.environment.kind = EnvironmentKind::kEquirect;
    s.environment.path = resolve(env, "equirect", base, scene_file, Expect::kFile);
  } else {
    s.environment.kind = EnvironmentKind::kConstant;
    s.environment.constant = env.nonnegative_vec3("constant");
  }
  s.environment.intensity = float(env.number_or("intensity", 1.0, 0.0, 1e6));
  s.environment.rotation_deg = float(env.number_or("rotation_deg", 0.0, -360.0, 360.0));
  if (env.has("ibl")) s.environment.ibl = resolve(env, "ibl", base, scene_file, Expect::kDir);
  if (env.has("orientation")) s.environment.orientation = read_rotation(env, "orientation");
  if (env.has("proxy")) {
    JsonObject proxy = env.object("proxy");
    s.environment.proxy_center = proxy.vec3("center");
    s.environment.proxy_radius = float(proxy.number("radius", 0.0, 1e6, true));
    s.environment.proxy_capture = proxy.vec3_or("capture", s.environment.proxy_center);
    if (glm::length(s.environment.proxy_capture - s.environment.proxy_center) >= s.environment.proxy_radius)
      proxy.fail("capture", "must lie inside the proxy sphere");
    if (proxy.has("distance")) {
      s.environment.proxy_distance = resolve(proxy, "distance", base, scene_file, Expect::kDir);
      // Linear floats only: an 8-bit face would be sRGB-decoded and capped at 1 m.
      for (const char* face : kFaceNames)
        if (!fs::exists(s.environment.proxy_distance / (std::string(face) + ".exr")))
          proxy.fail("distance", (s.environment.proxy_distance / (std::string(face) + ".exr")).string() + " is missing (distances are EXR faces)");
      auto cube = std::make_shared<CubeMap>(load_cubemap(s.environment.proxy_distance));
      for (const Image& f : cube->faces)
        for (int y = 0; y < f.height; ++y)
          for (int x = 0; x < f.width; ++x)
            if (!(f.at(x, y, 0) > 0.0f) || !std::isfinite(f.at(x, y, 0)))
              proxy.fail("distance", s.environment.proxy_distance.string() + ": a distance is not a positive number");
      s.environment.proxy_distance_map = std::move(cube);
    }
    proxy.finish();
  }
  env.finish();

  std::string bg = root.string_or("background", "skybox");
  if (bg == "skybox") s.background = Background::kSkybox;
  else if (bg == "skydome") s.background = Background::kSkydome;
  else root.fail("background", "expected \"skybox\" or \"skydome\", got \"" + bg + "\"");
  root.finish();
  return s;
}

Scene load_scene(const fs::path& file) {
  std::error_code ec;
  if (!fs::exists(file, ec)) throw Error(file.string(), "no such file");
  if (fs::is_directory(file, ec)) throw Error(file.string(), "is a directory, expected a scene .json file");
  if (!fs::is_regular_file(file, ec)) throw Error(file.string(), "not a regular file (a device or a pipe)");
  auto size = fs::file_size(file, ec);
  if (size == 0) throw Error(file.string(), "empty file (0 bytes)");
  if (size > (16u << 20)) throw Error(file.string(), "scene file larger than 16 MiB");
  std::ifstream f(file, std::ios::binary);
  std::ostringstream text;
  text << f.rdbuf();
  return parse_scene(text.str(), file);
}

}  // namespace envmap
