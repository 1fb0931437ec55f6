// The wet-tissue material: bounded energy, reciprocity, limits with known answers.
#include <gtest/gtest.h>

#include <cmath>

#include <glm/trigonometric.hpp>

#include "brdf.h"
#include "bsdf.h"
#include "color.h"
#include "sampling.h"

namespace envmap {
namespace {

glm::vec3 dir_at(float theta_deg, float phi_deg = 0.0f) {
  float t = glm::radians(theta_deg), p = glm::radians(phi_deg);
  return {std::sin(t) * std::cos(p), std::sin(t) * std::sin(p), std::cos(t)};
}

// Directional albedo of a white base under the coat, by importance sampling: it must stay below 1
// for every roughness and view (energy is bounded), with a 4-sigma margin for the estimate.
// (Albedo 1 makes all channels equal: the estimate uses the red one.)
TEST(TissueBsdf, WhiteBaseReflectsAtMostAllEnergy) {
  for (float alpha : {0.001f, 0.05f, 0.15f, 0.5f, 1.0f})
    for (float theta : {0.0f, 30.0f, 60.0f, 85.0f, 89.0f}) {
      glm::vec3 v = dir_at(theta);
      TissueBsdf bsdf(glm::vec3(1.0f), alpha, 1.38f, v);
      Rng rng(uint64_t(alpha * 1000 + theta), 1);
      const int n = 100000;
      double sum = 0, sum2 = 0;
      for (int i = 0; i < n; ++i) {
        BsdfSample s;
        float a = rng.uniform(), b = rng.uniform();
        double w = bsdf.sample(a, b, s) ? s.weight.x : 0.0;
        sum += w;
        sum2 += w * w;
      }
      double mean = sum / n, se = std::sqrt(std::max(0.0, sum2 / n - mean * mean) / n);
      EXPECT_LT(mean + 4 * se, 1.0) << "alpha " << alpha << " view " << theta;
      // The base alone returns (1 - F(n.v)) T, T the coat's hemispherical transmission; the
      // single-scattering coat adds to that (and loses energy at grazing, rough views).
      double base = (1.0 - fresnel_dielectric(v.z, 1.38f)) * coat_diffuse_transmission(1.38f);
      EXPECT_GT(mean + 4 * se, base) << "alpha " << alpha << " view " << theta;
    }
}

TEST(TissueBsdf, IsReciprocal) {
  const glm::vec3 albedo(0.7f, 0.4f, 0.3f);
  for (float a : {5.0f, 30.0f, 70.0f})
    for (float b : {10.0f, 45.0f, 80.0f}) {
      glm::vec3 v = dir_at(a, 20.0f), l = dir_at(b, 170.0f);
      glm::vec3 f1 = TissueBsdf(albedo, 0.2f, 1.38f, v).eval(l), f2 = TissueBsdf(albedo, 0.2f, 1.38f, l).eval(v);
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(f1[c], f2[c], 1e-5f * std::max(1.0f, f1[c]));
    }
}

TEST(TissueBsdf, IndexOneIsLambertian) {
  TissueBsdf bsdf(glm::vec3(0.5f, 0.25f, 1.0f), 0.15f, 1.0f, dir_at(30));
  glm::vec3 f = bsdf.eval(dir_at(60, 90));
  EXPECT_NEAR(f.x, 0.5f / kPi, 1e-6f);
  EXPECT_NEAR(f.z, 1.0f / kPi, 1e-6f);
  EXPECT_EQ(bsdf.coat_probability(), 0.0f);
  EXPECT_EQ(bsdf.eval(dir_at(100)), glm::vec3(0.0f));  // below the surface
}

// The view-bound BSDF keeps v's factors from its constructor: its eval and pdf must equal, bit for
// bit, core/brdf.h's formulas (which the realtime shaders follow) and ggx_reflection_pdf worked out
// whole at every call, for views and lights all over the hemisphere, roughnesses and albedos.
TEST(TissueBsdf, ViewBoundTermsEqualTheWholeFormulas) {
  Rng rng(17, 3);
  int lit = 0;
  for (int i = 0; i < 20000; ++i) {
    const glm::vec3 v = dir_at(89.9f * rng.uniform(), 360.0f * rng.uniform());
    const glm::vec3 l = dir_at(95.0f * rng.uniform(), 360.0f * rng.uniform());  // a few below
    const glm::vec3 albedo(rng.uniform(), rng.uniform(), rng.uniform());
    const float alpha = roughness_to_alpha(rng.uniform()), eta = 1.0f + rng.uniform();
    const TissueBsdf bsdf(albedo, alpha, eta, v);
    const glm::vec3 h = glm::normalize(v + l);
    const glm::vec3 f = glm::vec3(coat_specular(l.z, v.z, h.z, glm::dot(v, h), alpha, eta)) +
                        base_diffuse_weight(l.z, v.z, eta) * albedo;
    ASSERT_EQ(bsdf.eval(l), f) << i;
    const float fv = fresnel_dielectric(v.z, eta);
    const float base = (1.0f - fv) * coat_diffuse_transmission(eta) * luminance(albedo);
    const float p = fv <= 0.0f ? 0.0f : base <= 0.0f ? 1.0f : fv / (fv + base);
    ASSERT_EQ(bsdf.coat_probability(), p) << i;
    const float pdf = l.z <= 0.0f ? 0.0f : (1.0f - p) * cosine_hemisphere_pdf(l.z) + p * ggx_reflection_pdf(v, l, alpha);
    ASSERT_EQ(bsdf.pdf(l), pdf) << i;
    lit += l.z > 0.0f;
  }
  EXPECT_GT(lit, 18000);
  // Views at and below the horizon: nothing is reflected or sampled.
  for (float vz : {0.0f, -1e-20f, -0.3f}) {
    const glm::vec3 v = glm::normalize(glm::vec3(0.5f, 0.2f, vz));
    const TissueBsdf bsdf(glm::vec3(0.5f), 0.15f, 1.38f, v);
    BsdfSample s;
    EXPECT_EQ(bsdf.eval(dir_at(30)), glm::vec3(0.0f));
    EXPECT_EQ(bsdf.pdf(dir_at(30)), 0.0f);
    EXPECT_FALSE(bsdf.sample(0.3, 0.6f, s));
    EXPECT_FALSE(bsdf.sample_cosine(0.3f, 0.6f, s));
    EXPECT_EQ(bsdf.coat_probability(), 0.0f);
  }
}

TEST(Brdf, FresnelAndPhongTranslation) {
  float f0 = (0.38f / 2.38f) * (0.38f / 2.38f);
  EXPECT_NEAR(fresnel_dielectric(1.0f, 1.38f), f0, 1e-6f);
  EXPECT_NEAR(fresnel_dielectric(0.0f, 1.38f), 1.0f, 1e-6f);
  EXPECT_NEAR(phong_exponent_to_alpha(80.0f), 0.156f, 1e-3f);
  // Transmission into the diffuse base: 1 - hemispherical Fresnel average (about 0.93 at 1.38).
  float t = coat_diffuse_transmission(1.38f);
  EXPECT_GT(t, 0.9f);
  EXPECT_LT(t, 1.0f - f0);
}

}  // namespace
}  // namespace envmap
