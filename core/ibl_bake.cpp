#include "ibl_bake.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <functional>
#include <system_error>
#include <thread>

#include <glm/geometric.hpp>

#include "brdf.h"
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

std::vector<CubeMap> box_mip_chain(const CubeMap& cube) {
  std::vector<CubeMap> src{cube};
  while (src.back().size > 1) src.push_back(half_size(src.back()));
  return src;
}

std::vector<PrefilterSample> prefilter_samples(int level, int levels, int count, int face_size, int max_lod) {
  const float alpha = float(prefilter_alpha(level, levels));
  // The first levels hold most texels (level 1 three quarters of them) and the narrowest lobes,
  // which the source mips filter: they need fewer samples than the wide lobes. A level draws
  // 2048 alpha of them (all 512 of the default from alpha 1/4 up), at least 64.
  count = std::clamp(int(std::ceil(kSamplesPerAlpha * alpha)), std::min(count, kMinPrefilterSamples), count);
  const double texel_sr = 4.0 * M_PI / (6.0 * face_size * face_size);
  std::vector<PrefilterSample> samples;
  for (int k = 0; k < count; ++k) {
    float u1, u2;
    hammersley(k, count, u1, u2);
    glm::vec3 h = sample_ggx_half(u1, u2, alpha);
    glm::vec3 l(2.0f * h.z * h.x, 2.0f * h.z * h.y, 2.0f * h.z * h.z - 1.0f);
    if (l.z <= 0.0f) continue;
    double pdf = ggx_d(h.z, alpha) / 4.0;  // pdf of l = D (n.h) / (4 v.h), and v.h = n.h here
    double sample_sr = 1.0 / (count * pdf);
    // No +1 bias: against brute force it blurs 3x more error in than the noise it removes.
    samples.push_back({l, std::clamp(float(std::max(0.0, 0.5 * std::log2(sample_sr / texel_sr))), 0.0f, float(max_lod))});
  }
  // Too few samples can all fall below the horizon: keep at least the mirror direction.
  if (samples.empty()) samples.push_back({glm::vec3(0.0f, 0.0f, 1.0f), 0.0f});
  return samples;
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
  const std::vector<CubeMap> src = box_mip_chain(cube);
  const int max_lod = int(src.size()) - 1;

  // CubeMap::sample on two adjacent mips at once: the face and (u, v) are found once per direction,
  // then each mip is read bilinearly in place (the same arithmetic, without the per-call overhead
  // that dominated the prefilter).
  auto bilinear = [](const Image& img, float fx, float fy, float* c) {
    const int w = img.width;
    fx = std::clamp(fx - 0.5f, 0.0f, float(w - 1));
    fy = std::clamp(fy - 0.5f, 0.0f, float(w - 1));
    const int x0 = int(fx), y0 = int(fy), x1 = std::min(x0 + 1, w - 1), y1 = std::min(y0 + 1, w - 1);
    const float tx = fx - x0, ty = fy - y0;
    const float *p00 = &img.pixels[(size_t(y0) * w + x0) * 3], *p10 = &img.pixels[(size_t(y0) * w + x1) * 3];
    const float *p01 = &img.pixels[(size_t(y1) * w + x0) * 3], *p11 = &img.pixels[(size_t(y1) * w + x1) * 3];
    for (int k = 0; k < 3; ++k) {
      const float a = p00[k] * (1 - tx) + p10[k] * tx, b = p01[k] * (1 - tx) + p11[k] * tx;
      c[k] = a * (1 - ty) + b * ty;
    }
  };
  auto sample_lod = [&](const glm::vec3& d, int l0, float t) {
    int face;
    float u, v;
    cube_face_uv(d, face, u, v);
    float c[3], e[3];
    const float su = (u + 1.0f) * 0.5f, sv = (v + 1.0f) * 0.5f;
    bilinear(src[l0].faces[face], su * src[l0].size, sv * src[l0].size, c);
    if (t > 0.0f) {
      bilinear(src[l0 + 1].faces[face], su * src[l0 + 1].size, sv * src[l0 + 1].size, e);
      for (int k = 0; k < 3; ++k) c[k] = c[k] * (1.0f - t) + e[k] * t;
    }
    return glm::vec3(c[0], c[1], c[2]);
  };

  std::vector<CubeMap> out{cube};
  for (int level = 1; level < levels; ++level) {
    const int n = cube.size >> level;
    // With n = v = r the samples are the same in every texel's frame: precompute them.
    struct Sample { glm::vec3 l; float weight; int l0; float t; };
    std::vector<Sample> samples;
    for (const PrefilterSample& p : prefilter_samples(level, levels, options.samples, cube.size, max_lod)) {
      const int l0 = std::min(int(p.lod), max_lod);
      samples.push_back({p.l, p.l.z, l0, l0 < max_lod ? p.lod - l0 : 0.0f});
    }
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
          sum += glm::dvec3(sample_lod(t * s.l.x + b * s.l.y + nn * s.l.z, s.l0, s.t)) * double(s.weight);
        dst.faces[f].set_rgb(x, y, glm::vec3(sum / total));
      }
    });
    out.push_back(std::move(dst));
  }
  return out;
}

