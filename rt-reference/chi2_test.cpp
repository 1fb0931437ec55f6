// Chi-square goodness-of-fit tests of every sampler against its own pdf (the Mitsuba approach):
// 1e6 samples binned over the sphere, expected counts from integrating the pdf over each bin,
// bins expected under 5 pooled, alpha = 0.01 Sidak-corrected over the tests in this file.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <numeric>

#include "bsdf.h"
#include "color.h"
#include "environment.h"
#include "integrator.h"
#include "lights.h"
#include "sampling.h"

namespace envmap {
namespace {

constexpr int kSamples = 1000000;
constexpr int kCorrectSamplerTests = 24;  // the tests below that must pass
const double kAlpha = 1.0 - std::pow(1.0 - 0.01, 1.0 / kCorrectSamplerTests);

// Regularised upper incomplete gamma Q(a, x) (series below a + 1, Lentz continued fraction above).
double gamma_q(double a, double x) {
  if (x <= 0) return 1.0;
  double lg = std::lgamma(a);
  if (x < a + 1) {
    double sum = 1.0 / a, term = sum;
    for (int n = 1; n < 100000 && std::abs(term) > std::abs(sum) * 1e-15; ++n) sum += term *= x / (a + n);
    return 1.0 - sum * std::exp(-x + a * std::log(x) - lg);
  }
  double b = x + 1 - a, c = 1e300, d = 1 / b, h = d;
  for (int i = 1; i < 100000; ++i) {
    double an = -i * (i - a);
    b += 2;
    d = an * d + b;
    if (std::abs(d) < 1e-300) d = 1e-300;
    c = b + an / c;
    if (std::abs(c) < 1e-300) c = 1e-300;
    d = 1 / d;
    double del = d * c;
    h *= del;
    if (std::abs(del - 1) < 1e-15) break;
  }
  return std::exp(-x + a * std::log(x) - lg) * h;
}

struct Chi2 {
  double statistic = 0, p_value = 0;
  int dof = 0;
};

// Pools every bin expected under 5 into one (and that pool into the smallest bin if still < 5).
Chi2 chi2(const std::vector<double>& observed, const std::vector<double>& expected) {
  std::vector<size_t> order(expected.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return expected[a] < expected[b]; });
  Chi2 r;
  double pool_o = 0, pool_e = 0;
  int bins = 0;
  for (size_t i : order) {
    if (expected[i] == 0 && observed[i] > 0) {  // a sample where the pdf is zero
      r.statistic = INFINITY;
      return r;
    }
    if (expected[i] < 5 || (pool_e > 0 && pool_e < 5)) {
      pool_o += observed[i];
      pool_e += expected[i];
      continue;
    }
    r.statistic += (observed[i] - expected[i]) * (observed[i] - expected[i]) / expected[i];
    ++bins;
  }
  if (pool_e > 0) {
    r.statistic += (pool_o - pool_e) * (pool_o - pool_e) / pool_e;
    ++bins;
  }
  r.dof = bins - 1;
  r.p_value = gamma_q(r.dof / 2.0, r.statistic / 2.0);
  return r;
}

// Directions binned by (cos theta, phi) over the whole sphere, plus one bin for lost samples.
constexpr int kThetaBins = 50, kPhiBins = 100;

int sphere_bin(const glm::vec3& d) {
  int i = std::clamp(int((d.z + 1) * 0.5f * kThetaBins), 0, kThetaBins - 1);
  float phi = std::atan2(d.y, d.x);
  if (phi < 0) phi += 2 * kPi;
  int j = std::clamp(int(phi / (2 * kPi) * kPhiBins), 0, kPhiBins - 1);
  return i * kPhiBins + j;
}

glm::vec3 sphere_dir(double c, double phi) {
  double s = std::sqrt(std::max(0.0, 1 - c * c));
  return glm::vec3(float(s * std::cos(phi)), float(s * std::sin(phi)), float(c));
}

const double kGaussX[3] = {-0.7745966692414834, 0.0, 0.7745966692414834}, kGaussW[3] = {5.0 / 9, 8.0 / 9, 5.0 / 9};

using Sampler = std::function<bool(Rng&, glm::vec3&)>;
using Pdf = std::function<double(const glm::vec3&)>;

// Composite 6x6 cells of 3x3 Gauss-Legendre per bin, in (cos theta, phi) where d omega = dc dphi.
std::vector<double> sphere_expected(const Pdf& pdf) {
  std::vector<double> e(kThetaBins * kPhiBins + 1, 0.0);
  const int sub = 6;
  const double dc = 2.0 / kThetaBins / sub, dp = 2 * M_PI / kPhiBins / sub;
  double total = 0;
  for (int i = 0; i < kThetaBins; ++i)
    for (int j = 0; j < kPhiBins; ++j) {
      double acc = 0;
      for (int a = 0; a < sub; ++a)
        for (int b = 0; b < sub; ++b) {
          double c0 = -1 + 2.0 * i / kThetaBins + (a + 0.5) * dc, p0 = 2 * M_PI * j / kPhiBins + (b + 0.5) * dp;
          for (int ga = 0; ga < 3; ++ga)
            for (int gb = 0; gb < 3; ++gb)
              acc += kGaussW[ga] * kGaussW[gb] * pdf(sphere_dir(c0 + 0.5 * dc * kGaussX[ga], p0 + 0.5 * dp * kGaussX[gb]));
        }
      e[i * kPhiBins + j] = acc * 0.25 * dc * dp * kSamples;
      total += e[i * kPhiBins + j];
    }
  e.back() = std::max(0.0, kSamples - total);  // lost samples: the mass the pdf does not have
  return e;
}

Chi2 run_sphere_test(const Sampler& sample, const Pdf& pdf, uint64_t seed) {
  std::vector<double> obs(kThetaBins * kPhiBins + 1, 0.0);
  Rng rng(seed, 99);
  for (int n = 0; n < kSamples; ++n) {
    glm::vec3 d;
    if (sample(rng, d)) obs[sphere_bin(d)] += 1;
    else obs.back() += 1;
  }
  Chi2 r = chi2(obs, sphere_expected(pdf));
  return r;
}

glm::vec3 view_at(float theta_deg) {
  float t = theta_deg * kPi / 180;
  return {std::sin(t), 0.0f, std::cos(t)};
}

TEST(Chi2, CosineHemisphere) {
  Chi2 r = run_sphere_test([](Rng& g, glm::vec3& d) { d = sample_cosine_hemisphere(g.uniform(), g.uniform()); return d.z > 0; },
                           [](const glm::vec3& d) { return double(cosine_hemisphere_pdf(d.z)); }, 1);
  std::printf("cosine: chi2 %.1f dof %d p %.4f (threshold %.2e)\n", r.statistic, r.dof, r.p_value, kAlpha);
  EXPECT_GT(r.p_value, kAlpha);
}

TEST(Chi2, GgxCoatVisibleNormals) {
  int k = 0;
  for (float alpha : {0.1f, 0.15f, 0.5f, 1.0f})
    for (float theta : {0.0f, 40.0f, 80.0f}) {
      glm::vec3 v = view_at(theta);
      Chi2 r = run_sphere_test(
          [&](Rng& g, glm::vec3& d) {
            glm::vec3 h = sample_ggx_vndf(v, alpha, g.uniform(), g.uniform());
            d = 2.0f * glm::dot(v, h) * h - v;
            return d.z > 0;
          },
          [&](const glm::vec3& d) { return double(ggx_reflection_pdf(v, d, alpha)); }, 10 + k++);
      std::printf("ggx alpha %.2f view %2.0f deg: chi2 %.1f dof %d p %.4f\n", alpha, theta, r.statistic, r.dof, r.p_value);
      EXPECT_GT(r.p_value, kAlpha) << "alpha " << alpha << " theta " << theta;
    }
}

// The mixture's sampler against its pdf, and the coat lobe alone (as the first hit's extra coat
// samples draw it) against coat_pdf, for views at 20 and 70 degrees, and the coat also at 85
// (the outline, where most coat samples are taken).
TEST(Chi2, TissueBsdfMixtureAndCoatLobe) {
  int k = 0;
  for (bool coat_only : {false, true})
    for (float theta : {20.0f, 70.0f, 85.0f}) {
      if (!coat_only && theta > 80.0f) continue;  // the grazing view: the coat samples' case
      glm::vec3 v = view_at(theta);
      TissueBsdf bsdf(glm::vec3(0.3f, 0.2f, 0.1f), 0.15f, 1.38f, v);
      Chi2 r = run_sphere_test(
          [&](Rng& g, glm::vec3& d) {
            float a = g.uniform(), b = g.uniform();
            if (coat_only) return bsdf.sample_coat(a, b, d);
            BsdfSample s;
            if (!bsdf.sample(a, b, s)) return false;
            d = s.l;
            return true;
          },
          [&](const glm::vec3& d) { return double(coat_only ? bsdf.coat_pdf(d) : bsdf.pdf(d)); }, 40 + k++);
      std::printf("tissue bsdf %s view %2.0f deg: chi2 %.1f dof %d p %.4f\n", coat_only ? "coat lobe" : "mixture", theta,
                  r.statistic, r.dof, r.p_value);
      EXPECT_GT(r.p_value, kAlpha) << (coat_only ? "coat lobe" : "mixture") << " theta " << theta;
    }
}

// The coat lobe's pdf is its share of the mixture's, and eval_pdfs gives what the three separate
// calls give, bit for bit (so --coat-samples 0 renders what the two-technique estimator did).
TEST(TissueBsdf, EvalPdfsEqualsTheSeparateCalls) {
  Rng g(8, 8);
  for (float theta : {0.0f, 20.0f, 70.0f, 89.0f}) {
    TissueBsdf bsdf(glm::vec3(0.3f, 0.2f, 0.1f), 0.15f, 1.38f, view_at(theta));
    const float p = bsdf.coat_probability();
    for (int k = 0; k < 1000; ++k) {
      const glm::vec3 l = glm::normalize(glm::vec3(g.uniform() - 0.5f, g.uniform() - 0.5f, g.uniform() - 0.2f));
      glm::vec3 f;
      float pdf, coat;
      bsdf.eval_pdfs(l, f, pdf, coat);
      ASSERT_EQ(f, bsdf.eval(l));
      ASSERT_EQ(pdf, bsdf.pdf(l));
      ASSERT_EQ(coat, bsdf.coat_pdf(l));
      ASSERT_NEAR(pdf, (1.0f - p) * cosine_hemisphere_pdf(l.z) + p * coat, 1e-5f * pdf);
    }
  }
}

// The test must be able to fail: uniform hemisphere directions that claim the cosine pdf.
TEST(Chi2, RejectsAWrongSampler) {
  Chi2 r = run_sphere_test(
      [](Rng& g, glm::vec3& d) {
        float z = g.uniform(), phi = 2 * kPi * g.uniform(), s = std::sqrt(1 - z * z);
        d = {s * std::cos(phi), s * std::sin(phi), z};
        return z > 0;
      },
      [](const glm::vec3& d) { return double(cosine_hemisphere_pdf(d.z)); }, 3);
  std::printf("wrong sampler: chi2 %.1f dof %d p %.3g\n", r.statistic, r.dof, r.p_value);
  EXPECT_LT(r.p_value, kAlpha);
  // And a subtler one: GGX samples of alpha 0.55 judged against the pdf of alpha 0.5.
  glm::vec3 v = view_at(40);
  Chi2 s = run_sphere_test(
      [&](Rng& g, glm::vec3& d) {
        glm::vec3 h = sample_ggx_vndf(v, 0.55f, g.uniform(), g.uniform());
        d = 2.0f * glm::dot(v, h) * h - v;
        return d.z > 0;
      },
      [&](const glm::vec3& d) { return double(ggx_reflection_pdf(v, d, 0.5f)); }, 4);
  std::printf("ggx with the wrong alpha: chi2 %.1f dof %d p %.3g\n", s.statistic, s.dof, s.p_value);
  EXPECT_LT(s.p_value, kAlpha);
}

// A cube of random colours, 15% of its texels black.
CubeMap random_cube(int n, uint64_t seed) {
  CubeMap cube;
  cube.size = n;
  Rng g(seed, 5);
  for (auto& f : cube.faces) {
    f = Image(n, n, 3);
    for (size_t t = 0; t < f.pixels.size(); t += 3) {
      bool black = g.uniform() < 0.15f;
      for (int c = 0; c < 3; ++c) f.pixels[t + c] = black ? 0.0f : 4.0f * g.uniform() * g.uniform();
    }
  }
  return cube;
}

// Shading normals to condition the environment sampler on: a face centre, a cube corner (where
// normal bins meet), a bin edge and a generic direction.
const glm::vec3 kNormals[] = {{0, 1, 0}, glm::normalize(glm::vec3(1, 1, 1)), glm::normalize(glm::vec3(0.25f, -1, 0.5f)),
                              glm::normalize(glm::vec3(-0.6f, 0.3f, 0.74f))};

// Samples of `sample_normal`'s distribution binned per block of the sampling grid (world directions
// taken back to the map's frame), against `pdf_normal`'s pdf integrated over each block. The pdf
// over the Jacobian (1 + u^2 + v^2)^(3/2) is constant in a block, so 3x3 Gauss-Legendre is exact.
// sub > 1 bins each block into sub x sub parts: the point's placement within its block is tested.
Chi2 run_environment_test(const EnvironmentLight& env, const EnvironmentDesc& desc, const glm::vec3& sample_normal,
                          const glm::vec3& pdf_normal, uint64_t seed, int* edge_round_off, int sub = 1) {
  const int side = env.grid_size() * sub;
  std::vector<double> obs(6 * side * side + 1, 0.0), exp(obs.size(), 0.0);
  Rng g(seed, 1);
  for (int k = 0; k < kSamples; ++k) {
    glm::vec3 d;
    float pdf;
    const uint32_t a = g.next_u32(), b = g.next_u32();
    if (!env.sample(sample_normal, a, b, d, pdf)) {
      obs.back() += 1;
      continue;
    }
    int f;
    float u, v;
    cube_face_uv(environment_lookup_direction(desc, d), f, u, v);
    int x = std::clamp(int((u + 1) * 0.5f * side), 0, side - 1), y = std::clamp(int((v + 1) * 0.5f * side), 0, side - 1);
    // A direction within float round-off of a block edge can project into the neighbour (once in
    // ~1e6 here): where that neighbour has no density it is counted apart, not as a failure.
    auto near_edge = [&](float t) {
      float s = (t + 1) * 0.5f * side;
      return std::abs(s - std::round(s)) < 1e-5f;
    };
    if (sample_normal == pdf_normal && env.pdf(pdf_normal, d) == 0 && (near_edge(u) || near_edge(v))) {
      ++*edge_round_off;
      continue;
    }
    obs[(f * side + y) * side + x] += 1;
  }
  EnvironmentDesc back;
  back.rotation_deg = -desc.rotation_deg;
  double total = 0;
  for (int f = 0; f < 6; ++f)
    for (int y = 0; y < side; ++y)
      for (int x = 0; x < side; ++x) {
        double acc = 0, h = 2.0 / side;
        for (int a = 0; a < 3; ++a)
          for (int b = 0; b < 3; ++b) {
            double u = -1 + (x + 0.5) * h + 0.5 * h * kGaussX[a], v = -1 + (y + 0.5) * h + 0.5 * h * kGaussX[b];
            double r2 = 1 + u * u + v * v;
            glm::vec3 d = environment_lookup_direction(back, glm::normalize(cube_direction(f, float(u), float(v))));
            acc += kGaussW[a] * kGaussW[b] * env.pdf(pdf_normal, d) / (r2 * std::sqrt(r2));
          }
        exp[(f * side + y) * side + x] = acc * 0.25 * h * h * kSamples;
        total += exp[(f * side + y) * side + x];
      }
  exp.back() = std::max(0.0, kSamples - total);
  return chi2(obs, exp);
}

TEST(Chi2, EnvironmentSamplerForAShadingNormal) {
  int k = 0;
  {  // 256 px: blocks of 2 x 2 texels in the sampling grid, cells of 8 x 8 blocks
    EnvironmentDesc desc;
    EnvironmentLight env(random_cube(256, 13), desc);
    ASSERT_EQ(env.grid_size(), 128);
    int edge = 0;
    Chi2 r = run_environment_test(env, desc, kNormals[3], kNormals[3], 59, &edge);
    std::printf("environment 256 px, normal 3: chi2 %.1f dof %d p %.4f (%d on block edges)\n", r.statistic, r.dof, r.p_value, edge);
    EXPECT_GT(r.p_value, kAlpha);
    EXPECT_LE(edge, 10);
  }
  // 32 px: cells of 2 x 2 texels, so both the cell and the texel choice are tested.
  for (float rotation : {0.0f, 30.0f})
    for (const glm::vec3& n : {kNormals[0], kNormals[1], kNormals[2], kNormals[3]}) {
      // The rotated map: two of the normals are enough, but not normal 0, (0, 1, 0), which a
      // rotation about y leaves where it is.
      if (rotation != 0.0f && k % 2 == 0) {
        ++k;
        continue;
      }
      EnvironmentDesc desc;
      desc.rotation_deg = rotation;
      EnvironmentLight env(random_cube(32, 11), desc);
      int edge = 0;
      Chi2 r = run_environment_test(env, desc, n, n, 60 + k++, &edge);
      std::printf("environment, normal (%.2f %.2f %.2f), rotation %.0f: chi2 %.1f dof %d p %.4f (%d on block edges)\n", n.x,
                  n.y, n.z, rotation, r.statistic, r.dof, r.p_value, edge);
      EXPECT_LE(edge, 10);
      EXPECT_GT(r.p_value, kAlpha) << "normal " << n.x << " " << n.y << " " << n.z << " rotation " << rotation;
    }
}

// An equirect map: its tables are built over a cube resampled from it (face width / 4), while
// radiance comes from the equirect itself. Sampling and pdf must still agree.
TEST(Chi2, EnvironmentSamplerOfAnEquirect) {
  EnvironmentDesc desc;
  desc.rotation_deg = 30;
  EnvironmentMap map;
  map.equirect = Image(128, 64, 3);
  Rng g(23, 5);
  for (size_t t = 0; t < map.equirect.pixels.size(); t += 3) {
    bool black = g.uniform() < 0.15f;
    for (int c = 0; c < 3; ++c) map.equirect.pixels[t + c] = black ? 0.0f : 4.0f * g.uniform() * g.uniform();
  }
  EnvironmentLight env(std::move(map), desc);
  ASSERT_EQ(env.cube().size, 32);
  int edge = 0;
  Chi2 r = run_environment_test(env, desc, kNormals[2], kNormals[2], 81, &edge);
  std::printf("environment from a 128 x 64 equirect, normal 2: chi2 %.1f dof %d p %.4f (%d on block edges)\n", r.statistic,
              r.dof, r.p_value, edge);
  EXPECT_GT(r.p_value, kAlpha);
  EXPECT_LE(edge, 10);
}

// Within a block the point is uniform: the cell's and the block's numbers leave remainders that
// place it (a point taken from the raw numbers would crowd into a corner of the block).
TEST(Chi2, EnvironmentSamplerPlacesPointsUniformlyWithinBlocks) {
  EnvironmentDesc desc;
  EnvironmentLight env(random_cube(32, 11), desc);
  int edge = 0;
  Chi2 r = run_environment_test(env, desc, kNormals[3], kNormals[3], 77, &edge, 2);
  std::printf("environment, half-block bins: chi2 %.1f dof %d p %.4f (%d on block edges)\n", r.statistic, r.dof, r.p_value, edge);
  EXPECT_GT(r.p_value, kAlpha);
  EXPECT_LE(edge, 10);
}

// The test must see a pdf taken from the wrong normal bin: samples for one normal judged against
// the pdf of a normal 20 degrees away, in the next bin (the face-centre bin reaches 14 degrees).
TEST(Chi2, EnvironmentRejectsThePdfOfAnotherBin) {
  EnvironmentDesc desc;
  EnvironmentLight env(random_cube(32, 11), desc);
  const float t = 20 * kPi / 180;
  int edge = 0;
  Chi2 r = run_environment_test(env, desc, glm::vec3(0, 1, 0), glm::vec3(std::sin(t), std::cos(t), 0), 71, &edge);
  std::printf("environment, pdf of the neighbouring bin: chi2 %.1f dof %d p %.3g\n", r.statistic, r.dof, r.p_value);
  EXPECT_LT(r.p_value, kAlpha);
}

TEST(EnvironmentPdf, IntegratesToOneOverTheSphereForEachNormal) {
  EnvironmentDesc desc;
  desc.rotation_deg = 30;  // the rotation must not break normalisation
  for (int size : {8, 40}) {  // 40: cells of unequal size (texels 2 and 3 to a cell edge)
    EnvironmentLight env(random_cube(size, 21), desc);
    for (const glm::vec3& n : kNormals) {
      // Midpoint rule in (cos theta, phi), independent of the cube parameterisation.
      const int nc = 1000, np = 2000;
      double sum = 0;
      for (int i = 0; i < nc; ++i)
        for (int j = 0; j < np; ++j) sum += env.pdf(n, sphere_dir(-1 + 2.0 * (i + 0.5) / nc, 2 * M_PI * (j + 0.5) / np));
      double integral = sum * (2.0 / nc) * (2 * M_PI / np);
      std::printf("cube %d, normal (%.2f %.2f %.2f): integral of the environment pdf %.5f\n", size, n.x, n.y, n.z, integral);
      EXPECT_NEAR(integral, 1.0, 2e-3) << "cube " << size << " normal " << n.x << " " << n.y << " " << n.z;
      // Samples report the pdf of their direction for that normal.
      Rng g(3, 3);
      for (int k = 0; k < 1000; ++k) {
        glm::vec3 d;
        float pdf;
        ASSERT_TRUE(env.sample(n, g.next_u32(), g.next_u32(), d, pdf));
        // The same formula; only the direction's float round trip through the cube differs.
        EXPECT_NEAR(pdf, env.pdf(n, d), 1e-5f * pdf);
        EXPECT_GT(pdf, 0.0f);
      }
    }
  }
}

// The sampler follows the clamped cosine: for random normals nearly every sample lands above the
// horizon (the luminance-only sampler put about half below it for any normal), and the pdf is
// non-zero for every lit direction within 60 degrees of the normal (bins and cells span less than
// 30 degrees together, so their centres' cosine is positive there).
TEST(EnvironmentPdf, FollowsTheHemisphereOfEveryNormal) {
  EnvironmentDesc desc;
  desc.rotation_deg = 50;
  EnvironmentLight env(random_cube(32, 41), desc);
  Rng g(8, 8);
  int checked = 0, above = 0, drawn = 0;
  for (int k = 0; k < 200000; ++k) {
    glm::vec3 n = sphere_dir(2 * g.uniform() - 1, 2 * M_PI * g.uniform());
    glm::vec3 w = sphere_dir(2 * g.uniform() - 1, 2 * M_PI * g.uniform());
    glm::vec3 d;
    float pdf;
    if (env.sample(n, g.next_u32(), g.next_u32(), d, pdf)) {
      ++drawn;
      above += glm::dot(n, d) > 0.0f;
    }
    if (glm::dot(n, w) < 0.5f) continue;
    int f;
    float u, v;
    cube_face_uv(environment_lookup_direction(desc, w), f, u, v);
    int x = std::clamp(int((u + 1) * 16), 0, 31), y = std::clamp(int((v + 1) * 16), 0, 31);
    if (!(luminance(env.cube().texel(f, x, y)) > 0.0f)) continue;
    ++checked;
    ASSERT_GT(env.pdf(n, w), 0.0f) << "normal " << n.x << " " << n.y << " " << n.z << ", direction " << w.x << " " << w.y << " " << w.z;
  }
  std::printf("%d lit directions checked; %.1f%% of the samples above the horizon\n", checked, 100.0 * above / drawn);
  EXPECT_GT(checked, 20000);
  EXPECT_GT(double(above) / drawn, 0.9);
}

// Over every direction, for a normal and a view: the two strategies' weights sum to 1 with either
// heuristic, also where the environment's pdf for that normal is zero (below the bin's reach) and
// BSDF sampling is alone.
TEST(Mis, HeuristicWeightsSumToOne) {
  EnvironmentLight env(random_cube(8, 31), EnvironmentDesc{});
  glm::vec3 v = view_at(35);
  TissueBsdf bsdf(glm::vec3(0.6f, 0.3f, 0.2f), 0.15f, 1.38f, v);
  for (MisHeuristic h : {MisHeuristic::kBalance, MisHeuristic::kPower}) {
    Rng g(4, 4);
    int env_zero = 0;
    for (const glm::vec3& n : kNormals) {
      const Frame frame(n);
      for (int k = 0; k < 10000; ++k) {
        glm::vec3 local = glm::normalize(glm::vec3(g.uniform() - 0.5f, g.uniform() - 0.5f, g.uniform()));
        float pe = env.pdf(n, frame.to_world(local)), pb = bsdf.pdf(local);
        if (pe == 0 && pb == 0) continue;
        env_zero += pe == 0;
        ASSERT_NEAR(mis_weight(h, pe, pb) + mis_weight(h, pb, pe), 1.0f, 1e-6f) << int(h);
      }
    }
    EXPECT_GT(env_zero, 0);  // the case where BSDF sampling alone covers a direction did occur
    EXPECT_EQ(mis_weight(h, 0.0f, 2.0f), 0.0f);
    EXPECT_EQ(mis_weight(h, 2.0f, 0.0f), 1.0f);
  }
  // The two differ where it matters: equal pdfs share evenly, a 3:1 ratio does not. And the names
  // map to them (a swapped dispatch or parse would pass the sums above).
  EXPECT_FLOAT_EQ(mis_weight(parse_mis("balance"), 3.0f, 1.0f), 0.75f);
  EXPECT_FLOAT_EQ(mis_weight(parse_mis("power"), 3.0f, 1.0f), 0.9f);
  EXPECT_FLOAT_EQ(mis_weight(MisHeuristic::kBalance, 1.0f, 1.0f), 0.5f);
  EXPECT_EQ(parse_mis(to_string(MisHeuristic::kPower)), MisHeuristic::kPower);
  EXPECT_EQ(parse_mis(to_string(MisHeuristic::kBalance)), MisHeuristic::kBalance);
}

// The first hit's three techniques (environment, BSDF, n coat samples): their weights sum to 1 for
// every direction, and with no coat samples the weights are the two-technique ones bit for bit
// (so renders with --coat-samples 0 are those of the earlier estimator).
TEST(Mis, ThreeTechniqueWeightsSumToOne) {
  EnvironmentLight env(random_cube(8, 31), EnvironmentDesc{});
  Rng g(6, 6);
  for (MisHeuristic h : {MisHeuristic::kBalance, MisHeuristic::kPower})
    for (float theta : {10.0f, 60.0f, 85.0f}) {
      TissueBsdf bsdf(glm::vec3(0.6f, 0.3f, 0.2f), 0.15f, 1.38f, view_at(theta));
      const glm::vec3 n(0.0f, 0.0f, 1.0f);
      for (int k = 0; k < 5000; ++k) {
        glm::vec3 l = glm::normalize(glm::vec3(g.uniform() - 0.5f, g.uniform() - 0.5f, g.uniform()));
        const float pe = env.pdf(n, l), pb = bsdf.pdf(l), pc = 8.0f * bsdf.coat_pdf(l);
        if (pe == 0 && pb == 0 && pc == 0) continue;
        ASSERT_NEAR(mis_weight(h, pe, pb, pc) + mis_weight(h, pb, pe, pc) + mis_weight(h, pc, pe, pb), 1.0f, 1e-5f)
            << int(h) << " " << theta;
        ASSERT_EQ(mis_weight(h, pe, pb, 0.0f), mis_weight(h, pe, pb));
        ASSERT_EQ(mis_weight(h, pb, pe, 0.0f), mis_weight(h, pb, pe));
      }
    }
  EXPECT_FLOAT_EQ(mis_weight(MisHeuristic::kBalance, 2.0f, 1.0f, 1.0f), 0.5f);
  EXPECT_FLOAT_EQ(mis_weight(MisHeuristic::kPower, 2.0f, 1.0f, 1.0f), 4.0f / 6.0f);
}

}  // namespace
}  // namespace envmap
