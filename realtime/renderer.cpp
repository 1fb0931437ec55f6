#include "renderer.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <iostream>
#include <map>
#include <unordered_map>
#include <utility>

#include <glm/gtc/matrix_transform.hpp>

#include "brdf.h"
#include "environment.h"
#include "error.h"
#include "ibl_cache.h"
#include "json_reader.h"

namespace fs = std::filesystem;

namespace envmap {

const char* to_string(Mode m) {
  switch (m) {
    case Mode::kLocal: return "local";
    case Mode::kSeed: return "seed";
    case Mode::kIbl: return "ibl";
    case Mode::kIblNoAo: return "ibl-noao";
    default: return "ibl-sampled";
  }
}

Mode parse_mode(const std::string& name) {
  for (Mode m : kModes)
    if (name == to_string(m)) return m;
  throw Error("--mode", "expected local, seed, ibl, ibl-noao or ibl-sampled, got '" + name + "'");
}

// ---------------------------------------------------------------------------------------------
// CPU-side data

SceneData load_scene_data(const Scene& scene, bool with_ibl, PrefilterDevice prefilter) {
  SceneData d;
  d.scene = scene;
  d.mesh = load_obj(scene.mesh.obj);
  if (scene.enclosure)
    std::cerr << "note: " << scene.file.string() << ": the enclosure is not drawn by realtime (the liver is lit by the environment and lights alone, as without it); "
                 "rt-reference renders it\n";
  const bool compute_ao = with_ibl && scene.mesh.ao.empty();
  Mesh obj_mesh;
  if (compute_ao) obj_mesh = d.mesh;  // AO is computed on the OBJ as stored, as `bake ibl --mesh` does
  transform_mesh(d.mesh, scene.mesh.transform());
  if (!scene.material.base_texture.empty()) {
    d.base_texture = read_image(scene.material.base_texture, {true, 3});
    if (d.mesh.uvs.empty())
      throw Error(scene.mesh.obj.string(), "has no texture coordinates, but the material has a base_texture");
  }
  // Loaded once at intensity 1 (the IBL data's frame), then scaled for the background and seed mode.
  EnvironmentDesc unit = scene.environment;
  unit.intensity = 1.0f;
  d.environment = load_environment(unit);
  if (!scene.environment.ibl.empty()) d.ibl = load_ibl(scene.environment.ibl);
  else if (with_ibl) d.ibl = scene_ibl_on(scene, d.environment, prefilter, std::cerr);
  if (scene.environment.intensity != 1.0f)
    for (auto& f : d.environment.faces)
      for (float& v : f.pixels) v *= scene.environment.intensity;
  if (!scene.mesh.ao.empty()) d.ao = load_vertex_ao(scene.mesh.ao, scene.mesh.obj, d.mesh.vertex_count());
  else if (compute_ao) d.ao = scene_vertex_ao(scene, obj_mesh, std::cerr);
  glm::vec3 &lo = d.bounds_lo, &hi = d.bounds_hi;
  lo = glm::vec3(1e30f);
  hi = glm::vec3(-1e30f);
  for (const auto& p : d.mesh.positions) {
    lo = glm::min(lo, p);
    hi = glm::max(hi, p);
  }
  d.bounds_center = 0.5f * (lo + hi);
  for (const auto& p : d.mesh.positions) d.bounds_radius = std::max(d.bounds_radius, glm::length(p - d.bounds_center));
  d.closed_winding = closed_winding(d.mesh);
  if (scene.lights.size() > 8) throw Error(scene.file.string(), "lights: realtime supports at most 8 lights, the scene has " + std::to_string(scene.lights.size()));
  return d;
}

int closed_winding(const Mesh& mesh) {
  std::map<std::array<float, 3>, uint32_t> ids;
  std::vector<uint32_t> weld(mesh.positions.size());
  for (size_t i = 0; i < mesh.positions.size(); ++i) {
    const glm::vec3& p = mesh.positions[i];
    weld[i] = ids.emplace(std::array<float, 3>{p.x, p.y, p.z}, uint32_t(ids.size())).first->second;
  }
  // Connected shells (union-find over the welded corners), each with its own signed volume: shells
  // wound opposite ways must not pass as one orientation.
  std::vector<uint32_t> parent(ids.size());
  for (uint32_t i = 0; i < parent.size(); ++i) parent[i] = i;
  auto root = [&](uint32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  // Closed and consistently wound: every directed edge once, and its reverse once.
  std::unordered_map<uint64_t, int> edges;
  for (const glm::uvec3& t : mesh.triangles) {
    const uint32_t a = weld[t.x], b = weld[t.y], c = weld[t.z];
    if (a == b || b == c || c == a) continue;
    for (const auto& [u, v] : {std::pair{a, b}, std::pair{b, c}, std::pair{c, a}}) {
      ++edges[(uint64_t(u) << 32) | v];
      parent[root(u)] = root(v);
    }
  }
  if (edges.empty()) return 0;
  for (const auto& [key, count] : edges) {
    const auto reverse = edges.find((key << 32) | (key >> 32));
    if (count != 1 || reverse == edges.end() || reverse->second != 1) return 0;
  }
  std::unordered_map<uint32_t, double> volume;  // per shell, about its first corner's position
  std::unordered_map<uint32_t, glm::dvec3> origin;
  for (const glm::uvec3& t : mesh.triangles) {
    const uint32_t a = weld[t.x];
    if (a == weld[t.y] || weld[t.y] == weld[t.z] || weld[t.z] == a) continue;
    const uint32_t shell = root(a);
    const glm::dvec3 o = origin.emplace(shell, glm::dvec3(mesh.positions[t.x])).first->second;
    const glm::dvec3 pa = glm::dvec3(mesh.positions[t.x]) - o, pb = glm::dvec3(mesh.positions[t.y]) - o, pc = glm::dvec3(mesh.positions[t.z]) - o;
    volume[shell] += glm::dot(pa, glm::cross(pb, pc)) / 6.0;
  }
  int sign = 0;
  for (const auto& [shell, v] : volume) {
    const int s = v > 0.0 ? 1 : v < 0.0 ? -1 : 0;
    if (s == 0 || (sign != 0 && s != sign)) return 0;
    sign = s;
  }
  return sign;
}

std::string missing_ibl_data(const SceneData& d, Mode mode) {
  if (!is_ibl(mode)) return "";
  if (!d.ibl)
    return "mode " + std::string(to_string(mode)) + " needs environment.ibl (the `bake ibl` output folder); run `bake ibl CUBE_DIR --out DIR` and set environment.ibl";
  if (mode != Mode::kIblNoAo && d.ao.empty())
    return "mode " + std::string(to_string(mode)) + " needs mesh.ao (per-vertex AO); run `bake ibl CUBE_DIR --mesh OBJ --out DIR` and set mesh.ao, or use --mode ibl-noao";
  return "";
}

// ---------------------------------------------------------------------------------------------
// Camera maths

bool clip_planes(const Camera& camera, const glm::vec3& center, float radius, float& z_near, float& z_far) {
  float d = glm::length(center - camera.position);
  z_far = (d + radius) * 1.01f + 1e-4f;
  // Depth is measured along the view axis: a mesh point at distance d - r seen at the frustum's
  // corner, an angle a off the axis, lies at depth (d - r) cos a. The near plane stays in front of
  // every point the view can show, so it cuts nothing open (which the back-face culling relies on).
  const double tan_y = std::tan(glm::radians(double(camera.fov_y_deg)) / 2.0);
  const double aspect = double(camera.width) / double(std::max(camera.height, 1));
  const float cos_corner = float(1.0 / std::sqrt(1.0 + tan_y * tan_y * (1.0 + aspect * aspect)));
  z_near = std::max(d - radius, 0.0f) * cos_corner * 0.99f;
  // A camera at (or inside) the bounding sphere gets the depth buffer's floor instead, which can cut.
  const bool in_front = z_near >= z_far * 1e-4f;
  z_near = std::max(z_near, z_far * 1e-4f);
  return in_front;
}

glm::mat4 view_projection(const Camera& camera, float z_near, float z_far) {
  return camera.projection_matrix(z_near, z_far) * camera.view_matrix();
}

bool background_is_magnified(const Camera& camera, int face_size) {
  const double texels_per_pixel = 3.0 * face_size * std::tan(glm::radians(double(camera.fov_y_deg)) / 2.0) / camera.height;
  return texels_per_pixel <= 1.0;
}

glm::vec2 project_to_pixel(const Camera& camera, const glm::vec3& world, float z_near, float z_far) {
  glm::vec4 clip = view_projection(camera, z_near, z_far) * glm::vec4(world, 1.0f);
  glm::vec2 ndc = glm::vec2(clip) / clip.w;
  // GL window coordinates count rows from the bottom; our images from the top.
  return {(ndc.x + 1.0f) * 0.5f * camera.width, (1.0f - ndc.y) * 0.5f * camera.height};
}

// ---------------------------------------------------------------------------------------------
// GPU renderer

Renderer::Renderer(const SceneData& data) : data_(data), mesh_(data.mesh, data.ao) {
  glEnable(GL_TEXTURE_CUBE_MAP_SEAMLESS);
  if (!data.base_texture.empty()) {
    base_texture_ = Texture::from_image(data.base_texture, true);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_REPEAT);  // as rt-reference's lookup
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_REPEAT);
  }
  environment_ = Texture::from_cube(data.environment, true);
  environment_faces_ = Texture::from_cube_faces(data.environment, true);
  if (data.scene.environment.proxy_distance_map) proxy_distance_ = Texture::from_cube(*data.scene.environment.proxy_distance_map, false, true);  // distances: full floats
  if (data.ibl) {
    prefiltered_ = Texture::from_cube_levels(data.ibl->prefiltered);
    dfg_ = Texture::from_image(data.ibl->dfg, false, true);
  }
  {
    // Per triangle, per corner: (position, ao), (normal, u), (v, 0, 0, 0), for ibl_deferred.frag.
    const Mesh& m = data.mesh;
    std::vector<float> corners;
    corners.reserve(m.triangle_count() * 36);
    for (const auto& t : m.triangles)
      for (uint32_t i : {t.x, t.y, t.z}) {
        const glm::vec3 &p = m.positions[i], &n = m.normals[i];
        glm::vec2 uv = m.uvs.empty() ? glm::vec2(0.0f) : m.uvs[i];
        corners.insert(corners.end(), {p.x, p.y, p.z, data.ao.empty() ? 1.0f : data.ao[i], n.x, n.y, n.z, uv.x, uv.y, 0, 0, 0});
      }
    // The deferred path needs every triangle addressable; where the buffer texture cannot hold them
    // all (GL guarantees only 65536 texels) the ibl modes stay forward.
    GLint max_texels = 0;
    glGetIntegerv(GL_MAX_TEXTURE_BUFFER_SIZE, &max_texels);
    deferred_possible_ = corners.size() / 4 <= size_t(max_texels);
    glGenBuffers(1, &triangle_buffer_);
    glBindBuffer(GL_TEXTURE_BUFFER, triangle_buffer_);
    glBufferData(GL_TEXTURE_BUFFER, GLsizeiptr(corners.size() * sizeof(float)), corners.data(), GL_STATIC_DRAW);
    glGenTextures(1, &triangle_texture_);
    glBindTexture(GL_TEXTURE_BUFFER, triangle_texture_);
    glTexBuffer(GL_TEXTURE_BUFFER, GL_RGBA32F, triangle_buffer_);
    glBindTexture(GL_TEXTURE_BUFFER, 0);
    glBindBuffer(GL_TEXTURE_BUFFER, 0);
  }
  glGenSamplers(1, &level0_sampler_);
  glSamplerParameteri(level0_sampler_, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
  glSamplerParameteri(level0_sampler_, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  for (GLenum w : {GL_TEXTURE_WRAP_S, GL_TEXTURE_WRAP_T, GL_TEXTURE_WRAP_R}) glSamplerParameteri(level0_sampler_, w, GL_CLAMP_TO_EDGE);
  glGenVertexArrays(1, &empty_vao_);
  // Skydome: a UV sphere, 48 x 24 quads.
  const int slices = 48, stacks = 24;
  auto point = [&](int i, int j) {
    float phi = 2.0f * kPi * i / slices, theta = kPi * j / stacks;
    return glm::vec3(std::sin(theta) * std::cos(phi), std::cos(theta), std::sin(theta) * std::sin(phi));
  };
  std::vector<glm::vec3> tris;
  for (int j = 0; j < stacks; ++j)
    for (int i = 0; i < slices; ++i) {
      glm::vec3 a = point(i, j), b = point(i + 1, j), c = point(i + 1, j + 1), e = point(i, j + 1);
      tris.insert(tris.end(), {a, b, c, a, c, e});
    }
  dome_vertices_ = GLsizei(tris.size());
  glGenVertexArrays(1, &dome_vao_);
  glBindVertexArray(dome_vao_);
  glGenBuffers(1, &dome_vbo_);
  glBindBuffer(GL_ARRAY_BUFFER, dome_vbo_);
  glBufferData(GL_ARRAY_BUFFER, GLsizeiptr(tris.size() * sizeof(glm::vec3)), tris.data(), GL_STATIC_DRAW);
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, sizeof(glm::vec3), nullptr);
  glBindVertexArray(0);
  check_gl("uploading the scene");
}

Renderer::~Renderer() {
  glDeleteFramebuffers(1, &visibility_fbo_);
  GLuint textures[2] = {visibility_texture_, triangle_texture_};
  glDeleteTextures(2, textures);
  glDeleteBuffers(1, &triangle_buffer_);
  glDeleteSamplers(1, &level0_sampler_);
  glDeleteBuffers(1, &dome_vbo_);
  GLuint vaos[2] = {empty_vao_, dome_vao_};
  glDeleteVertexArrays(2, vaos);
}

// Entries of the coat's specular albedo table (ibl.glsl's u_coat_albedo): linear interpolation
// between 64 entries is within 1e-3 of the integral except in the last entry's grazing sliver.
constexpr int kCoatAlbedoSize = 64;

// The scene's lights as compile-time constants: their count (so the light loops unroll) and which
// of them sit at the camera (the scope light, bit i for light i), whose BRDF takes the l = v form;
// and the size of the coat's albedo table.
static std::string shader_defines(const Scene& scene) {
  unsigned camera_lights = 0;
  for (size_t i = 0; i < scene.lights.size(); ++i)
    if (scene.lights[i].type == LightType::kScope) camera_lights |= 1u << i;
  return "#define LIGHT_COUNT " + std::to_string(scene.lights.size()) + "\n#define CAMERA_LIGHTS " + std::to_string(camera_lights) +
         "\n#define COAT_ALBEDO_SIZE " + std::to_string(kCoatAlbedoSize);
}

Program& Renderer::program(Mode mode) {
  int k = mode == Mode::kLocal ? 0 : mode == Mode::kSeed ? 1 : 2;
  static const char* frags[3] = {"local.frag", "seed.frag", "ibl.frag"};
  if (!mesh_programs_[k])
    mesh_programs_[k] = std::make_unique<Program>("mesh.vert", frags[k], shader_defines(data_.scene));
  return *mesh_programs_[k];
}

// The skybox draws the faces at infinity; a proxy sphere needs the dome, which looks it up.
static Background drawn_background(const Scene& scene, Background asked) {
  return scene.environment.proxy_radius > 0.0f ? Background::kSkydome : asked;
}

Program& Renderer::background_program(Background b) {
  auto& p = b == Background::kSkybox ? skybox_program_ : skydome_program_;
  if (!p) p = b == Background::kSkybox ? std::make_unique<Program>("skybox.vert", "skybox.frag") : std::make_unique<Program>("skydome.vert", "background.frag");
  return *p;
}

void Renderer::prepare(Mode mode) {
  std::string missing = missing_ibl_data(data_, mode);
  if (!missing.empty()) throw Error(data_.scene.file.string(), missing);
  program(mode);
  background_program(drawn_background(data_.scene, data_.scene.background));
  if (is_ibl(mode)) {
    const std::string lights = shader_defines(data_.scene);
    if (!visibility_program_) visibility_program_ = std::make_unique<Program>("mesh.vert", "visibility.frag", lights);
    if (!deferred_program_) deferred_program_ = std::make_unique<Program>("fullscreen.vert", "ibl_deferred.frag", lights);
  }
}

// How the shaders' env_lookup (brdf.glsl) turns a world ray into a map direction: the rotation and
// the proxy sphere.
void Renderer::set_environment_frame(Program& p) {
  const EnvironmentDesc& env = data_.scene.environment;
  p.set("u_env_rotation", environment_to_map(env));
  p.set("u_env_proxy_center", env.proxy_center);
  p.set("u_env_proxy_capture", env.proxy_capture);
  p.set("u_env_proxy_radius", env.proxy_radius);
  p.set("u_env_proxy_has_distance", proxy_distance_.id() ? 1 : 0);
  // Always a cube on the unit (the environment when there is no distance cube): a sampler left
  // at its default unit 0 could meet a 2D texture there.
  p.set("u_env_proxy_distance", 7);
  (proxy_distance_.id() ? proxy_distance_ : environment_).bind(7);
}

void Renderer::set_lights(Program& p, const Camera& camera) {
  Scene s = data_.scene;
  s.camera = camera;  // the scope light follows the (possibly moved) camera
  std::vector<glm::vec3> pos, dir, intensity;
  for (const auto& l : s.lights) {
    pos.push_back(s.light_position(l));
    dir.push_back(glm::normalize(s.light_direction(l)));
    intensity.push_back(l.intensity);
  }
  p.set("u_light_count", int(s.lights.size()));
  p.set("u_light_position", pos);
  p.set("u_light_direction", dir);
  p.set("u_light_intensity", intensity);
  for (size_t i = 0; i < s.lights.size(); ++i) {
    const LightDesc& l = s.lights[i];
    std::string idx = "[" + std::to_string(i) + "]";
    p.set(("u_light_cos_inner" + idx).c_str(), std::cos(glm::radians(l.inner_deg)));
    p.set(("u_light_cos_outer" + idx).c_str(), l.outer_deg >= 180.0f ? -2.0f : std::cos(glm::radians(l.outer_deg)));
  }
}

void Renderer::set_surface(Program& p, const Camera& camera) {
  p.set("u_camera_position", camera.position);
  set_environment_frame(p);
  p.set("u_has_texture", base_texture_.id() != 0 ? 1 : 0);
  p.set("u_base_color", data_.scene.material.base_color);
  p.set("u_base_texture", 1);
  if (base_texture_.id()) base_texture_.bind(1);
}

static float coat_f0(float eta) { return std::pow((eta - 1.0f) / (eta + 1.0f), 2.0f); }

void Renderer::set_ibl(Program& p, Mode mode, const Camera& camera) {
  const Scene& scene = data_.scene;
  const IblData& ibl = *data_.ibl;
  set_lights(p, camera);  // (the camera and the environment's rotation come with set_surface)
  const float intensity = scene.environment.intensity;
  std::vector<glm::vec3> sh(ibl.sh9.begin(), ibl.sh9.end());
  for (auto& c : sh) c *= intensity;
  p.set("u_sh9", sh);
  p.set("u_env_intensity", intensity);
  p.set("u_prefiltered", 2);
  prefiltered_.bind(2);
  p.set("u_dfg", 3);
  dfg_.bind(3);
  // ibl-sampled's lobe samples: 32 reach FLIP 0.0187 against the path tracer on the default scene
  // (64: 0.0165; the split sum 0.0360), at 3.8x the split sum's frame time on llvmpipe (109 against
  // 29 ms at 1280x720).
  p.set("u_lobe_samples", mode == Mode::kIblSampled ? 32 : 0);
  p.set("u_env_base", 8);  // 4 and 5: the deferred pass's; 6: the skybox's; 7: the proxy's distances
  environment_.bind(8);
  p.set("u_env_base_size", float(data_.environment.size));
  const float alpha = roughness_to_alpha(scene.material.roughness);
  const float eta = scene.material.ior, f0 = coat_f0(eta);
  p.set("u_prefiltered_lod", std::sqrt(alpha) * float(ibl.prefiltered.size() - 1));
  p.set("u_dfg_v", std::sqrt(alpha));
  p.set("u_alpha", alpha);
  p.set("u_eta", eta);
  p.set("u_f0", f0);
  if (coat_albedo_.empty()) coat_albedo_ = coat_specular_albedo(alpha, eta, kCoatAlbedoSize);
  p.set("u_coat_albedo", coat_albedo_);
  p.set("u_coat_transmission", coat_diffuse_transmission(eta));
  p.set("u_use_ao", mode != Mode::kIblNoAo ? 1 : 0);
  p.set("u_multiscatter", multiscatter_ ? 1 : 0);
}

GLuint Renderer::deferrable_depth() const {
  GLint fbo = 0, samples = 0, type = 0, name = 0;
  glGetIntegerv(GL_DRAW_FRAMEBUFFER_BINDING, &fbo);
  if (fbo == 0) return 0;  // the window's own framebuffer: its depth cannot be shared
  glGetIntegerv(GL_SAMPLES, &samples);
  if (samples > 0) return 0;  // a G-buffer texel per pixel cannot stand for several samples
  glGetFramebufferAttachmentParameteriv(GL_DRAW_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_FRAMEBUFFER_ATTACHMENT_OBJECT_TYPE, &type);
  if (type != GL_RENDERBUFFER) return 0;
  glGetFramebufferAttachmentParameteriv(GL_DRAW_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_FRAMEBUFFER_ATTACHMENT_OBJECT_NAME, &name);
  return GLuint(name);
}

// The mesh's pixels in GL window coordinates (x0, y0, width, height): its world box projected, or
// the whole viewport when part of the box is behind the camera.
static std::array<GLint, 4> screen_rectangle(const glm::mat4& vp, glm::vec3 lo, glm::vec3 hi, int width, int height) {
  glm::vec2 a(1e30f), b(-1e30f);
  for (int c = 0; c < 8; ++c) {
    glm::vec4 clip = vp * glm::vec4((c & 1) ? hi.x : lo.x, (c & 2) ? hi.y : lo.y, (c & 4) ? hi.z : lo.z, 1.0f);
    if (clip.w < 1e-6f) return {0, 0, width, height};
    glm::vec2 w = (glm::vec2(clip) / clip.w + 1.0f) * 0.5f * glm::vec2(width, height);
    a = glm::min(a, w);
    b = glm::max(b, w);
  }
  // Clamped as floats first: a corner just in front of the camera projects billions of pixels out,
  // past what a GLint holds.
  const glm::vec2 size(width, height);
  a = glm::clamp(a, glm::vec2(0.0f), size);
  b = glm::clamp(b, glm::vec2(0.0f), size);
  GLint x0 = std::clamp(GLint(std::floor(a.x)) - 1, 0, width), y0 = std::clamp(GLint(std::floor(a.y)) - 1, 0, height);
  GLint x1 = std::clamp(GLint(std::ceil(b.x)) + 1, 0, width), y1 = std::clamp(GLint(std::ceil(b.y)) + 1, 0, height);
  return {x0, y0, x1 - x0, y1 - y0};
}

void Renderer::draw_ibl_deferred(Mode mode, const Camera& camera, const glm::mat4& vp, GLuint depth, GLint target_fbo) {
  if (!visibility_fbo_ || visibility_width_ != camera.width || visibility_height_ != camera.height) {
    if (!visibility_fbo_) {
      glGenFramebuffers(1, &visibility_fbo_);
      glGenTextures(1, &visibility_texture_);
    }
    glBindTexture(GL_TEXTURE_2D, visibility_texture_);
    glTexImage2D(GL_TEXTURE_2D, 0, GL_R32UI, camera.width, camera.height, 0, GL_RED_INTEGER, GL_UNSIGNED_INT, nullptr);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
    glBindFramebuffer(GL_DRAW_FRAMEBUFFER, visibility_fbo_);
    glFramebufferTexture2D(GL_DRAW_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, visibility_texture_, 0);
    visibility_width_ = camera.width;
    visibility_height_ = camera.height;
    visibility_depth_ = 0;
  }
  glBindFramebuffer(GL_DRAW_FRAMEBUFFER, visibility_fbo_);
  // Attached on every frame: a renderbuffer name can come back for a new target after the old one
  // was deleted, and this framebuffer would still hold the old one (GL keeps it alive).
  glFramebufferRenderbuffer(GL_DRAW_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depth);
  if (visibility_depth_ != depth) {
    GLenum status = glCheckFramebufferStatus(GL_DRAW_FRAMEBUFFER);
    if (status != GL_FRAMEBUFFER_COMPLETE) {
      glBindFramebuffer(GL_DRAW_FRAMEBUFFER, GLuint(target_fbo));  // a caller that retries draws where it meant to
      throw Error("OpenGL", "visibility buffer " + std::to_string(camera.width) + "x" + std::to_string(camera.height) + " is incomplete (status " + std::to_string(status) + ")");
    }
    visibility_depth_ = depth;  // only once it is known complete: a retry after the throw checks again
  }

  // Pass 1: the triangle at each pixel, and its depth into the target's (shared) depth buffer.
  Program& g = *visibility_program_;
  g.use();
  g.set("u_view_projection", vp);
  mesh_.draw();
  glDisable(GL_CULL_FACE);  // the full-screen triangle below is counter-clockwise: a back face under GL_CW

  // Pass 2: shading where the mesh is: a full-screen triangle at depth 1, scissored to the mesh's
  // rectangle, passing the depth test only in front of the cleared depth (early depth test: the
  // other pixels run no shader).
  glBindFramebuffer(GL_DRAW_FRAMEBUFFER, GLuint(target_fbo));
  Program& d = *deferred_program_;
  d.use();
  set_ibl(d, mode, camera);
  // (window x, y, 1) = S A dir / w, with A the view-projection's x, y, w rows on a direction and S
  // the viewport transform; its inverse maps a window position back to its ray (up to scale).
  glm::mat3 a(glm::vec3(vp[0][0], vp[0][1], vp[0][3]), glm::vec3(vp[1][0], vp[1][1], vp[1][3]), glm::vec3(vp[2][0], vp[2][1], vp[2][3]));
  const float w = float(camera.width), h = float(camera.height);
  glm::mat3 viewport(glm::vec3(0.5f * w, 0, 0), glm::vec3(0, 0.5f * h, 0), glm::vec3(0.5f * w, 0.5f * h, 1));
  d.set("u_pixel_to_ray", glm::inverse(viewport * a));
  set_surface(d, camera);
  d.set("u_visibility", 4);
  glActiveTexture(GL_TEXTURE4);
  glBindTexture(GL_TEXTURE_2D, visibility_texture_);
  d.set("u_triangles", 5);
  glActiveTexture(GL_TEXTURE5);
  glBindTexture(GL_TEXTURE_BUFFER, triangle_texture_);
  const auto rect = screen_rectangle(vp, data_.bounds_lo, data_.bounds_hi, camera.width, camera.height);
  glEnable(GL_SCISSOR_TEST);
  glScissor(rect[0], rect[1], rect[2], rect[3]);
  glDepthFunc(GL_GREATER);
  glDepthMask(GL_FALSE);
  glDepthRange(1.0, 1.0);
  glBindVertexArray(empty_vao_);
  glDrawArrays(GL_TRIANGLES, 0, 3);
  glDisable(GL_SCISSOR_TEST);
  glDepthRange(0.0, 1.0);
  glDepthMask(GL_TRUE);
  glDepthFunc(GL_LESS);
}

void Renderer::draw(Mode mode, const Camera& camera, Background background, int parts) {
  prepare(mode);
  const Scene& scene = data_.scene;
  background = drawn_background(scene, background);
  glViewport(0, 0, camera.width, camera.height);
  glClearColor(0, 0, 0, 0);
  glClearDepth(1.0);
  glDepthMask(GL_TRUE);
  // The background covers every pixel the mesh leaves (a closed cube or dome around the camera), so
  // with it drawn the colour clear would only be overwritten: clearing depth alone saves llvmpipe a
  // pass over the colour target.
  glClear((parts & kBackground) ? GL_DEPTH_BUFFER_BIT : (GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT));
  // A closed mesh seen from outside its bounding sphere, with a near plane that cuts nothing open,
  // shows only front faces: every ray that meets a back face has passed a front face first. Culling
  // the others halves the triangles llvmpipe sets up and rasterises (the demo's visibility pass:
  // 6.2 -> 4.0 ms at 1280x720), and a back face can no longer win the depth test along a
  // silhouette (one pixel of the 512x512 demo view did). Open meshes show both sides.
  // (clip_planes is false for a camera inside the sphere.)
  float z_near, z_far;
  const bool near_cuts_nothing = clip_planes(camera, data_.bounds_center, data_.bounds_radius, z_near, z_far);
  const glm::mat4 vp = view_projection(camera, z_near, z_far);
  last_culled_ = culling_ && data_.closed_winding != 0 && near_cuts_nothing;
  // Culling and the front face go back to GL's defaults however draw leaves (a throw included):
  // the view's display pass and other callers draw after it.
  struct CullState {
    explicit CullState(int winding) {
      if (!winding) {
        glDisable(GL_CULL_FACE);
        return;
      }
      glEnable(GL_CULL_FACE);
      glCullFace(GL_BACK);
      glFrontFace(winding > 0 ? GL_CCW : GL_CW);
    }
    ~CullState() { restore(); }
    static void restore() {
      glDisable(GL_CULL_FACE);
      glFrontFace(GL_CCW);
    }
  } cull_state(last_culled_ ? data_.closed_winding : 0);

  // The mesh first, so that the background shades only the pixels it leaves (early depth test).
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LESS);
  const bool ibl = is_ibl(mode);
  GLint target_fbo = 0;
  glGetIntegerv(GL_DRAW_FRAMEBUFFER_BINDING, &target_fbo);
  const GLuint depth = ibl && deferred_ && deferred_possible_ && (parts & kMesh) ? deferrable_depth() : 0;
  last_deferred_ = depth != 0;
  if (depth) {
    draw_ibl_deferred(mode, camera, vp, depth, target_fbo);
  } else {
    Program& p = program(mode);
    p.use();
    p.set("u_view_projection", vp);
    set_surface(p, camera);
    if (mode == Mode::kLocal) {
      set_lights(p, camera);
      p.set("u_f0", coat_f0(scene.material.ior));
      p.set("u_phong_exponent", scene.material.seed.phong_exponent);
    } else if (mode == Mode::kSeed) {
      set_lights(p, camera);
      p.set("u_environment", 0);
      environment_.bind(0);
      p.set("u_seed_ambient", scene.material.seed.ambient);
      p.set("u_seed_diffuse", scene.material.seed.diffuse);
      p.set("u_seed_specular", scene.material.seed.specular);
      p.set("u_seed_exponent", scene.material.seed.phong_exponent);
    } else {
      set_ibl(p, mode, camera);
    }
    if (parts & kMesh) mesh_.draw();
  }

