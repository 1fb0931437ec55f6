#pragma once
// Fixtures for realtime's tests (included by *_test.cpp only): small scenes written to a temporary
// folder, with the `bake ibl` data of a constant environment generated here, and a way to run the
// realtime program.
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <sys/wait.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include "brdf.h"
#include "cubemap.h"
#include "image.h"
#include "mesh.h"

namespace envmap::rt_test {

namespace fs = std::filesystem;

inline fs::path fresh_dir(const std::string& name) {
  fs::path d = fs::temp_directory_path() / ("envmap_realtime_" + name + "_" + std::to_string(getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

inline void write_text(const fs::path& p, const std::string& text) { std::ofstream(p, std::ios::binary) << text; }

// Sphere of radius r at the origin, `n` latitude bands; radial normals, OBJ-style uvs. The seam's
// and the poles' split vertices sit at exactly the same positions, so the mesh is closed.
inline Mesh sphere_mesh(float r, int n) {
  Mesh m;
  for (int lat = 0; lat <= n; ++lat)
    for (int lon = 0; lon <= 2 * n; ++lon) {
      float theta = kPi * float(lat) / float(n), phi = kPi * float(lon % (2 * n)) / float(n);
      glm::vec3 d(std::sin(theta) * std::sin(phi), std::cos(theta), std::sin(theta) * std::cos(phi));
      if (lat == 0 || lat == n) d = glm::vec3(0.0f, lat == 0 ? 1.0f : -1.0f, 0.0f);
      m.positions.push_back(r * d);
      m.normals.push_back(d);
      m.uvs.push_back({float(lon) / float(2 * n), 1.0f - float(lat) / float(n)});
    }
  const uint32_t row = uint32_t(2 * n + 1);
  for (uint32_t lat = 0; lat < uint32_t(n); ++lat)
    for (uint32_t lon = 0; lon < uint32_t(2 * n); ++lon) {
      uint32_t a = lat * row + lon, b = a + 1, c = a + row, d = c + 1;
      m.triangles.push_back({a, c, b});
      m.triangles.push_back({b, c, d});
    }
  return m;
}

// Axis-aligned square in the z = z0 plane, normal +z, side `s`, centred on (cx, cy).
inline Mesh square_mesh(float cx, float cy, float z0, float s) {
  Mesh m;
  for (int k = 0; k < 4; ++k) {
    m.positions.push_back({cx + (k & 1 ? 0.5f : -0.5f) * s, cy + (k & 2 ? 0.5f : -0.5f) * s, z0});
    m.normals.push_back({0, 0, 1});
    m.uvs.push_back({k & 1 ? 1.0f : 0.0f, k & 2 ? 1.0f : 0.0f});
  }
  m.triangles = {{0, 1, 3}, {0, 3, 2}};
  return m;
}

// Directional albedo of the GGX lobe with Fresnel weight fresnel(v.h), by importance sampling
// D(h) (n.h): the textbook integral, computed independently of the baker. n = z.
template <class F>
double ggx_albedo(float nv, float alpha, int samples, F fresnel) {
  glm::vec3 v(std::sqrt(1.0f - nv * nv), 0.0f, nv);
  double sum = 0.0;
  for (int s = 0; s < samples; ++s) {
    float u1 = (s + 0.5f) / samples, u2 = std::fmod(s * 0.618034f, 1.0f);
    float cos_h = std::sqrt((1.0f - u1) / (1.0f + (alpha * alpha - 1.0f) * u1));
    float sin_h = std::sqrt(1.0f - cos_h * cos_h), phi = 2.0f * kPi * u2;
    glm::vec3 h(sin_h * std::cos(phi), sin_h * std::sin(phi), cos_h);
    float vh = glm::dot(v, h);
    glm::vec3 l = 2.0f * vh * h - v;
    if (l.z <= 0.0f || vh <= 0.0f) continue;
    sum += fresnel(vh) * ggx_g2(l.z, nv, alpha) * vh / (h.z * nv);
  }
  return sum / samples;
}

// Split-sum DFG table in the contract's layout (column = n.v, row = sqrt(alpha)): R = scale,
// G = bias of Schlick's Fresnel.
inline Image dfg_table(int size, int samples) {
  Image lut(size, size, 3);
  for (int j = 0; j < size; ++j)
    for (int i = 0; i < size; ++i) {
      float nv = (i + 0.5f) / size, alpha = std::pow((j + 0.5f) / size, 2.0f);
      double a = ggx_albedo(nv, alpha, samples, [](float vh) { return 1.0f - std::pow(1.0f - vh, 5.0f); });
      double b = ggx_albedo(nv, alpha, samples, [](float vh) { return std::pow(1.0f - vh, 5.0f); });
      lut.set_rgb(i, j, {float(a), float(b), 0.0f});
    }
  return lut;
}

// A `bake ibl` folder for constant radiance L: SH9 = (pi L, 0...), every prefiltered level L.
inline void write_constant_ibl(const fs::path& dir, const glm::vec3& radiance, int face = 16, int levels = 3) {
  fs::create_directories(dir);
  nlohmann::json j;
  j["sh9"] = nlohmann::json::array();
  for (int i = 0; i < 9; ++i) {
    glm::vec3 c = i == 0 ? kPi * radiance : glm::vec3(0.0f);
    j["sh9"].push_back({c.r, c.g, c.b});
  }
  j["levels"] = levels;
  j["face_size"] = face;
  j["alpha"] = nlohmann::json::array();
  for (int l = 0; l < levels; ++l) j["alpha"].push_back(std::pow(double(l) / (levels - 1), 2.0));
  j["prefiltered"] = "prefiltered_{level}_{face}.exr";
  j["dfg"] = "dfg.exr";
  for (int l = 0; l < levels; ++l) {
    CubeMap c = constant_cubemap(radiance, face >> l);
    for (int f = 0; f < 6; ++f)
      write_image(dir / ("prefiltered_" + std::to_string(l) + "_" + kFaceNames[f] + ".exr"), c.faces[f], {true});
  }
  write_image(dir / "dfg.exr", dfg_table(32, 256));
  std::ofstream(dir / "ibl.json") << j.dump();
}

inline void write_ao(const fs::path& file, const std::string& obj_name, size_t vertices, float value) {
  nlohmann::json j = {{"obj", obj_name}, {"vertex_count", vertices}, {"rays", 1}, {"ao", std::vector<float>(vertices, value)}};
  std::ofstream(file) << j.dump();
}

// Smooth, direction-dependent radiance: easy to predict anywhere, distinct on every face.
inline glm::vec3 gradient_radiance(const glm::vec3& d) { return glm::vec3(0.5f) + 0.4f * d; }

inline void write_gradient_cube(const fs::path& dir, int size) {
  fs::create_directories(dir);
  for (int f = 0; f < 6; ++f) {
    Image img(size, size, 3);
    for (int y = 0; y < size; ++y)
      for (int x = 0; x < size; ++x) img.set_rgb(x, y, gradient_radiance(cube_texel_direction(f, x, y, size)));
    write_image(dir / (std::string(kFaceNames[f]) + ".exr"), img);
  }
}

// The parts of a scene file; scene_text() assembles them.
struct SceneSpec {
  std::string obj = "mesh.obj";
  glm::vec3 camera{0.0f, 0.03f, 0.25f}, target{0.0f};
  float fov = 40.0f;
  int width = 128, height = 128;
  std::string material = R"({"base_color": [0.7, 0.3, 0.25], "roughness": 0.15, "ior": 1.38})";
  std::string lights = R"([{"type": "scope", "intensity": [0.01, 0.01, 0.01]}])";
  std::string environment = R"({"constant": [0.3, 0.3, 0.3], "ibl": "ibl"})";
  std::string mesh_extra = R"(, "ao": "mesh.ao.json")";
  std::string background = "skybox";
};

inline std::string vec_json(const glm::vec3& v) {
  return "[" + std::to_string(v.x) + ", " + std::to_string(v.y) + ", " + std::to_string(v.z) + "]";
}

inline std::string scene_text(const SceneSpec& s) {
  return "{\"camera\": {\"position\": " + vec_json(s.camera) + ", \"target\": " + vec_json(s.target) +
         ", \"fov_y_deg\": " + std::to_string(s.fov) + ", \"resolution\": [" + std::to_string(s.width) + ", " +
         std::to_string(s.height) + "]},\n \"mesh\": {\"obj\": \"" + s.obj + "\"" + s.mesh_extra + "},\n \"material\": " +
         s.material + ",\n \"lights\": " + s.lights + ",\n \"environment\": " + s.environment + ",\n \"background\": \"" +
         s.background + "\"}\n";
}

// A folder with mesh.obj (the given mesh), mesh.ao.json (AO = ao), ibl/ (constant radiance
// ibl_radiance) and scene.json from `spec`. Returns the scene file.
inline fs::path write_scene(const fs::path& dir, const SceneSpec& spec, const Mesh& mesh, float ao = 1.0f,
                            const glm::vec3& ibl_radiance = glm::vec3(0.3f)) {
  fs::create_directories(dir);
  write_obj(dir / "mesh.obj", mesh);
  write_ao(dir / "mesh.ao.json", "mesh.obj", mesh.vertex_count(), ao);
  write_constant_ibl(dir / "ibl", ibl_radiance);
  write_text(dir / "scene.json", scene_text(spec));
  return dir / "scene.json";
}

inline std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
}

// Runs the realtime program (with `env` assignments in front); returns the exit status and fills
// `out` and `err` with what it printed.
inline int run_realtime(const std::string& args, std::string& out, std::string& err, const std::string& env = "") {
  static int counter = 0;
  fs::path log = fs::temp_directory_path() / ("envmap_realtime_run_" + std::to_string(getpid()) + "_" + std::to_string(counter++));
  std::string cmd = env + " " + std::string(ENVMAP_BIN_DIR) + "/realtime " + args + " >" + log.string() + ".out 2>" + log.string() + ".err";
  int rc = std::system(cmd.c_str());
  out = slurp(log.string() + ".out");
  err = slurp(log.string() + ".err");
  fs::remove(log.string() + ".out");
  fs::remove(log.string() + ".err");
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

}  // namespace envmap::rt_test
