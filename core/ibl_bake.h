#pragma once
// The image-based-lighting data the realtime `ibl` mode reads: SH9 irradiance, a GGX-prefiltered mip
// chain (one alpha per level), the split-sum DFG table and per-vertex ambient occlusion. One
// implementation for `bake ibl` (the explicit bake) and for the renderers, which compute the same
// data when a scene is loaded without one (core/ibl_cache.h). Deterministic whatever the thread count.
#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <vector>

#include <glm/vec2.hpp>
#include <glm/vec3.hpp>
#include <nlohmann/json.hpp>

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
  int samples = 512;  // GGX importance samples per texel (Hammersley) at most (prefilter_samples)
  int threads = 1;
};
// Level 0 is `cube` itself (the mirror); level i has face size cube.size >> i and GGX alpha
// prefilter_alpha(i), assuming n = v = r, with filtered importance sampling from a box mip chain.
std::vector<CubeMap> prefilter_ggx(const CubeMap& cube, const PrefilterOptions& options);
// The two halves of prefilter_ggx that a GPU prefilter (realtime/gpu_prefilter.h) shares, so both
// compute the same estimator. box_mip_chain: `cube` and its 2x2 box-filtered halvings down to 1 px
// (an odd last row or column dropped), the source of the filtered importance sampling.
std::vector<CubeMap> box_mip_chain(const CubeMap& cube);
// The GGX samples of one level in the texel's frame (n = v = r: the same for every texel): reflected
// direction l (its weight is l.z) and the source mip level to read it from, lod in [0, max_lod]
// (trilinear between floor(lod) and the next level). Never empty (the mirror direction when every
// sample falls below the horizon). A level draws kSamplesPerAlpha x its alpha samples, at least
// kMinPrefilterSamples and at most `samples`.
struct PrefilterSample {
  glm::vec3 l;
  float lod;
};
constexpr int kMinPrefilterSamples = 64;
constexpr double kSamplesPerAlpha = 2048.0;
std::vector<PrefilterSample> prefilter_samples(int level, int levels, int samples, int face_size, int max_lod);
// Another way to compute prefilter_ggx's result (compute_ibl's `prefilter`).
using PrefilterFn = std::function<std::vector<CubeMap>(const CubeMap&, const PrefilterOptions&)>;
// Resamples to face size n (box-filtered when shrinking).
CubeMap resample_cubemap(const CubeMap& cube, int n);

// Split-sum DFG table, size x size, RGB: R = scale, G = bias (spec = prefiltered * (F0 R + G)),
// B = 0. Column i: n.v = (i+0.5)/size; row j (0 at the top): sqrt(alpha) = (j+0.5)/size.
// R + G is the GGX lobe's single-scattering albedo E(n.v) for F = 1, which the multiscatter energy
// compensation 1 + F0 (1 / E - 1) reads (Fdez-Aguera 2019, as Filament does).
// dfg_lut_reference: `samples` visible-normal samples per entry on a Hammersley set (the slow,
// accurate table). dfg_lut: the fast path, a product rule on the same visible-normal integral.
Image dfg_lut_reference(int size, int samples, int threads);
// One entry of it (R, G) at any n.v and alpha: the tests' converged reference with many samples.
glm::dvec2 dfg_reference_entry(float n_dot_v, float alpha, int samples);
Image dfg_lut(int size, int threads);
// The coat's specular albedo E(n.v) = int f_spec cos dl of core/brdf.h's GGX lobe with its exact
// dielectric Fresnel, for one alpha and IOR: entry i at n.v = (i + 0.5) / size. The realtime ibl
// mode scales its prefiltered reflection by it. The DFG table's Schlick F0/F90 split is exact only
// at normal incidence: at IOR 1.38 and alpha 0.1 it gives 0.0288 at n.v = 0.7 where the lobe
// reflects 0.0356 (IblDfg.CoatSpecularAlbedoIsTheIntegralOfTheCoatsLobe).
std::vector<float> coat_specular_albedo(float alpha, float eta, int size);

struct AoOptions {
  int rays = 128;
  uint32_t seed = 0;
  int threads = 1;
  double max_distance = 1.0;  // fraction of the bounding-box diagonal (1 = any hit on the mesh)
};
// Fraction of cosine-weighted hemisphere rays around each vertex normal that escape the mesh.
std::vector<float> vertex_ao(const Mesh& mesh, const AoOptions& options);

// ---------------------------------------------------------------------------------------------
// The whole IBL data set, in the environment's own frame at intensity 1 (the renderers apply the
// scene's intensity and rotation when they draw, so neither changes it).
struct IblData {
  std::array<glm::vec3, 9> sh9{};   // irradiance polynomial
  std::vector<CubeMap> prefiltered;  // level i: face size face_size >> i, GGX alpha (i / (L-1))^2
  Image dfg;                         // 128 x 128, R = scale, G = bias (only RG is used)
};

// What the data depends on besides the map (the `bake ibl` options of the same names).
struct IblSettings {
  int face = 256;            // level-0 face size, >= 16 (the input is resampled to it)
  int samples = 512;         // prefilter GGX samples per texel
  int dfg_size = 128;
  int dfg_samples = 0;       // 0: the fast DFG (dfg_lut); N: dfg_lut_reference with N samples
  int threads = 1;
};
struct IblTimings {
  double sh9 = 0.0, prefilter = 0.0, dfg = 0.0;  // seconds
};
// `cube` at intensity 1. Throws Error("environment", ...) for a face below 16 px. `prefilter`, when
// given, computes the mip chain instead of prefilter_ggx (the realtime renderer's GPU path).
IblData compute_ibl(const CubeMap& cube, const IblSettings& settings, IblTimings* timings = nullptr,
                    const PrefilterFn& prefilter = {});

// The `bake ibl` folder: ibl.json (sh9, levels, face_size, alpha, prefiltered, dfg, plus `extra`'s
// keys) and prefiltered_{level}_{face}.exr (half floats unless full_float) and dfg.exr. ibl.json is
// written last: its presence means the folder is complete.
void write_ibl_folder(const std::filesystem::path& dir, const IblData& ibl, const nlohmann::json& extra = {},
                      bool full_float = false);
// Reads and checks such a folder; `json` (when given) receives ibl.json for the caller's own keys.
IblData load_ibl(const std::filesystem::path& dir, nlohmann::json* json = nullptr);
// Per-vertex AO written by `bake ibl --mesh` (values in [0, 1], core load_obj vertex order).
std::vector<float> load_vertex_ao(const std::filesystem::path& file, const std::filesystem::path& obj, size_t vertex_count);
nlohmann::json vertex_ao_json(const std::vector<float>& ao, const std::filesystem::path& obj, int rays);

}  // namespace envmap
