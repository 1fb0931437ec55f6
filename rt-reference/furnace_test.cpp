// pbrt-style furnaces: closed or convex scenes whose every pixel has a known value.
#include <gtest/gtest.h>

#include "cubemap.h"
#include "image.h"
#include "renderer.h"
#include "scene.h"
#include "test_scenes.h"

namespace envmap {
namespace {

using testing::scene_json;

struct Rendered {
  Image image;
  Film film;
};

// Two estimators compared by `agreement` take different seeds: with one seed their paths share
// numbers (BSDF-only paths draw the environment's numbers too), so their difference would vary less
// than its standard error says, and a bias would hide in it.
Rendered render_scene(const std::filesystem::path& file, uint64_t spp, int max_depth, int threads = 2,
                      RenderSettings settings = {}, uint64_t seed = 7) {
  Scene scene = load_scene(file);
  settings.max_depth = max_depth;
  auto rs = load_render_scene(scene, settings);
  Film film(RenderKey{scene.camera.width, scene.camera.height, seed, 0, spp}, 0, spp);
  RenderJob job;
  job.seed = seed;
  job.threads = threads;
  render_film(*rs, film, job);
  return {film_image(film), film};
}

// Mean over pixels and RGB, and the largest deviation from `expected` in units of the pixel's own
// standard error (with a floor for the sphere's tessellation, which moves the walls by < 6e-4).
void check_furnace(const Rendered& r, double expected, const char* what) {
  double sum = 0.0, worst = 0.0;
  for (int y = 0; y < r.image.height; ++y)
    for (int x = 0; x < r.image.width; ++x)
      for (int c = 0; c < 3; ++c) {
        double v = r.image.at(x, y, c), var = r.image.at(x, y, 10 + c);
        sum += v;
        worst = std::max(worst, std::abs(v - expected) / (std::sqrt(var) + 2e-3));
      }
  double mean = sum / (3.0 * r.image.width * r.image.height);
  std::printf("%s: mean %.5f (expected %.5f), worst pixel %.2f sigma\n", what, mean, expected, worst);
  EXPECT_NEAR(mean, expected, 0.005) << what;
  EXPECT_LT(worst, 6.0) << what;
  EXPECT_EQ(r.film.rejected, 0u) << what;
}

// Two unbiased estimators of one image, pixel by pixel: the largest difference in units of their
// joint standard error, the image means, and the means' difference in its own standard errors.
struct Agreement {
  double worst = 0.0, mean_a = 0.0, mean_b = 0.0, z_mean = 0.0;
};
Agreement agreement(const Image& a, const Image& b) {
  Agreement r;
  double var_sum = 0.0;
  const int n = a.width * a.height * 3;
  for (int y = 0; y < a.height; ++y)
    for (int x = 0; x < a.width; ++x)
      for (int c = 0; c < 3; ++c) {
        double va = a.at(x, y, c), vb = b.at(x, y, c);
        double var = a.at(x, y, 10 + c) + b.at(x, y, 10 + c);
        r.worst = std::max(r.worst, std::abs(va - vb) / (std::sqrt(var) + 1e-4));
        r.mean_a += va / n;
        r.mean_b += vb / n;
        var_sum += var;
      }
  r.z_mean = std::abs(r.mean_a - r.mean_b) * n / std::sqrt(var_sum);  // pixels are independent
  return r;
}

// Environment sampling + MIS against BSDF sampling alone (other seed), 1024 spp, depth 8: pixel by
// pixel within 6 joint standard errors, image means within 5. Returns the full estimator's render.
Rendered expect_env_sampling_agrees_with_bsdf_sampling(const std::filesystem::path& f, const char* what) {
  RenderSettings bsdf_only;
  bsdf_only.env_sampling = false;
  Rendered bsdf = render_scene(f, 1024, 8, 2, bsdf_only, 11), full = render_scene(f, 1024, 8);
  Agreement r = agreement(full.image, bsdf.image);
  std::printf("%s: environment sampling vs BSDF sampling: means %.5f %.5f (%.2f sigma), worst pixel %.2f sigma\n", what,
              r.mean_a, r.mean_b, r.z_mean, r.worst);
  EXPECT_LT(r.worst, 6.0) << what;
  EXPECT_LT(r.z_mean, 5.0) << what;
  EXPECT_EQ(full.film.rejected + bsdf.film.rejected, 0u) << what;
  return full;
}

class Furnace : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::temp_dir("furnace");
    write_obj(dir_ / "room.obj", testing::uv_sphere(64, 1.0f, true));
    write_obj(dir_ / "ball.obj", testing::uv_sphere(64, 1.0f, false));
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::filesystem::path scene(const std::string& name, const std::string& text) {
    testing::write_file(dir_ / name, text);
    return dir_ / name;
  }
  // A coated sphere in a rotated high-contrast map: a bright spot, 30% black texels.
  std::filesystem::path high_contrast_scene() {
    CubeMap cube;
    cube.size = 16;
    Rng g(5, 5);
    const glm::vec3 spot = glm::normalize(glm::vec3(0.5f, 1.0f, -0.2f));
    for (int f = 0; f < 6; ++f) {
      cube.faces[f] = Image(16, 16, 3);
      for (int y = 0; y < 16; ++y)
        for (int x = 0; x < 16; ++x) {
          bool bright = glm::dot(cube_texel_direction(f, x, y, 16), spot) > 0.95f;
          float l = bright ? 20.0f : g.uniform() < 0.3f ? 0.0f : 0.5f * g.uniform();
          cube.faces[f].set_rgb(x, y, glm::vec3(l, 0.8f * l, 0.6f * l));
        }
    }
    std::filesystem::create_directories(dir_ / "cube");
    save_cubemap(dir_ / "cube", cube, false);
    return scene("binned.json", scene_json("ball.obj", "[0, 0.5, 3]", "[0, 0, 0]", 16,
                                           "{\"base_color\": [0.6, 0.4, 0.3], \"roughness\": 0.15, \"ior\": 1.38}", "[]",
                                           "{\"cube\": \"cube\", \"rotation_deg\": 40}"));
  }
  std::filesystem::path dir_;
};

const char* kGreyLambert = "{\"base_color\": [0.5, 0.5, 0.5], \"ior\": 1.0}";  // ior 1: no coat
const char* kBlack = "{\"constant\": [0, 0, 0]}";

TEST_F(Furnace, PointLightInClosedSphereReadsOne) {
  // E = pi / 1^2 on every wall point, L = Kd E / pi = 0.5 per bounce: sum over bounces = 1.
  auto f = scene("one.json", scene_json("room.obj", "[0, 0, 0]", "[0, 0, -1]", 32, kGreyLambert,
                                        "[{\"type\": \"point\", \"position\": [0, 0, 0], \"intensity\": [3.14159265, 3.14159265, 3.14159265]}]", kBlack));
  check_furnace(render_scene(f, 1024, 64), 1.0, "point light, depth 64");
  // With the default depth of 8 bounces the sum stops at 1 - 2^-8.
  auto f16 = scene("one16.json", scene_json("room.obj", "[0, 0, 0]", "[0, 0, -1]", 16, kGreyLambert,
                                            "[{\"type\": \"point\", \"position\": [0, 0, 0], \"intensity\": [3.14159265, 3.14159265, 3.14159265]}]", kBlack));
  check_furnace(render_scene(f16, 1024, 8), 1.0 - std::ldexp(1.0, -8), "point light, depth 8");
}

TEST_F(Furnace, FourLightsInClosedSphereReadOne) {
  const std::string l = "{\"type\": \"point\", \"position\": [0, 0, 0], \"intensity\": [0.78539816, 0.78539816, 0.78539816]}";
  auto f = scene("four.json", scene_json("room.obj", "[0, 0, 0]", "[0.3, -0.2, -1]", 16, kGreyLambert,
                                         "[" + l + ", " + l + ", " + l + ", " + l + "]", kBlack));
  check_furnace(render_scene(f, 1024, 64), 1.0, "four lights");
}

TEST_F(Furnace, WhiteSphereInUniformEnvironmentReadsOne) {
  // A convex white Lambertian sees the whole environment over its hemisphere: L = 1 everywhere,
  // and the background is the environment itself.
  auto f = scene("white.json", scene_json("ball.obj", "[0, 0.5, 3]", "[0, 0, 0]", 32, "{\"base_color\": [1, 1, 1], \"ior\": 1.0}",
                                          "[]", "{\"constant\": [1, 1, 1]}"));
  check_furnace(render_scene(f, 1024, 8), 1.0, "white sphere, constant environment");
}

// In a constant environment the renderer samples no light (make_render_scene turns environment
// sampling off): no shadow rays, and a convex white Lambertian, every BSDF sample of which escapes
// with weight albedo x radiance, reads exactly 1 with zero variance. With environment sampling and
// MIS, as before, every sample cast a shadow ray and no pixel on the sphere was exact.
TEST_F(Furnace, ConstantEnvironmentIsReachedByBsdfSamplesAlone) {
  auto f = scene("white_nee.json", scene_json("ball.obj", "[0, 0.5, 3]", "[0, 0, 0]", 32, "{\"base_color\": [1, 1, 1], \"ior\": 1.0}",
                                              "[]", "{\"constant\": [1, 1, 1]}"));
  Scene scene = load_scene(f);
  RenderSettings settings;
  settings.max_depth = 8;
  auto rs = load_render_scene(scene, settings);
  EXPECT_FALSE(rs->settings.env_sampling);
  // The render's key hashes the settings it takes: checkpoints from before are another render.
  EXPECT_NE(render_hash(scene, rs->settings), render_hash(scene, settings));
  Film film(RenderKey{scene.camera.width, scene.camera.height, 7, 0, 64}, 0, 64);
  RenderJob job;
  job.seed = 7;
  job.threads = 2;
  const RenderStats stats = render_film(*rs, film, job);
  EXPECT_EQ(stats.shadow_rays, 0u);
  const Image img = film_image(film);
  size_t exact = 0, n = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      if (!(img.at(x, y, 9) > 0.0f)) continue;  // the background reads 1 whatever the estimator
      ++n;
      bool one = true;
      for (int c = 0; c < 3; ++c) one = one && std::abs(img.at(x, y, c) - 1.0f) < 1e-5f && img.at(x, y, 10 + c) < 1e-10f;
      exact += one;
    }
  // The rest lose a sample now and then where the tessellated sphere's interpolated normal sends a
  // cosine sample below its facet (the path ends there, as pbrt's does).
  std::printf("constant environment: %zu of %zu sphere pixels 1 with zero variance (to float rounding)\n", exact, n);
  EXPECT_GT(n, 100u);
  EXPECT_GT(double(exact), 0.98 * double(n));
}

