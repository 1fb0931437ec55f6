#pragma once
// The wet-tissue BSDF of core/brdf.h in a local shading frame (z = normal): evaluation, pdf and
// importance sampling. The coat is sampled with GGX visible normals, the base with a cosine lobe;
// one of the two is chosen with a probability that follows their expected reflectance.
#include <glm/vec3.hpp>

#include "brdf.h"

namespace envmap {

struct BsdfSample {
  glm::vec3 l{0.0f};       // sampled direction, local frame
  glm::vec3 weight{0.0f};  // f cos / pdf
  float pdf = 0.0f;        // solid angle, of the whole mixture
};

// Bound to one view v (local frame), as at a path vertex: the terms that depend on v alone (its
// Fresnel factor, Smith Lambda and lobe probability) are worked out once, not at every eval and pdf.
class TissueBsdf {
 public:
  TissueBsdf(const glm::vec3& albedo, float alpha, float eta, const glm::vec3& v);

  glm::vec3 eval(const glm::vec3& l) const;  // f(v, l), without the cosine
  float pdf(const glm::vec3& l) const;
  // False when the sample is lost (below the surface); its contribution is then zero.
  // u1 picks the lobe and is reused, stretched, for the lobe's direction (a double, so that a
  // 32-bit number keeps its precision through the stretch).
  bool sample(double u1, float u2, BsdfSample& s) const;
  // The cosine lobe alone (pdf cos / pi) for the whole BSDF, coat included: unbiased, but blind to
  // the coat's highlight. A baseline, not what renders use.
  bool sample_cosine(float u1, float u2, BsdfSample& s) const;
  // The coat lobe alone (GGX visible normals): a direction drawn with density coat_pdf. False when
  // lost below the surface, or when the view sees no coat.
  bool sample_coat(float u1, float u2, glm::vec3& l) const;
  float coat_pdf(const glm::vec3& l) const;  // the coat lobe's own solid-angle pdf (0 below the horizon)
  // eval, pdf and coat_pdf of one direction in one call (the half vector's sum and the Fresnel
  // and masking terms once), each bit for bit what the separate call gives.
  void eval_pdfs(const glm::vec3& l, glm::vec3& f, float& pdf, float& coat_pdf) const;

  // Probability of sampling the coat lobe (the rest goes to the cosine lobe); 0 for a view at or
  // below the horizon, which samples nothing.
  float coat_probability() const { return p_coat_; }

 private:
  glm::vec3 albedo_, v_;
  float alpha_, eta_;
  float lambda_v_ = 0.0f;       // Smith Lambda of v
  float g1_v_ = 0.0f;           // G1(v) = 1 / (1 + Lambda(v))
  float base_v_ = 0.0f;         // 1 - F(n.v): the base's share of the coat's transmission towards v
  float p_coat_ = 0.0f;
  GgxVisibleNormals vndf_;      // the coat's sampler for v
  // The pieces eval, pdf, coat_pdf and eval_pdfs share, so that each gives the same bits.
  glm::vec3 eval_half(const glm::vec3& l, const glm::vec3& h) const;
  float coat_pdf_of_sum(const glm::vec3& sum) const;
  float mixture_pdf(float cos_l, float coat) const;
};

}  // namespace envmap
