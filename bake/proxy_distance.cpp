#include "proxy_distance.h"

#include <algorithm>
#include <cmath>

#include <glm/geometric.hpp>

#include "error.h"

namespace envmap {
namespace {

// The texel a map direction falls in.
int texel_index(const glm::vec3& map_dir, int n) {
  int face;
  float u, v;
  cube_face_uv(map_dir, face, u, v);
  const int x = std::clamp(int((u + 1.0f) * 0.5f * n), 0, n - 1), y = std::clamp(int((v + 1.0f) * 0.5f * n), 0, n - 1);
  return (face * n + y) * n + x;
}

glm::vec3 texel_direction(int index, int n) { return cube_texel_direction(index / (n * n), index % n, (index / n) % n, n); }

// Texels without a distance take their nearest (largest cosine) seen texel's: the unseen sphere
// continues the nearest wall the footage saw rather than jumping to some mean radius.
void fill_unseen(std::vector<float>& d, int n) {
  std::vector<int> seen;
  for (int i = 0; i < int(d.size()); ++i)
    if (d[i] > 0.0f) seen.push_back(i);
  std::vector<glm::vec3> seen_dir(seen.size());
  for (size_t k = 0; k < seen.size(); ++k) seen_dir[k] = texel_direction(seen[k], n);
  for (int i = 0; i < int(d.size()); ++i) {
    if (d[i] > 0.0f) continue;
    const glm::vec3 w = texel_direction(i, n);
    float best = -2.0f, value = 0.0f;
    for (size_t k = 0; k < seen.size(); ++k) {
      const float c = glm::dot(w, seen_dir[k]);
      if (c > best) {
        best = c;
        value = d[seen[k]];
      }
    }
    d[i] = value;
  }
}

}  // namespace

CubeMap distance_cube(const std::vector<glm::vec3>& seen, const glm::vec3& capture, const glm::mat3& world_to_map, int size) {
  if (seen.empty()) throw Error("proxy distance", "no seen point to place the proxy by");
  const int n = size;
  std::vector<std::vector<float>> bins(size_t(6) * n * n);
  size_t binned = 0;
  for (const glm::vec3& x : seen) {
    const glm::vec3 q = x - capture;
    const float len = glm::length(q);
    if (!(len > 0.0f) || !std::isfinite(len)) continue;
    bins[texel_index(world_to_map * (q / len), n)].push_back(len);
    ++binned;
  }
  if (binned == 0) throw Error("proxy distance", "no seen point lies at a finite distance from the capture point");
  // The median: robust where a texel straddles a depth edge (an organ in front of the wall).
  std::vector<float> d(bins.size(), 0.0f);
  for (size_t i = 0; i < bins.size(); ++i) {
    auto& b = bins[i];
    if (b.empty()) continue;
    std::nth_element(b.begin(), b.begin() + b.size() / 2, b.end());
    d[i] = b[b.size() / 2];
  }
  fill_unseen(d, n);
  CubeMap cube;
  cube.size = n;
  for (int f = 0; f < 6; ++f) {
    cube.faces[f] = Image(n, n, 3);
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) cube.faces[f].set_rgb(x, y, glm::vec3(d[(f * n + y) * n + x]));
  }
  return cube;
}

}  // namespace envmap
