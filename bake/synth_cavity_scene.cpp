// The cavity scene: meshes of the wall, organs and instruments, the ray cast and the wet-tissue
// shading (see synth_cavity_scene.h).
#include "synth_cavity_scene.h"

#include <algorithm>
#include <cmath>

#include <glm/geometric.hpp>

#include "brdf.h"
#include "synth_mesh.h"
#include "synth_noise.h"
#include "synth_tissue.h"

namespace envmap::cavity {

using glm::vec3;

namespace {

const vec3 kWallSemiAxes(0.10f, 0.065f, 0.085f);
const vec3 kEnvPoint(0.0f, -0.025f, -0.015f);
constexpr float kRing = 0.055f;          // organ centres about the environment point
constexpr float kShaftRadius = 0.0025f;  // 5 mm instruments
constexpr float kJaw = 0.004f;           // length of the conical tip

// 1 / |d / a|: the radius of the ellipsoid of semi-axes a along unit direction d.
float ellipsoid_radius(const vec3& d, const vec3& a) { return 1.0f / glm::length(d / a); }

// Appends b to a, its triangles tagged `id`.
void append(Mesh& a, std::vector<uint8_t>& object, const Mesh& b, int id) {
  uint32_t base = uint32_t(a.positions.size());
  a.positions.insert(a.positions.end(), b.positions.begin(), b.positions.end());
  a.normals.insert(a.normals.end(), b.normals.begin(), b.normals.end());
  a.uvs.insert(a.uvs.end(), b.uvs.begin(), b.uvs.end());
  for (const auto& t : b.triangles) a.triangles.push_back(t + glm::uvec3(base));
  object.insert(object.end(), b.triangles.size(), uint8_t(id));
}

}  // namespace

vec3 wall_surface(uint32_t seed, const vec3& d) {
  float r = ellipsoid_radius(d, kWallSemiAxes);
  r *= 1.0f + 0.06f * synth::fbm(d * 2.2f, seed * 37U + 1U, 3) + 0.02f * synth::fbm(d * 6.5f, seed * 37U + 2U, 2);
  return r * d;
}

vec3 organ_surface(uint32_t seed, const Organ& o, int k, const vec3& d) {
  uint32_t s = seed * 41U + uint32_t(k) * 5U;
  float r = ellipsoid_radius(d, o.semi_axes);
  r *= 1.0f + 0.08f * synth::fbm(d * 2.5f, s + 1U, 3) + 0.015f * synth::fbm(d * 8.0f, s + 2U, 2);
  return o.centre + r * d;
}

bool inside_organ(const Scene& s, int k, const vec3& p) {
  const Organ& o = s.organs[size_t(k)];
  vec3 q = p - o.centre;
  float l = glm::length(q);
  return l < 1e-9f || l < glm::length(organ_surface(s.seed, o, k, q / l) - o.centre);
}

Scene make_scene(uint32_t seed, int grid) {
  Scene s;
  s.seed = seed;
  s.env_point = kEnvPoint;
  // Three organs on the floor in a ring around the environment point: one at the back facing the
  // scope (largest), two at the sides. Their colours: two pinker, one darker.
  const float deg = 3.14159265f / 180.0f;
  const float angle[kOrgans] = {-90.0f * deg, 30.0f * deg, 150.0f * deg};
  const vec3 axes[kOrgans] = {{0.042f, 0.024f, 0.032f}, {0.034f, 0.020f, 0.030f}, {0.030f, 0.018f, 0.026f}};
  const vec3 tint[kOrgans] = {{0.55f, 0.22f, 0.20f}, {0.62f, 0.30f, 0.24f}, {0.30f, 0.06f, 0.05f}};
  for (int k = 0; k < kOrgans; ++k)
    s.organs.push_back({kEnvPoint + vec3(kRing * std::cos(angle[k]), -0.018f, kRing * std::sin(angle[k])), axes[k], tint[k]});
  // The atlas: 6 x 4 tiles, the wall's six faces then each organ's.
  synth::AtlasLayout layout{6, 4, 0, 4.0f / 320.0f};
  Mesh wall = synth::cube_sphere_mesh(grid, [&](const vec3& d) { return wall_surface(seed, d); }, vec3(0.0f), layout);
  // Seen from inside: wound and shaded inwards.
  for (auto& t : wall.triangles) std::swap(t[1], t[2]);
  for (auto& n : wall.normals) n = -n;
  append(s.mesh, s.object, wall, kWall);
  for (int k = 0; k < kOrgans; ++k) {
    layout.first = 6 * (k + 1);
    const Organ& o = s.organs[size_t(k)];
    Mesh m = synth::cube_sphere_mesh(std::max(4, grid * 5 / 8), [&](const vec3& d) { return organ_surface(seed, o, k, d); },
                                     o.centre, layout);
    append(s.mesh, s.object, m, 1 + k);
  }
  s.tracer = std::make_unique<RayTracer>(s.mesh);
  // The umbilical trocar in the upper front wall, aimed at the organs' ring; the instrument ports
  // left and right of it, just inside the wall.
  s.trocar = wall_surface(seed, glm::normalize(vec3(0.0f, 0.6f, 0.8f)));
  s.aim = glm::normalize(kEnvPoint + vec3(0.0f, 0.0f, -0.01f) - s.trocar);
  for (const vec3& d : {vec3(0.7f, 0.55f, 0.45f), vec3(-0.7f, 0.55f, 0.45f), vec3(0.45f, 0.6f, -0.65f), vec3(-0.45f, 0.6f, -0.65f)})
    s.ports.push_back(0.97f * wall_surface(seed, glm::normalize(d)));
  return s;
}

Tools make_tools(const std::vector<vec3>& ports, const std::vector<vec3>& tips) {
  Tools t;
  const int seg = 20;
  for (size_t k = 0; k < tips.size(); ++k) {
    vec3 a = ports[k], b = tips[k], w = glm::normalize(b - a);
    vec3 u = glm::normalize(glm::cross(w, std::abs(w.y) < 0.9f ? vec3(0, 1, 0) : vec3(1, 0, 0))), v = glm::cross(w, u);
    vec3 shoulder = b - kJaw * w;
    Mesh m;
    // Rings: at the port and at the shoulder (radial normals), the shoulder again with the cone's
    // normals, then the apex.
    for (int ring = 0; ring < 3; ++ring)
      for (int i = 0; i < seg; ++i) {
        float phi = 6.2831853f * float(i) / float(seg);
        vec3 radial = std::cos(phi) * u + std::sin(phi) * v;
        m.positions.push_back((ring == 0 ? a : shoulder) + kShaftRadius * radial);
        m.normals.push_back(ring < 2 ? radial : glm::normalize(kJaw * radial + kShaftRadius * w));
      }
    m.positions.push_back(b);
    m.normals.push_back(w);
    const uint32_t apex = uint32_t(3 * seg);
    for (int i = 0; i < seg; ++i) {
      uint32_t i0 = uint32_t(i), i1 = uint32_t((i + 1) % seg);
      m.triangles.push_back({i0, i1, seg + i1});
      m.triangles.push_back({i0, seg + i1, seg + i0});
      m.triangles.push_back({2 * seg + i0, 2 * seg + i1, apex});
    }
    append(t.mesh, t.object, m, kFirstInstrument + int(k));
  }
  if (!t.mesh.triangles.empty()) t.tracer = std::make_unique<RayTracer>(t.mesh);
  return t;
}

namespace {

bool trace_one(const RayTracer& rt, const Mesh& m, const std::vector<uint8_t>& object, const vec3& o, const vec3& d,
               float t_far, SurfacePoint& out) {
  Hit h;
  if (!rt.intersect(o, d, 1e-6f, t_far, h)) return false;
  const glm::uvec3& tri = m.triangles[h.triangle];
  vec3 n = (1.0f - h.u - h.v) * m.normals[tri[0]] + h.u * m.normals[tri[1]] + h.v * m.normals[tri[2]];
  n = glm::normalize(n);
  if (glm::dot(n, d) > 0.0f) n = -n;  // organs poking through the wall are seen from either side
  out.t = h.t;
  out.p = o + h.t * d;
  out.n = n;
  out.object = object[h.triangle];
  return true;
}

}  // namespace

bool trace(const Scene& s, const Tools* tools, const vec3& origin, const vec3& dir, SurfacePoint& hit) {
  bool any = trace_one(*s.tracer, s.mesh, s.object, origin, dir, 1e3f, hit);
  if (tools && tools->tracer) {
    SurfacePoint th;
    if (trace_one(*tools->tracer, tools->mesh, tools->object, origin, dir, any ? hit.t : 1e3f, th)) {
      hit = th;
      any = true;
    }
  }
  return any;
}

vec3 albedo(const Scene& s, const SurfacePoint& hit) {
  if (hit.object >= kFirstInstrument) return vec3(0.20f, 0.21f, 0.22f);
  if (hit.object == kWall) return synth::cavity_albedo(s.seed, 1.0f, hit.p);
  // Organs: the same solid texture, shifted (so no organ repeats the wall's pattern), half of it
  // replaced by the organ's own colour modulated by the texture's brightness (a per-channel tint
  // would turn the whitish fascia cyan).
  const Organ& o = s.organs[size_t(hit.object - 1)];
  vec3 c = synth::cavity_albedo(s.seed, 1.0f, hit.p + vec3(0.37f, 0.11f, -0.23f) * float(hit.object));
  float brightness = glm::dot(c, vec3(0.5f, 0.3f, 0.2f)) / 0.24f;  // 1 for the mean tissue colour
  return glm::clamp(0.5f * c + 0.5f * brightness * o.tint, vec3(0.0f), vec3(1.0f));
}

Shading shade(const Scene& s, const SurfacePoint& hit, const vec3& eye) {
  vec3 to_eye = eye - hit.p;
  float d2 = glm::dot(to_eye, to_eye);
  vec3 v = to_eye / std::sqrt(d2);
  const bool metal = hit.object >= kFirstInstrument;
  vec3 n = metal ? hit.n : synth::bumped_normal(s.seed, hit.p, hit.n);
  float nv = std::max(0.0f, glm::dot(n, v));
  // The light at the eye: l = v, so h = v, n.h = n.l = n.v and v.h = 1.
  float irradiance = kLightIntensity / d2 * nv;
  Shading out;
  vec3 a = albedo(s, hit);
  if (metal) {
    // Brushed steel: a broad GGX lobe with a metal's high, flat reflectance, little diffuse.
    const float alpha = 0.25f, f0 = 0.35f;
    float spec = nv > 0.0f ? ggx_d(nv, alpha) * ggx_g2(nv, nv, alpha) * f0 / (4.0f * nv * nv) : 0.0f;
    out.diffuse = 0.5f * a / kPi * irradiance;
    out.specular = vec3(spec * irradiance);
  } else {
    out.diffuse = base_diffuse_weight(nv, nv, kCoatIor) * a * irradiance;
    out.specular = vec3(coat_specular(nv, nv, nv, 1.0f, kCoatAlpha, kCoatIor) * irradiance);
  }
  return out;
}

}  // namespace envmap::cavity
