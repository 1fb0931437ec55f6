// The procedural liver: a two-lobed closed mesh and its albedo atlas (see synth.h).
#include <algorithm>
#include <cmath>

#include <glm/geometric.hpp>

#include "cubemap.h"
#include "synth.h"
#include "synth_noise.h"

namespace envmap {
namespace {

using glm::vec3;

// The lobes: ellipsoids that both contain the star centre, so the blend is star-shaped from it.
struct LiverShape {
  vec3 centre{0.02f, 0.0f, 0.0f};  // ray-marching origin at the lobes' junction
  vec3 c1{-0.035f, 0.0f, 0.0f}, a1{0.075f, 0.042f, 0.062f};      // right lobe (larger)
  vec3 c2{0.055f, 0.006f, -0.006f}, a2{0.052f, 0.026f, 0.046f};  // left lobe (thinner)
  uint32_t seed = 1;

  explicit LiverShape(uint32_t s) : seed(s) {
    // A few per-seed proportions, within +-6 %.
    auto jitter = [&](uint32_t k) { return 1.0f + 0.12f * (synth::to_unit(synth::hash4(int(k), 7, 11, s)) - 0.5f); };
    a1 *= vec3(jitter(1), jitter(2), jitter(3));
    a2 *= vec3(jitter(4), jitter(5), jitter(6));
  }

  // < 0 inside: smooth union of the two normalised ellipsoid distances.
  float field(const vec3& p) const {
    float e1 = glm::length((p - c1) / a1) - 1.0f, e2 = glm::length((p - c2) / a2) - 1.0f;
    const float k = 0.25f;
    float h = std::max(k - std::abs(e1 - e2), 0.0f) / k;
    return std::min(e1, e2) - h * h * k * 0.25f;
  }

  // Radius of the blended lobes along unit direction d from the centre.
  float base_radius(const vec3& d) const {
    float lo = 0.0f, hi = 0.0f;
    for (float t = 0.004f; t < 0.3f; t += 0.004f) {
      if (field(centre + t * d) > 0.0f) { hi = t; break; }
      lo = t;
    }
    if (hi == 0.0f) return lo;
    for (int i = 0; i < 24; ++i) {
      float m = 0.5f * (lo + hi);
      (field(centre + m * d) > 0.0f ? hi : lo) = m;
    }
    return 0.5f * (lo + hi);
  }

  // The surface point along direction d (uncentred): low-frequency irregularity, flatter underside.
  vec3 surface(const vec3& d) const {
    float r = base_radius(d);
    r *= 1.0f + 0.06f * synth::fbm(d * 2.2f, seed * 31U + 1U, 3) + 0.012f * synth::fbm(d * 7.0f, seed * 31U + 2U, 2);
    vec3 p = centre + r * d;
    p.y *= 0.82f + 0.18f * std::tanh(p.y / 0.012f);  // visceral (lower) surface flatter
    return p;
  }

