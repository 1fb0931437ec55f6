#include "sampling.h"

#include <algorithm>

namespace envmap {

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