// The bench's cosine-only baseline (no environment sampling, the coat never sampled by its lobe) is
// unbiased too: on a coated sphere, where the coat's highlight matters, it agrees pixel by pixel
// with BSDF sampling of both lobes (what the renderer takes in a constant environment) within
// their joint standard error.
TEST_F(Furnace, CosineOnlySamplingAgreesWithFullSampling) {
  auto f = scene("coated.json", scene_json("ball.obj", "[0, 0.5, 3]", "[0, 0, 0]", 16,
                                           "{\"base_color\": [0.6, 0.4, 0.3], \"roughness\": 0.15, \"ior\": 1.38}", "[]",
                                           "{\"constant\": [1, 1, 1]}"));
  RenderSettings cosine;
  cosine.env_sampling = false;
  cosine.cosine_only = true;
  Rendered full = render_scene(f, 1024, 8), cos = render_scene(f, 1024, 8, 2, cosine, 11);
  Agreement r = agreement(full.image, cos.image);
  std::printf("cosine-only vs full sampling: means %.5f %.5f, worst pixel %.2f sigma\n", r.mean_a, r.mean_b, r.worst);
  EXPECT_LT(r.worst, 6.0);
  EXPECT_NEAR(r.mean_b, r.mean_a, 0.005);
  EXPECT_EQ(cos.film.rejected, 0u);
}

