// Determinism and lost-work guarantees: threads, shards + merge and checkpoint + resume all give
// the bit-identical image; the film guard keeps non-finite samples out.
#include <gtest/gtest.h>

#include <chrono>
#include <cstring>
#include <csignal>
#include <thread>

#include "cubemap.h"
#include "error.h"
#include "film.h"
#include "image.h"
#include "sampling.h"
#include "test_scenes.h"

namespace envmap {
namespace {

namespace fs = std::filesystem;
using testing::run_rt;

// A textured sphere with every light type in a non-uniform cube environment.
class RenderFixture : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::temp_dir("film");
    write_obj(dir_ / "ball.obj", testing::uv_sphere(24, 1.0f, false));
    Image tex(8, 8, 3);
    Rng g(1, 1);
    for (float& v : tex.pixels) v = 0.2f + 0.6f * g.uniform();
    write_image(dir_ / "albedo.png", tex);
    CubeMap cube;
    cube.size = 8;
    for (auto& f : cube.faces) {
      f = Image(8, 8, 3);
      for (float& v : f.pixels) v = 2.0f * g.uniform() * g.uniform();
    }
    fs::create_directories(dir_ / "cube");
    save_cubemap(dir_ / "cube", cube);
    testing::write_file(dir_ / "scene.json", testing::scene_json(
        "ball.obj", "[0.5, 0.8, 3]", "[0, 0, 0]", 24, "{\"base_texture\": \"albedo.png\", \"roughness\": 0.15, \"ior\": 1.38}",
        "[{\"type\": \"scope\", \"intensity\": [2, 2, 2], \"outer_deg\": 20},"
        " {\"type\": \"point\", \"position\": [2, 2, 1], \"intensity\": [1, 0.5, 0.5]},"
        " {\"type\": \"spot\", \"position\": [-2, 1, 1], \"direction\": [2, -1, -1], \"intensity\": [3, 3, 3]}]",
        "{\"cube\": \"cube\", \"intensity\": 0.7, \"rotation_deg\": 40}"));
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string render(const std::string& out, const std::string& extra) {
    std::string err;
    int rc = run_rt("render " + (dir_ / "scene.json").string() + " --out " + (dir_ / out).string() + " " + extra, &err);
    EXPECT_EQ(rc, 0) << err;
    return (dir_ / out).string();
  }
  static void expect_identical(const std::string& a, const std::string& b) {
    Image x = read_image(a), y = read_image(b);
    ASSERT_EQ(x.channels, 13);
    ASSERT_EQ(x.channel_names, y.channel_names);
    ASSERT_EQ(x.pixels.size(), y.pixels.size());
    size_t diff = 0;
    for (size_t i = 0; i < x.pixels.size(); ++i) diff += std::memcmp(&x.pixels[i], &y.pixels[i], 4) != 0;
    EXPECT_EQ(diff, 0u) << a << " vs " << b;
  }
  fs::path dir_;
};

// EXR stores channels sorted by name (OIIO reads R G B first, then the layers alphabetically), so
// readers look channels up by name.
int channel(const Image& img, const std::string& name) {
  for (int c = 0; c < img.channels; ++c)
    if (img.channel_names[c] == name) return c;
  ADD_FAILURE() << "no channel " << name;
  return 0;
}

TEST_F(RenderFixture, ChannelsFollowTheContract) {
  Image img = read_image(render("c.exr", "--spp 4 --threads 2"));
  std::vector<std::string> names = {"R", "G", "B", "albedo.R", "albedo.G", "albedo.B", "normal.X", "normal.Y", "normal.Z",
                                    "depth.Z", "variance.R", "variance.G", "variance.B"};
  ASSERT_EQ(img.channels, 13);
  for (const auto& n : names) channel(img, n);
  // The centre pixel sees the sphere (depth about |camera| - 1), a corner escapes (depth 0).
  const int depth = channel(img, "depth.Z");
  EXPECT_NEAR(img.at(12, 12, depth), std::sqrt(0.25 + 0.64 + 9.0) - 1.0, 0.05);
  EXPECT_EQ(img.at(0, 0, depth), 0.0f);
  glm::vec3 n(img.at(12, 12, channel(img, "normal.X")), img.at(12, 12, channel(img, "normal.Y")), img.at(12, 12, channel(img, "normal.Z")));
  EXPECT_NEAR(glm::length(n), 1.0f, 1e-3f);
  EXPECT_GT(img.at(12, 12, channel(img, "variance.G")), 0.0f);
  EXPECT_GT(img.at(12, 12, channel(img, "albedo.R")), 0.1f);
}

TEST_F(RenderFixture, SameSeedIsBitIdenticalForAnyThreadCount) {
  std::string a = render("t1.exr", "--spp 8 --seed 5 --threads 1");
  std::string b = render("t2.exr", "--spp 8 --seed 5 --threads 2");
  std::string c = render("t3.exr", "--spp 8 --seed 5 --threads 3");
  expect_identical(a, b);
  expect_identical(a, c);
  // A different seed is a different image.
  Image x = read_image(a), y = read_image(render("s6.exr", "--spp 8 --seed 6 --threads 2"));
  EXPECT_NE(x.pixels, y.pixels);
}

TEST_F(RenderFixture, FourMergedShardsEqualTheOneShotRender) {
  std::string one = render("one.exr", "--spp 10 --seed 3 --threads 2");
  std::string shards;
  for (int i = 0; i < 4; ++i) shards += " " + render("s" + std::to_string(i) + ".exr", "--spp 10 --seed 3 --shard " + std::to_string(i) + "/4");
  std::string err;
  ASSERT_EQ(run_rt("merge" + shards + " --out " + (dir_ / "merged.exr").string(), &err), 0) << err;
  expect_identical(one, (dir_ / "merged.exr").string());
  // Overlapping sample indices and other renders are refused.
  EXPECT_NE(run_rt("merge" + shards + " " + (dir_ / "s1.exr").string() + " --out " + (dir_ / "bad.exr").string(), &err), 0);
  EXPECT_NE(err.find("overlaps"), std::string::npos) << err;
  render("other.exr", "--spp 10 --seed 4 --shard 0/4");
  EXPECT_NE(run_rt("merge " + (dir_ / "other.exr").string() + " " + (dir_ / "s1.exr").string() + " --out " + (dir_ / "bad.exr").string(), &err), 0);
  EXPECT_NE(err.find("different render"), std::string::npos) << err;
  // Another MIS heuristic is another estimator: its shard does not merge with these.
  render("power.exr", "--spp 10 --seed 3 --mis power --shard 0/4");
  EXPECT_NE(run_rt("merge " + (dir_ / "power.exr").string() + " " + (dir_ / "s1.exr").string() + " --out " + (dir_ / "bad.exr").string(), &err), 0);
  EXPECT_NE(err.find("different render"), std::string::npos) << err;
}

// The scrambled Sobol sampler (the default since issue 17; the tests above render with it) keeps
// every guarantee: its numbers depend only on the seed, the pixel and the sample index. Its shards
// are another render than the independent sampler's.
TEST_F(RenderFixture, SobolRendersAreBitIdenticalForAnyThreadCountAndShardSplit) {
  std::string a = render("q1.exr", "--spp 12 --seed 5 --threads 1 --sampler sobol");
  expect_identical(a, render("q2.exr", "--spp 12 --seed 5 --threads 2 --sampler sobol"));
  expect_identical(a, render("q0.exr", "--spp 12 --seed 5 --threads 2"));  // it is the default
  std::string shards;
  for (int i = 0; i < 4; ++i)
    shards += " " + render("qs" + std::to_string(i) + ".exr", "--spp 12 --seed 5 --sampler sobol --shard " + std::to_string(i) + "/4");
  std::string err;
  ASSERT_EQ(run_rt("merge" + shards + " --out " + (dir_ / "qmerged.exr").string(), &err), 0) << err;
  expect_identical(a, (dir_ / "qmerged.exr").string());
  // Not the independent sampler's image, and not mergeable with its shards.
  Image x = read_image(a), y = read_image(render("i.exr", "--spp 12 --seed 5 --threads 2 --sampler independent"));
  EXPECT_NE(x.pixels, y.pixels);
  render("is1.exr", "--spp 12 --seed 5 --sampler independent --shard 1/4");
  EXPECT_NE(run_rt("merge " + (dir_ / "qs0.exr").string() + " " + (dir_ / "is1.exr").string() + " --out " + (dir_ / "bad.exr").string(), &err), 0);
  EXPECT_NE(err.find("different render"), std::string::npos) << err;
}

TEST_F(RenderFixture, KilledRenderResumesToTheUninterruptedImage) {
  const uint64_t spp = 1500;
  std::string full = render("full.exr", "--spp " + std::to_string(spp) + " --seed 2 --threads 2");
  fs::path out = dir_ / "ck.exr";
  pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    std::string bin = std::string(ENVMAP_BIN_DIR) + "/rt-reference", scene = (dir_ / "scene.json").string(), o = out.string(), s = std::to_string(spp);
    freopen("/dev/null", "w", stderr);
    execl(bin.c_str(), bin.c_str(), "render", scene.c_str(), "--out", o.c_str(), "--spp", s.c_str(), "--seed", "2", "--threads", "2",
          "--checkpoint", "0.05", (char*)nullptr);
    _exit(127);
  }
  // Kill it as soon as the first checkpoint is on disk.
  auto t0 = std::chrono::steady_clock::now();
  while (!fs::exists(state_path(out)) && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(60))
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  kill(pid, SIGKILL);
  int status;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the render finished before it could be killed";
  Film partial = load_film(state_path(out));
  std::printf("killed after %llu of %llu spp\n", (unsigned long long)partial.done, (unsigned long long)spp);
  ASSERT_LT(partial.done, spp);
  EXPECT_GT(partial.done, 0u);
  // Resume with another thread count: the exact sums make the result bit-identical.
  render("ck.exr", "--spp " + std::to_string(spp) + " --seed 2 --threads 1 --checkpoint 0.5 --resume");
  expect_identical(full, out.string());
  // A checkpoint of another render is refused.
  std::string err;
  EXPECT_NE(run_rt("render " + (dir_ / "scene.json").string() + " --out " + out.string() + " --spp 99 --resume", &err), 0);
  EXPECT_NE(err.find("different render"), std::string::npos) << err;
}

