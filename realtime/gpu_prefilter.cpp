#include "gpu_prefilter.h"

#include <memory>
#include <ostream>
#include <utility>

#include <EGL/egl.h>

#include "error.h"
#include "gl_context.h"
#include "gpu_resources.h"

namespace envmap {

namespace {

// The samples of one level as an RGBA32F buffer texture: (l.x, l.y, l.z, lod) per sample.
struct SampleBuffer {
  GLuint buffer = 0, texture = 0;
  int count = 0;
  float inv_total = 0.0f;
  explicit SampleBuffer(const std::vector<PrefilterSample>& samples) : count(int(samples.size())) {
    std::vector<float> data;
    double total = 0.0;  // summed in double, as the CPU does
    for (const auto& s : samples) {
      data.insert(data.end(), {s.l.x, s.l.y, s.l.z, s.lod});
      total += s.l.z;
    }
    inv_total = float(1.0 / total);
    glGenBuffers(1, &buffer);
    glBindBuffer(GL_TEXTURE_BUFFER, buffer);
    glBufferData(GL_TEXTURE_BUFFER, GLsizeiptr(data.size() * sizeof(float)), data.data(), GL_STATIC_DRAW);
    glGenTextures(1, &texture);
    glBindTexture(GL_TEXTURE_BUFFER, texture);
    glTexBuffer(GL_TEXTURE_BUFFER, GL_RGBA32F, buffer);
    glBindBuffer(GL_TEXTURE_BUFFER, 0);
  }
  ~SampleBuffer() {
    glDeleteTextures(1, &texture);
    glDeleteBuffers(1, &buffer);
  }
  SampleBuffer(const SampleBuffer&) = delete;
  SampleBuffer& operator=(const SampleBuffer&) = delete;
};

// Draws one level (its six faces stacked in a n x 6n float target) and reads it back.
CubeMap draw_level(Program& program, const std::vector<PrefilterSample>& samples, int n) {
  SampleBuffer buffer(samples);
  Framebuffer fb(n, 6 * n, 0, GL_RGBA32F);
  fb.bind();
  glViewport(0, 0, n, 6 * n);
  program.set("u_sample_count", buffer.count);
  program.set("u_size", n);
  program.set("u_inv_total", buffer.inv_total);
  glActiveTexture(GL_TEXTURE1);
  glBindTexture(GL_TEXTURE_BUFFER, buffer.texture);
  glDrawArrays(GL_TRIANGLES, 0, 3);
  std::vector<float> rgba(size_t(n) * 6 * n * 4);
  glPixelStorei(GL_PACK_ALIGNMENT, 4);
  glReadPixels(0, 0, n, 6 * n, GL_RGBA, GL_FLOAT, rgba.data());
  glBindTexture(GL_TEXTURE_BUFFER, 0);
  check_gl("GPU prefilter, level of face size " + std::to_string(n));
  // GL row r of the target is face r / n, texel row r % n (the shader's layout): no flip.
  CubeMap level;
  level.size = n;
  for (int f = 0; f < 6; ++f) {
    level.faces[f] = Image(n, n, 3);
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        const float* p = &rgba[((size_t(f) * n + y) * n + x) * 4];
        level.faces[f].set_rgb(x, y, glm::vec3(p[0], p[1], p[2]));
      }
  }
  return level;
}

// The GL state the prefilter changes, put back when it ends (by return or by an error), so a
// caller's context draws as before.
struct StateGuard {
  GLboolean seamless = glIsEnabled(GL_TEXTURE_CUBE_MAP_SEAMLESS), depth = glIsEnabled(GL_DEPTH_TEST), blend = glIsEnabled(GL_BLEND);
  GLint fbo = 0, viewport[4] = {0, 0, 0, 0};
  GLuint vao = 0;
  StateGuard() {
    glGetIntegerv(GL_DRAW_FRAMEBUFFER_BINDING, &fbo);
    glGetIntegerv(GL_VIEWPORT, viewport);
    glGenVertexArrays(1, &vao);
  }
  ~StateGuard() {
    glBindVertexArray(0);
    glDeleteVertexArrays(1, &vao);
    glUseProgram(0);
    glBindFramebuffer(GL_FRAMEBUFFER, GLuint(fbo));
    glViewport(viewport[0], viewport[1], viewport[2], viewport[3]);
    for (auto [cap, on] : {std::pair{GL_TEXTURE_CUBE_MAP_SEAMLESS, seamless}, {GL_DEPTH_TEST, depth}, {GL_BLEND, blend}})
      on ? glEnable(cap) : glDisable(cap);
  }
};

std::vector<CubeMap> prefilter_in_current_context(const CubeMap& cube, const PrefilterOptions& options) {
  const int levels = prefilter_level_count(cube.size);
  const std::vector<CubeMap> chain = box_mip_chain(cube);
  const int max_lod = int(chain.size()) - 1;
  StateGuard guard;
  Texture source = Texture::from_cube_levels(chain, true);
  // The CPU clamps each face at its edges; seamless filtering would blend across them instead.
  glDisable(GL_TEXTURE_CUBE_MAP_SEAMLESS);
  glDisable(GL_DEPTH_TEST);
  glDisable(GL_BLEND);
  Program program("fullscreen.vert", "prefilter.frag");
  program.use();
  program.set("u_source", 0);
  program.set("u_samples", 1);
  source.bind(0);
  glBindVertexArray(guard.vao);
  std::vector<CubeMap> out{cube};
  for (int level = 1; level < levels; ++level)
    out.push_back(draw_level(program, prefilter_samples(level, levels, options.samples, cube.size, max_lod), cube.size >> level));
  return out;
}

}  // namespace

std::vector<CubeMap> gpu_prefilter_ggx(const CubeMap& cube, const PrefilterOptions& options) {
  // The scene is loaded before the renderer's context exists: make one for the call then.
  std::unique_ptr<HeadlessContext> own;
  if (eglGetCurrentContext() == EGL_NO_CONTEXT) own = std::make_unique<HeadlessContext>();
  return prefilter_in_current_context(cube, options);
}

PrefilterDevice parse_prefilter_device(const std::string& name) {
  if (name == "cpu") return PrefilterDevice::kCpu;
  if (name == "gpu") return PrefilterDevice::kGpu;
  throw Error("--prefilter", "expected cpu or gpu, got '" + name + "'");
}

const char* to_string(PrefilterDevice d) { return d == PrefilterDevice::kCpu ? "cpu" : "gpu"; }

const PrefilterPath* prefilter_path(PrefilterDevice d) {
  if (d == PrefilterDevice::kCpu) return nullptr;
  static const PrefilterPath gpu{"gpu", gpu_prefilter_ggx};
  return &gpu;
}

IblData scene_ibl_on(const Scene& scene, const CubeMap& environment, PrefilterDevice device, std::ostream& log) {
  if (device == PrefilterDevice::kCpu) return scene_ibl(scene, environment, log);
  try {
    return scene_ibl(scene, environment, log, prefilter_path(device));
  } catch (const Error& e) {
    // Only a missing or failing GL falls back; nothing was cached for the failed try.
    if (e.where() != "OpenGL" && e.where() != "EGL") throw;
    log << "ibl: GPU prefilter unavailable (" << e.what() << "); prefiltering on the CPU\n";
    return scene_ibl(scene, environment, log);
  }
}

}  // namespace envmap