// The environment sampled for the shading normal (its pdf zero below the reach of the normal's
// bin and on black texels, where bilinear filtering still gives light) + BSDF sampling by MIS is
// unbiased with either heuristic: on a coated sphere in a high-contrast map, rotated, it agrees
// pixel by pixel with BSDF sampling alone within their joint standard error.
TEST_F(Furnace, NormalBinnedEnvironmentSamplingAgreesWithBsdfSampling) {
  auto f = high_contrast_scene();
  RenderSettings bsdf_only;
  bsdf_only.env_sampling = false;
  Rendered bsdf = render_scene(f, 1024, 8, 2, bsdf_only, 11);
  EXPECT_EQ(bsdf.film.rejected, 0u);
  std::vector<float> previous;
  for (MisHeuristic h : {MisHeuristic::kBalance, MisHeuristic::kPower}) {
    RenderSettings with_env;
    with_env.mis = h;
    Rendered full = render_scene(f, 1024, 8, 2, with_env);
    // Same seed, same paths: only the weights differ, so an ignored setting gives equal images.
    if (!previous.empty()) {
      EXPECT_NE(full.image.pixels, previous) << "--mis changed nothing";
    }
    previous = full.image.pixels;
    Agreement r = agreement(full.image, bsdf.image);
    std::printf("binned environment sampling (%s) vs BSDF sampling: means %.5f %.5f (%.2f sigma), worst pixel %.2f sigma\n",
                to_string(h), r.mean_a, r.mean_b, r.z_mean, r.worst);
    EXPECT_LT(r.worst, 6.0) << to_string(h);
    EXPECT_LT(r.z_mean, 5.0) << to_string(h);  // the image means differ by less than 5 standard errors of their difference
    EXPECT_EQ(full.film.rejected, 0u);
  }
}