glm::dvec2 dfg_reference_entry(float nv, float alpha, int samples) {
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
  return {a / samples, b / samples};
}

Image dfg_lut_reference(int size, int samples, int threads) {
  Image lut(size, size, 3);
  parallel_for(size, threads, [&](int j) {
    const float s = (j + 0.5f) / size, alpha = s * s;
    for (int i = 0; i < size; ++i) {
      const glm::dvec2 e = dfg_reference_entry((i + 0.5f) / size, alpha, samples);
      lut.at(i, j, 0) = float(e.x);
      lut.at(i, j, 1) = float(e.y);
    }
  });
  return lut;
}

namespace {

// Gauss-Legendre nodes and weights on [a, b] (Newton on P_n from the Chebyshev guess; converges to
// double precision in a few steps for any n used here).
void gauss_legendre(int n, double a, double b, std::vector<double>& x, std::vector<double>& w) {
  x.assign(n, 0.0);
  w.assign(n, 0.0);
  for (int i = 0; i < n; ++i) {
    double z = std::cos(M_PI * (i + 0.75) / (n + 0.5)), dp = 1.0;
    for (int it = 0; it < 100; ++it) {
      double p0 = 1.0, p1 = 0.0;
      for (int k = 1; k <= n; ++k) {
        double p2 = p1;
        p1 = p0;
        p0 = ((2.0 * k - 1.0) * z * p1 - (k - 1.0) * p2) / k;
      }
      dp = n * (z * p0 - p1) / (z * z - 1.0);
      double dz = p0 / dp;
      z -= dz;
      if (std::abs(dz) < 1e-15) break;
    }
    x[i] = 0.5 * (a + b) - 0.5 * (b - a) * z;
    w[i] = (b - a) / ((1.0 - z * z) * dp * dp);
  }
}

// The same visible-normal integral as dfg_lut_reference, int (G2 / G1(v)) w(v.h) dP over the
// projected disk of Heitz's sampler (uniform density 1 / pi), by a product rule instead of a point
// set. The disk is parametrised as p = (sin t cos phi, sin t sin phi): the hemisphere normal of the
// sampler is then cos t, smooth up to the rim (in u1 = r^2 it has a square root there, which is what
// limits plain sampling), so Gauss-Legendre in t converges fast; in phi the integrand is periodic,
// where the midpoint rule converges fast, and symmetric about the plane of v (phi -> pi - phi
// mirrors y, which leaves l.z and v.h alone), so half the circle is enough. Where l dips below the
// horizon G2 falls to zero continuously, so the cut costs accuracy only as a kink.
// 256 evaluations per entry against the reference's 1024 samples, and more accurate (measured in
// IblDfg.FastIsAsAccurateAsTheSampledTable: worst entry 3.4e-4 against 9.6e-4, mean 5.6e-5 against
// 1.2e-4; 12 + 12 nodes in t missed, 8 nodes in phi are already past what t allows).
class VisibleNormalRule {
 public:
  explicit VisibleNormalRule(float alpha) : alpha_(alpha) {
    constexpr int kInner = 16, kOuter = 16, kPhi = 8;
    // Two Gauss-Legendre panels in t, split where alpha tan t = 1 (the microfacet normal at 45
    // degrees for a normal view): the outer one holds the rim, where the normal tilts from 45 to
    // 90 degrees within a sliver of t and where the reflected ray leaves below the horizon.
    const double t_split = std::atan(1.0 / alpha);
    std::vector<double> tx, tw, ox, ow;
    gauss_legendre(kInner, 0.0, t_split, tx, tw);
    gauss_legendre(kOuter, t_split, M_PI / 2, ox, ow);
    tx.insert(tx.end(), ox.begin(), ox.end());
    tw.insert(tw.end(), ow.begin(), ow.end());
    nodes_.reserve(tx.size() * kPhi);
    for (size_t a = 0; a < tx.size(); ++a)
      for (int b = 0; b < kPhi; ++b) {
        double phi = M_PI * ((b + 0.5) / kPhi - 0.5), r = std::sin(tx[a]);
        // dP = r dr dphi = sin t cos t dt dphi over the disk's area pi, doubled for the mirrored half.
        nodes_.push_back({float(r * std::cos(phi)), float(r * std::sin(phi)), 2.0 * tw[a] * r * std::cos(tx[a]) * (M_PI / kPhi) / M_PI});
      }
  }