  cull_state.restore();  // the background is seen from inside
  // Background: its geometry is clipped as usual but lands at depth 1 (the depth range), so it only
  // shades the pixels where the mesh left the clear depth.
  glDepthFunc(GL_LEQUAL);
  glDepthMask(GL_FALSE);
  glDepthRange(1.0, 1.0);
  Program& bg = background_program(background);
  bg.use();
  glm::mat4 rot_view = glm::mat4(glm::mat3(camera.view_matrix()));
  // A near plane far inside the unit cube and dome: every pixel's ray meets them in front of it up
  // to tan(fov_y / 2) sqrt(1 + aspect^2) = 990 (a 0.05 plane left the corners of views past 20
  // uncovered). Depth precision does not matter here: the depth range puts it all at 1.
  bg.set("u_view_rotation_projection", camera.projection_matrix(1e-3f, 10.0f) * rot_view);
  set_environment_frame(bg);
  bg.set("u_camera_position", camera.position);  // where the background's rays start (the proxy)
  // The skybox draws each face from its own image (unit 6), the skydome looks the cube up (unit 0).
  const bool skybox = background == Background::kSkybox;
  const int unit = skybox ? 6 : 0;
  if (skybox) {
    bg.set("u_environment_faces", unit);
    environment_faces_.bind(unit);
  } else {
    bg.set("u_environment", unit);
    environment_.bind(unit);
  }
  // Magnified everywhere: level 0 without the level-of-detail computation (the same pixels, and
  // llvmpipe's cheapest lookup; the mip chains stay for the seed mode's reflections and for views
  // that minify).
  const bool level0 = background_is_magnified(camera, data_.environment.size);
  if (level0) glBindSampler(GLuint(unit), level0_sampler_);
  if (parts & kBackground) {
    glBindVertexArray(skybox ? empty_vao_ : dome_vao_);
    glDrawArrays(GL_TRIANGLES, 0, skybox ? 36 : dome_vertices_);
  }
  if (level0) glBindSampler(GLuint(unit), 0);
  glDepthRange(0.0, 1.0);
  glDepthMask(GL_TRUE);
  glDepthFunc(GL_LESS);
  glBindVertexArray(0);
  check_gl(std::string("drawing mode ") + to_string(mode));
}

