// The enclosure (issue 16): a second mesh with its own material, rendered as geometry in the same
// Embree scene as the liver. Furnace values, no escape to the environment, its own material per
// hit, determinism across threads, and the render hash.
#include <cmath>
#include <cstdio>
#include <limits>

#include <gtest/gtest.h>

#include "error.h"
#include "image.h"
#include "renderer.h"
#include "scene.h"
#include "test_scenes.h"

namespace envmap {
namespace {

const char* kPointAtCentre = "[{\"type\": \"point\", \"position\": [0, 0, 0], \"intensity\": [3.14159265, 3.14159265, 3.14159265]}]";

// A closed sphere whose seam and poles share their vertices (uv_sphere's repeat them at slightly
// different float positions: rays leak through those cracks, which a huge environment shows).
Mesh welded_sphere(int rings, float radius, bool inward) {
  Mesh m;
  const int seg = 2 * rings;
  auto add = [&](const glm::vec3& n) {
    m.positions.push_back(radius * n);
    m.normals.push_back(inward ? -n : n);
  };
  add({0, 1, 0});
  for (int i = 1; i < rings; ++i)
    for (int j = 0; j < seg; ++j) {
      float th = kPi * i / rings, ph = 2 * kPi * j / seg;
      add({std::sin(th) * std::cos(ph), std::cos(th), std::sin(th) * std::sin(ph)});
    }
  add({0, -1, 0});
  const uint32_t south = uint32_t(m.positions.size() - 1);
  auto id = [&](int i, int j) { return uint32_t(1 + (i - 1) * seg + (j % seg)); };
  for (int j = 0; j < seg; ++j) {
    m.triangles.emplace_back(0u, id(1, j), id(1, j + 1));
    m.triangles.emplace_back(id(rings - 1, j + 1), id(rings - 1, j), south);
    for (int i = 1; i < rings - 1; ++i) {
      m.triangles.emplace_back(id(i, j + 1), id(i, j), id(i + 1, j));
      m.triangles.emplace_back(id(i, j + 1), id(i + 1, j), id(i + 1, j + 1));
    }
  }
  return m;
}

// A scene with the liver (`mesh`, placed by `mesh_extra`) and the closed room as its enclosure.
std::string enclosure_scene(const std::string& mesh_extra, const std::string& liver_material, const std::string& enclosure_material,
                            const std::string& lights, const std::string& environment, int size = 16) {
  return "{\"camera\": {\"position\": [0, 0, 0.5], \"target\": [0, 0, -1], \"up\": [0, 1, 0], \"fov_y_deg\": 60, "
         "\"resolution\": [" + std::to_string(size) + ", " + std::to_string(size) + "]},\n"
         " \"mesh\": {\"obj\": \"ball.obj\"" + mesh_extra + "},\n \"material\": " + liver_material +
         ",\n \"enclosure\": {\"obj\": \"room.obj\", " + enclosure_material + "},\n \"lights\": " + lights +
         ",\n \"environment\": " + environment + "}\n";
}

class Enclosure : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::temp_dir("enclosure");
    write_obj(dir_ / "room.obj", welded_sphere(64, 1.0f, true));
    write_obj(dir_ / "ball.obj", testing::uv_sphere(16, 0.25f, false));
    // An environment of 1e6 as a (uniform) map, not a constant: a constant one is never light
    // sampled, and the tests below want the environment's shadow rays to show any leak too.
    write_image(dir_ / "bright.exr", Image(16, 8, 3, 1e6f));
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  std::filesystem::path scene(const std::string& name, const std::string& text) {
    testing::write_file(dir_ / name, text);
    return dir_ / name;
  }
  static Film render(const std::filesystem::path& file, uint64_t spp, int max_depth, int threads, uint64_t seed = 7) {
    Scene s = load_scene(file);
    RenderSettings settings;
    settings.max_depth = max_depth;
    auto rs = load_render_scene(s, settings);
    Film film(RenderKey{s.camera.width, s.camera.height, seed, 0, spp}, 0, spp);
    RenderJob job;
    job.seed = seed;
    job.threads = threads;
    render_film(*rs, film, job);
    return film;
  }
  std::filesystem::path dir_;
};

// The closed-sphere furnace of furnace_test.cpp with the room as the enclosure (grey Lambertian,
// 0.5) and the liver a white coated ball outside it, never seen: E = pi on every wall point, so the
// bounces sum to 1 - 2^-8 at depth 8. Using the liver's material on the wall would give another
// value; an environment of 1e6 reached by any ray would show at once.
TEST_F(Enclosure, ClosedEnclosureFurnaceReadsItsOwnMaterial) {
  auto f = scene("furnace.json", enclosure_scene(", \"translate\": [0, 0, 5]", "{\"base_color\": [1, 1, 1], \"roughness\": 0.3, \"ior\": 1.5}",
                                                 "\"base_color\": [0.5, 0.5, 0.5], \"ior\": 1.0", kPointAtCentre,
                                                 "{\"equirect\": \"bright.exr\"}"));
  Image img = film_image(render(f, 512, 8, 2));
  const double expected = 1.0 - std::ldexp(1.0, -8);
  double sum = 0.0, worst = 0.0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x)
      for (int c = 0; c < 3; ++c) {
        double v = img.at(x, y, c), var = img.at(x, y, 10 + c);
        sum += v;
        worst = std::max(worst, std::abs(v - expected) / (std::sqrt(var) + 2e-3));
      }
  const double mean = sum / (3.0 * img.width * img.height);
  std::printf("enclosure furnace: mean %.5f (expected %.5f), worst pixel %.2f sigma\n", mean, expected, worst);
  EXPECT_NEAR(mean, expected, 0.005);
  EXPECT_LT(worst, 6.0);
}

