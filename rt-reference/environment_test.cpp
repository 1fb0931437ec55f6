// The environment at its own resolution: a camera ray that escapes sees the scene's map exactly as
// its file holds it, through the map's own bilinear lookup (no resampling into a coarser cube).
#include <gtest/gtest.h>

#include <cmath>

#include "cubemap.h"
#include "environment.h"
#include "image.h"
#include "integrator.h"
#include "test_scenes.h"

namespace envmap {
namespace {

namespace fs = std::filesystem;

// The equirect's bilinear lookup written out on its own, in double: texel centres at (i + 0.5) / w,
// x wrapping around the azimuth seam, y clamped at the poles.
glm::dvec3 equirect_bilinear(const Image& img, const glm::vec3& dir) {
  const glm::dvec3 d = glm::normalize(glm::dvec3(dir));
  const double u = std::atan2(d.x, -d.z) / (2 * M_PI) + 0.5, v = std::acos(std::clamp(d.y, -1.0, 1.0)) / M_PI;
  const double fx = u * img.width - 0.5, fy = std::clamp(v * img.height - 0.5, 0.0, img.height - 1.0);
  const double x_floor = std::floor(fx), tx = fx - x_floor;
  const int x0 = ((int(x_floor) % img.width) + img.width) % img.width, x1 = (x0 + 1) % img.width;
  const int y0 = int(fy), y1 = std::min(y0 + 1, img.height - 1);
  const double ty = fy - y0;
  auto at = [&](int x, int y) { return glm::dvec3(img.rgb(x, y)); };
  return (at(x0, y0) * (1 - tx) + at(x1, y0) * tx) * (1 - ty) + (at(x0, y1) * (1 - tx) + at(x1, y1) * tx) * ty;
}

class Background : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::temp_dir("background");
    // A small ball, so that most camera rays escape.
    write_obj(dir_ / "ball.obj", testing::uv_sphere(16, 0.2f, false));
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Random colours with sharp steps (a quarter of the texels black): any resampling shows.
  static void fill(Image& img, Rng& g) {
    for (size_t t = 0; t < img.pixels.size(); t += 3) {
      const bool black = g.uniform() < 0.25f;
      for (int c = 0; c < 3; ++c) img.pixels[t + c] = black ? 0.0f : 3.0f * g.uniform();
    }
  }

  // Camera rays in random directions that miss the ball: what trace_path returns against
  // `expected` (environment-frame direction -> radiance). Returns the largest absolute difference.
  double worst_difference(const std::string& environment, const std::function<glm::dvec3(const glm::vec3&)>& expected) {
    testing::write_file(dir_ / "scene.json", testing::scene_json("ball.obj", "[0, 0.3, 2]", "[0, 0, 0]", 8,
                                                                 "{\"base_color\": [0.5, 0.5, 0.5]}", "[]", environment));
    const Scene scene = load_scene(dir_ / "scene.json");
    const auto rs = load_render_scene(scene);
    Rng g(17, 3);
    double worst = 0.0;
    int escaped = 0;
    for (int k = 0; k < 20000; ++k) {
      const glm::vec3 d = glm::normalize(glm::vec3(2 * g.uniform() - 1, 2 * g.uniform() - 1, 2 * g.uniform() - 1));
      if (first_hit_aov(*rs, scene.camera.position, d).depth > 0.0f) continue;
      ++escaped;
      PathSampler sampler(SamplerKind::kSobol, 1, k, 0);
      PathCounters counters;
      const glm::vec3 seen = trace_path(*rs, scene.camera.position, d, sampler, counters);
      const glm::dvec3 want = expected(environment_lookup_direction(scene.environment, d));
      for (int c = 0; c < 3; ++c) worst = std::max(worst, std::abs(double(seen[c]) - want[c]));
    }
    EXPECT_GT(escaped, 15000);
    return worst;
  }
  fs::path dir_;
};

// A 64 x 32 equirect, rotated and scaled by the scene: before, it was resampled into a 16 px cube and
// a direction saw a blend of up to 4 x 4 texels (errors of order 1 on this map).
TEST_F(Background, SeenDirectlyIsTheEquirectsOwnBilinearLookup) {
  Image sky(64, 32, 3);
  Rng g(5, 1);
  fill(sky, g);
  write_image(dir_ / "sky.exr", sky, {false});
  const Image source = read_image(dir_ / "sky.exr", {true, 3});
  const double worst = worst_difference("{\"equirect\": \"sky.exr\", \"intensity\": 2, \"rotation_deg\": 35}",
                                        [&](const glm::vec3& d) { return 2.0 * equirect_bilinear(source, d); });
  std::printf("equirect background: largest difference from the map's own lookup %.3g (values up to 6)\n", worst);
  EXPECT_LT(worst, 2e-4);  // float round-off of the direction and of the texel weights, on steps of up to 6
}

// A 256 px cube: the sampling tables group its texels into 2 x 2 blocks, but radiance comes from
// every texel (CubeMap::sample on the faces as written).
TEST_F(Background, SeenDirectlyIsTheCubesOwnBilinearLookup) {
  CubeMap cube;
  cube.size = 256;
  Rng g(6, 1);
  for (auto& f : cube.faces) {
    f = Image(256, 256, 3);
    fill(f, g);
  }
  fs::create_directories(dir_ / "cube");
  save_cubemap(dir_ / "cube", cube, false);
  const CubeMap source = load_cubemap(dir_ / "cube");
  const double worst = worst_difference("{\"cube\": \"cube\", \"rotation_deg\": -20}",
                                        [&](const glm::vec3& d) { return glm::dvec3(source.sample(d)); });
  std::printf("cube background: largest difference from the map's own lookup %.3g (values up to 3)\n", worst);
  EXPECT_LT(worst, 1e-6);  // the same lookup: equal up to the rotation's round-off
}

// The equirect lookup wraps around the azimuth seam (u = 0 and 1 are neighbours) instead of
// clamping: a map black except for its first column is lit just across the seam.
TEST(EnvironmentMap, EquirectWrapsAroundTheSeam) {
  EnvironmentMap map;
  map.equirect = Image(16, 8, 3, 0.0f);
  for (int y = 0; y < 8; ++y) map.equirect.set_rgb(0, y, glm::vec3(1.0f));
  // u = 1 - 0.25 / 16: a quarter texel left of the seam, halfway between the last column's centre
  // and the first column's (which sits half a texel right of the seam).
  const glm::vec3 d = equirect_direction(1.0f - 0.25f / 16, 0.5f);
  EXPECT_NEAR(map.lookup(d).x, 0.25f, 1e-4f);
  EXPECT_NEAR(map.lookup(equirect_direction(0.5f / 16, 0.5f)).x, 1.0f, 1e-4f);
}

// A direction with a NaN (a broken shading normal's bounce) reads some texel of the map, never
// outside it: whichever component is NaN, u, v or both come out NaN.
TEST(EnvironmentMap, NanDirectionReadsATexelOfTheMap) {
  EnvironmentMap map;
  map.equirect = Image(16, 8, 3, 0.5f);
  const float nan = std::nanf("");
  for (const glm::vec3& d : {glm::vec3(nan, 0, 1), glm::vec3(0, nan, 1), glm::vec3(1, 0, nan), glm::vec3(nan)}) {
    const glm::vec3 c = map.lookup(d);
    EXPECT_EQ(c, glm::vec3(0.5f)) << d.x << " " << d.y << " " << d.z;
  }
}

}  // namespace
}  // namespace envmap
