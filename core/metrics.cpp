#include "metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <thread>

#include <glm/common.hpp>

#include "color.h"

namespace envmap {

namespace {

constexpr double kPi = 3.14159265358979323846;

using Plane = std::vector<float>;  // one channel, width * height

void require_same_rgb(const Image& a, const Image& b, const char* what) {
  if (a.width != b.width || a.height != b.height || a.channels != 3 || b.channels != 3)
    throw std::invalid_argument(std::string(what) + ": needs two RGB images of the same size");
}

void require_mask(const Image& img, const Mask& mask) {
  if (!mask.empty() && mask.size() != size_t(img.width) * img.height)
    throw std::invalid_argument("metrics: mask size differs from the image");
}

bool counted(const Mask& mask, size_t i) { return mask.empty() || mask[i] != 0; }

// out = separable convolution of `in` with kx along x, then ky along y; borders clamped.
// Kernels have odd length 2r+1 and are applied as correlation (tap j at offset j - r).
Plane convolve(const Plane& in, int w, int h, const std::vector<float>& kx, const std::vector<float>& ky) {
  Plane tmp(in.size()), out(in.size());
  const int rx = int(kx.size()) / 2, ry = int(ky.size()) / 2;
  for (int y = 0; y < h; ++y) {
    const float* row = &in[size_t(y) * w];
    for (int x = 0; x < w; ++x) {
      float s = 0;
      for (int j = 0; j < int(kx.size()); ++j) s += kx[j] * row[std::clamp(x + j - rx, 0, w - 1)];
      tmp[size_t(y) * w + x] = s;
    }
  }
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      float s = 0;
      for (int j = 0; j < int(ky.size()); ++j) s += ky[j] * tmp[size_t(std::clamp(y + j - ry, 0, h - 1)) * w + x];
      out[size_t(y) * w + x] = s;
    }
  }
  return out;
}

// Linear sRGB (D65) <-> CIE XYZ.
glm::vec3 rgb_to_xyz(const glm::vec3& c) {
  return {0.4124564f * c.r + 0.3575761f * c.g + 0.1804375f * c.b,
          0.2126729f * c.r + 0.7151522f * c.g + 0.0721750f * c.b,
          0.0193339f * c.r + 0.1191920f * c.g + 0.9503041f * c.b};
}
glm::vec3 xyz_to_rgb(const glm::vec3& c) {
  return {3.2404542f * c.x - 1.5371385f * c.y - 0.4985314f * c.z,
          -0.9692660f * c.x + 1.8760108f * c.y + 0.0415560f * c.z,
          0.0556434f * c.x - 0.2040259f * c.y + 1.0572252f * c.z};
}
// The reference white: XYZ of linear RGB (1, 1, 1).
const glm::vec3 kWhite = rgb_to_xyz(glm::vec3(1.0f));

// YyCxCz: CIELAB with the cube root left out (linear, so spatial filtering is meaningful).
glm::vec3 xyz_to_ycxcz(const glm::vec3& c) {
  glm::vec3 n = c / kWhite;
  return {116.0f * n.y - 16.0f, 500.0f * (n.x - n.y), 200.0f * (n.y - n.z)};
}
glm::vec3 ycxcz_to_xyz(const glm::vec3& c) {
  float ny = (c.x + 16.0f) / 116.0f;
  return glm::vec3(c.y / 500.0f + ny, ny, ny - c.z / 200.0f) * kWhite;
}

float lab_f(float t) {
  constexpr float d = 6.0f / 29.0f;
  return t > d * d * d ? std::cbrt(t) : t / (3.0f * d * d) + 4.0f / 29.0f;
}
glm::vec3 xyz_to_lab(const glm::vec3& c) {
  glm::vec3 n = c / kWhite;
  float fx = lab_f(n.x), fy = lab_f(n.y), fz = lab_f(n.z);
  return {116.0f * fy - 16.0f, 500.0f * (fx - fy), 200.0f * (fy - fz)};
}
// Hunt effect: chroma scales with lightness, so dark colours differ less.
glm::vec3 hunt(const glm::vec3& lab) { return {lab.x, 0.01f * lab.x * lab.y, 0.01f * lab.x * lab.z}; }
float hyab(const glm::vec3& a, const glm::vec3& b) {
  return std::abs(a.x - b.x) + std::hypot(a.y - b.y, a.z - b.z);
}

