#pragma once
// The realtime renderer: the scene's data loaded and checked on the CPU (SceneData), then drawn with
// one of four shading modes into the bound framebuffer (Renderer, needs a current GL context).
#include <array>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <glm/mat4x4.hpp>
#include <glm/vec3.hpp>

#include "cubemap.h"
#include "gpu_prefilter.h"
#include "gpu_resources.h"
#include "ibl_bake.h"
#include "image.h"
#include "mesh.h"
#include "scene.h"

namespace envmap {

// ibl-sampled is ibl with the environment's specular lobe sampled instead of the split sum's one
// prefiltered lookup: slower, closer to the path tracer at grazing views (shaders/ibl.glsl).
enum class Mode { kLocal, kSeed, kIbl, kIblNoAo, kIblSampled };
constexpr std::array<Mode, 5> kModes = {Mode::kLocal, Mode::kSeed, Mode::kIbl, Mode::kIblNoAo, Mode::kIblSampled};
// The modes that shade with the IBL data (SH9, prefiltered mips, DFG, and all but ibl-noao the AO).
inline bool is_ibl(Mode m) { return m == Mode::kIbl || m == Mode::kIblNoAo || m == Mode::kIblSampled; }
const char* to_string(Mode m);
Mode parse_mode(const std::string& name);  // throws Error("--mode", ...)

struct SceneData {
  Scene scene;
  Mesh mesh;                     // world space: scene.mesh.transform() applied
  Image base_texture;            // linear RGB; empty when the material has a base_color
  CubeMap environment;           // intensity applied (core load_environment)
  std::optional<IblData> ibl;    // scene.environment.ibl, or computed on load (with_ibl)
  std::vector<float> ao;         // scene.mesh.ao, or computed on load (with_ibl)
  glm::vec3 bounds_lo{0.0f}, bounds_hi{0.0f};  // the mesh's world box (the deferred pass's scissor)
  glm::vec3 bounds_center{0.0f};
  float bounds_radius = 0.0f;
  int closed_winding = 0;  // closed_winding(mesh)
};
// +1 when the mesh is closed and its triangles wind counter-clockwise seen from outside (positive
// volume, for every connected shell), -1 when clockwise, 0 when it is open, wound inconsistently,
// or its shells disagree. Positions are welded by exact equality (UV seams split vertices), and
// triangles with two equal corners, which draw nothing, are left out. Assumes the surface does not
// cross itself.
int closed_winding(const Mesh& mesh);
// Loads everything the scene names. The IBL folder and AO file are read when the scene has them;
// with_ibl computes (or takes from the cache beside the scene, core/ibl_cache.h) what it lacks, so
// every mode works on any environment. Without with_ibl the ibl modes need the scene's own.
// `prefilter` is where a computed prefiltered chain is computed (SH9 and DFG are the CPU's).
SceneData load_scene_data(const Scene& scene, bool with_ibl = false, PrefilterDevice prefilter = kDefaultPrefilter);
// The one-line error for ibl modes without their data (nullptr-free: returns "" when all is there).
std::string missing_ibl_data(const SceneData& data, Mode mode);

// Near and far planes that enclose the mesh for this camera (the background has its own).
// Returns whether the near plane lies in front of every point of the sphere the view can show
// (false when the camera is so close that the depth buffer's floor for z_near wins).
bool clip_planes(const Camera& camera, const glm::vec3& center, float radius, float& z_near, float& z_far);
// The GL view-projection of the camera: pixel (x, y), y down, is where ray_direction(x+.5, y+.5) lands.
glm::mat4 view_projection(const Camera& camera, float z_near, float z_far);
// True when no pixel of the background minifies a cube map of face size `face_size` seen by this
// camera: then its level 0 alone, bilinearly, is exactly what trilinear filtering returns (GL uses
// the magnification filter), without the per-pixel level of detail. Bound: a pixel spans at most
// 2 tan(fov_y / 2) / height radians (at the image centre), and a radian spans at most 3 face units
// (at a cube corner, along the diagonal), so at most 3 face_size tan(fov_y / 2) / height texels.
bool background_is_magnified(const Camera& camera, int face_size);
// World point -> continuous pixel coordinates (x right, y down from the top row), through the same
// matrices the renderer uses. For tests and picking.
glm::vec2 project_to_pixel(const Camera& camera, const glm::vec3& world, float z_near, float z_far);

class Renderer {
 public:
  explicit Renderer(const SceneData& data);  // uploads mesh, textures and cube maps
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // Draws background and mesh into the bound framebuffer, viewport camera.width x camera.height.
  // Shaders compile on first use of a mode; a missing IBL/AO throws the missing_ibl_data() error.
  // `parts` (a Parts mask) leaves out the mesh or the background: for the bench's cost split only.
  enum Parts { kClearOnly = 0, kMesh = 1, kBackground = 2, kFrame = 3 };
  void draw(Mode mode, const Camera& camera, Background background, int parts = kFrame);
  // Compiles every shader the mode needs (so a compile error surfaces before timing or rendering).
  void prepare(Mode mode);
  size_t triangles() const { return mesh_.triangles(); }
  // ibl modes shade deferred where the target allows it (see deferrable_depth), else forward;
  // false forces forward everywhere (the bench's A/B and the test that compares the two).
  void set_deferred(bool on) { deferred_ = on; }
  bool last_draw_deferred() const { return last_deferred_; }
  // Back faces of a closed mesh are culled when the camera is outside its bounding sphere (see
  // draw: only front faces can show there, but for a back face that won a depth tie along a
  // silhouette); false draws both sides always (the test that compares the two, the bench's A/B).
  void set_culling(bool on) { culling_ = on; }
  // Multiscatter energy compensation of the ibl modes' environment specular (shaders/ibl.glsl); off by
  // default, since the path-traced reference's BSDF is single-scattering.
  void set_multiscatter(bool on) { multiscatter_ = on; }
  bool last_draw_culled() const { return last_culled_; }

