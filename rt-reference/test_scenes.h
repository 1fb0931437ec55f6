#pragma once
// Test fixtures (included by *_test.cpp only): tessellated spheres written as OBJ, scene files
// around them, and running the rt-reference program.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include <sys/wait.h>
#include <unistd.h>

#include "brdf.h"
#include "mesh.h"

namespace envmap::testing {

// A UV sphere of `rings` x 2*rings quads, radial normals (outward, or inward for a closed room).
inline Mesh uv_sphere(int rings, float radius, bool inward) {
  Mesh m;
  const int seg = 2 * rings;
  for (int i = 0; i <= rings; ++i)
    for (int j = 0; j <= seg; ++j) {
      float th = kPi * i / rings, ph = 2 * kPi * j / seg;
      glm::vec3 n(std::sin(th) * std::cos(ph), std::cos(th), std::sin(th) * std::sin(ph));
      m.positions.push_back(radius * n);
      m.normals.push_back(inward ? -n : n);
      m.uvs.emplace_back(float(j) / seg, 1.0f - float(i) / rings);
    }
  auto id = [&](int i, int j) { return uint32_t(i * (seg + 1) + j); };
  for (int i = 0; i < rings; ++i)
    for (int j = 0; j < seg; ++j) {
      if (i > 0) m.triangles.emplace_back(id(i, j), id(i + 1, j), id(i, j + 1));
      if (i < rings - 1) m.triangles.emplace_back(id(i, j + 1), id(i + 1, j), id(i + 1, j + 1));
    }
  return m;
}

inline std::filesystem::path temp_dir(const std::string& name) {
  auto d = std::filesystem::temp_directory_path() / ("envmap_rt_" + name + "_" + std::to_string(getpid()));
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

inline void write_file(const std::filesystem::path& p, const std::string& text) {
  std::ofstream f(p, std::ios::binary);
  f << text;
}

// A scene file: camera at `camera` looking at `target`, the given mesh file, lights and
// environment as JSON fragments.
inline std::string scene_json(const std::string& obj, const std::string& camera, const std::string& target,
                              int size, const std::string& material, const std::string& lights,
                              const std::string& environment) {
  return "{\"camera\": {\"position\": " + camera + ", \"target\": " + target + ", \"up\": [0, 1, 0], \"fov_y_deg\": 60, "
         "\"resolution\": [" + std::to_string(size) + ", " + std::to_string(size) + "]},\n"
         " \"mesh\": {\"obj\": \"" + obj + "\"},\n \"material\": " + material + ",\n \"lights\": " + lights +
         ",\n \"environment\": " + environment + "}\n";
}

// Runs the rt-reference program; returns its exit status and captures stderr.
inline int run_rt(const std::string& args, std::string* err = nullptr) {
  std::string log = std::filesystem::temp_directory_path() / ("envmap_rt_stderr_" + std::to_string(getpid()));
  std::string cmd = std::string(ENVMAP_BIN_DIR) + "/rt-reference " + args + " 2>" + log + " >/dev/null";
  int rc = std::system(cmd.c_str());
  if (err) {
    std::ifstream f(log);
    *err = std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  }
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : 128 + WTERMSIG(rc);
}

}  // namespace envmap::testing
