// Bad input: every case exits non-zero with one line naming the file (or option) and the problem.
// Degenerate geometry renders without a single non-finite sample.
#include <gtest/gtest.h>

#include <algorithm>

#include "cubemap.h"
#include "image.h"
#include "renderer.h"
#include "test_scenes.h"

namespace envmap {
namespace {

namespace fs = std::filesystem;
using testing::run_rt;
using testing::scene_json;
using testing::write_file;

class BadInput : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::temp_dir("input");
    write_obj(dir_ / "ball.obj", testing::uv_sphere(8, 1.0f, false));
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path scene(const std::string& obj, const std::string& env = "{\"constant\": [1, 1, 1]}") {
    write_file(dir_ / "scene.json", scene_json(obj, "[0, 0, 3]", "[0, 0, 0]", 8, "{\"base_color\": [0.5, 0.5, 0.5]}", "[]", env));
    return dir_ / "scene.json";
  }
  // Runs a render that must fail; returns its single stderr line.
  std::string fails(const fs::path& scene_file, const std::string& extra = "--spp 1") {
    std::string err;
    int rc = run_rt("render " + scene_file.string() + " --out " + (dir_ / "out.exr").string() + " " + extra, &err);
    EXPECT_NE(rc, 0) << extra;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
    EXPECT_FALSE(fs::exists(dir_ / "out.exr"));
    return err;
  }
  CubeMap cube(int n) {
    CubeMap c;
    c.size = n;
    for (auto& f : c.faces) f = Image(n, n, 3, 0.5f);
    return c;
  }
  fs::path dir_;
};

#define EXPECT_CONTAINS(text, part) EXPECT_NE((text).find(part), std::string::npos) << (text)

TEST_F(BadInput, MissingObj) { EXPECT_CONTAINS(fails(scene("nothere.obj")), "nothere.obj"); }

TEST_F(BadInput, CorruptObj) {
  write_file(dir_ / "bad.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n");
  std::string e = fails(scene("bad.obj"));
  EXPECT_CONTAINS(e, "bad.obj");
  EXPECT_CONTAINS(e, "vertex");
  write_file(dir_ / "nan.obj", "v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n");
  EXPECT_CONTAINS(fails(scene("nan.obj")), "nan.obj");
}

TEST_F(BadInput, MeshWithoutTriangles) {
  write_file(dir_ / "points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n");
  std::string e = fails(scene("points.obj"));
  EXPECT_CONTAINS(e, "points.obj");
  EXPECT_CONTAINS(e, "no triangles");
}

TEST_F(BadInput, CubeFacesOfDifferentSizesOrMissing) {
  CubeMap c = cube(8);
  fs::create_directories(dir_ / "cube");
  save_cubemap(dir_ / "cube", c);
  write_image(dir_ / "cube" / "nz.exr", Image(4, 4, 3, 0.5f));
  std::string e = fails(scene("ball.obj", "{\"cube\": \"cube\"}"));
  EXPECT_CONTAINS(e, "nz.exr");
  EXPECT_CONTAINS(e, "px");
  fs::remove(dir_ / "cube" / "nz.exr");
  e = fails(scene("ball.obj", "{\"cube\": \"cube\"}"));
  EXPECT_CONTAINS(e, "nz");
  EXPECT_CONTAINS(e, "missing");
}

// core read_image rejects non-finite images, so a NaN in the environment stops the render.
TEST_F(BadInput, NanInExrEnvironment) {
  Image eq(16, 8, 3, 0.5f);
  eq.at(3, 2, 1) = NAN;
  write_image(dir_ / "env.exr", eq);
  std::string e = fails(scene("ball.obj", "{\"equirect\": \"env.exr\"}"));
  EXPECT_CONTAINS(e, "env.exr");
  EXPECT_CONTAINS(e, "NaN");
}

TEST_F(BadInput, SamplesAndShards) {
  fs::path s = scene("ball.obj");
  EXPECT_CONTAINS(fails(s, "--spp 0"), "--spp");
  EXPECT_CONTAINS(fails(s, "--spp -4"), "--spp");
  EXPECT_CONTAINS(fails(s, "--spp 4 --shard 4/4"), "out of range");
  EXPECT_CONTAINS(fails(s, "--spp 4 --shard 1/0"), "--shard");
  EXPECT_CONTAINS(fails(s, "--spp 4 --shard -1/4"), "--shard");
  EXPECT_CONTAINS(fails(s, "--spp 4 --shard x"), "--shard");
  EXPECT_CONTAINS(fails(s, "--spp 2 --shard 0/4"), "no samples");
  EXPECT_CONTAINS(fails(s, "--spp 2 --resume"), "no checkpoint");
  EXPECT_CONTAINS(fails(s, "--spp 2 --max-depth 0"), "--max-depth");
  EXPECT_CONTAINS(fails(s, "--spp 2 --sampler halton"), "--sampler");
  EXPECT_CONTAINS(fails(s, "--spp 2 --mis cutoff"), "--mis");
  std::string err;
  EXPECT_NE(run_rt("bench " + s.string() + " --env-only --mis cutoff", &err), 0);
  EXPECT_CONTAINS(err, "--mis");
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
}

TEST(Degenerate, TrianglesAndZeroNormalsNeverReachTheFilm) {
  auto dir = testing::temp_dir("degenerate");
  Mesh m = testing::uv_sphere(12, 1.0f, false);
  // Zero-length normals on a third of the vertices, collapsed triangles (repeated and collinear
  // vertices) and a sliver spread through the sphere.
  for (size_t i = 0; i < m.normals.size(); i += 3) m.normals[i] = glm::vec3(0.0f);
  size_t n = m.positions.size();
  m.positions.push_back({0.0f, 0.0f, 1.2f});
  m.positions.push_back({0.0f, 0.0f, 1.2f});
  m.positions.push_back({1e-30f, 0.0f, 1.2f});
  m.positions.push_back({-0.5f, 0.5f, 1.1f});
  m.positions.push_back({0.5f, -0.5f, 1.1f});
  for (int k = 0; k < 5; ++k) {
    m.normals.push_back(glm::vec3(0.0f));
    m.uvs.push_back(glm::vec2(0.5f));
  }
  m.triangles.emplace_back(n, n + 1, n + 2);
  m.triangles.emplace_back(n, n, n);
  m.triangles.emplace_back(n + 3, n + 4, n);  // collinear with the centre line
  m.triangles.emplace_back(0, 1, 0);
  write_obj(dir / "degenerate.obj", m);
  write_image(dir / "sky.exr", Image(16, 8, 3, 0.5f));  // a map, not a constant: one that is light-sampled
  write_file(dir / "scene.json", scene_json("degenerate.obj", "[0, 0, 3]", "[0, 0, 0]", 24, "{\"base_color\": [0.8, 0.5, 0.4]}",
                                            "[{\"type\": \"scope\", \"intensity\": [3, 3, 3]}]", "{\"equirect\": \"sky.exr\"}"));
  Scene scene = load_scene(dir / "scene.json");
  auto rs = load_render_scene(scene);
  Film film(RenderKey{24, 24, 1, 0, 16}, 0, 16);
  RenderJob job;
  job.threads = 2;
  render_film(*rs, film, job);
  EXPECT_EQ(film.rejected, 0u);
  Image img = film_image(film);
  for (float v : img.pixels) ASSERT_TRUE(std::isfinite(v));
  EXPECT_GT(img.at(12, 12, 0), 0.0f);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace envmap
