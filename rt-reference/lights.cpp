#include "lights.h"

#include <algorithm>
#include <cmath>

#include <glm/matrix.hpp>
#include <glm/trigonometric.hpp>

#include "color.h"
#include "environment.h"

namespace envmap {

namespace {

// Negative texels (ringing in a resampled map) are not light.
void clamp_negative(Image& img) {
  for (float& v : img.pixels) v = std::max(v, 0.0f);
}

}  // namespace

glm::vec3 EnvironmentMap::lookup(const glm::vec3& d) const {
  if (equirect.empty()) return cube.sample(d);
  // Texel centres at (i + 0.5) / width: x wraps around the azimuth seam, y clamps at the poles.
  const glm::vec2 e = equirect_uv_fast(d);
  const int w = equirect.width, h = equirect.height;
  float fx = e.x * w - 0.5f, fy = std::clamp(e.y * h - 0.5f, 0.0f, float(h - 1));
  // A NaN direction: any texel, never out of bounds (std::clamp passes a NaN through).
  if (!std::isfinite(fx)) fx = 0.0f;
  if (!std::isfinite(fy)) fy = 0.0f;
  const float x_floor = std::floor(fx);
  const float tx = fx - x_floor;
  int x0 = int(x_floor);  // -1 .. w - 1 for a unit direction; the wrap without a division
  if (x0 < 0 || x0 >= w) {
    x0 %= w;
    if (x0 < 0) x0 += w;
  }
  const int x1 = x0 + 1 == w ? 0 : x0 + 1;
  const int y0 = int(fy), y1 = std::min(y0 + 1, h - 1);
  const float ty = fy - float(y0);
  const glm::vec3 a = equirect.rgb(x0, y0) * (1 - tx) + equirect.rgb(x1, y0) * tx;
  const glm::vec3 b = equirect.rgb(x0, y1) * (1 - tx) + equirect.rgb(x1, y1) * tx;
  return a * (1 - ty) + b * ty;
}

EnvironmentMap load_environment_map(const EnvironmentDesc& desc) {
  EnvironmentMap map;
  if (desc.kind == EnvironmentKind::kEquirect) {
    map.equirect = read_image(desc.path, {true, 3});
    if (desc.intensity != 1.0f)
      for (float& v : map.equirect.pixels) v *= desc.intensity;
  } else {
    map.cube = load_environment(desc);  // a cube at its own face size, or a constant
  }
  return map;
}

EnvironmentLight::EnvironmentLight(CubeMap cube, const EnvironmentDesc& desc) : EnvironmentLight(EnvironmentMap{std::move(cube), {}}, desc) {}

EnvironmentLight::EnvironmentLight(EnvironmentMap map, const EnvironmentDesc& desc) : map_(std::move(map)) {
  to_map_ = environment_to_map(desc);
  to_world_ = glm::transpose(to_map_);
  proxy_ = desc;  // core proxy_direction reads the proxy and the frame its distance cube is in
  for (auto& f : map_.cube.faces) clamp_negative(f);
  clamp_negative(map_.equirect);
  // The tables of an equirect map are built over a cube resampled from it (the resolution the
  // renderer had before it looked the equirect up directly); its texels are never looked up.
  if (!map_.equirect.empty()) sampling_cube_ = cubemap_from_equirect(map_.equirect, std::max(8, map_.equirect.width / 4));
  build_tables(cube());
}

void EnvironmentLight::build_tables(const CubeMap& cube) {
  // The sampling grid: blocks of k x k texels, k the largest divisor of the face size up to
  // size / kSampleFace.
  int k = std::max(1, cube.size / kSampleFace);
  while (cube.size % k) --k;
  const int n = cube.size / k, c = std::min(kCells, n);
  grid_ = n;
  cells_per_edge_ = c;
  cell_of_column_.resize(n);
  for (int i = 0; i < c; ++i)
    for (int x = i * n / c; x < (i + 1) * n / c; ++x) cell_of_column_[x] = i;
  // Cells: their blocks' distribution, power, and the direction of their centre.
  std::vector<double> power;
  std::vector<glm::vec3> centre;
  for (int f = 0; f < 6; ++f)
    for (int cy = 0; cy < c; ++cy)
      for (int cx = 0; cx < c; ++cx) {
        Cell cell{f, cx * n / c, cy * n / c, (cx + 1) * n / c, (cy + 1) * n / c, {}};
        std::vector<double> w;
        for (int y = cell.y0; y < cell.y1; ++y)
          for (int x = cell.x0; x < cell.x1; ++x) {  // a block's power: its texels' luminance x solid angle
            double p = 0.0;
            for (int ty = y * k; ty < (y + 1) * k; ++ty)
              for (int tx = x * k; tx < (x + 1) * k; ++tx)
                p += double(luminance(cube.texel(f, tx, ty))) * cube_texel_solid_angle(tx, ty, cube.size);
            w.push_back(p);
          }
        cell.blocks = Distribution(w);
        power.push_back(cell.blocks.total());
        centre.push_back(glm::normalize(cube_direction(f, float(cell.x0 + cell.x1) / n - 1, float(cell.y0 + cell.y1) / n - 1)));
        cells_.push_back(std::move(cell));
      }
  // Normal bins: cell power x max(0, n.w) between the centres of bin and cell. Not a bound: a
  // direction that lights a normal of the bin but whose cell is below the centre normal's horizon
  // has pdf 0 and is BSDF sampling's alone under MIS. (The largest cosine over bin and cell, a bound,
  // flattened the lobe so much that on a near-uniform map it had 1.5x the variance of cosine
  // sampling on a diffuse surface; the centres' cosine had 0.7x.)
  const int b = kNormalBins;
  std::vector<double> w(cells_.size());
  for (int f = 0; f < 6; ++f)
    for (int by = 0; by < b; ++by)
      for (int bx = 0; bx < b; ++bx) {
        const glm::vec3 nb = glm::normalize(cube_direction(f, 2.0f * (bx + 0.5f) / b - 1, 2.0f * (by + 0.5f) / b - 1));
        for (size_t i = 0; i < cells_.size(); ++i) w[i] = power[i] * std::max(0.0f, glm::dot(nb, centre[i]));
        bins_.emplace_back(w);
      }
}

glm::vec3 EnvironmentLight::radiance(const glm::vec3& world_dir) const {
  return map_.lookup(to_map_ * world_dir);
}

glm::vec3 EnvironmentLight::radiance(const glm::vec3& origin, const glm::vec3& world_dir) const {
  return radiance(proxy_direction(proxy_, origin, world_dir));
}

int EnvironmentLight::normal_bin(const glm::vec3& world_normal) const {
  int f;
  float u, v;
  cube_face_uv(to_map_ * world_normal, f, u, v);
  const int b = kNormalBins;
  int x = std::clamp(int((u + 1.0f) * 0.5f * b), 0, b - 1), y = std::clamp(int((v + 1.0f) * 0.5f * b), 0, b - 1);
  return (f * b + y) * b + x;
}

// Probability p of a block of the sampling grid -> solid-angle density at (u, v) in it; the
// Jacobian is (1 + u^2 + v^2)^(3/2).
float EnvironmentLight::texel_pdf(double p, float u, float v) const {
  const int n = grid_;
  double texel_area = 4.0 / (double(n) * n), r2 = 1.0 + double(u) * u + double(v) * v;
  return float(p / texel_area * r2 * std::sqrt(r2));
}

bool EnvironmentLight::sample(const glm::vec3& normal, uint32_t u_cell, uint32_t u_block, glm::vec3& world_dir,
                              float& pdf_out) const {
  return sample(normal_bin(normal), u_cell, u_block, world_dir, pdf_out);
}

bool EnvironmentLight::sample(int normal_bin, uint32_t u_cell, uint32_t u_block, glm::vec3& world_dir, float& pdf_out) const {
  const Distribution& bin = bins_[normal_bin];
  if (bin.empty()) return false;
  // Each number chooses, and where it fell within its choice's interval places the point within
  // the block: one 2D point per sample, so a scrambled Sobol pair keeps its stratification.
  double u1, u2;
  const size_t ci = bin.sample(u_cell, u1);
  const Cell& cell = cells_[ci];
  const size_t t = cell.blocks.sample(u_block, u2);
  const int n = grid_, width = cell.x1 - cell.x0;
  const int x = cell.x0 + int(t % width), y = cell.y0 + int(t / width);
  // Uniform in the block's (u, v) square, in double: x + u1 in float would keep only 24 bits in all,
  // and rounded up to the next texel's edge once in 2^16 draws on a 512 px face.
  float u = float(2.0 * (x + u1) / n - 1.0), v = float(2.0 * (y + u2) / n - 1.0);
  world_dir = to_world_ * glm::normalize(cube_direction(cell.face, u, v));
  // The density of this very sample, from its texel and (u, v): pdf()'s formula without projecting
  // the direction back onto the cube.
  pdf_out = texel_pdf(bin.probability(ci) * cell.blocks.probability(t), u, v);
  return pdf_out > 0.0f;
}

float EnvironmentLight::pdf(const glm::vec3& normal, const glm::vec3& world_dir) const {
  return pdf(normal_bin(normal), world_dir);
}

float EnvironmentLight::pdf(int normal_bin, const glm::vec3& world_dir) const {
  const Distribution& bin = bins_[normal_bin];
  if (bin.empty()) return 0.0f;
  const int n = grid_, c = cells_per_edge_;
  int f;
  float u, v;
  cube_face_uv(to_map_ * world_dir, f, u, v);
  int x = std::clamp(int((u + 1.0f) * 0.5f * n), 0, n - 1), y = std::clamp(int((v + 1.0f) * 0.5f * n), 0, n - 1);
  const size_t ci = (size_t(f) * c + cell_of_column_[y]) * c + cell_of_column_[x];
  const double p_cell = bin.probability(ci);
  if (!(p_cell > 0.0)) return 0.0f;
  const Cell& cell = cells_[ci];
  return texel_pdf(p_cell * cell.blocks.probability(size_t(y - cell.y0) * (cell.x1 - cell.x0) + (x - cell.x0)), u, v);
}

size_t EnvironmentLight::memory_bytes() const {
  size_t bytes = cell_of_column_.capacity() * sizeof(int);
  for (const Cell& c : cells_) bytes += sizeof(Cell) + c.blocks.memory_bytes();
  for (const Distribution& d : bins_) bytes += sizeof(Distribution) + d.memory_bytes();
  return bytes;
}

std::vector<DeltaLight> delta_lights(const Scene& scene) {
  std::vector<DeltaLight> out;
  for (const LightDesc& l : scene.lights) {
    DeltaLight d;
    d.desc = l;
    d.position = scene.light_position(l);
    d.axis = scene.light_direction(l);
    d.has_cone = l.type != LightType::kPoint && l.outer_deg < 180.0f;
    if (d.has_cone) {  // the cosines cone_falloff works out at every call
      d.cos_outer = std::cos(glm::radians(l.outer_deg));
      d.cos_inner = std::cos(glm::radians(l.inner_deg));
    }
    out.push_back(d);
  }
  return out;
}

bool arrive_from_light(const DeltaLight& light, const glm::vec3& p, LightArrival& a) {
  glm::vec3 to = light.position - p;
  float d2 = glm::dot(to, to);
  if (!(d2 > 1e-20f)) return false;
  a.distance = std::sqrt(d2);
  a.dir = to / a.distance;
  float cone = 1.0f;
  if (light.has_cone) {
    // Outside the cone and inside the inner cone cone_falloff gives 0 and 1: only the band between
    // pays for its call (and its two cosines).
    float c = glm::dot(light.axis, -a.dir);
    if (c <= light.cos_outer) return false;
    if (c < light.cos_inner) cone = cone_falloff(light.desc, c);
  }
  if (cone <= 0.0f) return false;
  a.irradiance = light.desc.intensity * (cone / d2);
  return true;
}

}  // namespace envmap
