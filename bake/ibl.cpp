#include "ibl.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <functional>
#include <iostream>
#include <system_error>
#include <thread>

#include <glm/geometric.hpp>
#include <nlohmann/json.hpp>

#include "brdf.h"
#include "cli.h"
#include "error.h"
#include "json_reader.h"
#include "raytrace.h"

namespace fs = std::filesystem;

namespace envmap {

namespace {

// Runs fn(i) for i in [0, count) on `threads` workers. Every item writes only its own outputs, so
// the result does not depend on the thread count or the scheduling.
void parallel_for(int count, int threads, const std::function<void(int)>& fn) {
  threads = std::clamp(threads, 1, std::max(1, count));
  if (threads == 1) {
    for (int i = 0; i < count; ++i) fn(i);
    return;
  }
  std::atomic<int> next{0};
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t)
    pool.emplace_back([&] {
      for (int i = next++; i < count; i = next++) fn(i);
    });
  for (auto& th : pool) th.join();
}

float radical_inverse(uint32_t bits) {
  bits = (bits << 16u) | (bits >> 16u);
  bits = ((bits & 0x55555555u) << 1u) | ((bits & 0xAAAAAAAAu) >> 1u);
  bits = ((bits & 0x33333333u) << 2u) | ((bits & 0xCCCCCCCCu) >> 2u);
  bits = ((bits & 0x0F0F0F0Fu) << 4u) | ((bits & 0xF0F0F0F0u) >> 4u);
  bits = ((bits & 0x00FF00FFu) << 8u) | ((bits & 0xFF00FF00u) >> 8u);
  return float(bits) * 2.3283064365386963e-10f;
}

// Hammersley point k of n in [0,1)^2.
void hammersley(uint32_t k, uint32_t n, float& u1, float& u2) {
  u1 = (k + 0.5f) / n;
  u2 = radical_inverse(k);
}

// GGX half vector about +z: D(h) (n.h) is the pdf (Walter et al. 2007).
glm::vec3 sample_ggx_half(float u1, float u2, float alpha) {
  float a2 = alpha * alpha;
  float cos2 = (1.0f - u1) / (1.0f + (a2 - 1.0f) * u1);
  float cos_t = std::sqrt(std::clamp(cos2, 0.0f, 1.0f));
  float sin_t = std::sqrt(std::max(0.0f, 1.0f - cos2));
  float phi = 2.0f * kPi * u2;
  return {sin_t * std::cos(phi), sin_t * std::sin(phi), cos_t};
}

// Orthonormal frame around a unit n (Duff et al. 2017).
void frame(const glm::vec3& n, glm::vec3& t, glm::vec3& b) {
  float s = std::copysign(1.0f, n.z);
  float a = -1.0f / (s + n.z);
  float c = n.x * n.y * a;
  t = {1.0f + s * n.x * n.x * a, s * c, -s * n.x};
  b = {c, s + n.y * n.y * a, -n.y};
}

// Box-filtered 2x2 downsample; an odd last row/column is dropped.
CubeMap half_size(const CubeMap& c) {
  CubeMap out;
  out.size = c.size / 2;
  for (int f = 0; f < 6; ++f) {
    out.faces[f] = Image(out.size, out.size, 3);
    for (int y = 0; y < out.size; ++y)
      for (int x = 0; x < out.size; ++x)
        out.faces[f].set_rgb(x, y, 0.25f * (c.texel(f, 2 * x, 2 * y) + c.texel(f, 2 * x + 1, 2 * y) +
                                            c.texel(f, 2 * x, 2 * y + 1) + c.texel(f, 2 * x + 1, 2 * y + 1)));
  }
  return out;
}

}  // namespace

std::array<double, 9> sh9_basis(const glm::dvec3& n) {
  const double x = n.x, y = n.y, z = n.z;
  return {1.0, y, z, x, x * y, y * z, 3.0 * z * z - 1.0, x * z, x * x - y * y};
}

Sh9 sh9_irradiance(const CubeMap& cube) {
  // sh9[i] = A_l * k_i^2 * int L p_i dw, with Y_i = k_i p_i the real SH and A_l the clamped-cosine
  // band factors (pi, 2pi/3, pi/4; Ramamoorthi & Hanrahan 2001).
  const double scale[9] = {1.0 / 4, 1.0 / 2, 1.0 / 2, 1.0 / 2, 15.0 / 16, 15.0 / 16, 5.0 / 64, 15.0 / 16, 15.0 / 64};
  Sh9 sum{};
  const int n = cube.size;
  for (int f = 0; f < 6; ++f)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        glm::dvec3 w = glm::normalize(glm::dvec3(cube_direction(f, 2.0f * (x + 0.5f) / n - 1.0f, 2.0f * (y + 0.5f) / n - 1.0f)));
        glm::dvec3 l = glm::dvec3(cube.texel(f, x, y)) * cube_texel_solid_angle(x, y, n);
        auto p = sh9_basis(w);
        for (int i = 0; i < 9; ++i) sum[i] += l * p[i];
      }
  for (int i = 0; i < 9; ++i) sum[i] *= scale[i];
  return sum;
}

