// Fuzzes core parse_scene: the input is the scene JSON of a scene file in a temporary folder that
// holds a mesh, a texture and a cube folder, so that valid relative paths resolve.
#include <cmath>
#include <cstdint>
#include <fstream>
#include <string>

#include "error.h"
#include "fuzz_util.h"
#include "scene.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  namespace fs = std::filesystem;
  static const fs::path scene = [] {
    const fs::path& d = envmap_fuzz::temp_dir();
    std::ofstream(d / "mesh.obj") << "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    std::ofstream(d / "albedo.png") << "x";
    fs::create_directories(d / "cube");
    std::ofstream(d / "scene.json") << "{}";
    return d / "scene.json";
  }();
  try {
    envmap::Scene s = envmap::parse_scene(std::string(reinterpret_cast<const char*>(data), size), scene);
    // What the loader promises: finite geometry and a usable camera.
    auto finite = [](const glm::vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); };
    const envmap::Camera& c = s.camera;
    if (!finite(c.position) || !finite(c.target) || !finite(c.up) || !finite(s.mesh.translate) ||
        !finite(s.mesh.rotate_deg) || !std::isfinite(s.mesh.scale) || !finite(s.environment.constant))
      __builtin_trap();
    if (!finite(c.forward()) || !finite(c.right()) || !finite(c.true_up())) __builtin_trap();
    if (c.width < 1 || c.height < 1 || !(c.fov_y_deg > 0 && c.fov_y_deg < 180)) __builtin_trap();
    if (s.enclosure && (!finite(s.enclosure->mesh.translate) || !finite(s.enclosure->mesh.rotate_deg) ||
                        !std::isfinite(s.enclosure->mesh.scale) || !(s.enclosure->material.roughness > 0)))
      __builtin_trap();
    for (const auto& l : s.lights)
      if (!finite(l.intensity) || !finite(l.position) || !finite(l.direction)) __builtin_trap();
  } catch (const envmap::Error&) {
    // the expected rejection; anything else escapes and libFuzzer reports it
  }
  return 0;
}