constexpr float kQc = 0.7f, kQf = 0.5f, kPc = 0.4f, kPt = 0.95f;
constexpr double kFeatureWidthDeg = 0.082;

// The largest colour error, between pure green and pure blue (the paper's choice).
float max_color_error() {
  glm::vec3 g = hunt(xyz_to_lab(rgb_to_xyz({0, 1, 0}))), b = hunt(xyz_to_lab(rgb_to_xyz({0, 0, 1})));
  return std::pow(hyab(g, b), kQc);
}

// Maps the compressed colour difference to [0, 1]: the lower 40% of the range to [0, 0.95].
float map_color_error(float e, float cmax) {
  if (e < kPc * cmax) return kPt / (kPc * cmax) * e;
  return std::min(1.0f, kPt + (e - kPc * cmax) / (cmax - kPc * cmax) * (1.0f - kPt));
}

// The contrast sensitivity filter of one opponent channel: sum_i a_i sqrt(pi/b_i) exp(-pi^2 r^2/b_i)
// with r in degrees, normalised to sum 1. Each term is a separable Gaussian; returned as
// (1-D kernel, 2-D weight) pairs.
struct CsfTerm {
  std::vector<float> kernel;
  float weight;
};
std::vector<CsfTerm> csf_filter(float a1, float b1, float a2, float b2, double ppd) {
  const double b_max = std::max(b1, b2);
  const int r = int(std::ceil(3.0 * std::sqrt(b_max / (2.0 * kPi * kPi)) * ppd));
  std::vector<CsfTerm> terms;
  double total = 0;
  for (auto [a, b] : {std::pair<double, double>{a1, b1}, {a2, b2}}) {
    if (a == 0) continue;
    CsfTerm t;
    double sum1 = 0;
    for (int i = -r; i <= r; ++i) {
      double x = i / ppd;
      t.kernel.push_back(float(std::exp(-kPi * kPi * x * x / b)));
      sum1 += t.kernel.back();
    }
    t.weight = float(a * std::sqrt(kPi / b));
    total += t.weight * sum1 * sum1;
    terms.push_back(t);
  }
  for (auto& t : terms) t.weight = float(t.weight / total);
  return terms;
}

struct FeatureKernels {
  std::vector<float> gauss, edge, point;  // along one axis; the other axis uses `gauss`
};
// First and second derivatives of a Gaussian of sigma = 0.5 w ppd pixels. The 2-D edge kernel's
// positive weights sum to 1 (and its negative ones to -1); the point kernel's positive and negative
// parts are scaled separately to 1 and -1, so both respond 0 to a flat image.
FeatureKernels feature_kernels(double ppd) {
  const double sigma = 0.5 * kFeatureWidthDeg * ppd;
  const int r = int(std::ceil(3.0 * sigma));
  FeatureKernels k;
  double gsum = 0, epos = 0, ppos = 0, pneg = 0;
  for (int i = -r; i <= r; ++i) {
    double g = std::exp(-(i * i) / (2.0 * sigma * sigma));
    k.gauss.push_back(float(g));
    k.edge.push_back(float(-i * g));
    k.point.push_back(float((i * i / (sigma * sigma) - 1.0) * g));
    gsum += g;
    if (i > 0) epos += i * g;
    double p = k.point.back();
    (p > 0 ? ppos : pneg) += p;
  }
  // The 2-D kernels are (1-D derivative) x (1-D Gaussian): fold the Gaussian's sum into the scale.
  for (auto& v : k.edge) v = float(v / (epos * gsum));
  for (auto& v : k.point) v = float(v > 0 ? v / (ppos * gsum) : v / (-pneg * gsum));
  return k;
}