glm::dvec3 sh9_eval(const Sh9& sh, const glm::dvec3& n) {
  auto p = sh9_basis(n);
  glm::dvec3 e(0.0);
  for (int i = 0; i < 9; ++i) e += sh[i] * p[i];
  return e;
}

glm::dvec3 irradiance_brute_force(const CubeMap& cube, const glm::dvec3& n) {
  glm::dvec3 e(0.0);
  const int s = cube.size;
  for (int f = 0; f < 6; ++f)
    for (int y = 0; y < s; ++y)
      for (int x = 0; x < s; ++x) {
        double c = glm::dot(glm::dvec3(cube_texel_direction(f, x, y, s)), n);
        if (c > 0.0) e += glm::dvec3(cube.texel(f, x, y)) * (c * cube_texel_solid_angle(x, y, s));
      }
  return e;
}

int prefilter_level_count(int face_size) {
  int levels = 1;
  while ((face_size >> levels) >= 8) ++levels;
  return levels;
}

double prefilter_alpha(int level, int levels) {
  double t = levels > 1 ? double(level) / (levels - 1) : 0.0;
  return t * t;
}

CubeMap resample_cubemap(const CubeMap& cube, int n) {
  if (n == cube.size) return cube;
  // Supersample enough to cover every source texel when shrinking.
  const int ss = std::max(2, (2 * cube.size + n - 1) / n);
  CubeMap out;
  out.size = n;
  for (int f = 0; f < 6; ++f) {
    out.faces[f] = Image(n, n, 3);
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        glm::vec3 sum(0.0f);
        for (int j = 0; j < ss; ++j)
          for (int i = 0; i < ss; ++i)
            sum += cube.sample(cube_direction(f, 2.0f * (x + (i + 0.5f) / ss) / n - 1.0f, 2.0f * (y + (j + 0.5f) / ss) / n - 1.0f));
        out.faces[f].set_rgb(x, y, sum / float(ss * ss));
      }
  }
  return out;
}

std::vector<CubeMap> prefilter_ggx(const CubeMap& cube, const PrefilterOptions& options) {
  const int levels = prefilter_level_count(cube.size);
  // Source mip chain for filtered importance sampling (Colbert & Krivanek 2007): each sample reads
  // the mip whose texel matches the solid angle the sample stands for, which removes fireflies.
  std::vector<CubeMap> src{cube};
  while (src.back().size > 1) src.push_back(half_size(src.back()));
  const int max_lod = int(src.size()) - 1;
  const double texel_sr = 4.0 * M_PI / (6.0 * cube.size * cube.size);

  auto sample_lod = [&](const glm::vec3& d, float lod) {
    lod = std::clamp(lod, 0.0f, float(max_lod));
    int l0 = int(lod);
    float t = lod - l0;
    glm::vec3 c = src[l0].sample(d);
    if (t > 0.0f && l0 < max_lod) c = c * (1.0f - t) + src[l0 + 1].sample(d) * t;
    return c;
  };

  std::vector<CubeMap> out{cube};
  for (int level = 1; level < levels; ++level) {
    const float alpha = float(prefilter_alpha(level, levels));
    const int n = cube.size >> level;
    // With n = v = r the samples are the same in every texel's frame: precompute them.
    struct Sample { glm::vec3 l; float weight, lod; };
    std::vector<Sample> samples;
    for (int k = 0; k < options.samples; ++k) {
      float u1, u2;
      hammersley(k, options.samples, u1, u2);
      glm::vec3 h = sample_ggx_half(u1, u2, alpha);
      glm::vec3 l(2.0f * h.z * h.x, 2.0f * h.z * h.y, 2.0f * h.z * h.z - 1.0f);
      if (l.z <= 0.0f) continue;
      double pdf = ggx_d(h.z, alpha) / 4.0;  // pdf of l = D (n.h) / (4 v.h), and v.h = n.h here
      double sample_sr = 1.0 / (options.samples * pdf);
      // No +1 bias: against brute force it blurs 3x more error in than the noise it removes.
      float lod = float(std::max(0.0, 0.5 * std::log2(sample_sr / texel_sr)));
      samples.push_back({l, l.z, lod});
    }
    // Too few samples can all fall below the horizon: keep at least the mirror direction.
    if (samples.empty()) samples.push_back({glm::vec3(0.0f, 0.0f, 1.0f), 1.0f, 0.0f});
    double total = 0.0;
    for (const auto& s : samples) total += s.weight;
    CubeMap dst;
    dst.size = n;
    for (auto& f : dst.faces) f = Image(n, n, 3);
    parallel_for(6 * n, options.threads, [&](int row) {
      const int f = row / n, y = row % n;
      for (int x = 0; x < n; ++x) {
        glm::vec3 nn = cube_texel_direction(f, x, y, n), t, b;
        frame(nn, t, b);
        glm::dvec3 sum(0.0);
        for (const auto& s : samples)
          sum += glm::dvec3(sample_lod(t * s.l.x + b * s.l.y + nn * s.l.z, s.lod)) * double(s.weight);
        dst.faces[f].set_rgb(x, y, glm::vec3(sum / total));
      }
    });
    out.push_back(std::move(dst));
  }
  return out;
}

