#include "sampling.h"

#include <algorithm>

namespace envmap {

glm::vec3 sample_ggx_visible_normal(const glm::vec3& v, float alpha, float u1, float u2) {
  // Stretch the view to the hemisphere configuration, sample the projected disk, unstretch.
  glm::vec3 vh = glm::normalize(glm::vec3(alpha * v.x, alpha * v.y, v.z));
  float lensq = vh.x * vh.x + vh.y * vh.y;
  glm::vec3 t1 = lensq > 0.0f ? glm::vec3(-vh.y, vh.x, 0.0f) / std::sqrt(lensq) : glm::vec3(1.0f, 0.0f, 0.0f);
  glm::vec3 t2 = glm::cross(vh, t1);
  float r = std::sqrt(u1), phi = 2.0f * kPi * u2;
  float p1 = r * std::cos(phi), p2 = r * std::sin(phi);
  float s = 0.5f * (1.0f + vh.z);
  p2 = (1.0f - s) * std::sqrt(std::max(0.0f, 1.0f - p1 * p1)) + s * p2;
  glm::vec3 nh = p1 * t1 + p2 * t2 + std::sqrt(std::max(0.0f, 1.0f - p1 * p1 - p2 * p2)) * vh;
  return glm::normalize(glm::vec3(alpha * nh.x, alpha * nh.y, std::max(1e-7f, nh.z)));
}

float ggx_reflection_pdf(const glm::vec3& v, const glm::vec3& l, float alpha) {
  if (v.z <= 0.0f || l.z <= 0.0f) return 0.0f;
  glm::vec3 h = v + l;
  float len = glm::length(h);
  if (!(len > 0.0f)) return 0.0f;
  h /= len;
  // D_v(h) / (4 v.h) with D_v = G1(v) (v.h) D(h) / v.z.
  return ggx_g1(v.z, alpha) * ggx_d(h.z, alpha) / (4.0f * v.z);
}

Distribution::Distribution(const std::vector<double>& weights) {
  cdf_.assign(weights.size() + 1, 0.0);
  double sum = 0.0;
  for (size_t i = 0; i < weights.size(); ++i) {
    sum += std::max(0.0, weights[i]);
    cdf_[i + 1] = sum;
  }
  total_ = sum;
  if (sum > 0.0)
    for (double& c : cdf_) c /= sum;
  cdf_.back() = 1.0;
}

size_t Distribution::sample(float u) const {
  // First entry whose CDF upper edge exceeds u: zero-weight entries have an empty interval.
  auto it = std::upper_bound(cdf_.begin() + 1, cdf_.end(), double(u));
  size_t i = size_t(it - cdf_.begin()) - 1;
  return std::min(i, size() - 1);
}

}  // namespace envmap