// With a proxy sphere (and an orientation) a ray's radiance depends on where it starts, while the
// environment's sampling tables stay those of the view from the capture point: a texel they give
// no power can carry radiance from some origin. Environment sampling + MIS must still agree with
// BSDF sampling alone, and the proxy must change the image.
TEST_F(Furnace, EnvironmentSamplingWithAProxySphereAgreesWithBsdfSampling) {
  high_contrast_scene();
  const std::string env = "{\"cube\": \"cube\", \"rotation_deg\": 40, \"orientation\": [1, 0, 0, 0, 0, -1, 0, 1, 0], "
                          "\"proxy\": {\"center\": [0.2, 0.1, 0], \"radius\": 4, \"capture\": [0.5, 0.3, -0.2]}}";
  auto f = scene("proxy.json", scene_json("ball.obj", "[0, 0.5, 3]", "[0, 0, 0]", 16,
                                          "{\"base_color\": [0.6, 0.4, 0.3], \"roughness\": 0.15, \"ior\": 1.38}", "[]", env));
  const Rendered full = expect_env_sampling_agrees_with_bsdf_sampling(f, "proxy sphere");
  auto at_infinity = scene("infinity.json", scene_json("ball.obj", "[0, 0.5, 3]", "[0, 0, 0]", 16,
                                                       "{\"base_color\": [0.6, 0.4, 0.3], \"roughness\": 0.15, \"ior\": 1.38}", "[]",
                                                       "{\"cube\": \"cube\", \"rotation_deg\": 40, \"orientation\": [1, 0, 0, 0, 0, -1, 0, 1, 0]}"));
  Agreement moved = agreement(render_scene(at_infinity, 1024, 8).image, full.image);
  EXPECT_GT(moved.worst, 10.0) << "the proxy changed nothing";
}

// The scrambled Sobol sampler is unbiased. The closed-sphere furnace checks its Russian roulette
// and depth (every path there has the same value otherwise: 1 - 2^-8 at depth 8); the coated
// sphere in the high-contrast map, where directions matter, must agree with independent sampling
// within their joint standard error (Sobol's own variance estimate usually overstates its error,
// which loosens that bound on its side only).
TEST_F(Furnace, SobolSamplerIsUnbiased) {
  RenderSettings sobol;
  sobol.sampler = SamplerKind::kSobol;
  auto room = scene("room16.json", scene_json("room.obj", "[0, 0, 0]", "[0.3, -0.2, -1]", 16, kGreyLambert,
                                              "[{\"type\": \"point\", \"position\": [0, 0, 0], \"intensity\": [3.14159265, 3.14159265, 3.14159265]}]", kBlack));
  check_furnace(render_scene(room, 1024, 8, 2, sobol), 1.0 - std::ldexp(1.0, -8), "point light, depth 8, sobol");
  auto f = high_contrast_scene();
  Rendered independent = render_scene(f, 1024, 8), qmc = render_scene(f, 1024, 8, 2, sobol, 11);
  Agreement r = agreement(independent.image, qmc.image);
  std::printf("sobol vs independent sampling: means %.5f %.5f (%.2f sigma), worst pixel %.2f sigma\n", r.mean_a, r.mean_b,
              r.z_mean, r.worst);
  EXPECT_LT(r.worst, 6.0);
  EXPECT_LT(r.z_mean, 5.0);
  EXPECT_EQ(qmc.film.rejected, 0u);
}

