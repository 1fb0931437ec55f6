#include "bsdf.h"

#include <algorithm>
#include <cmath>

#include <glm/geometric.hpp>

#include "brdf.h"
#include "color.h"
#include "sampling.h"

namespace envmap {

TissueBsdf::TissueBsdf(const glm::vec3& albedo, float alpha, float eta)
    : albedo_(albedo), alpha_(alpha), eta_(eta) {
  // One IOR per scene: the 256-step quadrature is cached instead of repeated at every hit.
  static thread_local float cached_eta = -1.0f, cached_t = 0.0f;
  if (eta != cached_eta) {
    cached_eta = eta;
    cached_t = coat_diffuse_transmission(eta);
  }
  transmission_ = cached_t;
}

float TissueBsdf::coat_probability(const glm::vec3& v) const {
  float f = fresnel_dielectric(v.z, eta_);
  float coat = f, base = (1.0f - f) * transmission_ * std::max(luminance(albedo_), 0.0f);
  if (coat <= 0.0f) return 0.0f;
  if (base <= 0.0f) return 1.0f;
  return coat / (coat + base);
}

glm::vec3 TissueBsdf::eval(const glm::vec3& v, const glm::vec3& l) const {
  if (v.z <= 0.0f || l.z <= 0.0f) return glm::vec3(0.0f);
  glm::vec3 h = glm::normalize(v + l);
  float spec = coat_specular(l.z, v.z, h.z, glm::dot(v, h), alpha_, eta_);
  return glm::vec3(spec) + base_diffuse_weight(l.z, v.z, eta_) * albedo_;
}

float TissueBsdf::pdf(const glm::vec3& v, const glm::vec3& l) const {
  if (v.z <= 0.0f || l.z <= 0.0f) return 0.0f;
  float p = coat_probability(v);
  float pdf = (1.0f - p) * cosine_hemisphere_pdf(l.z);
  if (p > 0.0f) pdf += p * ggx_reflection_pdf(v, l, alpha_);
  return pdf;
}

bool TissueBsdf::sample(const glm::vec3& v, double u1, float u2, BsdfSample& s) const {
  if (v.z <= 0.0f) return false;
  const float p = coat_probability(v);
  // The lobe from u1, which is then stretched back over [0, 1) for the lobe's own sampling: one 2D
  // point per sample keeps the stratification of a scrambled Sobol pair within each lobe.
  if (u1 < p) {
    glm::vec3 h = sample_ggx_vndf(v, alpha_, std::min(float(u1 / p), kOneMinusEpsilon), u2);
    s.l = 2.0f * glm::dot(v, h) * h - v;
  } else {
    s.l = sample_cosine_hemisphere(std::min(float((u1 - p) / (1.0 - p)), kOneMinusEpsilon), u2);
  }
  if (s.l.z <= 0.0f) return false;
  s.pdf = pdf(v, s.l);
  if (!(s.pdf > 0.0f)) return false;
  s.weight = eval(v, s.l) * (s.l.z / s.pdf);
  return true;
}

bool TissueBsdf::sample_cosine(const glm::vec3& v, float u1, float u2, BsdfSample& s) const {
  if (v.z <= 0.0f) return false;
  s.l = sample_cosine_hemisphere(u1, u2);
  s.pdf = cosine_hemisphere_pdf(s.l.z);
  if (!(s.pdf > 0.0f)) return false;
  s.weight = eval(v, s.l) * (s.l.z / s.pdf);
  return true;
}

}  // namespace envmap