  // The integral of (G2 / G1(v)) weight(v.h) for a view at n.v = nv; weight returns a glm::dvec2.
  template <class Weight>
  glm::dvec2 integrate(float nv, Weight weight) const {
    const float alpha = alpha_;
    const glm::vec3 v(std::sqrt(1.0f - nv * nv), 0.0f, nv);
    const float g1v = ggx_g1(nv, alpha);
    // sample_ggx_vndf's frame and warp, with the disk point given instead of drawn.
    const glm::vec3 vh = glm::normalize(glm::vec3(alpha * v.x, alpha * v.y, v.z));
    const float lensq = vh.x * vh.x + vh.y * vh.y;
    const glm::vec3 t1 = lensq > 0.0f ? glm::vec3(-vh.y, vh.x, 0.0f) / std::sqrt(lensq) : glm::vec3(1.0f, 0.0f, 0.0f);
    const glm::vec3 t2 = glm::cross(vh, t1);
    const float sw = 0.5f * (1.0f + vh.z);
    glm::dvec2 sum(0.0);
    for (const Node& q : nodes_) {
      const float p2 = (1.0f - sw) * std::sqrt(std::max(0.0f, 1.0f - q.p1 * q.p1)) + sw * q.p2;
      const glm::vec3 nh = q.p1 * t1 + p2 * t2 + std::sqrt(std::max(0.0f, 1.0f - q.p1 * q.p1 - p2 * p2)) * vh;
      const glm::vec3 h = glm::normalize(glm::vec3(alpha * nh.x, alpha * nh.y, std::max(1e-7f, nh.z)));
      const float vdh = glm::dot(v, h), lz = 2.0f * vdh * h.z - v.z;
      if (lz <= 0.0f || vdh <= 0.0f) continue;
      sum += (q.w * double(ggx_g2(lz, nv, alpha)) / g1v) * weight(vdh);
    }
    return sum;
  }

 private:
  struct Node { float p1, p2; double w; };
  float alpha_;
  std::vector<Node> nodes_;
};

}  // namespace

Image dfg_lut(int size, int threads) {
  Image lut(size, size, 3);
  parallel_for(size, threads, [&](int j) {
    const float s = (j + 0.5f) / size;
    const VisibleNormalRule rule(s * s);
    for (int i = 0; i < size; ++i) {
      const glm::dvec2 e = rule.integrate((i + 0.5f) / size, [](float vdh) {
        const double x = 1.0 - vdh, x2 = x * x, fc = x2 * x2 * x;
        return glm::dvec2(1.0 - fc, fc);
      });
      lut.at(i, j, 0) = float(e.x);
      lut.at(i, j, 1) = float(e.y);
    }
  });
  return lut;
}

std::vector<float> coat_specular_albedo(float alpha, float eta, int size) {
  const VisibleNormalRule rule(alpha);
  std::vector<float> out(size);
  for (int i = 0; i < size; ++i)
    out[i] = float(rule.integrate((i + 0.5f) / size, [eta](float vdh) { return glm::dvec2(fresnel_dielectric(vdh, eta), 0.0); }).x);
  return out;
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

// Half floats overflow to inf above 65504: clamp so a bright sun stays finite.
void write_face(const fs::path& path, Image img, bool full_float) {
  if (!full_float)
    for (float& v : img.pixels) v = std::min(v, 65504.0f);
  write_image(path, img, {!full_float});
}

}  // namespace

