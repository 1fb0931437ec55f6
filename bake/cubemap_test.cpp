#include <gtest/gtest.h>
#include <glm/geometric.hpp>

#include "cubemap_mapping.h"

namespace envmap {
namespace {

TEST(Cubemap, NextPowerOfTwoIsTwoToTheCeilOfLog2) {
  EXPECT_EQ(next_power_of_two(1), 1);
  EXPECT_EQ(next_power_of_two(255), 256);
  EXPECT_EQ(next_power_of_two(256), 256);
  EXPECT_EQ(next_power_of_two(257), 512);
  EXPECT_EQ(next_power_of_two(133), 256);  // the thesis's 2^(ceil(log2 y)^2) would give 2^64
}

TEST(Cubemap, SeedCropSquaresAreEqualInsideAndCoverTheMosaic) {
  for (auto [w, h] : {std::pair{1000, 600}, {640, 480}, {1800, 300}, {300, 900}, {777, 777}}) {
    const SeedCropLayout l = seed_crop_layout(w, h);
    EXPECT_EQ(l.face, next_power_of_two(l.cut));
    cv::Mat1b covered(h, w, uchar(0));
    for (const auto& r : l.squares) {
      EXPECT_EQ(r.width, l.cut);
      EXPECT_EQ(r.height, l.cut);
      EXPECT_EQ(r & cv::Rect(0, 0, w, h), r) << w << "x" << h;
      covered(r & cv::Rect(0, 0, w, h)).setTo(255);
    }
    // A mosaic at most 6:1 is covered completely.
    EXPECT_EQ(cv::countNonZero(covered), w * h) << w << "x" << h;
  }
  EXPECT_EQ(seed_crop_layout(1000, 600, 64).face, 64);
}

// A mosaic with a left (red) and a right (blue) half, a top (bright) and bottom (dark) half.
Image quadrant_mosaic(int w, int h) {
  Image m(w, h, 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) m.set_rgb(x, y, {x < w / 2 ? 1.0f : 0.0f, y < h / 2 ? 1.0f : 0.5f, x < w / 2 ? 0.0f : 1.0f});
  return m;
}

TEST(Cubemap, SphereMappingPutsTheMosaicAtMinusZTheRightWayRound) {
  const int w = 320, h = 240;
  MosaicCamera cam{{300, 0, 160, 0, 300, 120, 0, 0, 1}, cv::Matx33d::eye(), ""};
  const CubeMap cube = sphere_cubemap(quadrant_mosaic(w, h), cam, 64);
  // 10 degrees right of -z and 10 degrees up: the top right of the mosaic (blue, bright).
  const float a = float(std::tan(10 * CV_PI / 180));
  const glm::vec3 tr = cube.sample({a, a, -1}), bl = cube.sample({-a, -a, -1});
  EXPECT_GT(tr.b, 0.9f);
  EXPECT_LT(tr.r, 0.1f);
  EXPECT_GT(tr.g, 0.9f);
  EXPECT_GT(bl.r, 0.9f);
  EXPECT_LT(bl.g, 0.6f);
  // The pixel seen at the angle the camera gives it: mosaic column 160 + 300 tan(20 deg) is blue
  // just inside the half boundary... and the same angle to the left is red.
  const float b = float(std::tan(20 * CV_PI / 180));
  EXPECT_GT(cube.sample({b, 0.01f, -1}).b, 0.9f);
  EXPECT_GT(cube.sample({-b, 0.01f, -1}).r, 0.9f);
}

TEST(Cubemap, SphereMappingHasNoSeamsAndFillsTheUnseenSphere) {
  // A smooth mosaic: any jump between faces would be a seam of the mapping, not content.
  const int w = 200, h = 150;
  Image m(w, h, 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) m.set_rgb(x, y, {float(x) / w, float(y) / h, 0.5f + 0.5f * std::sin(x * 0.05f)});
  MosaicCamera cam{{150, 0, 100, 0, 150, 75, 0, 0, 1}, cv::Matx33d::eye(), ""};
  const int n = 32;
  const CubeMap cube = sphere_cubemap(m, cam, n);
  double within = 0, across = 0;
  for (int f = 0; f < 6; ++f)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        const glm::vec3 v = cube.texel(f, x, y);
        ASSERT_TRUE(std::isfinite(v.r) && std::isfinite(v.g) && std::isfinite(v.b));
        if (x + 1 < n) within = std::max(within, double(glm::length(v - cube.texel(f, x + 1, y))));
        if (y + 1 < n) within = std::max(within, double(glm::length(v - cube.texel(f, x, y + 1))));
        // Across an edge: the texel one step beyond this edge texel, on whichever face it lands.
        if (x == 0 || y == 0 || x == n - 1 || y == n - 1) {
          const glm::vec3 d = cube_texel_direction(f, x, y, n);
          for (const glm::vec3 step : {glm::vec3(1, 0, 0), glm::vec3(0, 1, 0), glm::vec3(0, 0, 1)})
            for (float s : {-1.5f / n, 1.5f / n}) {
              int g;
              float u, vv;
              cube_face_uv(d + step * s, g, u, vv);
              if (g == f) continue;
              const int gx = std::clamp(int((u + 1) * 0.5f * n), 0, n - 1), gy = std::clamp(int((vv + 1) * 0.5f * n), 0, n - 1);
              across = std::max(across, double(glm::length(v - cube.texel(g, gx, gy))));
            }
        }
      }
  EXPECT_LT(across, 2.5 * within) << "a face edge jumps more than neighbouring texels do";
  // The back of the sphere is filled with the mosaic's colours, not black.
  const glm::vec3 back = cube.sample({0, 0, 1});
  EXPECT_GT(back.r + back.g + back.b, 0.5f);
}

}  // namespace
}  // namespace envmap