struct FeatureResponse {
  Plane edge, point;
};
FeatureResponse features(const Plane& lum, int w, int h, const FeatureKernels& k) {
  Plane ex = convolve(lum, w, h, k.edge, k.gauss), ey = convolve(lum, w, h, k.gauss, k.edge);
  Plane px = convolve(lum, w, h, k.point, k.gauss), py = convolve(lum, w, h, k.gauss, k.point);
  FeatureResponse f{Plane(lum.size()), Plane(lum.size())};
  for (size_t i = 0; i < lum.size(); ++i) {
    f.edge[i] = std::hypot(ex[i], ey[i]);
    f.point[i] = std::hypot(px[i], py[i]);
  }
  return f;
}

// The colour pipeline's view of one image: CSF-filtered, back to RGB clamped to [0, 1], then
// Hunt-adjusted L*a*b*; and the feature pipeline's input, the normalised achromatic channel.
struct Prepared {
  std::vector<glm::vec3> lab;
  Plane achromatic;
};
Prepared prepare(const Image& img, double ppd) {
  const int w = img.width, h = img.height;
  const size_t n = size_t(w) * h;
  Plane ch[3] = {Plane(n), Plane(n), Plane(n)};
  Prepared p{std::vector<glm::vec3>(n), Plane(n)};
  for (size_t i = 0; i < n; ++i) {
    glm::vec3 c = glm::clamp(glm::vec3(img.pixels[3 * i], img.pixels[3 * i + 1], img.pixels[3 * i + 2]), 0.0f, 1.0f);
    glm::vec3 o = xyz_to_ycxcz(rgb_to_xyz(c));
    for (int k = 0; k < 3; ++k) ch[k][i] = o[k];
    p.achromatic[i] = (o.x + 16.0f) / 116.0f;
  }
  // Achromatic, red-green, blue-yellow contrast sensitivity (the paper's Table 1).
  const std::vector<CsfTerm> filters[3] = {csf_filter(1.0f, 0.0047f, 0.0f, 1e-5f, ppd),
                                          csf_filter(1.0f, 0.0053f, 0.0f, 1e-5f, ppd),
                                          csf_filter(34.1f, 0.04f, 13.5f, 0.025f, ppd)};
  Plane filtered[3];
  for (int k = 0; k < 3; ++k) {
    filtered[k].assign(n, 0.0f);
    for (const CsfTerm& t : filters[k]) {
      Plane f = convolve(ch[k], w, h, t.kernel, t.kernel);
      for (size_t i = 0; i < n; ++i) filtered[k][i] += t.weight * f[i];
    }
  }
  for (size_t i = 0; i < n; ++i) {
    glm::vec3 rgb = glm::clamp(xyz_to_rgb(ycxcz_to_xyz({filtered[0][i], filtered[1][i], filtered[2][i]})), 0.0f, 1.0f);
    p.lab[i] = hunt(xyz_to_lab(rgb_to_xyz(rgb)));
  }
  return p;
}

Image flip_prepared(const Prepared& r, const Prepared& t, int w, int h, double ppd) {
  const FeatureKernels k = feature_kernels(ppd);
  FeatureResponse fr = features(r.achromatic, w, h, k), ft = features(t.achromatic, w, h, k);
  const float cmax = max_color_error();
  Image out(w, h, 1);
  for (size_t i = 0; i < out.pixels.size(); ++i) {
    float color = map_color_error(std::pow(hyab(r.lab[i], t.lab[i]), kQc), cmax);
    float feature = std::pow(std::max(std::abs(fr.edge[i] - ft.edge[i]), std::abs(fr.point[i] - ft.point[i])) /
                             std::sqrt(2.0f), kQf);
    out.pixels[i] = std::pow(color, 1.0f - std::min(feature, 1.0f));
  }
  return out;
}

}  // namespace

ErrorSummary summarize(const Image& map, const Mask& mask) {
  if (map.channels != 1) throw std::invalid_argument("summarize: needs a one-channel map");
  require_mask(map, mask);
  std::vector<float> v;
  v.reserve(map.pixels.size());
  for (size_t i = 0; i < map.pixels.size(); ++i)
    if (counted(mask, i)) v.push_back(map.pixels[i]);
  ErrorSummary s;
  s.pixels = v.size();
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  double sum = 0;
  for (float x : v) sum += x;
  // Quantile by linear interpolation between the order statistics.
  auto quantile = [&](double q) {
    double pos = q * double(v.size() - 1);
    size_t i = size_t(pos);
    double f = pos - double(i);
    return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : double(v[i]);
  };
  s.mean = sum / double(v.size());
  s.min = v.front();
  s.max = v.back();
  s.q1 = quantile(0.25);
  s.median = quantile(0.5);
  s.q3 = quantile(0.75);
  return s;
}

