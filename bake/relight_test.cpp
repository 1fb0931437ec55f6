// bake/relight: the texel gain on a distance-cube proxy against the same surface as a sphere.
#include "relight.h"

#include <cmath>
#include <cstdio>
#include <filesystem>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include "cubemap.h"
#include "environment.h"
#include "scene.h"

namespace envmap {
namespace {

// A sphere proxy about a point off the capture point, and the distance cube of that same sphere
// seen from the capture point: relighting must place each texel at the same point with the same
// normal (the distance path takes its normal from neighbouring surface points), so the two relit
// cubes agree to the finite differences' error.
TEST(Relight, DistanceCubeOfASphereRelightsAsTheSphere) {
  const std::filesystem::path base = std::filesystem::path(ENVMAP_SOURCE_DIR) / "scenes/liver/scene.json";
  if (!std::filesystem::exists(base)) GTEST_SKIP() << "scenes/liver/scene.json not generated yet";
  Scene s = load_scene(base);
  EnvironmentDesc& e = s.environment;
  e.proxy_center = glm::vec3(0.0f, -0.01f, 0.0f);
  e.proxy_radius = 0.12f;
  e.proxy_capture = s.camera.position * 0.3f;  // inside the sphere, off its centre
  const int n = 64;
  auto sphere_distance = [&](const glm::vec3& w) {
    const glm::vec3 o = e.proxy_capture - e.proxy_center;
    const float b = glm::dot(o, w), c = glm::dot(o, o) - e.proxy_radius * e.proxy_radius;
    return -b + std::sqrt(b * b - c);
  };
  auto d = std::make_shared<CubeMap>(cubemap_from_directions(n, [&](const glm::vec3& w) { return glm::vec3(sphere_distance(w)); }));
  const CubeMap white = constant_cubemap(glm::vec3(1.0f), 32);
  const CubeMap as_sphere = relight_for_scene(white, s);
  Scene with_distance = s;
  with_distance.environment.proxy_distance_map = d;
  with_distance.environment.proxy_radius = 0.5f;  // now only the bound
  const CubeMap as_distance = relight_for_scene(white, with_distance);
  // Texels on a face's border apart: there the distance cube's own lookups (core CubeMap::sample,
  // bilinear within one face, clamped at its edge) flatten the surface across the seam, and the
  // normal's finite differences see it. Measured: interior 0.02% of the peak, border 4.4%.
  double worst = 0.0, worst_border = 0.0, peak = 0.0;
  for (int f = 0; f < 6; ++f)
    for (int y = 0; y < 32; ++y)
      for (int x = 0; x < 32; ++x) {
        const double a = as_sphere.faces[f].rgb(x, y).x, b = as_distance.faces[f].rgb(x, y).x;
        const bool border = x == 0 || y == 0 || x == 31 || y == 31;
        (border ? worst_border : worst) = std::max(border ? worst_border : worst, std::abs(a - b));
        peak = std::max(peak, a);
      }
  std::printf("relit on the distance cube against the sphere: worst %.4g inside, %.4g on face borders, of a peak gain %.4g\n",
              worst, worst_border, peak);
  ASSERT_GT(peak, 0.0);
  EXPECT_LT(worst, 0.01 * peak);
  EXPECT_LT(worst_border, 0.06 * peak);
}

}  // namespace
}  // namespace envmap