IblData compute_ibl(const CubeMap& input, const IblSettings& settings, IblTimings* timings, const PrefilterFn& prefilter) {
  if (settings.face < 16) throw Error("environment", "IBL faces must be at least 16 px, got " + std::to_string(settings.face));
  const CubeMap cube = resample_cubemap(input, settings.face);
  IblTimings t;
  IblData ibl;
  auto t0 = std::chrono::steady_clock::now();
  const Sh9 sh = sh9_irradiance(cube);
  for (int i = 0; i < 9; ++i) ibl.sh9[i] = glm::vec3(sh[i]);
  t.sh9 = seconds_since(t0);
  t0 = std::chrono::steady_clock::now();
  const PrefilterOptions options{settings.samples, settings.threads};
  ibl.prefiltered = prefilter ? prefilter(cube, options) : prefilter_ggx(cube, options);
  t.prefilter = seconds_since(t0);
  t0 = std::chrono::steady_clock::now();
  ibl.dfg = settings.dfg_samples > 0 ? dfg_lut_reference(settings.dfg_size, settings.dfg_samples, settings.threads)
                                     : dfg_lut(settings.dfg_size, settings.threads);
  t.dfg = seconds_since(t0);
  if (timings) *timings = t;
  return ibl;
}

void write_ibl_folder(const fs::path& dir, const IblData& ibl, const nlohmann::json& extra, bool full_float) {
  const int levels = int(ibl.prefiltered.size());
  for (int l = 0; l < levels; ++l)
    for (int f = 0; f < 6; ++f)
      write_face(dir / ("prefiltered_" + std::to_string(l) + "_" + kFaceNames[f] + ".exr"), ibl.prefiltered[l].faces[f], full_float);
  write_image(dir / "dfg.exr", ibl.dfg);
  nlohmann::json j = extra.is_object() ? extra : nlohmann::json::object();
  j["sh9"] = nlohmann::json::array();
  // Written from the doubles' float values: reading them back gives the same floats.
  for (const auto& c : ibl.sh9) j["sh9"].push_back({double(c.r), double(c.g), double(c.b)});
  j["levels"] = levels;
  j["face_size"] = levels ? ibl.prefiltered[0].size : 0;
  j["alpha"] = nlohmann::json::array();
  for (int l = 0; l < levels; ++l) j["alpha"].push_back(prefilter_alpha(l, levels));
  j["prefiltered"] = "prefiltered_{level}_{face}.exr";
  j["dfg"] = "dfg.exr";
  write_json_file(dir / "ibl.json", j);  // last: its presence means the folder is complete
}

nlohmann::json vertex_ao_json(const std::vector<float>& ao, const fs::path& obj, int rays) {
  nlohmann::json j;
  j["obj"] = obj.filename().string();
  j["vertex_count"] = ao.size();
  j["rays"] = rays;
  j["ao"] = ao;
  return j;
}

// ---------------------------------------------------------------------------------------------
// The folder format

static std::string replace_all(std::string s, const std::string& from, const std::string& to) {
  for (size_t p = s.find(from); p != std::string::npos; p = s.find(from, p + to.size())) s.replace(p, from.size(), to);
  return s;
}

