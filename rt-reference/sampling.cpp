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
  // The index is monotone in u, so every u in bucket k = floor(u m) lands in [guide_[k], guide_[k + 1]].
  if (weights.empty()) return;
  const size_t m = std::min<size_t>(weights.size(), size_t(1) << 24);
  guide_.resize(m + 1);
  for (size_t k = 0; k <= m; ++k) guide_[k] = uint32_t(search(double(k) / double(m), 0, size() - 1));
}

size_t Distribution::search(double u, size_t lo, size_t hi) const {
  // First entry whose CDF upper edge exceeds u: zero-weight entries have an empty interval.
  auto it = std::upper_bound(cdf_.begin() + 1 + lo, cdf_.begin() + 2 + hi, u);
  size_t i = size_t(it - cdf_.begin()) - 1;
  return std::min(i, size() - 1);
}

size_t Distribution::sample(uint32_t bits, double& remainder) const {
  // u = bits / 2^32 is exact in double and k = floor(u m) is exact in integers, so k / m <= u; the
  // constructor's rounded k / m is <= u too (the nearest double to k / m is not above a double >= it).
  const size_t m = guide_.size() - 1;
  const double u = double(bits) * 0x1p-32;
  const size_t k = size_t((uint64_t(bits) * m) >> 32);  // < m, as bits < 2^32
  const size_t i = search(u, guide_[k], guide_[k + 1]);
  remainder = std::min(std::max((u - cdf_[i]) / (cdf_[i + 1] - cdf_[i]), 0.0), 0x1.fffffffffffffp-1);
  return i;
}

}  // namespace envmap