// Mean over the masked pixels' R, G, B channels of term(ref value, test value).
template <class Term>
double channel_mean(const Image& ref, const Image& test, const Mask& mask, const char* what, Term term) {
  require_same_rgb(ref, test, what);
  require_mask(ref, mask);
  double sum = 0;
  size_t count = 0;
  for (size_t i = 0; i < size_t(ref.width) * ref.height; ++i) {
    if (!counted(mask, i)) continue;
    for (int c = 0; c < 3; ++c) sum += term(double(ref.pixels[3 * i + c]), double(test.pixels[3 * i + c]));
    count += 3;
  }
  return count ? sum / double(count) : 0.0;
}

double mse(const Image& ref, const Image& test, const Mask& mask) {
  return channel_mean(ref, test, mask, "mse", [](double r, double t) { return (t - r) * (t - r); });
}

double rmse(const Image& ref, const Image& test, const Mask& mask) { return std::sqrt(mse(ref, test, mask)); }

double relative_rmse(const Image& ref, const Image& test, const Mask& mask) {
  return std::sqrt(channel_mean(ref, test, mask, "relative_rmse",
                                [](double r, double t) { return (t - r) * (t - r) / (r * r + 0.01); }));
}

double psnr(double mse_value, double peak) {
  if (mse_value <= 0) return std::numeric_limits<double>::infinity();
  return 10.0 * std::log10(peak * peak / mse_value);
}

Image ssim_map(const Image& ref, const Image& test) {
  require_same_rgb(ref, test, "ssim");
  const int w = ref.width, h = ref.height;
  const size_t n = size_t(w) * h;
  Plane a(n), b(n), aa(n), bb(n), ab(n);
  for (size_t i = 0; i < n; ++i) {
    a[i] = linear_to_srgb(luminance({ref.pixels[3 * i], ref.pixels[3 * i + 1], ref.pixels[3 * i + 2]}));
    b[i] = linear_to_srgb(luminance({test.pixels[3 * i], test.pixels[3 * i + 1], test.pixels[3 * i + 2]}));
    aa[i] = a[i] * a[i];
    bb[i] = b[i] * b[i];
    ab[i] = a[i] * b[i];
  }
  std::vector<float> g;
  double sum = 0;
  for (int i = -5; i <= 5; ++i) {
    g.push_back(float(std::exp(-(i * i) / (2.0 * 1.5 * 1.5))));
    sum += g.back();
  }
  for (auto& v : g) v = float(v / sum);
  Plane ma = convolve(a, w, h, g, g), mb = convolve(b, w, h, g, g);
  Plane saa = convolve(aa, w, h, g, g), sbb = convolve(bb, w, h, g, g), sab = convolve(ab, w, h, g, g);
  const double c1 = 0.01 * 0.01, c2 = 0.03 * 0.03;
  Image out(w, h, 1);
  for (size_t i = 0; i < n; ++i) {
    double mx = ma[i], my = mb[i];
    double vx = saa[i] - mx * mx, vy = sbb[i] - my * my, cxy = sab[i] - mx * my;
    out.pixels[i] = float(((2 * mx * my + c1) * (2 * cxy + c2)) / ((mx * mx + my * my + c1) * (vx + vy + c2)));
  }
  return out;
}

Image flip_ldr(const Image& ref, const Image& test, double ppd) {
  require_same_rgb(ref, test, "flip");
  if (!(ppd > 0)) throw std::invalid_argument("flip: pixels per degree must be positive");
  return flip_prepared(prepare(ref, ppd), prepare(test, ppd), ref.width, ref.height, ppd);
}

float flip_tone_map(float x) {
  // (x (a x + b)) / (x (c x + d) + e) with Narkowicz's ACES fit applied to 0.6 x.
  constexpr float a = 0.6f * 0.6f * 2.51f, b = 0.6f * 0.03f, c = 0.6f * 0.6f * 2.43f, d = 0.6f * 0.59f, e = 0.14f;
  x = std::max(x, 0.0f);
  return std::clamp((x * (a * x + b)) / (x * (c * x + d) + e), 0.0f, 1.0f);
}