// The liver inside the room, the room lit by a point light: every bounce between them stays inside,
// so an environment of 1e6 never shows (one escaping sample in a pixel would add >= 1e6 / spp).
// The liver's pixels take the liver's albedo (the AOV) and the wall's the wall's.
TEST_F(Enclosure, NoRayEscapesAndEachHitTakesItsOwnMaterial) {
  auto f = scene("inside.json", enclosure_scene(", \"translate\": [0, 0, -0.4]", "{\"base_color\": [0.6, 0.3, 0.2], \"roughness\": 0.15, \"ior\": 1.38}",
                                                "\"base_color\": [0.8, 0.8, 0.8], \"roughness\": 0.1, \"ior\": 1.38",
                                                "[{\"type\": \"point\", \"position\": [0.3, 0.4, 0.3], \"intensity\": [1, 1, 1]}]",
                                                "{\"equirect\": \"bright.exr\"}", 24));
  Film film = render(f, 64, 8, 2);
  Image img = film_image(film);
  int liver_px = 0, wall_px = 0;
  double largest = 0.0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      for (int c = 0; c < 3; ++c) largest = std::max(largest, double(img.at(x, y, c)));
      const float* aov = &film.aov[(size_t(y) * img.width + x) * 7];
      ASSERT_GT(aov[6], 0.0f) << "pixel " << x << "," << y << " sees no surface";
      if (std::abs(aov[0] - 0.6f) < 1e-5f && std::abs(aov[1] - 0.3f) < 1e-5f) ++liver_px;
      else if (std::abs(aov[0] - 0.8f) < 1e-5f && std::abs(aov[2] - 0.8f) < 1e-5f) ++wall_px;
      else ADD_FAILURE() << "pixel " << x << "," << y << " albedo " << aov[0] << " " << aov[1] << " " << aov[2];
    }
  std::printf("liver %d px, wall %d px, largest value %.4f\n", liver_px, wall_px, largest);
  EXPECT_GT(liver_px, 20);
  EXPECT_GT(wall_px, 20);
  EXPECT_LT(largest, 100.0);
  EXPECT_GT(largest, 0.0);
  EXPECT_EQ(film.rejected, 0u);
}

// A fixed seed gives the same bits with 1, 2 or 3 threads, the enclosure included.
TEST_F(Enclosure, DeterministicAcrossThreads) {
  auto f = scene("threads.json", enclosure_scene(", \"translate\": [0.1, 0, -0.4]", "{\"base_color\": [0.6, 0.3, 0.2], \"roughness\": 0.15, \"ior\": 1.38}",
                                                 "\"base_color\": [0.8, 0.7, 0.6], \"roughness\": 0.06, \"ior\": 1.38",
                                                 "[{\"type\": \"scope\", \"intensity\": [0.5, 0.5, 0.5], \"inner_deg\": 25, \"outer_deg\": 50}]",
                                                 "{\"constant\": [1, 1, 1]}", 20));
  Image one = film_image(render(f, 16, 8, 1)), two = film_image(render(f, 16, 8, 2)), three = film_image(render(f, 16, 8, 3));
  EXPECT_EQ(one.pixels, two.pixels);
  EXPECT_EQ(one.pixels, three.pixels);
  Image other_seed = film_image(render(f, 16, 8, 2, 8));
  EXPECT_NE(one.pixels, other_seed.pixels);
}

// The render hash (what checkpoints and shards must agree on) changes with the enclosure's mesh.
TEST_F(Enclosure, RenderHashIncludesTheEnclosure) {
  const std::string text = enclosure_scene("", "{\"base_color\": [0.6, 0.3, 0.2]}", "\"base_color\": [0.8, 0.8, 0.8]", "[]",
                                           "{\"constant\": [1, 1, 1]}");
  Scene s = load_scene(scene("hash.json", text));
  const uint64_t before = render_hash(s, {});
  write_obj(dir_ / "room.obj", testing::uv_sphere(32, 1.0f, true));
  EXPECT_NE(render_hash(s, {}), before);
}

// make_render_scene refuses an enclosure mesh the scene does not name, and a named one not given.
TEST_F(Enclosure, InMemoryMeshesMustMatchTheScene) {
  Scene s = load_scene(scene("mem.json", enclosure_scene("", "{\"base_color\": [0.6, 0.3, 0.2]}", "\"base_color\": [0.8, 0.8, 0.8]",
                                                         "[]", "{\"constant\": [1, 1, 1]}")));
  EXPECT_THROW(make_render_scene(s, testing::uv_sphere(8, 0.2f, false)), Error);
  Mesh room = testing::uv_sphere(8, 1.0f, true);
  auto rs = make_render_scene(s, testing::uv_sphere(8, 0.2f, false), {}, &room);
  EXPECT_EQ(rs->liver_triangles, testing::uv_sphere(8, 0.2f, false).triangle_count());
  EXPECT_EQ(rs->mesh.triangle_count(), rs->liver_triangles + room.triangle_count());
  s.enclosure.reset();
  EXPECT_THROW(make_render_scene(s, testing::uv_sphere(8, 0.2f, false), {}, &room), Error);
}

}  // namespace
}  // namespace envmap
