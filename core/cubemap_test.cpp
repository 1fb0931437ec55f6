#include "cubemap.h"

#include <cmath>
#include <random>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

namespace envmap {
namespace {

TEST(CubeMap, FaceDirectionRoundTrip) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> uni(-0.999f, 0.999f);
  for (int f = 0; f < 6; ++f)
    for (int i = 0; i < 1000; ++i) {
      float u = uni(rng), v = uni(rng);
      int face;
      float u2, v2;
      cube_face_uv(cube_direction(f, u, v), face, u2, v2);
      ASSERT_EQ(face, f);
      EXPECT_NEAR(u2, u, 1e-6f);
      EXPECT_NEAR(v2, v, 1e-6f);
    }
}

TEST(CubeMap, FaceCentresPointAlongTheirAxes) {
  const glm::vec3 axes[6] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  for (int f = 0; f < 6; ++f) EXPECT_EQ(cube_direction(f, 0, 0), axes[f]) << kFaceNames[f];
  // OpenGL layout: on +z, the image top (v = -1) is +y and the right edge (u = 1) is +x.
  EXPECT_GT(cube_direction(kPZ, 0, -1).y, 0.0f);
  EXPECT_GT(cube_direction(kPZ, 1, 0).x, 0.0f);
  // On +x the right edge looks towards -z; on +y the image bottom (v = 1) is +z.
  EXPECT_LT(cube_direction(kPX, 1, 0).z, 0.0f);
  EXPECT_GT(cube_direction(kPY, 0, 1).z, 0.0f);
}

TEST(CubeMap, SolidAnglesSumToFourPi) {
  for (int n : {1, 2, 7, 64, 256}) {
    double sum = 0.0;
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) sum += cube_texel_solid_angle(x, y, n);
    EXPECT_NEAR(6.0 * sum, 4.0 * M_PI, 1e-4) << "face size " << n;
  }
}

TEST(CubeMap, SolidAngleMatchesNumericalIntegration) {
  // A corner texel of an 8x8 face against a fine midpoint rule of dA * cos / r^2 = dA / r^3.
  const int n = 8, x = 0, y = 0, m = 400;
  double sum = 0.0, h = 2.0 / n / m;
  for (int j = 0; j < m; ++j)
    for (int i = 0; i < m; ++i) {
      double u = -1.0 + (i + 0.5) * h, v = -1.0 + (j + 0.5) * h;
      double r2 = u * u + v * v + 1.0;
      sum += h * h / (r2 * std::sqrt(r2));
    }
  EXPECT_NEAR(cube_texel_solid_angle(x, y, n), sum, 1e-7);
}

// The fast angles against double-precision ones, as u and v: every octant, the axes, directions
// within a few ulps of the poles and of the azimuth seam, and unnormalised lengths.
TEST(CubeMap, FastEquirectUvIsWithinOneAndAHalfTenthsOfAMillionth) {
  std::mt19937 rng(5);
  std::normal_distribution<float> gauss;
  std::vector<glm::vec3> dirs = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1},
                                 {1e-6f, 1, 0}, {0, -1, -1e-7f}, {1e-7f, 0, 1}, {-1e-7f, 0, 1}, {3, 4, 5}};
  for (int i = 0; i < 200000; ++i) {
    glm::vec3 d(gauss(rng), gauss(rng), gauss(rng));
    if (i % 4 == 1) d.y *= 1e-4f;                // near the equator
    if (i % 4 == 2) d.x *= 1e-5f, d.z *= 1e-5f;  // near a pole
    if (i % 4 == 3) d.x *= 1e-5f;                // near the seam (or its opposite)
    dirs.push_back(d * (i % 3 == 0 ? 1.0f : i % 3 == 1 ? 1e-3f : 7e3f));
  }
  double worst_u = 0, worst_v = 0;
  for (const glm::vec3& d : dirs) {
    const double x = d.x, y = d.y, z = d.z;
    const double u = std::atan2(x, -z) / (2 * M_PI) + 0.5, v = std::atan2(std::sqrt(x * x + z * z), y) / M_PI;
    const glm::vec2 e = equirect_uv_fast(d);
    double du = std::abs(e.x - u);
    du = std::min(du, 1 - du);  // u = 0 and u = 1 are one azimuth
    worst_u = std::max(worst_u, du);
    worst_v = std::max(worst_v, std::abs(e.y - v));
  }
  EXPECT_LT(worst_u, 1.5e-7);
  EXPECT_LT(worst_v, 1.5e-7);
  EXPECT_TRUE(std::isnan(atan2_fast(std::nanf(""), 1.0f)));
  EXPECT_TRUE(std::isnan(atan2_fast(1.0f, std::nanf(""))));
  EXPECT_EQ(atan2_fast(0.0f, 1.0f), 0.0f);
  EXPECT_FLOAT_EQ(atan2_fast(0.0f, -1.0f), float(M_PI));
  EXPECT_FLOAT_EQ(atan2_fast(1.0f, 0.0f), float(M_PI / 2));
  EXPECT_FLOAT_EQ(atan2_fast(-1.0f, -1.0f), float(-3 * M_PI / 4));
}