TEST(FilmGuard, RejectsNonFiniteNegativeAndHugeSamples) {
  Film film(RenderKey{2, 1, 0, 0, 4}, 0, 4);
  uint64_t rejected = 0;
  PixelSums& p = film.at(0, 0);
  EXPECT_TRUE(film.add(p, glm::vec3(0.5f), rejected));
  EXPECT_FALSE(film.add(p, glm::vec3(NAN, 0.0f, 0.0f), rejected));
  EXPECT_FALSE(film.add(p, glm::vec3(0.0f, INFINITY, 0.0f), rejected));
  EXPECT_FALSE(film.add(p, glm::vec3(0.0f, 0.0f, -1.0f), rejected));
  EXPECT_FALSE(film.add(p, glm::vec3(2e6f), rejected));
  EXPECT_EQ(rejected, 4u);
  film.done = 1;
  Image img = film_image(film);
  EXPECT_FLOAT_EQ(img.at(0, 0, 0), 0.5f);
  for (float v : img.pixels) EXPECT_TRUE(std::isfinite(v));
}

TEST(FilmState, RoundTripsAndRejectsCorruption) {
  auto dir = testing::temp_dir("state");
  Film film(RenderKey{3, 2, 9, 77, 16}, 4, 8);
  uint64_t r = 0;
  film.add(film.at(1, 1), glm::vec3(0.25f, 3.0f, 1e-7f), r);
  film.done = 1;
  save_film(dir / "a.accum", film);
  Film back = load_film(dir / "a.accum");
  EXPECT_EQ(back.key.scene_hash, 77u);
  EXPECT_EQ(back.first, 4u);
  EXPECT_TRUE(back.sums[4].value[1] == film.sums[4].value[1]);
  std::string bytes;
  {
    std::ifstream f(dir / "a.accum", std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(f), {});
  }
  bytes[100] ^= 1;
  testing::write_file(dir / "b.accum", bytes);
  EXPECT_THROW(load_film(dir / "b.accum"), Error);
  testing::write_file(dir / "c.accum", bytes.substr(0, 50));
  EXPECT_THROW(load_film(dir / "c.accum"), Error);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace envmap
