#pragma once
// The generated test and bench mesh: a tessellated sphere with exact radial normals and UVs.
#include <cmath>

#include "brdf.h"
#include "mesh.h"

namespace envmap {

// A UV sphere of `rings` x 2*rings quads (4 rings^2 - 4 rings triangles), radial normals (outward, or inward for a closed room).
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

}  // namespace envmap
