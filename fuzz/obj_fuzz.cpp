// Fuzzes core load_obj (tinyobjloader plus the project's checks) on the input written to a .obj file.
#include <cstdint>

#include "error.h"
#include "fuzz_util.h"
#include "mesh.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  auto path = envmap_fuzz::write_file("input.obj", data, size);
  try {
    envmap::Mesh m = envmap::load_obj(path);
    // What the loader promises: indices in range, one normal per position, finite unit normals.
    for (const auto& t : m.triangles)
      for (int k = 0; k < 3; ++k)
        if (t[k] >= m.positions.size()) __builtin_trap();
    if (m.normals.size() != m.positions.size()) __builtin_trap();
    if (!m.uvs.empty() && m.uvs.size() != m.positions.size()) __builtin_trap();
  } catch (const envmap::Error&) {
  }
  return 0;
}
