#pragma once
// `bake ibl`: the image-based-lighting data the realtime `ibl` mode reads (see the brief's contract):
// SH9 irradiance, a GGX-prefiltered mip chain (one alpha per level), the split-sum DFG table and
// per-vertex ambient occlusion. Everything here is deterministic whatever the thread count.
#include <array>
#include <cstdint>
#include <vector>

#include <glm/vec3.hpp>

#include "cubemap.h"
#include "image.h"
#include "mesh.h"

namespace envmap {

// Irradiance E(n) = sum_i c[i] * p_i(n), p = [1, y, z, x, xy, yz, 3z^2-1, xz, x^2-y^2]: the SH9
// projection of the radiance, convolved with the clamped cosine and folded into the polynomial
// basis (constant radiance 1 -> c[0] = pi, the rest 0).
using Sh9 = std::array<glm::dvec3, 9>;
std::array<double, 9> sh9_basis(const glm::dvec3& n);
// Exact over the cube's texels (each texel constant, with its exact solid angle).
Sh9 sh9_irradiance(const CubeMap& cube);
glm::dvec3 sh9_eval(const Sh9& sh, const glm::dvec3& n);
// Brute-force reference: sum over every texel of L max(n.w, 0) dw.
glm::dvec3 irradiance_brute_force(const CubeMap& cube, const glm::dvec3& n);

// Mip levels for face size n: down to the last size >= 8 px. Needs n >= 16 (so at least 2 levels).
int prefilter_level_count(int face_size);
// GGX alpha of level i: (i / (L-1))^2.
double prefilter_alpha(int level, int levels);

struct PrefilterOptions {
  int samples = 512;  // GGX importance samples per texel (Hammersley), levels >= 1
  int threads = 1;
};
// Level 0 is `cube` itself (the mirror); level i has face size cube.size >> i and GGX alpha
// prefilter_alpha(i), assuming n = v = r, with filtered importance sampling from a box mip chain.
std::vector<CubeMap> prefilter_ggx(const CubeMap& cube, const PrefilterOptions& options);
// Resamples to face size n (box-filtered when shrinking).
CubeMap resample_cubemap(const CubeMap& cube, int n);

// Split-sum DFG table, size x size, RGB: R = scale, G = bias (spec = prefiltered * (F0 R + G)),
// B = 0. Column i: n.v = (i+0.5)/size; row j (0 at the top): sqrt(alpha) = (j+0.5)/size.
Image dfg_lut(int size, int samples, int threads);

struct AoOptions {
  int rays = 128;
  uint32_t seed = 0;
  int threads = 1;
  double max_distance = 1.0;  // fraction of the bounding-box diagonal (1 = any hit on the mesh)
};
// Fraction of cosine-weighted hemisphere rays around each vertex normal that escape the mesh.
std::vector<float> vertex_ao(const Mesh& mesh, const AoOptions& options);

}  // namespace envmap