void check_rendered_image(const Image& image, const std::string& where) {
  size_t bad = 0, nonzero = 0;
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x)
      for (int c = 0; c < std::min(image.channels, 3); ++c) {
        float v = image.at(x, y, c);
        if (!std::isfinite(v)) ++bad;
        else if (v != 0.0f) ++nonzero;
      }
  if (bad) throw Error(where, "rendered image has " + std::to_string(bad) + " NaN or infinite values (not written)");
  if (!nonzero) throw Error(where, "rendered image is black everywhere (not written): the renderer drew nothing");
}

Image render_image(const SceneData& data, Mode mode, int msaa, bool multiscatter) {
  Renderer renderer(data);
  renderer.set_multiscatter(multiscatter);
  renderer.prepare(mode);
  if (msaa > 0) {
    GLint max_samples = 0;
    glGetIntegerv(GL_MAX_SAMPLES, &max_samples);
    if (msaa > max_samples) throw Error("--msaa", std::to_string(msaa) + " samples exceed this GL's GL_MAX_SAMPLES " + std::to_string(max_samples));
  }
  Framebuffer fb(data.scene.camera.width, data.scene.camera.height, msaa);
  renderer.draw(mode, data.scene.camera, data.scene.background);
  return fb.read_rgba();
}

}  // namespace envmap