Image dfg_lut(int size, int samples, int threads) {
  Image lut(size, size, 3);
  parallel_for(size, threads, [&](int j) {
    const float s = (j + 0.5f) / size, alpha = s * s;
    for (int i = 0; i < size; ++i) {
      const float nv = (i + 0.5f) / size;
      const glm::vec3 v(std::sqrt(1.0f - nv * nv), 0.0f, nv);
      // Visible normals: the weight f cos / pdf is G2 / G1(v) in [0, 1], so grazing views stay
      // accurate (plain D sampling is ~2% off at n.v < 0.1 with 1024 samples) and R + G <= 1.
      const float g1v = ggx_g1(nv, alpha);
      double a = 0.0, b = 0.0;
      for (int k = 0; k < samples; ++k) {
        float u1, u2;
        hammersley(k, samples, u1, u2);
        glm::vec3 h = sample_ggx_vndf(v, alpha, u1, u2);
        float vh = glm::dot(v, h);
        glm::vec3 l = 2.0f * vh * h - v;
        if (l.z <= 0.0f || vh <= 0.0f) continue;
        double w = double(ggx_g2(l.z, nv, alpha)) / g1v;
        double fc = std::pow(1.0 - vh, 5.0);
        a += (1.0 - fc) * w;
        b += fc * w;
      }
      lut.at(i, j, 0) = float(a / samples);
      lut.at(i, j, 1) = float(b / samples);
    }
  });
  return lut;
}

std::vector<float> vertex_ao(const Mesh& mesh, const AoOptions& options) {
  glm::vec3 lo(INFINITY), hi(-INFINITY);
  for (const auto& p : mesh.positions) {
    lo = glm::min(lo, p);
    hi = glm::max(hi, p);
  }
  const float diag = glm::length(hi - lo);
  const float offset = 1e-4f * diag, t_far = float(options.max_distance) * diag;
  RayTracer tracer(mesh);
  std::vector<float> ao(mesh.vertex_count());
  parallel_for(int(mesh.vertex_count()), options.threads, [&](int vi) {
    // A per-vertex rotation of one Hammersley set (Cranley-Patterson): stratified, and a function of
    // (seed, vertex) only.
    uint64_t z = (uint64_t(options.seed) << 32) ^ uint64_t(vi);
    auto next = [&z] {
      z += 0x9E3779B97F4A7C15ull;
      uint64_t r = z;
      r = (r ^ (r >> 30)) * 0xBF58476D1CE4E5B9ull;
      r = (r ^ (r >> 27)) * 0x94D049BB133111EBull;
      return float((r ^ (r >> 31)) >> 40) / 16777216.0f;
    };
    const float r1 = next(), r2 = next();
    const glm::vec3 n = mesh.normals[vi], o = mesh.positions[vi] + offset * n;
    glm::vec3 t, b;
    frame(n, t, b);
    int open = 0;
    for (int k = 0; k < options.rays; ++k) {
      float u1, u2;
      hammersley(k, options.rays, u1, u2);
      u1 = std::fmod(u1 + r1, 1.0f);
      u2 = std::fmod(u2 + r2, 1.0f);
      float r = std::sqrt(u1), phi = 2.0f * kPi * u2;  // cosine-weighted
      glm::vec3 d = t * (r * std::cos(phi)) + b * (r * std::sin(phi)) + n * std::sqrt(std::max(0.0f, 1.0f - u1));
      if (!tracer.occluded(o, d, 0.0f, t_far)) ++open;
    }
    ao[vi] = float(open) / options.rays;
  });
  return ao;
}

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void require_finite(const CubeMap& cube, const fs::path& dir) {
  for (int f = 0; f < 6; ++f)
    for (float v : cube.faces[f].pixels)
      if (!std::isfinite(v)) throw Error((dir / kFaceNames[f]).string(), "cube face contains non-finite values");
}

