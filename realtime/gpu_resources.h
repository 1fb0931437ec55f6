#pragma once
// GPU-side objects the renderer owns: shader programs (GLSL from shaders/, with #include), textures,
// cube maps, meshes and float framebuffers. Each is a move-only RAII wrapper; every failure is an
// Error naming the file or the GL step.
#include <map>
#include <string>
#include <vector>

#include <glm/mat3x3.hpp>
#include <glm/mat4x4.hpp>
#include <glm/vec3.hpp>

#include "cubemap.h"
#include "gl.h"
#include "image.h"
#include "mesh.h"

namespace envmap {

// Shader text by file name ("ibl.frag"): from $ENVMAP_SHADER_DIR when set, else the copy compiled
// into the binary from shaders/.
std::string shader_source(const std::string& name);
// Expands `#include "file"` lines (one level deep is all we use; cycles are errors) and inserts
// #line directives so compiler messages can be mapped back: names[k] is GLSL source string k.
std::string expand_includes(const std::string& name, std::vector<std::string>& names);
// Rewrites "k:LINE(COL): ..." in a compiler log to "file:LINE(COL): ..." and joins it to one line.
std::string map_info_log(const std::string& log, const std::vector<std::string>& names);

class Program {
 public:
  Program() = default;
  // Shader file names; `defines` ("#define NAME VALUE" lines) goes right after each stage's #version.
  Program(const std::string& vertex, const std::string& fragment, const std::string& defines = "");
  ~Program();
  Program(Program&& o) noexcept { *this = std::move(o); }
  Program& operator=(Program&& o) noexcept;
  void use() const { glUseProgram(id_); }
  GLuint id() const { return id_; }
  // Setters on the program in use; unknown names (optimised away) are ignored.
  void set(const char* name, int v);
  void set(const char* name, float v);
  void set(const char* name, const glm::vec3& v);
  void set(const char* name, const glm::mat3& v);
  void set(const char* name, const glm::mat4& v);
  void set(const char* name, const std::vector<glm::vec3>& v);
  void set(const char* name, const std::vector<float>& v);

 private:
  GLint location(const char* name);
  GLuint id_ = 0;
  std::map<std::string, GLint> locations_;
};

class Texture {
 public:
  Texture() = default;
  ~Texture();
  Texture(Texture&& o) noexcept { *this = std::move(o); }
  Texture& operator=(Texture&& o) noexcept;
  void bind(int unit) const;
  GLuint id() const { return id_; }
  GLenum target() const { return target_; }

  // Linear float image (1-4 channels); row 0 at the top, so t = 0 is the top row. Bilinear (trilinear
  // with mipmaps), clamped. Half floats unless `full_float` (look-up tables, test inputs).
  static Texture from_image(const Image& image, bool mipmaps, bool full_float = false);
  // One cube map; `mipmaps` generates a chain for trilinear minification (seamless filtering on).
  static Texture from_cube(const CubeMap& cube, bool mipmaps, bool full_float = false);
  // The six faces as the layers of a 2D array texture (core/cubemap.h order), each filtered on its
  // own and clamped at its edges: for drawing the faces themselves (the skybox).
  static Texture from_cube_faces(const CubeMap& cube, bool mipmaps);
  // An explicit mip chain: levels[i] has face size levels[0].size >> i. Half floats unless
  // `full_float` (the GPU prefilter's source, read as the CPU reads its float copy).
  static Texture from_cube_levels(const std::vector<CubeMap>& levels, bool full_float = false);

 private:
  GLuint id_ = 0;
  GLenum target_ = GL_TEXTURE_2D;
};

// Interleaved position, normal, uv, ao (location 0..3) with an index buffer.
class MeshBuffers {
 public:
  MeshBuffers() = default;
  MeshBuffers(const Mesh& mesh, const std::vector<float>& ao);  // ao empty: 1 everywhere
  ~MeshBuffers();
  MeshBuffers(MeshBuffers&& o) noexcept { *this = std::move(o); }
  MeshBuffers& operator=(MeshBuffers&& o) noexcept;
  void draw() const;
  size_t triangles() const { return index_count_ / 3; }

 private:
  GLuint vao_ = 0, vbo_ = 0, ebo_ = 0;
  GLsizei index_count_ = 0;
};

// Float colour (RGBA32F, or RGBA16F: the usual HDR target, half the memory traffic) plus depth;
// optionally multisampled, resolved on read. Without multisampling the colour is a texture
// (color_texture()) that a display pass can sample.
class Framebuffer {
 public:
  Framebuffer(int width, int height, int samples = 0, GLenum color_format = GL_RGBA32F);
  ~Framebuffer();
  Framebuffer(const Framebuffer&) = delete;
  Framebuffer& operator=(const Framebuffer&) = delete;
  void bind() const;
  // RGBA, row 0 at the top (the core Image convention; GL's row 0 is the bottom).
  Image read_rgba() const;
  int width() const { return width_; }
  int height() const { return height_; }
  GLuint color_texture() const { return samples_ > 0 ? 0 : color_; }

 private:
  int width_, height_, samples_;
  GLenum format_;
  GLuint fbo_ = 0, color_ = 0, depth_ = 0, resolve_fbo_ = 0, resolve_color_ = 0;
};

// Throws Error("OpenGL", "<what>: <error name>") if glGetError reports anything.
void check_gl(const std::string& what);

}  // namespace envmap