 private:
  Program& program(Mode mode);
  Program& background_program(Background b);
  void set_lights(Program& p, const Camera& camera);
  void set_surface(Program& p, const Camera& camera);
  void set_ibl(Program& p, Mode mode, const Camera& camera);
  // env_lookup's uniforms (brdf.glsl): the map's rotation and the proxy, its distance cube on unit 7.
  void set_environment_frame(Program& p);
  // The deferred ibl path needs a single-sampled framebuffer object with a depth renderbuffer:
  // its visibility buffer shares that depth. Returns the renderbuffer, or 0 where only forward works.
  GLuint deferrable_depth() const;
  void draw_ibl_deferred(Mode mode, const Camera& camera, const glm::mat4& vp, GLuint depth, GLint target_fbo);

  const SceneData& data_;
  MeshBuffers mesh_;
  Texture base_texture_, environment_, environment_faces_, prefiltered_, dfg_, proxy_distance_;
  std::array<std::unique_ptr<Program>, 3> mesh_programs_;  // local, seed, ibl (ibl-noao and ibl-sampled share ibl)
  std::unique_ptr<Program> skybox_program_, skydome_program_;
  std::unique_ptr<Program> visibility_program_, deferred_program_;
  // The deferred ibl path: a visibility buffer (R32UI: triangle + 1), sized on use, and the mesh's
  // corners per triangle in a buffer texture (position + AO, normal + u, v).
  GLuint visibility_fbo_ = 0, visibility_texture_ = 0, visibility_depth_ = 0;
  int visibility_width_ = 0, visibility_height_ = 0;
  GLuint triangle_buffer_ = 0, triangle_texture_ = 0;
  bool deferred_ = true, deferred_possible_ = true, last_deferred_ = false;
  bool culling_ = true, last_culled_ = false;
  bool multiscatter_ = false;
  std::vector<float> coat_albedo_;  // core's coat_specular_albedo for the material, made on first use
  GLuint empty_vao_ = 0, dome_vao_ = 0, dome_vbo_ = 0;
  GLuint level0_sampler_ = 0;  // bilinear, no mip levels: the background when it is magnified
  GLsizei dome_vertices_ = 0;
};

// Renders the scene's view (its camera and resolution) headlessly into a float framebuffer with
// `msaa` samples (0: none) and returns linear RGBA, row 0 at the top; alpha is 1 on the mesh.
Image render_image(const SceneData& data, Mode mode, int msaa, bool multiscatter = false);
// Refuses images that would be a silent failure: any NaN/infinity, or every pixel zero.
void check_rendered_image(const Image& image, const std::string& where);

}  // namespace envmap
