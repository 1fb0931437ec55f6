#include "bsdf.h"

#include <algorithm>
#include <cmath>

#include <glm/geometric.hpp>

#include "brdf.h"
#include "color.h"
#include "sampling.h"

namespace envmap {

TissueBsdf::TissueBsdf(const glm::vec3& albedo, float alpha, float eta, const glm::vec3& v)
    : albedo_(albedo), v_(v), alpha_(alpha), eta_(eta) {
  // One IOR per scene: the 256-step quadrature is cached instead of repeated at every hit.
  static thread_local float cached_eta = -1.0f, cached_t = 0.0f;
  if (eta != cached_eta) {
    cached_eta = eta;
    cached_t = coat_diffuse_transmission(eta);
  }
  if (v.z <= 0.0f) return;  // every eval, pdf and sample is then zero or lost
  vndf_ = GgxVisibleNormals(v, alpha);
  lambda_v_ = ggx_lambda(v.z, alpha);
  g1_v_ = 1.0f / (1.0f + lambda_v_);
  const float f = fresnel_dielectric(v.z, eta);
  base_v_ = 1.0f - f;
  // The lobes in proportion to their expected reflectance: the coat's Fresnel, the base's albedo
  // through the coat.
  const float base = (1.0f - f) * cached_t * std::max(luminance(albedo), 0.0f);
  p_coat_ = f <= 0.0f ? 0.0f : base <= 0.0f ? 1.0f : f / (f + base);
}

// core/brdf.h's coat_specular and base_diffuse_weight, with v's factors from the constructor (the
// same operations in the same order, so the values are bit for bit those of brdf.h); h is
// normalize(v + l).
glm::vec3 TissueBsdf::eval_half(const glm::vec3& l, const glm::vec3& h) const {
  const glm::vec3& v = v_;
  float g2 = 1.0f / (1.0f + ggx_lambda(l.z, alpha_) + lambda_v_);
  float spec = ggx_d(h.z, alpha_) * g2 * fresnel_dielectric(glm::dot(v, h), eta_) / (4.0f * l.z * v.z);
  float diffuse = (1.0f - fresnel_dielectric(l.z, eta_)) * base_v_ / kPi;
  return glm::vec3(spec) + diffuse * albedo_;
}

// ggx_reflection_pdf with G1(v) from the constructor, from the unnormalised v + l.
float TissueBsdf::coat_pdf_of_sum(const glm::vec3& sum) const {
  float len = glm::length(sum);
  return len > 0.0f ? g1_v_ * ggx_d(sum.z / len, alpha_) / (4.0f * v_.z) : 0.0f;
}

float TissueBsdf::mixture_pdf(float cos_l, float coat) const {
  const float p = p_coat_;
  float pdf = (1.0f - p) * cosine_hemisphere_pdf(cos_l);
  if (p > 0.0f) pdf += p * coat;
  return pdf;
}

glm::vec3 TissueBsdf::eval(const glm::vec3& l) const {
  if (v_.z <= 0.0f || l.z <= 0.0f) return glm::vec3(0.0f);
  return eval_half(l, glm::normalize(v_ + l));
}

float TissueBsdf::pdf(const glm::vec3& l) const {
  if (v_.z <= 0.0f || l.z <= 0.0f) return 0.0f;
  return mixture_pdf(l.z, p_coat_ > 0.0f ? coat_pdf_of_sum(v_ + l) : 0.0f);
}

float TissueBsdf::coat_pdf(const glm::vec3& l) const {
  if (v_.z <= 0.0f || l.z <= 0.0f) return 0.0f;
  return coat_pdf_of_sum(v_ + l);
}

bool TissueBsdf::sample_coat(float u1, float u2, glm::vec3& l) const {
  if (v_.z <= 0.0f || !(p_coat_ > 0.0f)) return false;
  glm::vec3 h = vndf_.sample(u1, u2);
  l = 2.0f * glm::dot(v_, h) * h - v_;
  return l.z > 0.0f;
}

void TissueBsdf::eval_pdfs(const glm::vec3& l, glm::vec3& f, float& pdf, float& coat) const {
  if (v_.z <= 0.0f || l.z <= 0.0f) {
    f = glm::vec3(0.0f);
    pdf = coat = 0.0f;
    return;
  }
  const glm::vec3 sum = v_ + l;
  f = eval_half(l, glm::normalize(sum));
  coat = coat_pdf_of_sum(sum);
  pdf = mixture_pdf(l.z, coat);
}

bool TissueBsdf::sample(double u1, float u2, BsdfSample& s) const {
  const glm::vec3& v = v_;
  if (v.z <= 0.0f) return false;
  const float p = p_coat_;
  // The lobe from u1, which is then stretched back over [0, 1) for the lobe's own sampling: one 2D
  // point per sample keeps the stratification of a scrambled Sobol pair within each lobe.
  if (u1 < p) {
    glm::vec3 h = vndf_.sample(std::min(float(u1 / p), kOneMinusEpsilon), u2);
    s.l = 2.0f * glm::dot(v, h) * h - v;
  } else {
    s.l = sample_cosine_hemisphere(std::min(float((u1 - p) / (1.0 - p)), kOneMinusEpsilon), u2);
  }
  if (s.l.z <= 0.0f) return false;
  s.pdf = pdf(s.l);
  if (!(s.pdf > 0.0f)) return false;
  s.weight = eval(s.l) * (s.l.z / s.pdf);
  return true;
}

bool TissueBsdf::sample_cosine(float u1, float u2, BsdfSample& s) const {
  if (v_.z <= 0.0f) return false;
  s.l = sample_cosine_hemisphere(u1, u2);
  s.pdf = cosine_hemisphere_pdf(s.l.z);
  if (!(s.pdf > 0.0f)) return false;
  s.weight = eval(s.l) * (s.l.z / s.pdf);
  return true;
}

}  // namespace envmap
