// The realtime program end to end: render, bench and view command lines, and their errors (one
// line, non-zero exit, the file named; no output image).
#include <gtest/gtest.h>

#include "image.h"
#include "test_scene.h"

namespace envmap {
namespace {

using namespace rt_test;

int one_line(const std::string& err) { return int(std::count(err.begin(), err.end(), '\n')); }

TEST(RenderCommand, WritesLinearExrAndPng) {
  fs::path dir = fresh_dir("cmd_render");
  fs::path scene = write_scene(dir, SceneSpec(), sphere_mesh(0.05f, 16), 0.9f);
  for (const char* mode : {"local", "seed", "ibl", "ibl-noao", "ibl-sampled"}) {
    std::string out, err;
    fs::path exr = dir / (std::string(mode) + ".exr"), png = dir / (std::string(mode) + ".png");
    ASSERT_EQ(run_realtime("render " + scene.string() + " --mode " + mode + " --out " + exr.string() + " --png " + png.string(), out, err), 0) << err;
    Image img = read_image(exr);
    EXPECT_EQ(img.width, 128);
    EXPECT_EQ(img.channels, 3);
    EXPECT_NEAR(img.at(0, 0, 0), 0.3f, 2e-3f) << "linear background radiance, no tone mapping";
    Image p = read_image(png);
    EXPECT_EQ(p.width, 128);
    EXPECT_NEAR(p.at(0, 0, 0), 0.3f, 0.01f) << "the PNG decodes (sRGB) to the same radiance";
  }
}

TEST(RenderCommand, BadInputIsOneLineAndWritesNothing) {
  fs::path dir = fresh_dir("cmd_bad");
  SceneSpec spec;
  spec.environment = R"({"constant": [0.3, 0.3, 0.3]})";
  spec.mesh_extra = "";
  fs::path scene = write_scene(dir, spec, sphere_mesh(0.05f, 8));
  fs::path exr = dir / "out.exr";
  std::string out, err;
  // ibl data that the scene names but that is not there.
  spec.environment = R"({"constant": [0.3, 0.3, 0.3], "ibl": "no_such_folder"})";
  write_text(scene, scene_text(spec));
  EXPECT_EQ(run_realtime("render " + scene.string() + " --mode ibl --out " + exr.string(), out, err), 1);
  EXPECT_EQ(one_line(err), 1) << err;
  EXPECT_NE(err.find("no_such_folder"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(exr));
  spec.environment = R"({"constant": [0.3, 0.3, 0.3]})";
  write_text(scene, scene_text(spec));
  // Unknown mode, wrong extension.
  EXPECT_EQ(run_realtime("render " + scene.string() + " --mode phong --out " + exr.string(), out, err), 1);
  EXPECT_NE(err.find("--mode"), std::string::npos) << err;
  EXPECT_EQ(run_realtime("render " + scene.string() + " --mode seed --out " + (dir / "x.png").string(), out, err), 1);
  // No EGL device: glvnd pointed at no vendor library at all.
  EXPECT_EQ(run_realtime("render " + scene.string() + " --mode seed --out " + exr.string(), out, err,
                         "__EGL_VENDOR_LIBRARY_FILENAMES=/nonexistent/egl_vendor.json"), 1);
  EXPECT_EQ(one_line(err), 1) << err;
  EXPECT_NE(err.find("EGL"), std::string::npos) << err;
  // A shader that does not compile (a broken copy of shaders/): file and line in the message.
  fs::path shaders = dir / "shaders";
  fs::create_directories(shaders);
  for (const auto& e : fs::directory_iterator(fs::path(ENVMAP_SOURCE_DIR) / "shaders")) fs::copy(e.path(), shaders / e.path().filename());
  std::string seed = slurp(shaders / "seed.frag");
  seed.replace(seed.find("vec3 co = c + o;"), 16, "vec3 co = c + undefined_name;");
  write_text(shaders / "seed.frag", seed);
  EXPECT_EQ(run_realtime("render " + scene.string() + " --mode seed --out " + exr.string(), out, err, "ENVMAP_SHADER_DIR=" + shaders.string()), 1);
  EXPECT_EQ(one_line(err), 1) << err;
  EXPECT_NE(err.find((shaders / "seed.frag").string() + ":"), std::string::npos) << err;
  EXPECT_NE(err.find("undefined_name"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(exr)) << "no image after any failure";
}

TEST(RenderCommand, NeverOverwritesAnInput) {
  fs::path dir = fresh_dir("cmd_inputs");
  write_gradient_cube(dir / "cube", 16);
  SceneSpec spec;
  spec.environment = R"({"cube": "cube"})";
  spec.mesh_extra = "";
  fs::path scene = write_scene(dir, spec, sphere_mesh(0.05f, 8));
  const std::string before = slurp(dir / "cube" / "px.exr");
  std::string out, err;
  EXPECT_EQ(run_realtime("render " + scene.string() + " --mode seed --out " + (dir / "cube" / "px.exr").string(), out, err), 1);
  EXPECT_NE(err.find("refusing to overwrite"), std::string::npos) << err;
  EXPECT_EQ(slurp(dir / "cube" / "px.exr"), before);
}

TEST(BenchCommand, PrintsOneJsonLine) {
  fs::path dir = fresh_dir("cmd_bench");
  Mesh mesh = sphere_mesh(0.05f, 16);
  fs::path scene = write_scene(dir, SceneSpec(), mesh, 0.9f);
  std::string out, err;
  // A few small frames: this checks the command and its output, not the speed.
  ASSERT_EQ(run_realtime("bench " + scene.string() + " --mode ibl --frames 5 --width 160 --height 90", out, err), 0) << err;
  ASSERT_EQ(std::count(out.begin(), out.end(), '\n'), 1) << out;
  nlohmann::json j = nlohmann::json::parse(out);
  EXPECT_EQ(j["mode"], "ibl");
  EXPECT_EQ(j["width"], 160);
  EXPECT_EQ(j["height"], 90);
  EXPECT_EQ(j["frames"], 5);
  EXPECT_EQ(j["triangles"], mesh.triangle_count());
  EXPECT_GT(j["mean_ms"].get<double>(), 0.0);
  EXPECT_GE(j["p95_ms"].get<double>(), j["mean_ms"].get<double>() * 0.5);
  EXPECT_FALSE(j["gl_renderer"].get<std::string>().empty());
}

// The default scene on a fresh clone: no `bake ibl` folder, no AO file. Every mode renders; the ibl
// data is computed on the first load, cached beside the scene, and served from there afterwards.
TEST(RenderCommand, DefaultSceneRendersEveryModeWithoutABake) {
  fs::path dir = fresh_dir("cmd_default");
  for (const auto& e : fs::directory_iterator(fs::path(ENVMAP_SOURCE_DIR) / "scenes" / "liver"))
    if (e.is_regular_file()) fs::copy(e.path(), dir / e.path().filename());  // a copy: the clone stays as it is
  const fs::path scene = dir / "scene.json";
  ASSERT_FALSE(fs::exists(dir / ".envmap-cache"));
  std::string out, err;
  for (const char* mode : {"ibl", "ibl-noao", "ibl-sampled", "seed", "local"}) {
    const fs::path exr = dir / (std::string(mode) + ".exr");
    ASSERT_EQ(run_realtime("render " + scene.string() + " --mode " + mode + " --msaa 0 --out " + exr.string(), out, err), 0) << mode << ": " << err;
    if (std::string(mode) == "ibl") {
      EXPECT_NE(err.find("environment has no ibl: computed"), std::string::npos) << err;
      EXPECT_NE(err.find("mesh has no ao: computed"), std::string::npos) << err;
    } else {
      EXPECT_EQ(err.find("computed"), std::string::npos) << mode << " recomputed: " << err;
    }
    Image img = read_image(exr);
    EXPECT_EQ(img.width, 512) << mode;
  }
  EXPECT_TRUE(fs::exists(dir / ".envmap-cache" / ".gitignore"));
  // The ibl image differs from ibl-noao only by the (computed) AO: darker on average, not equal.
  const Image ibl = read_image(dir / "ibl.exr"), noao = read_image(dir / "ibl-noao.exr");
  double sum_ibl = 0.0, sum_noao = 0.0;
  for (size_t k = 0; k < ibl.pixels.size(); ++k) {
    sum_ibl += ibl.pixels[k];
    sum_noao += noao.pixels[k];
  }
  EXPECT_LT(sum_ibl, sum_noao);
}

// Through a real window: GLFW under a virtual X server.
TEST(ViewCommand, ScreenshotThroughAWindow) {
  if (std::system("command -v xvfb-run >/dev/null 2>&1") != 0) GTEST_SKIP() << "xvfb-run is not installed";
  fs::path dir = fresh_dir("cmd_view");
  fs::path scene = write_scene(dir, SceneSpec(), sphere_mesh(0.05f, 16), 0.9f);
  fs::path shot = dir / "shot.png";
  std::string out, err;
  ASSERT_EQ(run_realtime("view " + scene.string() + " --mode seed --screenshot " + shot.string() + " --frames 3", out, err,
                         "xvfb-run -a -s '-screen 0 640x480x24'"), 0) << err;
  EXPECT_NE(err.find("keys"), std::string::npos) << "the keys are printed at start";
  Image img = read_image(shot);
  ASSERT_EQ(img.width, 128);
  // Non-trivial: the background corner is the environment, the centre is the lit sphere.
  EXPECT_NEAR(img.at(2, 2, 0), 0.3f, 0.01f);
  float centre = img.at(64, 64, 0);
  EXPECT_GT(std::abs(centre - 0.3f), 0.05f) << "the sphere shows in the window";
}

}  // namespace
}  // namespace envmap