TEST(CubeMap, EquirectRoundTripAndSolidAngle) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> uni(0.01f, 0.99f);
  for (int i = 0; i < 1000; ++i) {
    float u = uni(rng), v = uni(rng);
    glm::vec2 back = equirect_uv(equirect_direction(u, v));
    EXPECT_NEAR(back.x, u, 1e-5f);
    EXPECT_NEAR(back.y, v, 1e-5f);
  }
  EXPECT_NEAR(glm::length(equirect_direction(0.5f, 0.5f) - glm::vec3(0, 0, -1)), 0.0f, 1e-6f);
  EXPECT_NEAR(equirect_direction(0.5f, 0.0f).y, 1.0f, 1e-6f);
  double sum = 0.0;
  for (int y = 0; y < 50; ++y) sum += 100 * equirect_pixel_solid_angle(y, 100, 50);
  EXPECT_NEAR(sum, 4.0 * M_PI, 1e-9);
}

TEST(CubeMap, EquirectToCubeKeepsDirections) {
  // An equirect whose colour encodes its own direction survives the resampling to a cube.
  Image eq(256, 128, 3);
  for (int y = 0; y < eq.height; ++y)
    for (int x = 0; x < eq.width; ++x)
      eq.set_rgb(x, y, equirect_direction((x + 0.5f) / eq.width, (y + 0.5f) / eq.height) * 0.5f + 0.5f);
  CubeMap cube = cubemap_from_equirect(eq, 32);
  double err = 0.0;
  int count = 0;
  for (int f = 0; f < 6; ++f)
    for (int y = 0; y < 32; ++y)
      for (int x = 0; x < 32; ++x) {
        glm::vec3 expected = cube_texel_direction(f, x, y, 32) * 0.5f + 0.5f;
        err += glm::length(cube.texel(f, x, y) - expected);
        ++count;
      }
  EXPECT_LT(err / count, 0.02);
  // And back: the cube sampled along a direction gives that direction's colour.
  glm::vec3 d = glm::normalize(glm::vec3(0.3f, -0.5f, 0.8f));
  EXPECT_LT(glm::length(cube.sample(d) - (d * 0.5f + 0.5f)), 0.03f);
}

TEST(CubeMap, CrossPlacesFaces) {
  CubeMap cube = constant_cubemap(glm::vec3(0.0f), 4);
  for (int f = 0; f < 6; ++f) cube.faces[f].set_rgb(1, 1, glm::vec3(float(f + 1)));
  Image cross = cube_cross(cube);
  ASSERT_EQ(cross.width, 16);
  ASSERT_EQ(cross.height, 12);
  EXPECT_EQ(cross.rgb(4 + 1, 4 + 1).x, float(kPZ + 1));  // centre cell is +z
  EXPECT_EQ(cross.rgb(4 + 1, 0 + 1).x, float(kPY + 1));
  EXPECT_EQ(cross.rgb(12 + 1, 4 + 1).x, float(kNZ + 1));
}

}  // namespace
}  // namespace envmap
