// The GPU prefilter (shaders/prefilter.frag) against core prefilter_ggx: the same estimator, so the
// levels agree up to how GL filters (its bilinear weights and lod fraction may be quantised, and it
// sums in float where the CPU sums in double); the ibl render from either chain is the same image
// up to that; and the on-load path keeps the GPU's data in cache entries of its own.
#include <gtest/gtest.h>

#include <cmath>
#include <sstream>

#include "error.h"
#include "gl_context.h"
#include "gpu_prefilter.h"
#include "ibl_cache.h"
#include "renderer.h"
#include "test_scene.h"

namespace envmap {
namespace {

using namespace rt_test;

// An HDR environment with what a prefilter can get wrong: a small sun 200 times the sky (the lod
// rule and the weights), a sharp horizon that crosses four faces (face edges, where each face is
// clamped on its own) and a colour gradient (the frame and the face orientation).
CubeMap test_environment(int n) {
  CubeMap c;
  c.size = n;
  const glm::vec3 sun = glm::normalize(glm::vec3(0.4f, 0.5f, -0.75f));
  for (int f = 0; f < 6; ++f) {
    c.faces[f] = Image(n, n, 3);
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        const glm::vec3 d = cube_texel_direction(f, x, y, n);
        glm::vec3 l = d.y > 0.05f ? glm::vec3(0.3f, 0.5f, 0.9f) * (0.5f + 0.5f * d.y) : glm::vec3(0.35f, 0.2f, 0.1f) * (0.6f + 0.4f * d.x);
        if (glm::dot(d, sun) > 0.995f) l += glm::vec3(200.0f, 180.0f, 150.0f);
        c.faces[f].set_rgb(x, y, l);
      }
  }
  return c;
}

double relative_rmse(const CubeMap& got, const CubeMap& want) {
  double d2 = 0.0, c2 = 0.0;
  for (int f = 0; f < 6; ++f)
    for (size_t i = 0; i < want.faces[f].pixels.size(); ++i) {
      const double c = want.faces[f].pixels[i], g = got.faces[f].pixels[i];
      d2 += (g - c) * (g - c);
      c2 += c * c;
    }
  return std::sqrt(d2 / c2);
}

// Tolerance per level: relative RMSE 2e-3. Measured on llvmpipe: at most 9.3e-4 on the golden
// scene's cube, at the 8 px level (alpha 1: every sample at lod 2.79 at a 64 px face, 3.79 at 128,
// 4.79 at 256, so the same 9.3e-4 at each face size in realtime bench-prefilter: GL keeps the lod
// fraction to 8 bits, which moves the blend of two coarse mips), 1.5e-5 on the synthetic cube. 2e-3 leaves room for hardware with 8-bit filter
// weights, and is below what a wrong estimator gives: 64 samples instead of 512
// (WrongSampleCountIsCaught), or seamless filtering, which blends across the face edges that the
// CPU clamps (1.9e-3 at 128 px level 1, 7e-3 at the 8 px level).
constexpr double kLevelTolerance = 2e-3;

TEST(GpuPrefilter, LevelsAgreeWithTheCpuEstimator) {
  const fs::path golden_cube = fs::path(ENVMAP_SOURCE_DIR) / "scenes" / "small" / "cube";
  HeadlessContext context;
  for (const CubeMap& env : {test_environment(64), resample_cubemap(load_cubemap(golden_cube), 64)}) {
    const std::vector<CubeMap> cpu = prefilter_ggx(env, {512, 2});
    const std::vector<CubeMap> gpu = gpu_prefilter_ggx(env, {512, 1});
    ASSERT_EQ(gpu.size(), cpu.size());
    ASSERT_EQ(cpu.size(), 4u);
    for (size_t l = 0; l < cpu.size(); ++l) {
      ASSERT_EQ(gpu[l].size, cpu[l].size) << "level " << l;
      const double e = relative_rmse(gpu[l], cpu[l]);
      if (l == 0) {
        EXPECT_EQ(e, 0.0);  // the mirror level is the input itself
      }
      EXPECT_LT(e, kLevelTolerance) << "level " << l << " (" << context.info().renderer << ")";
      std::cerr << "level " << l << " relative RMSE " << e << "\n";
    }
  }
}

// The comparison can fail: 64 samples instead of 512 (noise of the same estimator) is well outside it.
TEST(GpuPrefilter, WrongSampleCountIsCaught) {
  const CubeMap env = test_environment(64);
  const std::vector<CubeMap> cpu = prefilter_ggx(env, {512, 2});
  HeadlessContext context;
  const std::vector<CubeMap> gpu = gpu_prefilter_ggx(env, {64, 1});
  double worst = 0.0;
  for (size_t l = 1; l < cpu.size(); ++l) worst = std::max(worst, relative_rmse(gpu[l], cpu[l]));
  EXPECT_GT(worst, 5.0 * kLevelTolerance);
}

// The golden scene's ibl render with its prefiltered chain computed on the CPU and on the GPU (its
// 32 px cube resampled to 64 px: four levels). Bound: mean |gpu - cpu| within 1e-3 of the mean, and
// no channel of any pixel off by more than 1% of the brightest.
TEST(GpuPrefilter, IblRenderMatchesTheCpuChain) {
  SceneData data = load_scene_data(load_scene(fs::path(ENVMAP_SOURCE_DIR) / "scenes" / "small" / "scene.json"));
  ASSERT_TRUE(data.ibl);
  ASSERT_EQ(data.scene.environment.intensity, 1.0f);  // the IBL data's frame
  const CubeMap env = resample_cubemap(load_cubemap(data.scene.environment.path), 64);
  HeadlessContext context;
  data.ibl->prefiltered = prefilter_ggx(env, {512, 2});
  const Image cpu = render_image(data, Mode::kIblNoAo, 0);
  data.ibl->prefiltered = gpu_prefilter_ggx(env, {512, 1});
  const Image gpu = render_image(data, Mode::kIblNoAo, 0);
  double diff = 0.0, sum = 0.0, worst = 0.0, peak = 0.0;
  for (size_t i = 0; i < cpu.pixels.size(); ++i) {
    if (i % 4 == 3) continue;
    diff += std::abs(gpu.pixels[i] - cpu.pixels[i]);
    sum += cpu.pixels[i];
    worst = std::max(worst, double(std::abs(gpu.pixels[i] - cpu.pixels[i])));
    peak = std::max(peak, double(cpu.pixels[i]));
  }
  std::cerr << "mean relative difference " << diff / sum << ", worst " << worst / peak << " of the peak\n";
  EXPECT_LT(diff / sum, 1e-3);
  EXPECT_LT(worst, 1e-2 * peak);
}

// On load the GPU's chain is cached under a key of its own (its bits differ from the CPU's): a CPU
// load of the same scene computes and caches its own entry, and a second GPU load is served from
// the cache.
TEST(GpuPrefilter, OnLoadCachesTheGpuChainApart) {
  const fs::path dir = fresh_dir("gpu_prefilter_cache");
  const fs::path src = fs::path(ENVMAP_SOURCE_DIR) / "scenes" / "small";
  fs::copy(src / "cube", dir / "cube");
  Scene scene = load_scene(src / "scene.json");
  scene.file = dir / "scene.json";
  scene.environment.path = dir / "cube";
  scene.environment.ibl.clear();
  const CubeMap env = load_cubemap(dir / "cube");
  std::ostringstream first, second, third;
  const IblData gpu = scene_ibl_on(scene, env, PrefilterDevice::kGpu, first);
  EXPECT_NE(first.str().find("px, gpu)"), std::string::npos) << first.str();
  const IblData again = scene_ibl_on(scene, env, PrefilterDevice::kGpu, second);
  EXPECT_EQ(second.str().find("computed"), std::string::npos) << second.str();
  EXPECT_EQ(hash_ibl_data(again), hash_ibl_data(gpu));
  const IblData cpu = scene_ibl_on(scene, env, PrefilterDevice::kCpu, third);
  EXPECT_NE(third.str().find("px, cpu)"), std::string::npos) << third.str();
  EXPECT_EQ(hash_ibl_data(cpu), hash_ibl_data(compute_ibl(env, on_load_ibl_settings(env.size))));
  for (size_t l = 1; l < cpu.prefiltered.size(); ++l) EXPECT_LT(relative_rmse(gpu.prefiltered[l], cpu.prefiltered[l]), kLevelTolerance) << l;
  fs::remove_all(dir);
}

TEST(GpuPrefilter, ParsesTheDevice) {
  EXPECT_EQ(parse_prefilter_device("cpu"), PrefilterDevice::kCpu);
  EXPECT_EQ(parse_prefilter_device("gpu"), PrefilterDevice::kGpu);
  EXPECT_THROW(parse_prefilter_device("tpu"), Error);
}

TEST(GpuPrefilter, CommandsRefuseAnUnknownDevice) {
  std::string out, err;
  const fs::path scene = fs::path(ENVMAP_SOURCE_DIR) / "scenes" / "small" / "scene.json";
  const fs::path exr = fresh_dir("gpu_prefilter_cli") / "x.exr";
  EXPECT_NE(run_realtime("render " + scene.string() + " --mode ibl --prefilter tpu --out " + exr.string(), out, err), 0);
  EXPECT_NE(err.find("--prefilter: expected cpu or gpu, got 'tpu'"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(exr));
}

// bench-prefilter's line: both paths on the same cube, their levels' distance within the tolerance.
TEST(GpuPrefilter, BenchPrintsOneLine) {
  std::string out, err;
  const fs::path scene = fs::path(ENVMAP_SOURCE_DIR) / "scenes" / "small" / "scene.json";
  ASSERT_EQ(run_realtime("bench-prefilter " + scene.string() + " --face 32", out, err), 0) << err;
  const nlohmann::json j = nlohmann::json::parse(out);
  EXPECT_EQ(j["face"], 32);
  EXPECT_EQ(j["levels"], 3);
  EXPECT_EQ(j["samples"], 512);
  ASSERT_EQ(j["level_rel_rmse"].size(), 3u);
  EXPECT_EQ(j["level_rel_rmse"][0].get<double>(), 0.0);
  for (int l = 1; l < 3; ++l) EXPECT_LT(j["level_rel_rmse"][l].get<double>(), kLevelTolerance) << l;
  for (const char* k : {"cpu_prefilter_s", "gpu_prefilter_s", "gpu_context_s", "cpu_prefilter_cpu_s", "gpu_prefilter_cpu_s", "sh9_s", "dfg_s"})
    EXPECT_GT(j[k].get<double>(), 0.0) << k;
  EXPECT_FALSE(j["gl_renderer"].get<std::string>().empty());
}

}  // namespace
}  // namespace envmap
