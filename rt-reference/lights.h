#pragma once
// The emitters: the environment as an infinitely distant light, importance-sampled for a shading
// normal, and the delta lights (point, spot, scope) of the scene.
#include <vector>

#include <glm/mat3x3.hpp>
#include <glm/vec3.hpp>

#include "cubemap.h"
#include "sampling.h"
#include "scene.h"

namespace envmap {

// The environment's radiance as the scene's file holds it, at its own resolution: a cube map's
// faces, or an equirect image (never resampled into a cube on load: that blurred the background
// seen directly by 5-14% relative RMSE against Cycles on the liver). Lookups are bilinear in linear
// colour: within the face for a cube (CubeMap::sample, what the GPU filters), wrapping in azimuth
// and clamped at the poles for an equirect.
struct EnvironmentMap {
  CubeMap cube;    // a cube or a constant scene: the faces; empty for an equirect
  Image equirect;  // an equirect scene: the image
  glm::vec3 lookup(const glm::vec3& env_dir) const;  // a direction in the map's own frame
};
// The scene's map with its intensity applied and negative texels (ringing) clamped to 0: they are
// not light. Errors name the file.
EnvironmentMap load_environment_map(const EnvironmentDesc& desc);

// The environment, sampled for a shading normal n roughly in proportion to L(w) max(0, n.w), the
// integrand of diffuse direct lighting: a sampler by luminance alone spends most samples below the
// horizon when the bright part of the map is behind the surface. Normals are quantised to the bins
// of a small cube (kNormalBins per face edge); each bin holds a distribution over coarse cells of
// the map (kCells per face edge): cell power (luminance x solid angle) times max(0, n.w) between
// the centres of bin and cell. Within a cell a block of the sampling grid (texels, or k x k of them
// on faces over kSampleFace: the tables then stay small) is chosen by its power, and a point
// uniformly in its (u, v) square. pdf(n, w) is exact for that distribution:
// P(cell | bin of n) P(block | cell) / (2/G)^2 (1 + u^2 + v^2)^(3/2), G blocks to a face edge. It is 0
// for a few directions above n's horizon (cells below the bin centre's): BSDF sampling covers
// those, with MIS weight 1.
// The distribution is built over a cube: the map's own for a cube scene, for an equirect one a cube
// of face width / 4 resampled from it for the tables alone. Radiance always comes from the map
// itself, so a direction whose sampling cell has no power but whose map texels do is left to BSDF
// sampling like one below the horizon (MIS weight 1 there): unbiased either way.
class EnvironmentLight {
 public:
  static constexpr int kNormalBins = 8, kCells = 16, kSampleFace = 128;

  // `map` already carries the scene's intensity (load_environment_map); desc gives the rotation.
  EnvironmentLight(EnvironmentMap map, const EnvironmentDesc& desc);
  // A cube given directly (tests, the bench's synthetic map): the map is that cube.
  EnvironmentLight(CubeMap cube, const EnvironmentDesc& desc);

  // The map's own bilinear lookup in the world direction (rotated into the map's frame).
  glm::vec3 radiance(const glm::vec3& world_dir) const;
  // The radiance arriving at `origin` along -world_dir: with the scene's proxy sphere, the map at
  // the direction from the proxy's capture point to where the ray leaves it (core
  // proxy_direction); the sampling tables stay those of the view from the capture point, which
  // MIS keeps unbiased.
  glm::vec3 radiance(const glm::vec3& origin, const glm::vec3& world_dir) const;
  // A world direction for the (unit, world) shading normal, with its solid-angle pdf given that
  // normal. False when no lit cell lies above the horizon of the normal's bin centre (cells the
  // bin leaves out are BSDF sampling's alone under MIS).
  // u_cell picks the cell and u_block the block (32-bit fixed point, value = bits / 2^32); what is
  // left of each places the point in the block.
  bool sample(const glm::vec3& normal, uint32_t u_cell, uint32_t u_block, glm::vec3& world_dir, float& pdf) const;
  float pdf(const glm::vec3& normal, const glm::vec3& world_dir) const;
  // The same for the normal's bin (normal_bin): a vertex that asks for several directions finds
  // its bin once.
  int normal_bin(const glm::vec3& world_normal) const;
  bool sample(int normal_bin, uint32_t u_cell, uint32_t u_block, glm::vec3& world_dir, float& pdf) const;
  float pdf(int normal_bin, const glm::vec3& world_dir) const;
  // The cube the sampling tables were built over: the map's own, or the one resampled from its equirect.
  const CubeMap& cube() const { return map_.equirect.empty() ? map_.cube : sampling_cube_; }
  const EnvironmentMap& map() const { return map_; }
  int grid_size() const { return grid_; }  // blocks of the sampling grid to a face edge
  size_t memory_bytes() const;  // the sampling tables

 private:
  struct Cell {
    int face, x0, y0, x1, y1;  // blocks [x0, x1) x [y0, y1) of the sampling grid
    Distribution blocks;       // row-major within the cell
  };
  float texel_pdf(double p, float u, float v) const;

  void build_tables(const CubeMap& cube);

  EnvironmentMap map_;
  CubeMap sampling_cube_;  // an equirect map only
  glm::mat3 to_map_{1.0f}, to_world_{1.0f};  // rotations: world -> environment frame, and back
  EnvironmentDesc proxy_;                     // the scene's description: its proxy for proxy_direction
  int grid_ = 0;                       // blocks of the sampling grid to a face edge
  int cells_per_edge_ = 0;             // min(kCells, grid_)
  std::vector<int> cell_of_column_;    // block column (or row) -> cell column (or row)
  std::vector<Cell> cells_;            // face-major, then row, then column
  std::vector<Distribution> bins_;     // per normal bin (face-major): P(cell | bin)
};

// A delta light as seen from a surface point.
struct LightArrival {
  glm::vec3 dir{0.0f};        // unit, from the point towards the light
  float distance = 0.0f;
  glm::vec3 irradiance{0.0f};  // at normal incidence: I * cone / d^2
};

// A delta light with what every shading point needs worked out once per render: its position and
// axis (the scope's from the camera) and its cone's cosines.
struct DeltaLight {
  LightDesc desc;
  glm::vec3 position{0.0f}, axis{0.0f};
  bool has_cone = false;
  float cos_outer = -1.0f, cos_inner = -1.0f;
};
std::vector<DeltaLight> delta_lights(const Scene& scene);

// False when the light cannot reach p (coincident, or outside its cone). The cone weight is
// cone_falloff's, bit for bit.
bool arrive_from_light(const DeltaLight& light, const glm::vec3& p, LightArrival& a);

}  // namespace envmap
