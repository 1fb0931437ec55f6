// The procedural liver: a two-lobed closed mesh and its albedo atlas (see synth.h).
#include <algorithm>
#include <cmath>

#include <glm/geometric.hpp>

#include "synth.h"
#include "synth_mesh.h"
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
};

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
  Mesh m = synth::cube_sphere_mesh(n, [&](const vec3& d) { return shape.surface(d); }, shape.centre, synth::AtlasLayout{});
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
  const synth::AtlasLayout layout;
  parallel_rows(img.height, threads, [&](int y) {
    for (int x = 0; x < img.width; ++x) {
      vec3 d;
      synth::atlas_texel_direction(layout, tile, x, y, d);
      img.set_rgb(x, y, liver_albedo_at(shape.surface(d), seed));
    }
  });
  return img;
}

}  // namespace envmap
