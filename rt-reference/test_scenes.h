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
#include "uv_sphere.h"

namespace envmap::testing {

using envmap::uv_sphere;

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