ExposureRange flip_exposure_range(const Image& ref, const Mask& mask) {
  if (ref.channels != 3) throw std::invalid_argument("flip_exposure_range: needs an RGB image");
  require_mask(ref, mask);
  std::vector<float> y;
  for (size_t i = 0; i < size_t(ref.width) * ref.height; ++i) {
    if (!counted(mask, i)) continue;
    float l = luminance({ref.pixels[3 * i], ref.pixels[3 * i + 1], ref.pixels[3 * i + 2]});
    if (l > 0) y.push_back(l);
  }
  ExposureRange r;
  if (y.empty()) return r;  // all black: one exposure is as good as any
  std::nth_element(y.begin(), y.begin() + y.size() / 2, y.end());
  const double median = y[y.size() / 2], max = *std::max_element(y.begin(), y.end());
  // Invert the tone curve at 0.85 by bisection (it is monotonic).
  double lo = 0, hi = 64;
  for (int i = 0; i < 100; ++i) {
    double mid = 0.5 * (lo + hi);
    (flip_tone_map(float(mid)) < 0.85f ? lo : hi) = mid;
  }
  const double x85 = 0.5 * (lo + hi);
  r.start = std::log2(x85 / max);
  r.stop = std::log2(x85 / median);
  r.count = std::max(2, int(std::ceil(r.stop - r.start)));
  return r;
}

Image flip_hdr(const Image& ref, const Image& test, const ExposureRange& range, double ppd) {
  require_same_rgb(ref, test, "flip");
  if (range.count < 1 || range.count > 64) throw std::invalid_argument("flip: 1 to 64 exposures");
  std::vector<Image> maps(size_t(range.count));
  // Exposures are independent: one thread each (at most hardware_concurrency at a time); the
  // per-pixel maximum does not depend on the order.
  auto run = [&](int i) {
    double c = range.count == 1 ? range.start : range.start + (range.stop - range.start) * i / (range.count - 1);
    float scale = float(std::exp2(c));
    Image r = ref, t = test;
    for (auto& v : r.pixels) v = flip_tone_map(v * scale);
    for (auto& v : t.pixels) v = flip_tone_map(v * scale);
    maps[size_t(i)] = flip_ldr(r, t, ppd);
  };
  const int workers = std::max(1, std::min<int>(range.count, int(std::thread::hardware_concurrency())));
  for (int first = 0; first < range.count; first += workers) {
    std::vector<std::thread> threads;
    for (int i = first; i < std::min(range.count, first + workers); ++i) threads.emplace_back(run, i);
    for (auto& th : threads) th.join();
  }
  Image out = maps[0];
  for (const Image& m : maps)
    for (size_t i = 0; i < out.pixels.size(); ++i) out.pixels[i] = std::max(out.pixels[i], m.pixels[i]);
  return out;
}

Image error_color_map(const Image& map) {
  if (map.channels != 1) throw std::invalid_argument("error_color_map: needs a one-channel map");
  // Control points (linear RGB) of a dark-to-bright ramp, evenly spaced over [0, 1].
  static const glm::vec3 ramp[] = {{0.0f, 0.0f, 0.0f}, {0.05f, 0.01f, 0.20f}, {0.35f, 0.02f, 0.30f},
                                   {0.85f, 0.12f, 0.10f}, {0.98f, 0.50f, 0.05f}, {0.98f, 0.95f, 0.55f}};
  constexpr int n = int(sizeof(ramp) / sizeof(ramp[0]));
  Image out(map.width, map.height, 3);
  for (size_t i = 0; i < map.pixels.size(); ++i) {
    float v = std::clamp(map.pixels[i], 0.0f, 1.0f) * (n - 1);
    int k = std::min(int(v), n - 2);
    glm::vec3 c = ramp[k] + (ramp[k + 1] - ramp[k]) * (v - float(k));
    for (int j = 0; j < 3; ++j) out.pixels[3 * i + j] = c[j];
  }
  return out;
}

}  // namespace envmap