IblData load_ibl(const fs::path& dir, nlohmann::json* json_out) {
  const fs::path json_file = dir / "ibl.json";
  const std::string name = json_file.string();
  std::error_code ec;
  if (!fs::exists(json_file, ec)) throw Error(name, "no such file (an incomplete `bake ibl` output folder? run bake ibl again)");
  nlohmann::json j = read_json_file(json_file);
  if (!j.is_object()) throw Error(name, "expected a JSON object");
  // Extra keys are the baker's own metadata: read only what the contract defines.
  JsonObject o(j, name, "");
  IblData ibl;
  const auto& sh = o.array("sh9");
  if (sh.size() != 9) o.fail("sh9", "expected 9 [r, g, b] coefficients, got " + std::to_string(sh.size()));
  for (int i = 0; i < 9; ++i) {
    if (!sh[i].is_array() || sh[i].size() != 3) o.fail("sh9", "coefficient " + std::to_string(i) + " is not [r, g, b]");
    for (int c = 0; c < 3; ++c) {
      if (!sh[i][c].is_number() || !std::isfinite(sh[i][c].get<double>())) o.fail("sh9", "coefficient " + std::to_string(i) + " is not a finite number");
      ibl.sh9[i][c] = sh[i][c].get<float>();
    }
  }
  const int levels = o.integer("levels", 1, 16);
  const int face = o.integer("face_size", 1, 16384);
  if ((face >> (levels - 1)) < 1) o.fail("levels", std::to_string(levels) + " levels do not fit a face of " + std::to_string(face) + " px");
  const auto& alpha = o.array("alpha");
  if (int(alpha.size()) != levels) o.fail("alpha", "expected " + std::to_string(levels) + " values (one per level)");
  for (int i = 0; i < levels; ++i) {
    double expect = levels == 1 ? 0.0 : std::pow(double(i) / (levels - 1), 2.0);
    // The shader picks the level from alpha with this mapping, so another one would be misread.
    if (!alpha[i].is_number() || std::abs(alpha[i].get<double>() - expect) > 1e-4)
      o.fail("alpha", "level " + std::to_string(i) + " must have alpha (i / (L-1))^2 = " + std::to_string(expect));
  }
  const std::string pattern = o.string("prefiltered");
  if (pattern.find("{level}") == std::string::npos || pattern.find("{face}") == std::string::npos)
    o.fail("prefiltered", "expected a pattern with {level} and {face}, got '" + pattern + "'");
  for (int i = 0; i < levels; ++i) {
    CubeMap level;
    level.size = face >> i;
    for (int f = 0; f < 6; ++f) {
      fs::path p = dir / replace_all(replace_all(pattern, "{level}", std::to_string(i)), "{face}", kFaceNames[f]);
      Image img = read_image(p, {true, 3});
      if (img.width != level.size || img.height != level.size)
        throw Error(p.string(), "prefiltered face is " + std::to_string(img.width) + "x" + std::to_string(img.height) + ", level " +
                                    std::to_string(i) + " needs " + std::to_string(level.size) + "x" + std::to_string(level.size));
      for (float v : img.pixels)
        if (!std::isfinite(v) || v < 0.0f) throw Error(p.string(), "prefiltered face holds a negative or non-finite value");
      level.faces[f] = std::move(img);
    }
    ibl.prefiltered.push_back(std::move(level));
  }
  fs::path dfg_file = dir / o.string("dfg");
  ibl.dfg = read_image(dfg_file, {true, 3});
  if (ibl.dfg.width < 2 || ibl.dfg.height < 2) throw Error(dfg_file.string(), "DFG table is smaller than 2x2");
  for (float v : ibl.dfg.pixels)
    if (!std::isfinite(v) || v < -1e-3f || v > 1.5f) throw Error(dfg_file.string(), "DFG table value outside [0, 1]");
  if (json_out) *json_out = std::move(j);
  return ibl;
}

std::vector<float> load_vertex_ao(const fs::path& file, const fs::path& obj, size_t vertex_count) {
  const std::string name = file.string();
  nlohmann::json j = read_json_file(file);
  if (!j.is_object()) throw Error(name, "expected a JSON object");
  JsonObject o(j, name, "");
  if (o.has("obj") && o.string("obj") != obj.filename().string())
    o.fail("obj", "was baked for " + o.string("obj") + ", but the scene's mesh is " + obj.filename().string());
  const int n = o.integer("vertex_count", 0, 1 << 30);
  const auto& ao = o.array("ao");
  if (size_t(n) != vertex_count || ao.size() != vertex_count)
    o.fail("ao", "has " + std::to_string(ao.size()) + " values for " + std::to_string(n) + " vertices, but " + obj.filename().string() +
                     " has " + std::to_string(vertex_count) + " (bake ibl again for this mesh)");
  std::vector<float> out(vertex_count);
  for (size_t i = 0; i < vertex_count; ++i) {
    if (!ao[i].is_number()) o.fail("ao", "value " + std::to_string(i) + " is not a number");
    double v = ao[i].get<double>();
    if (!(v >= 0.0 && v <= 1.0)) o.fail("ao", "value " + std::to_string(i) + " is outside [0, 1]");
    out[i] = float(v);
  }
  return out;
}


}  // namespace envmap
