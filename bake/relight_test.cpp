// bake/relight: the texel gain on a distance-cube proxy against the same surface as a sphere, and
// the interreflection against the integrating sphere's exact answer.
#include "relight.h"

#include <cmath>
#include <cstdio>
#include <filesystem>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include "brdf.h"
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

// A sphere of uniform albedo rho, filmed from a point off its centre by the scope there and relit
// by two unconed lights elsewhere inside: whatever the lights' positions, all their flux
// 4 pi (I1 + I2) lands on the wall, so the bounced irradiance is the same everywhere,
// rho (I1 + I2) / (R^2 (1 - rho)) (an integrating sphere's), and each texel gains rho / pi times
// that over its direct relighting. The footage is made here from the filming physics, so the
// albedo relighting reads back is rho: the test checks the area weighting (the capture point is
// off centre, so texels cover unequal areas) and the geometric series.
TEST(Relight, InterreflectionIsTheIntegratingSpheres) {
  const std::filesystem::path base = std::filesystem::path(ENVMAP_SOURCE_DIR) / "scenes/liver/scene.json";
  if (!std::filesystem::exists(base)) GTEST_SKIP() << "scenes/liver/scene.json not generated yet";
  Scene s = load_scene(base);
  EnvironmentDesc& e = s.environment;
  e.orientation = glm::mat3(1.0f);
  e.rotation_deg = 0.0f;
  e.proxy_distance_map = nullptr;
  e.proxy_center = glm::vec3(0.01f, -0.02f, 0.0f);
  e.proxy_radius = 0.1f;
  e.proxy_capture = e.proxy_center + glm::vec3(0.02f, 0.01f, -0.015f);
  s.camera.position = e.proxy_center + glm::vec3(-0.03f, 0.02f, 0.04f);  // the scene's scope sits here
  LightDesc scope;
  scope.type = LightType::kScope;
  scope.intensity = glm::vec3(0.012f);
  LightDesc point;
  point.type = LightType::kPoint;
  point.intensity = glm::vec3(0.02f, 0.03f, 0.01f);  // grey mean 0.02
  point.position = e.proxy_center + glm::vec3(0.0f, -0.05f, 0.02f);
  s.lights = {scope, point};
  const glm::vec3 rho(0.6f, 0.3f, 0.15f);
  const float R = e.proxy_radius;
  auto wall_distance = [&](const glm::vec3& w) {  // from the capture point along unit w to the sphere
    const glm::vec3 o = e.proxy_capture - e.proxy_center;
    const float b = glm::dot(o, w);
    return -b + std::sqrt(b * b - glm::dot(o, o) + R * R);
  };
  auto filmed = [&](const glm::vec3& w) {  // irradiance per unit intensity from the capture point
    const float t = wall_distance(w);
    const glm::vec3 n = -glm::normalize(e.proxy_capture + t * w - e.proxy_center);
    return glm::dot(n, -w) / (t * t);
  };
  const int size = 48;
  const CubeMap footage = cubemap_from_directions(size, [&](const glm::vec3& w) { return rho / kPi * 0.012f * filmed(w); });
  const CubeMap with = relight_for_scene(footage, s);
  RelightOptions direct_only;
  direct_only.interreflection = false;
  const CubeMap without = relight_for_scene(footage, s, direct_only);
  const glm::vec3 expect = rho / kPi * (rho * (0.012f + 0.02f) / (R * R)) / (glm::vec3(1.0f) - rho);
  double worst = 0.0;
  for (int f = 0; f < 6; ++f)
    for (int y = 0; y < size; y += 5)
      for (int x = 0; x < size; x += 5) {
        const glm::vec3 bounced = with.faces[f].rgb(x, y) - without.faces[f].rgb(x, y);
        for (int c = 0; c < 3; ++c) worst = std::max(worst, std::abs(double(bounced[c]) / expect[c] - 1.0));
      }
  std::printf("bounced radiance against the integrating sphere's: worst relative error %.3g\n", worst);
  // The cube's sums against the integral (measured 6e-6). Dropping the 1/cos of the area a texel
  // covers moves it by 0.2 %, the area weighting altogether by 11 %.
  EXPECT_LT(worst, 1e-4);
  // Direct light alone is left as it was: the scope at s.camera.position lights this texel.
  EXPECT_GT(without.faces[0].rgb(size / 2, size / 2).x, 0.0f);

  // Two albedos, 0.2 on the wall's upper half (y > centre) and 0.7 on the lower, one light at the
  // centre (E = I / R^2 everywhere): the mean albedo is the halves' mean by area, 0.45, which the
  // off-centre capture point sees under unequal solid angles.
  s.camera.position = e.proxy_center;
  s.lights = {scope};
  auto albedo = [&](const glm::vec3& w) { return (e.proxy_capture + wall_distance(w) * w).y > e.proxy_center.y ? 0.2f : 0.7f; };
  const CubeMap halves = cubemap_from_directions(size, [&](const glm::vec3& w) { return glm::vec3(albedo(w) / kPi * 0.012f * filmed(w)); });
  const CubeMap halves_with = relight_for_scene(halves, s), halves_without = relight_for_scene(halves, s, direct_only);
  const float bounce = 0.45f * 0.012f / (R * R) / (1.0f - 0.45f);
  double worst_halves = 0.0;
  for (int f = 0; f < 6; ++f)
    for (int y = 0; y < size; y += 5)
      for (int x = 0; x < size; x += 5) {
        const glm::vec3 w = cube_texel_direction(f, x, y, size);
        const double got = halves_with.faces[f].rgb(x, y).x - halves_without.faces[f].rgb(x, y).x;
        worst_halves = std::max(worst_halves, std::abs(got / (albedo(w) / kPi * bounce) - 1.0));
      }
  std::printf("two albedos: worst relative error %.3g\n", worst_halves);
  // The border's texels count wholly to one half or the other: at 48 px that moves the mean albedo,
  // and so the bounce, by up to about 2 % (measured 0.3 %; weighted by solid angle, not area, 10 %).
  EXPECT_LT(worst_halves, 0.02);
}

}  // namespace
}  // namespace envmap