// The first hit's extra coat samples (RenderSettings::coat_samples, multi-sample MIS with the
// environment and BSDF samples) are unbiased with either heuristic: on the coated sphere in the
// high-contrast map, the default count and 16 agree pixel by pixel with none (the two-technique
// estimator, other seed). And the pixel variance (independent samples, so variance.RGB is the true
// variance of the mean) falls as the count grows: 16 at least halve it.
TEST_F(Furnace, CoatSamplesAreUnbiasedAndLowerTheVariance) {
  auto f = high_contrast_scene();
  RenderSettings none;
  none.coat_samples = 0;
  const Rendered base = render_scene(f, 1024, 8, 2, none, 11);
  auto variance = [](const Image& im) {
    double v = 0.0;
    for (size_t i = 0; i < im.pixels.size(); i += im.channels)
      for (int c = 0; c < 3; ++c) v += im.pixels[i + 10 + c];
    return v;
  };
  const int default_count = RenderSettings{}.coat_samples;
  ASSERT_GT(default_count, 0);
  ASSERT_LT(default_count, 16);
  std::vector<double> ratio;
  for (int count : {default_count, 16})
    for (MisHeuristic h : {MisHeuristic::kBalance, MisHeuristic::kPower}) {
      RenderSettings coat;
      coat.coat_samples = count;
      coat.mis = h;
      const Rendered r = render_scene(f, 1024, 8, 2, coat);
      const Agreement a = agreement(r.image, base.image);
      std::printf("%d coat samples (%s) vs none: means %.5f %.5f (%.2f sigma), worst pixel %.2f sigma\n", count, to_string(h),
                  a.mean_a, a.mean_b, a.z_mean, a.worst);
      EXPECT_LT(a.worst, 6.0) << count << " " << to_string(h);
      EXPECT_LT(a.z_mean, 5.0) << count << " " << to_string(h);
      EXPECT_EQ(r.film.rejected, 0u);
      if (h == MisHeuristic::kBalance) ratio.push_back(variance(r.image) / variance(base.image));
    }
  std::printf("pixel variance against none: %d coat samples %.3f, 16: %.3f\n", default_count, ratio[0], ratio[1]);
  EXPECT_LT(ratio[0], 1.0);
  EXPECT_LT(ratio[1], ratio[0]);
  EXPECT_LT(ratio[1], 0.5);
  // A checkpoint of one is never resumed as the other.
  const Scene sc = load_scene(f);
  EXPECT_NE(render_hash(sc, RenderSettings{}), render_hash(sc, none));
}

// A material without a coat (ior 1) takes no coat samples: the same image, bit for bit, whatever
// coat_samples says. (Its Fresnel factor is not exactly 0 in float, so the lobe probability alone
// would let them through: before the ior test, 8 of them changed this image.)
TEST_F(Furnace, NoCoatNoCoatSamples) {
  high_contrast_scene();
  auto f = scene("lambert.json", scene_json("ball.obj", "[0, 0.5, 3]", "[0, 0, 0]", 16, kGreyLambert, "[]",
                                            "{\"cube\": \"cube\", \"rotation_deg\": 40}"));
  RenderSettings none, many;
  none.coat_samples = 0;
  many.coat_samples = 16;
  const Rendered a = render_scene(f, 64, 8, 2, none), b = render_scene(f, 64, 8, 2, many);
  EXPECT_EQ(a.image.pixels, b.image.pixels);
  // So its render key ignores the count: its checkpoints resume whatever the count.
  const Scene sc = load_scene(f);
  EXPECT_EQ(render_hash(sc, none), render_hash(sc, many));
}