// Half floats overflow to inf above 65504: clamp so a bright sun stays finite.
void write_half(const fs::path& path, Image img) {
  for (float& v : img.pixels) v = std::min(v, 65504.0f);
  write_image(path, img, {true});
}

int run_ibl(Args& args) {
  if (args.positional().size() != 1) throw Error("bake ibl", "expected one CUBE_DIR (see --help)");
  const fs::path cube_dir = args.positional()[0];
  const fs::path out_dir = args.require("--out");
  const std::string mesh_arg = args.get("--mesh", "");
  const std::string ao_arg = args.get("--ao-out", "");
  PrefilterOptions pre;
  pre.samples = int(args.get_int("--samples", 512, 1, 1 << 20));
  AoOptions aoo;
  aoo.rays = int(args.get_int("--ao-rays", 128, 1, 1 << 20));
  aoo.seed = uint32_t(args.get_int("--seed", 0, 0, 0xFFFFFFFFll));
  aoo.max_distance = args.get_double("--ao-distance", 1.0, 1e-6, 1e6);
  pre.threads = aoo.threads = thread_count(args);
  const long long face_arg = args.get_int("--face", 0, 16, 4096);
  const int dfg_samples = int(args.get_int("--dfg-samples", 1024, 1, 1 << 20));
  const std::string json_arg = args.get("--json", "");
  args.finish();
  if (!ao_arg.empty() && mesh_arg.empty()) throw Error("--ao-out", "needs --mesh");

  auto t0 = std::chrono::steady_clock::now();
  CubeMap input = load_cubemap(cube_dir);
  require_finite(input, cube_dir);
  const int face = face_arg ? int(face_arg) : std::min(input.size, 256);
  if (face < 16) throw Error(cube_dir.string(), "cube faces are " + std::to_string(face) + " px; bake ibl needs at least 16 px");
  Mesh mesh;
  fs::path ao_path;
  if (!mesh_arg.empty()) {
    mesh = load_obj(mesh_arg);
    ao_path = ao_arg.empty() ? fs::path(mesh_arg + ".ao.json") : fs::path(ao_arg);
    std::error_code ec;
    if (fs::equivalent(ao_path, mesh_arg, ec)) throw Error(ao_path.string(), "AO output would overwrite the mesh");
  }
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (!fs::is_directory(out_dir)) throw Error(out_dir.string(), "cannot create output folder");
  require_writable_parent(out_dir / "ibl.json");
  if (!ao_path.empty()) require_writable_parent(ao_path);
  const CubeMap cube = resample_cubemap(input, face);
  const double t_load = seconds_since(t0);

  t0 = std::chrono::steady_clock::now();
  const Sh9 sh = sh9_irradiance(cube);
  // How well 9 terms fit this map: relative error of luminance against brute force over 384
  // normals, measured on a 32 px copy (the fit error hardly depends on resolution; brute force does).
  const CubeMap small = resample_cubemap(cube, std::min(cube.size, 32));
  const Sh9 sh_small = sh9_irradiance(small);
  double err_sum = 0.0, err_max = 0.0;
  int err_n = 0;
  std::vector<double> errs(6 * 64);
  parallel_for(6 * 64, pre.threads, [&](int k) {
    glm::dvec3 n = cube_texel_direction(k / 64, k % 8, (k % 64) / 8, 8);
    auto lum = [](const glm::dvec3& c) { return 0.2126 * c.r + 0.7152 * c.g + 0.0722 * c.b; };
    double ref = lum(irradiance_brute_force(small, n));
    errs[k] = ref > 0.0 ? std::abs(lum(sh9_eval(sh_small, n)) - ref) / ref : -1.0;
  });
  for (double e : errs)
    if (e >= 0.0) {
      err_sum += e;
      err_max = std::max(err_max, e);
      ++err_n;
    }
  const double t_sh = seconds_since(t0);

  t0 = std::chrono::steady_clock::now();
  const std::vector<CubeMap> mips = prefilter_ggx(cube, pre);
  const double t_pre = seconds_since(t0);
  t0 = std::chrono::steady_clock::now();
  const Image dfg = dfg_lut(128, dfg_samples, pre.threads);
  const double t_dfg = seconds_since(t0);

  std::vector<float> ao;
  double t_ao = 0.0;
  if (!mesh_arg.empty()) {
    t0 = std::chrono::steady_clock::now();
    ao = vertex_ao(mesh, aoo);
    t_ao = seconds_since(t0);
  }

  const int levels = int(mips.size());
  for (int l = 0; l < levels; ++l)
    for (int f = 0; f < 6; ++f)
      write_half(out_dir / ("prefiltered_" + std::to_string(l) + "_" + kFaceNames[f] + ".exr"), mips[l].faces[f]);
  write_image(out_dir / "dfg.exr", dfg);
  if (!ao.empty()) {
    nlohmann::json j;
    j["obj"] = fs::path(mesh_arg).filename().string();
    j["vertex_count"] = ao.size();
    j["rays"] = aoo.rays;
    j["ao"] = ao;
    write_json_file(ao_path, j);
  }
  nlohmann::json ibl;
  ibl["sh9"] = nlohmann::json::array();
  for (const auto& c : sh) ibl["sh9"].push_back({c.r, c.g, c.b});
  ibl["levels"] = levels;
  ibl["face_size"] = face;
  ibl["alpha"] = nlohmann::json::array();
  for (int l = 0; l < levels; ++l) ibl["alpha"].push_back(prefilter_alpha(l, levels));
  ibl["prefiltered"] = "prefiltered_{level}_{face}.exr";
  ibl["dfg"] = "dfg.exr";
  write_json_file(out_dir / "ibl.json", ibl);  // last: its presence means the folder is complete

  double ao_mean = 0.0;
  for (float a : ao) ao_mean += a;
  if (!ao.empty()) ao_mean /= ao.size();
  nlohmann::json summary = {{"face_size", face}, {"input_face_size", input.size}, {"levels", levels},
                            {"samples", pre.samples}, {"threads", pre.threads},
                            {"sh9_rel_error_mean", err_n ? err_sum / err_n : 0.0}, {"sh9_rel_error_max", err_max},
                            {"ao_vertices", ao.size()}, {"ao_rays", aoo.rays}, {"ao_mean", ao_mean},
                            {"seconds", {{"load", t_load}, {"sh9", t_sh}, {"prefilter", t_pre}, {"dfg", t_dfg}, {"ao", t_ao}}}};
  std::cout << "bake ibl: " << out_dir.string() << "/ibl.json: face " << face << " px, " << levels << " levels, "
            << pre.samples << " samples, L00 = (" << sh[0].r << ", " << sh[0].g << ", " << sh[0].b << "), SH9 fit error mean "
            << 100.0 * (err_n ? err_sum / err_n : 0.0) << "% max " << 100.0 * err_max << "%\n"
            << "bake ibl: prefilter " << t_pre << " s, DFG " << t_dfg << " s";
  if (!ao.empty()) std::cout << ", AO " << ao.size() << " vertices x " << aoo.rays << " rays " << t_ao << " s (mean " << ao_mean << ") -> " << ao_path.string();
  std::cout << "\n";
  if (!json_arg.empty()) write_json_file(json_arg, summary);
  return 0;
}

CommandRegistration reg{{"ibl", "cube map -> SH9 irradiance, GGX-prefiltered mips, DFG table, per-vertex AO",
                         "CUBE_DIR --out DIR [--mesh OBJ] [--ao-out FILE] [--samples N] [--ao-rays R] [--ao-distance F]\n"
                         "  [--seed S] [--threads T] [--face N] [--dfg-samples N] [--json F]\n"
                         "  CUBE_DIR holds px nx py ny pz nz (.exr or .png). Writes DIR/ibl.json, DIR/prefiltered_{level}_{face}.exr\n"
                         "  (half float; level i: face N >> i, GGX alpha (i/(L-1))^2), DIR/dfg.exr (128x128, R = scale, G = bias).\n"
                         "  --face N: face size of level 0 (default: the input's, at most 256). --samples: GGX samples per\n"
                         "  texel (512). --mesh: per-vertex AO (--ao-rays cosine rays, default 128; --ao-distance: ray length\n"
                         "  as a fraction of the bounding-box diagonal, default 1) to --ao-out (default OBJ.ao.json).\n"
                         "  --dfg-samples: visible-normal samples per DFG entry (1024).",
                         {},
                         run_ibl}};

}  // namespace

}  // namespace envmap
