#include "integrator.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "bsdf.h"
#include "environment.h"
#include "error.h"

namespace envmap {

namespace {

struct Surface {
  glm::vec3 p, ng, ns, albedo;
  const SurfaceMaterial* material;
};

const SurfaceMaterial& material_of(const RenderScene& rs, const Hit& hit) {
  return rs.materials[hit.triangle < rs.liver_triangles ? 0 : 1];
}

glm::vec3 base_albedo(const RenderScene& rs, const SurfaceMaterial& m, const Hit& hit) {
  if (m.texture.empty() || !m.has_uvs) return m.base_color;
  const glm::uvec3& t = rs.mesh.triangles[hit.triangle];
  float w0 = 1.0f - hit.u - hit.v;
  glm::vec2 uv = w0 * rs.mesh.uvs[t[0]] + hit.u * rs.mesh.uvs[t[1]] + hit.v * rs.mesh.uvs[t[2]];
  float u = uv.x - std::floor(uv.x), v = uv.y - std::floor(uv.y);  // repeat
  // OBJ v grows upwards, image rows downwards.
  return glm::clamp(m.texture.bilinear_rgb(u * m.texture.width, (1.0f - v) * m.texture.height), 0.0f, 1.0f);
}

// False for a hit on a degenerate triangle: the path ends there.
bool surface_at(const RenderScene& rs, const Hit& hit, const glm::vec3& dir, Surface& s) {
  const glm::uvec3& t = rs.mesh.triangles[hit.triangle];
  const glm::vec3 &p0 = rs.mesh.positions[t[0]], &p1 = rs.mesh.positions[t[1]], &p2 = rs.mesh.positions[t[2]];
  float w0 = 1.0f - hit.u - hit.v;
  s.p = w0 * p0 + hit.u * p1 + hit.v * p2;
  glm::vec3 ng = glm::cross(p1 - p0, p2 - p0);
  float len = glm::length(ng);
  if (!(len > 0.0f) || !std::isfinite(len)) return false;
  s.ng = ng / len;
  if (glm::dot(s.ng, dir) > 0.0f) s.ng = -s.ng;  // two-sided: face the incoming ray
  glm::vec3 ns = w0 * rs.mesh.normals[t[0]] + hit.u * rs.mesh.normals[t[1]] + hit.v * rs.mesh.normals[t[2]];
  float ls = glm::length(ns);
  s.ns = (ls > 1e-12f && std::isfinite(ls)) ? ns / ls : s.ng;
  if (glm::dot(s.ns, s.ng) < 0.0f) s.ns = -s.ns;
  // A shading normal that faces away from the viewer would make the BSDF vanish: use the true one.
  if (glm::dot(s.ns, -dir) <= 1e-6f) s.ns = s.ng;
  s.material = &material_of(rs, hit);
  s.albedo = base_albedo(rs, *s.material, hit);
  return true;
}

constexpr float kInf = std::numeric_limits<float>::infinity();

// How many extra coat-lobe samples vertex `depth` (1: the camera ray's hit) takes for the
// environment. The liver under the cavity map, coated: the environment's direct light at the first
// hit is all of the noise (the same with --max-depth 1), most of it on the outline, where the coat
// reflects the map at grazing angles. So the first hit takes them, in proportion to the coat's
// share of the BSDF's reflectance at this view (its lobe probability): all of coat_samples at a
// grazing view, about a quarter facing the camera, at least one. In proportion, the same error
// came 1.5x sooner than with a fixed count (RenderSettings::coat_samples; rt-reference/README.md).
int first_hit_coat_samples(const RenderScene& rs, const Surface& s, const TissueBsdf& bsdf, int depth) {
  const float p = bsdf.coat_probability();
  if (depth != 1 || !rs.settings.env_sampling || rs.settings.coat_samples <= 0 || s.material->eta == 1.0f || !(p > 0.0f))
    return 0;
  return std::max(1, int(std::lround(rs.settings.coat_samples * p)));
}

struct ShadowRay {
  glm::vec3 dir{0.0f};
  float t_far = 0.0f;
  glm::vec3 value{0.0f};  // what it adds when unoccluded (for the environment, times radiance and MIS)
  bool environment = false;
  glm::vec3 local{0.0f};  // environment: the direction in the shading frame
  bool coat = false;      // environment: drawn from the coat lobe (else from the environment)
  float pdf = 0.0f;       // an environment sample: its pdf, and its BSDF's pdf and coat-lobe pdf there
  float pdf_bsdf = 0.0f, pdf_coat = 0.0f;
  bool visible = false;
};

// Sets `visible` on rays[0, n), all from origin o: rtcOccluded4 for two or more, rtcOccluded1 for one.
void trace_shadow_rays(const RenderScene& rs, const glm::vec3& o, ShadowRay* rays, int n, PathCounters& counters) {
  counters.rays += n;
  counters.shadow += n;
  if (n == 1) {
    rays[0].visible = !rs.tracer->occluded(o, rays[0].dir, 0.0f, rays[0].t_far);
    return;
  }
  if (n == 0) return;
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRay4 packet;
  alignas(16) int valid[4];  // Embree reads the mask as one vector: aligned as the packet is
  for (int i = 0; i < 4; ++i) {
    const ShadowRay& r = rays[std::min(i, n - 1)];
    valid[i] = i < n ? -1 : 0;
    packet.org_x[i] = o.x;
    packet.org_y[i] = o.y;
    packet.org_z[i] = o.z;
    packet.dir_x[i] = r.dir.x;
    packet.dir_y[i] = r.dir.y;
    packet.dir_z[i] = r.dir.z;
    packet.tnear[i] = 0.0f;
    packet.tfar[i] = r.t_far;
    packet.time[i] = 0.0f;
    packet.mask[i] = 0xFFFFFFFFu;
    packet.id[i] = unsigned(i);
    packet.flags[i] = 0;
  }
  rtcOccluded4(valid, rs.tracer->scene(), &ctx, &packet);
  for (int i = 0; i < n; ++i) rays[i].visible = !(packet.tfar[i] < 0.0f);  // Embree sets tfar to -inf on a hit
}

}  // namespace

SamplerKind parse_sampler(const std::string& name) {
  if (name == "sobol") return SamplerKind::kSobol;
  if (name == "independent") return SamplerKind::kIndependent;
  throw Error("--sampler", "expected sobol or independent, got '" + name + "'");
}

const char* to_string(SamplerKind kind) { return kind == SamplerKind::kSobol ? "sobol" : "independent"; }

MisHeuristic parse_mis(const std::string& name) {
  if (name == "balance") return MisHeuristic::kBalance;
  if (name == "power") return MisHeuristic::kPower;
  throw Error("--mis", "expected balance or power, got '" + name + "'");
}

const char* to_string(MisHeuristic h) { return h == MisHeuristic::kPower ? "power" : "balance"; }

namespace {

SurfaceMaterial prepare_material(const MaterialDesc& desc, bool has_uvs) {
  SurfaceMaterial m;
  if (!desc.base_texture.empty()) m.texture = read_image(desc.base_texture, {true, 3});
  m.base_color = desc.base_color;
  m.has_uvs = has_uvs;
  m.alpha = roughness_to_alpha(desc.roughness);
  m.eta = desc.ior;
  return m;
}

// Appends b's vertices and triangles to a; UVs are kept when either has them (zeros for the other,
// whose material then ignores its texture).
void append_mesh(Mesh& a, const Mesh& b) {
  const uint32_t base = uint32_t(a.positions.size());
  const bool uvs = !a.uvs.empty() || !b.uvs.empty();
  if (uvs && a.uvs.empty()) a.uvs.assign(a.positions.size(), glm::vec2(0.0f));
  a.positions.insert(a.positions.end(), b.positions.begin(), b.positions.end());
  a.normals.insert(a.normals.end(), b.normals.begin(), b.normals.end());
  if (uvs) {
    if (b.uvs.empty()) a.uvs.resize(a.positions.size(), glm::vec2(0.0f));
    else a.uvs.insert(a.uvs.end(), b.uvs.begin(), b.uvs.end());
  }
  for (const glm::uvec3& t : b.triangles) a.triangles.push_back(t + glm::uvec3(base));
}

}  // namespace

std::unique_ptr<RenderScene> make_render_scene(const Scene& scene, Mesh mesh, const RenderSettings& settings,
                                               const Mesh* enclosure) {
  // Cosine-only continuation beside environment sampling would weigh the two by different BSDF
  // pdfs (the cosine lobe's at the escape, the mixture's at the light sample): biased.
  if (settings.cosine_only && settings.env_sampling) throw Error("render settings", "cosine_only needs env_sampling off");
  if (scene.enclosure.has_value() != (enclosure != nullptr))
    throw Error("render scene", scene.enclosure ? "the scene has an enclosure but no enclosure mesh was given"
                                                : "an enclosure mesh was given but the scene has no enclosure");
  auto rs = std::make_unique<RenderScene>();
  rs->scene = scene;
  rs->settings = settings;
  // A constant environment needs no light sampling: BSDF sampling alone then carries an unoccluded
  // lobe's radiance exactly (for the Lambertian base every such sample weighs albedo x radiance),
  // where the uniform light samples MIS mixes in only add variance, and each costs a shadow ray.
  // Measured on Cycles bench S1 (the liver in white, Lambertian): see rt-reference/README.md.
  if (scene.environment.kind == EnvironmentKind::kConstant) rs->settings.env_sampling = false;
  rs->mesh = std::move(mesh);
  rs->liver_triangles = uint32_t(rs->mesh.triangle_count());
  const bool liver_uvs = !rs->mesh.uvs.empty();
  rs->materials[0] = prepare_material(scene.material, liver_uvs);
  if (enclosure) {
    append_mesh(rs->mesh, *enclosure);
    rs->materials[1] = prepare_material(scene.enclosure->material, !enclosure->uvs.empty());
  }
  glm::vec3 lo(kInf), hi(-kInf);
  for (const auto& p : rs->mesh.positions) {
    lo = glm::min(lo, p);
    hi = glm::max(hi, p);
  }
  float extent = std::max(glm::length(hi - lo), glm::length(scene.camera.position - 0.5f * (lo + hi)));
  rs->epsilon = std::max(1e-4f * extent, 1e-7f);
  // Inside a closed enclosure every escape is a leak through an edge: trace watertight there.
  rs->tracer = std::make_unique<RayTracer>(rs->mesh, enclosure != nullptr);
  rs->env = std::make_unique<EnvironmentLight>(load_environment_map(scene.environment), scene.environment);
  rs->lights = delta_lights(scene);
  return rs;
}

std::unique_ptr<RenderScene> load_render_scene(const Scene& scene, const RenderSettings& settings) {
  Mesh mesh = load_obj(scene.mesh.obj);
  transform_mesh(mesh, scene.mesh.transform());
  if (!scene.enclosure) return make_render_scene(scene, std::move(mesh), settings);
  Mesh enclosure = load_obj(scene.enclosure->mesh.obj);
  transform_mesh(enclosure, scene.enclosure->mesh.transform());
  return make_render_scene(scene, std::move(mesh), settings, &enclosure);
}

void intersect_packet(const RenderScene& rs, const glm::vec3& o, const glm::vec3* dirs, int n, FirstHit* out,
                      PathCounters& counters) {
  counters.rays += n;
  counters.camera += n;
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  RTCRayHit16 p;
  // Embree reads the mask as one 64-byte vector: unaligned, it worked only where the compiler
  // happened to place it on a 64-byte boundary (a link-time-optimised build crashed in rtcIntersect16).
  alignas(64) int valid[16];
  for (int i = 0; i < 16; ++i) {
    const glm::vec3& d = dirs[std::min(i, n - 1)];
    valid[i] = i < n ? -1 : 0;
    p.ray.org_x[i] = o.x;
    p.ray.org_y[i] = o.y;
    p.ray.org_z[i] = o.z;
    p.ray.dir_x[i] = d.x;
    p.ray.dir_y[i] = d.y;
    p.ray.dir_z[i] = d.z;
    p.ray.tnear[i] = 0.0f;
    p.ray.tfar[i] = kInf;
    p.ray.time[i] = 0.0f;
    p.ray.mask[i] = 0xFFFFFFFFu;
    p.ray.id[i] = unsigned(i);
    p.ray.flags[i] = 0;
    p.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID;
    p.hit.instID[0][i] = RTC_INVALID_GEOMETRY_ID;
  }
  rtcIntersect16(valid, rs.tracer->scene(), &ctx, &p);
  for (int i = 0; i < n; ++i) {
    out[i].found = p.hit.geomID[i] != RTC_INVALID_GEOMETRY_ID;
    out[i].hit.t = p.ray.tfar[i];
    out[i].hit.triangle = p.hit.primID[i];
    out[i].hit.u = p.hit.u[i];
    out[i].hit.v = p.hit.v[i];
  }
}

glm::vec3 trace_path(const RenderScene& rs, const glm::vec3& origin, const glm::vec3& direction, PathSampler& sampler, PathCounters& counters,
                     const FirstHit* first) {
  const EnvironmentLight& env = *rs.env;
  const bool env_nee = rs.settings.env_sampling;
  glm::vec3 L(0.0f), beta(1.0f), o = origin, d = direction;
  float prev_pdf = 0.0f;  // solid-angle pdf of the BSDF sample that made the current ray
  int prev_bin = 0;  // and the environment's bin for the shading normal it left: its pdf depends on it
  float prev_coat = 0.0f;       // and n p of the extra coat samples taken there, for that ray
  for (int depth = 0;;) {
    Hit hit;
    bool found;
    if (depth == 0 && first) {
      found = first->found;
      hit = first->hit;
    } else {
      ++counters.rays;
      if (depth == 0) ++counters.camera;
      found = rs.tracer->intersect(o, d, 0.0f, kInf, hit);
    }
    if (!found) {
      float w = (depth == 0 || !env_nee) ? 1.0f : mis_weight(rs.settings.mis, prev_pdf, env.pdf(prev_bin, d), prev_coat);
      L += beta * env.radiance(o, d) * w;
      break;
    }
    Surface s;
    if (!surface_at(rs, hit, d, s)) break;
    if (depth++ == rs.settings.max_depth) break;

    Frame frame(s.ns);
    glm::vec3 wo = frame.to_local(-d);
    TissueBsdf bsdf(s.albedo, s.material->alpha, s.material->eta, wo);
    glm::vec3 po = s.p + s.ng * rs.epsilon;
    const int coat_n = first_hit_coat_samples(rs, s, bsdf, depth);
    const int env_bin = env_nee ? env.normal_bin(s.ns) : 0;

    // The shadow rays of this vertex (every delta light, the environment sample, the first hit's
    // coat samples) start at one point: they go to Embree together, four to a packet, and are
    // added in light order, then the environment and the coat samples, as one at a time would.
    ShadowRay shadow[4];
    int pending = 0;
    auto flush = [&] {
      trace_shadow_rays(rs, po, shadow, pending, counters);
      for (int i = 0; i < pending; ++i) {
        const ShadowRay& r = shadow[i];
        if (!r.visible) continue;
        if (!r.environment) {
          L += r.value;
        } else {
          // n p of each technique at this direction: the environment sample, the BSDF sample, the
          // coat samples. A coat sample's BSDF is evaluated only once it is known to be unoccluded.
          glm::vec3 value = r.value;
          float pl = r.pdf, pb = r.pdf_bsdf, pc = r.pdf_coat;
          if (r.coat) {
            glm::vec3 f;
            bsdf.eval_pdfs(r.local, f, pb, pc);
            value = beta * f;
            pl = env.pdf(env_bin, r.dir);
          }
          pc *= float(coat_n);
          const float own = r.coat ? pc : pl;
          if (!(own > 0.0f)) continue;  // a direction its own technique cannot draw adds nothing
          float w = mis_weight(rs.settings.mis, own, pb, r.coat ? pl : pc);
          L += value * env.radiance(po, r.dir) * (r.local.z * w / own);
        }
      }
      pending = 0;
    };

    // Delta lights: no MIS, BSDF sampling can never hit them.
    for (const DeltaLight& light : rs.lights) {
      LightArrival a;
      if (!arrive_from_light(light, s.p, a) || glm::dot(s.ng, a.dir) <= 0.0f) continue;
      glm::vec3 wl = frame.to_local(a.dir);
      glm::vec3 f = bsdf.eval(wl);
      if (f.x <= 0.0f && f.y <= 0.0f && f.z <= 0.0f) continue;
      ShadowRay& r = shadow[pending++];
      r.dir = a.dir;
      r.t_far = a.distance - 2.0f * rs.epsilon;
      r.value = beta * f * (wl.z * a.irradiance);
      r.environment = false;
      if (pending == 4) flush();
    }

    // The environment, sampled for the shading normal: light sampling weighted against BSDF sampling.
    uint32_t u1, u2;
    sampler.next2d_bits(u1, u2);
    glm::vec3 wi;
    float pe;
    if (env_nee && env.sample(env_bin, u1, u2, wi, pe) && glm::dot(s.ng, wi) > 0.0f) {
      glm::vec3 wl = frame.to_local(wi), f;
      float pb, pc;
      bsdf.eval_pdfs(wl, f, pb, pc);
      if (f.x > 0.0f || f.y > 0.0f || f.z > 0.0f) {
        if (pending == 4) flush();
        ShadowRay& r = shadow[pending++];
        r.dir = wi;
        r.t_far = kInf;
        r.value = beta * f;
        r.environment = true;
        r.local = wl;
        r.coat = false;
        r.pdf = pe;
        r.pdf_bsdf = pb;
        r.pdf_coat = pc;
      }
    }
    for (int k = 0; k < coat_n; ++k) {
      uint32_t c1, c2;
      sampler.side2d_bits(uint32_t(k), c1, c2);
      glm::vec3 wl;
      if (!bsdf.sample_coat(unit_float(c1), unit_float(c2), wl)) continue;
      glm::vec3 wi = glm::normalize(frame.to_world(wl));
      if (glm::dot(s.ng, wi) <= 0.0f) continue;
      if (pending == 4) flush();
      ShadowRay& r = shadow[pending++];
      r.dir = wi;
      r.t_far = kInf;
      r.environment = true;
      r.local = wl;
      r.coat = true;
    }
    flush();

    uint32_t b1, b2;
    sampler.next2d_bits(b1, b2);
    const double lobe = double(b1) * 0x1p-32;
    BsdfSample bs;
    if (!(rs.settings.cosine_only ? bsdf.sample_cosine(unit_float(b1), unit_float(b2), bs)
                                  : bsdf.sample(lobe, unit_float(b2), bs)))
      break;
    glm::vec3 next = glm::normalize(frame.to_world(bs.l));
    if (glm::dot(s.ng, next) <= 0.0f) break;  // the shading normal let it through the surface
    beta *= bs.weight;
    prev_pdf = bs.pdf;
    prev_bin = env_bin;
    prev_coat = coat_n > 0 ? float(coat_n) * bsdf.coat_pdf(bs.l) : 0.0f;
    o = po;
    d = next;
    if (depth >= 3) {
      float q = std::min(0.95f, std::max(beta.x, std::max(beta.y, beta.z)));
      if (!(sampler.next1d() < q)) break;
      beta /= q;
    }
  }
  return L;
}

SurfaceAov first_hit_aov(const RenderScene& rs, const glm::vec3& origin, const glm::vec3& dir) {
  SurfaceAov a;
  Hit hit;
  Surface s;
  if (!rs.tracer->intersect(origin, dir, 0.0f, kInf, hit) || !surface_at(rs, hit, dir, s)) return a;
  a.albedo = s.albedo;
  a.normal = s.ns;
  a.depth = hit.t;
  return a;
}

}  // namespace envmap
