// Cube-sphere meshes of star-shaped surfaces and their atlas (see synth_mesh.h).
#include "synth_mesh.h"

#include <algorithm>
#include <cmath>

#include <glm/geometric.hpp>

#include "cubemap.h"

namespace envmap::synth {

using glm::vec3;

namespace {

// Cube coordinate of grid line i of n, exactly -1 and 1 at the ends, spread towards the face edges
// (a cheap equal-angle warp that keeps w(+-1) = +-1 and w(-x) = -w(x) bit-exactly, so the
// duplicated seam vertices of neighbouring faces get identical positions).
float grid(float g) { return g * (1.0f - 0.215f * (1.0f - g * g)); }
float grid_line(int i, int n) { return float(2 * i - n) / float(n); }

}  // namespace

vec3 star_normal(const StarSurface& surface, const vec3& d, float e) {
  vec3 a = std::abs(d.y) < 0.9f ? vec3(0, 1, 0) : vec3(1, 0, 0);
  vec3 t1 = glm::normalize(glm::cross(d, a)), t2 = glm::cross(d, t1);
  vec3 du = surface(glm::normalize(d + e * t1)) - surface(glm::normalize(d - e * t1));
  vec3 dv = surface(glm::normalize(d + e * t2)) - surface(glm::normalize(d - e * t2));
  vec3 n = glm::normalize(glm::cross(du, dv));
  return glm::dot(n, d) < 0.0f ? -n : n;
}

Mesh cube_sphere_mesh(int n, const StarSurface& surface, const vec3& centre, const AtlasLayout& layout) {
  Mesh m;
  const int per_face = (n + 1) * (n + 1);
  for (int f = 0; f < 6; ++f) {
    int col = (layout.first + f) % layout.cols, row = (layout.first + f) / layout.cols;
    for (int j = 0; j <= n; ++j)
      for (int i = 0; i <= n; ++i) {
        vec3 d = glm::normalize(cube_direction(f, grid(grid_line(i, n)), grid(grid_line(j, n))));
        m.positions.push_back(surface(d));
        m.normals.push_back(star_normal(surface, d, 2e-3f));
        // Atlas tile (col, row); OBJ v grows upwards.
        const float T = 1.0f, g = layout.gutter;
        float tu = g + (T - 2 * g) * float(i) / float(n), tv = g + (T - 2 * g) * float(j) / float(n);
        m.uvs.push_back({(float(col) + tu) / float(layout.cols), 1.0f - (float(row) + tv) / float(layout.rows)});
      }
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        uint32_t a = uint32_t(f * per_face + j * (n + 1) + i), b = a + 1, c = a + uint32_t(n + 1), d = c + 1;
        m.triangles.push_back({a, b, d});
        m.triangles.push_back({a, d, c});
      }
    // Orient the face's triangles outwards (the face normal agrees with the centre-to-vertex ray).
    size_t first = m.triangles.size() - size_t(2 * n * n), mid = first + size_t(n * n) + size_t(n);
    const auto& t = m.triangles[mid];
    vec3 fn = glm::cross(m.positions[t[1]] - m.positions[t[0]], m.positions[t[2]] - m.positions[t[0]]);
    if (glm::dot(fn, m.positions[t[0]] - centre) < 0.0f)
      for (size_t k = first; k < m.triangles.size(); ++k) std::swap(m.triangles[k][1], m.triangles[k][2]);
  }
  return m;
}

bool atlas_texel_direction(const AtlasLayout& layout, int tile, int x, int y, vec3& d) {
  const float g = layout.gutter * float(tile);  // the same fraction of a tile as the UVs
  int row = y / tile, col = x / tile, f = row * layout.cols + col - layout.first;
  if (f < 0 || f >= 6) return false;
  float gu = 2.0f * ((float(x - col * tile) + 0.5f) - g) / (float(tile) - 2.0f * g) - 1.0f;
  float gv = 2.0f * ((float(y - row * tile) + 0.5f) - g) / (float(tile) - 2.0f * g) - 1.0f;
  d = glm::normalize(cube_direction(f, grid(gu), grid(gv)));
  return true;
}

}  // namespace envmap::synth