// An equirect map is looked up at its own resolution while its sampling tables come from a cube
// resampled from it, so the two disagree texel by texel (a lit equirect pixel can fall in a block
// of no power). The estimator must stay unbiased: on a coated sphere in a rotated high-contrast
// equirect (a bright spot, 30% black pixels, so blocks are mixed), environment sampling + MIS
// agrees pixel by pixel with BSDF sampling alone. (The spot is wider and dimmer than the cube
// test's: with a 20x spot over 18 degrees, BSDF sampling alone at 1024 spp missed it often enough
// that one pixel in four seeds read 7.8 sigma while the image means agreed within 0.6 sigma.)
TEST_F(Furnace, EnvironmentSamplingOfAnEquirectAgreesWithBsdfSampling) {
  Image sky(64, 32, 3);
  Rng g(9, 9);
  const glm::vec3 spot = glm::normalize(glm::vec3(-0.4f, 0.9f, 0.3f));
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 64; ++x) {
      bool bright = glm::dot(equirect_direction((x + 0.5f) / 64, (y + 0.5f) / 32), spot) > 0.9f;
      float l = bright ? 8.0f : g.uniform() < 0.3f ? 0.0f : 0.5f * g.uniform();
      sky.set_rgb(x, y, glm::vec3(l, 0.7f * l, 0.5f * l));
    }
  write_image(dir_ / "contrast.exr", sky);
  auto f = scene("contrast.json", scene_json("ball.obj", "[0, 0.5, 3]", "[0, 0, 0]", 16,
                                             "{\"base_color\": [0.6, 0.4, 0.3], \"roughness\": 0.15, \"ior\": 1.38}", "[]",
                                             "{\"equirect\": \"contrast.exr\", \"rotation_deg\": 40}"));
  expect_env_sampling_agrees_with_bsdf_sampling(f, "equirect");
}

// The same furnace lit by an equirect file (looked up at its own resolution), rotated: still 1.
TEST_F(Furnace, WhiteSphereInUniformEquirectReadsOne) {
  write_image(dir_ / "sky.exr", Image(64, 32, 3, 1.0f));
  auto f = scene("equirect.json", scene_json("ball.obj", "[0, 0.5, 3]", "[0, 0, 0]", 16, "{\"base_color\": [1, 1, 1], \"ior\": 1.0}",
                                             "[]", "{\"equirect\": \"sky.exr\", \"rotation_deg\": 75}"));
  check_furnace(render_scene(f, 1024, 8), 1.0, "white sphere, equirect environment");
}

// Direct light only (one bounce) from a scope light at the camera in the centre of the room:
// a wall point in direction d reads Kd / pi * I * cone(forward . d) / 1^2 = 0.5 cone(forward . d).
// Expected pixel values average that over a 16x16 grid of the pixel's footprint.
TEST_F(Furnace, ScopeLightConeDirectLighting) {
  auto f = scene("scope.json", scene_json("room.obj", "[0, 0, 0]", "[0, 0, -1]", 32, kGreyLambert,
                                          "[{\"type\": \"scope\", \"intensity\": [3.14159265, 3.14159265, 3.14159265], "
                                          "\"inner_deg\": 10, \"outer_deg\": 22}]", kBlack));
  Rendered r = render_scene(f, 256, 1);
  Scene s = load_scene(f);
  const LightDesc& light = s.lights[0];
  double worst = 0;
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x) {
      double expect = 0;
      for (int a = 0; a < 16; ++a)
        for (int b = 0; b < 16; ++b)
          expect += 0.5 * cone_falloff(light, glm::dot(s.camera.forward(), s.camera.ray_direction(x + (a + 0.5f) / 16, y + (b + 0.5f) / 16)));
      expect /= 256;
      double dev = std::abs(r.image.at(x, y, 1) - expect) / (std::sqrt(r.image.at(x, y, 11)) + 2e-3);
      worst = std::max(worst, dev);
    }
  std::printf("scope cone: worst pixel %.2f sigma\n", worst);
  EXPECT_LT(worst, 6.0);
  EXPECT_NEAR(r.image.at(16, 16, 0), 0.5, 2e-3);  // inside the inner cone
  EXPECT_EQ(r.image.at(0, 0, 0), 0.0f);           // outside the outer cone (about 40 degrees off axis)
}

}  // namespace
}  // namespace envmap