  vec3 normal(const vec3& d) const {
    vec3 a = std::abs(d.y) < 0.9f ? vec3(0, 1, 0) : vec3(1, 0, 0);
    vec3 t1 = glm::normalize(glm::cross(d, a)), t2 = glm::cross(d, t1);
    const float e = 2e-3f;
    vec3 du = surface(glm::normalize(d + e * t1)) - surface(glm::normalize(d - e * t1));
    vec3 dv = surface(glm::normalize(d + e * t2)) - surface(glm::normalize(d - e * t2));
    vec3 n = glm::normalize(glm::cross(du, dv));
    return glm::dot(n, d) < 0.0f ? -n : n;
  }
};

// Cube coordinate of grid line i of n, exactly -1 and 1 at the ends, spread towards the face edges
// (a cheap equal-angle warp that keeps w(+-1) = +-1 and w(-x) = -w(x) bit-exactly, so the
// duplicated seam vertices of neighbouring faces get identical positions).
float grid(float g) { return g * (1.0f - 0.215f * (1.0f - g * g)); }
float grid_line(int i, int n) { return float(2 * i - n) / float(n); }

constexpr int kGutter = 4;  // texels painted beyond each tile's edge, for bilinear filtering

// Solid albedo texture of the liver at an (uncentred) surface point, linear RGB.
vec3 liver_albedo_at(const vec3& p, uint32_t seed) {
  vec3 base(0.20f, 0.040f, 0.026f);  // dark red-brown
  float var = synth::fbm(p * 40.0f, seed + 101U, 4);
  vec3 c = base * (1.0f + 0.25f * var);
  // Hexagon-like lobules about 4 mm across: pale borders (portal tracts), dark central veins.
  synth::Cells cells = synth::voronoi(p * 250.0f, seed + 202U);
  float border = 1.0f - synth::smoothstep(0.0f, 0.14f, cells.f2 - cells.f1);
  float centre = 1.0f - synth::smoothstep(0.0f, 0.22f, cells.f1);
  c = glm::mix(c, c * vec3(1.55f, 1.45f, 1.4f), 0.4f * border);
  c = glm::mix(c, c * 0.55f, 0.6f * centre);
  // A few darker vessels: thin ridges, only where a sparse mask allows them.
  float mask = synth::smoothstep(0.05f, 0.35f, synth::fbm(p * 12.0f, seed + 303U, 2));
  float vessel = mask * synth::ridge_lines(p * 28.0f, seed + 404U, 0.05f);
  c = glm::mix(c, vec3(0.085f, 0.010f, 0.018f), 0.85f * vessel);
  return glm::clamp(c, vec3(0.0f), vec3(1.0f));
}

}  // namespace

Mesh make_liver_mesh(uint32_t seed, int n) {
  LiverShape shape(seed);
  Mesh m;
  const int per_face = (n + 1) * (n + 1);
  for (int f = 0; f < 6; ++f) {
    int col = f % 3, row = f / 3;
    for (int j = 0; j <= n; ++j)
      for (int i = 0; i <= n; ++i) {
        vec3 d = glm::normalize(cube_direction(f, grid(grid_line(i, n)), grid(grid_line(j, n))));
        m.positions.push_back(shape.surface(d));
        m.normals.push_back(shape.normal(d));
        // Atlas tile (col, row) of a 3 x 2 layout; OBJ v grows upwards.
        const float T = 1.0f, g = float(kGutter) / 320.0f;  // gutter as a fraction of a tile
        float tu = g + (T - 2 * g) * float(i) / float(n), tv = g + (T - 2 * g) * float(j) / float(n);
        m.uvs.push_back({(float(col) + tu) / 3.0f, 1.0f - (float(row) + tv) / 2.0f});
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
    if (glm::dot(fn, m.positions[t[0]] - shape.centre) < 0.0f)
      for (size_t k = first; k < m.triangles.size(); ++k) std::swap(m.triangles[k][1], m.triangles[k][2]);
  }
  // Centre the bounding box at the origin.
  vec3 lo(1e9f), hi(-1e9f);
  for (const auto& p : m.positions) { lo = glm::min(lo, p); hi = glm::max(hi, p); }
  vec3 mid = 0.5f * (lo + hi);
  for (auto& p : m.positions) p -= mid;
  return m;
}

Image make_liver_albedo(uint32_t seed, int tile, int threads) {
  LiverShape shape(seed);
  Image img(3 * tile, 2 * tile, 3);
  const float g = float(kGutter) / 320.0f * float(tile);  // same fraction of a tile as the UVs
  parallel_rows(img.height, threads, [&](int y) {
    int row = y / tile;
    for (int x = 0; x < img.width; ++x) {
      int col = x / tile, f = row * 3 + col;
      // Texel centre -> cube coordinate, linear in the UVs exactly as the mesh interpolates them.
      float gu = 2.0f * ((float(x - col * tile) + 0.5f) - g) / (float(tile) - 2.0f * g) - 1.0f;
      float gv = 2.0f * ((float(y - row * tile) + 0.5f) - g) / (float(tile) - 2.0f * g) - 1.0f;
      vec3 d = glm::normalize(cube_direction(f, grid(gu), grid(gv)));
      img.set_rgb(x, y, liver_albedo_at(shape.surface(d), seed));
    }
  });
  return img;
}

}  // namespace envmap
