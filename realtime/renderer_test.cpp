// Headless renders through EGL at 128^2: every mode, the furnace, the view against core's Camera,
// the background against core's cube-map lookup, and the bad inputs the renderer must refuse.
#include <gtest/gtest.h>

#include <glm/trigonometric.hpp>

#include "environment.h"
#include "error.h"
#include "gl_context.h"
#include "json_reader.h"
#include "renderer.h"
#include "test_scene.h"

namespace envmap {
namespace {

using namespace rt_test;

Image render(const fs::path& scene_file, Mode mode, int msaa = 0, bool ibl_on_load = false) {
  SceneData data = load_scene_data(load_scene(scene_file), ibl_on_load);
  HeadlessContext context;
  return render_image(data, mode, msaa);
}

struct Coverage {
  int mesh = 0, background = 0;
};
Coverage coverage(const Image& img) {
  Coverage c;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) (img.at(x, y, 3) > 0.5f ? c.mesh : c.background)++;
  return c;
}

TEST(Render, EveryModeGivesPlausibleValues) {
  fs::path dir = fresh_dir("modes");
  fs::path scene = write_scene(dir, SceneSpec(), sphere_mesh(0.05f, 24), 0.8f);
  for (Mode mode : kModes) {
    SCOPED_TRACE(to_string(mode));
    Image img = render(scene, mode);
    ASSERT_EQ(img.width, 128);
    ASSERT_EQ(img.height, 128);
    Coverage c = coverage(img);
    // The sphere (radius 0.05 at 0.25 under a 40 degree view) covers about a quarter of the image.
    EXPECT_GT(c.mesh, 128 * 128 / 8);
    EXPECT_GT(c.background, 128 * 128 / 3);
    double mesh_sum = 0.0;
    float mesh_max = 0.0f;
    for (int y = 0; y < 128; ++y)
      for (int x = 0; x < 128; ++x)
        for (int k = 0; k < 3; ++k) {
          float v = img.at(x, y, k);
          ASSERT_TRUE(std::isfinite(v));
          ASSERT_GE(v, 0.0f);
          if (img.at(x, y, 3) > 0.5f) {
            mesh_sum += v;
            mesh_max = std::max(mesh_max, v);
          } else {
            ASSERT_NEAR(v, 0.3f, 2e-3f);  // constant environment in the background
          }
        }
    double mean = mesh_sum / (3.0 * c.mesh);
    // Lit tissue under a 0.3 environment and a weak scope light: well above black, below 1.
    // The scope light alone gives about E albedo / pi ~ 0.25 * 0.4 / pi ~ 0.03 at the centre (local).
    EXPECT_GT(mean, 0.005) << "mean over the mesh";
    EXPECT_LT(mesh_max, 1.5f);
    // The red base must show: red exceeds blue on average (albedo 0.7 vs 0.25).
    double r = 0, b = 0;
    for (int y = 0; y < 128; ++y)
      for (int x = 0; x < 128; ++x)
        if (img.at(x, y, 3) > 0.5f) {
          r += img.at(x, y, 0);
          b += img.at(x, y, 2);
        }
    EXPECT_GT(r, b * 1.1);
  }
}

// White furnace: constant radiance 1 everywhere, albedo 1, no coat (IOR 1: F = 0), no lights. The
// SH9 irradiance is pi, the diffuse term albedo/pi * pi = 1: every pixel reads 1.
TEST(Render, IblFurnaceReadsOne) {
  fs::path dir = fresh_dir("furnace");
  SceneSpec spec;
  spec.material = R"({"base_color": [1, 1, 1], "roughness": 0.3, "ior": 1.0})";
  spec.lights = "[]";
  // Radiance 0.5 at intensity 2: the IBL data are baked at intensity 1 and must be scaled.
  spec.environment = R"({"constant": [0.5, 0.5, 0.5], "intensity": 2, "ibl": "ibl"})";
  fs::path scene = write_scene(dir, spec, sphere_mesh(0.05f, 24), 1.0f, glm::vec3(0.5f));
  for (Mode mode : {Mode::kIbl, Mode::kIblNoAo}) {
    Image img = render(scene, mode);
    int mesh = 0;
    double worst = 0.0;
    for (int y = 0; y < img.height; ++y)
      for (int x = 0; x < img.width; ++x) {
        if (img.at(x, y, 3) < 0.5f) continue;
        ++mesh;
        for (int k = 0; k < 3; ++k) worst = std::max(worst, std::abs(double(img.at(x, y, k)) - 1.0));
      }
    EXPECT_GT(mesh, 1000);
    EXPECT_LT(worst, 0.01) << to_string(mode);
  }
}

// With the coat on, each pixel of the white furnace reads the directional albedo of the brdf.h
// material at its n.v: the exact-Fresnel GGX lobe (integrated here) plus (1 - F(n.v)) T for the
// base. The split sum is exact for a constant environment and the mode's specular weight is the
// exact-Fresnel lobe's albedo (core's coat_specular_albedo), so at n.v >= 0.4 only 0.002 is
// allowed (measured: under 0.001), which the Schlick split of the DFG table used before misses by
// up to about 0.007 at n.v 0.5-0.8. Nearer the rim the 32-segment sphere's interpolated normals
// part from the ideal sphere's enough to move the albedo by up to 0.056 at n.v 0.1: not checked.
// Both the split sum and ibl-sampled (whose self-normalised lobe average of a constant is that
// constant), at intensity 2 over a radiance of 0.5: each applies the intensity once.
TEST(Render, IblFurnaceWithCoatMatchesTheMaterialAlbedo) {
  fs::path dir = fresh_dir("furnace_coat");
  SceneSpec spec;
  spec.material = R"({"base_color": [1, 1, 1], "roughness": 0.15, "ior": 1.38})";
  spec.lights = "[]";
  spec.environment = R"({"constant": [0.5, 0.5, 0.5], "intensity": 2, "ibl": "ibl"})";
  fs::path scene = write_scene(dir, spec, sphere_mesh(0.05f, 32), 1.0f, glm::vec3(0.5f));
  const Camera cam = load_scene(scene).camera;
  const float eta = 1.38f, alpha = 0.15f, t = coat_diffuse_transmission(eta);
  for (Mode mode : {Mode::kIbl, Mode::kIblSampled}) {
    SCOPED_TRACE(to_string(mode));
    Image img = render(scene, mode);
    int checked = 0;
    float hi = 0.0f;
    double worst = 0.0;
    for (int y = 0; y < img.height; ++y)
      for (int x = 0; x < img.width; ++x) {
        if (img.at(x, y, 3) < 0.5f) continue;
        hi = std::max(hi, img.at(x, y, 0));
        // The pixel's ray against the ideal sphere (radius 0.05 at the origin).
        glm::vec3 d = cam.ray_direction(x + 0.5f, y + 0.5f), o = cam.position;
        float b = glm::dot(o, d), c = glm::dot(o, o) - 0.05f * 0.05f, disc = b * b - c;
        if (disc <= 0.0f) continue;
        glm::vec3 n = glm::normalize(o + (-b - std::sqrt(disc)) * d);
        float nv = -glm::dot(n, d);
        if (nv < 0.4f) continue;  // towards the silhouette the polygon and the sphere part ways
        double spec_albedo = ggx_albedo(nv, alpha, 1024, [&](float vh) { return fresnel_dielectric(vh, eta); });
        double expect = spec_albedo + (1.0 - fresnel_dielectric(nv, eta)) * t;
        EXPECT_NEAR(img.at(x, y, 0), expect, 0.002) << "pixel " << x << "," << y << " n.v " << nv;
        worst = std::max(worst, std::abs(img.at(x, y, 0) - expect));
        ++checked;
      }
    EXPECT_GT(checked, 1000);
    EXPECT_LE(hi, 1.01f);  // never more light out than in
    std::cout << "coated furnace, " << to_string(mode) << ": worst pixel off by " << worst << " (n.v >= 0.4)\n";
  }
}

// ibl-sampled against the lobe integral itself, where the split sum is weakest: a black-based coated
// sphere (so only the coat's reflection shows), no lights, under a smooth sky L(d) = ((1 + d.y) / 2)^4
// that changes most across the horizon, which grazing lobes reach. Per pixel of the rim band
// (n.v 0.15-0.5), the expected radiance is int f_spec cos L dl over the ideal sphere's normal, by
// D-sampling (not the shader's visible-normal sampling). The sampled mode must be at least twice
// as close as the split sum there, and within 3% of the integral on average.
TEST(Render, IblSampledFollowsTheLobeAtGrazingViews) {
  fs::path dir = fresh_dir("lobe_sampled");
  auto sky = [](const glm::vec3& d) { return std::pow(0.5f * (1.0f + d.y), 4.0f); };
  save_cubemap(dir / "cube", cubemap_from_directions(64, [&](const glm::vec3& d) { return glm::vec3(sky(d)); }), false);
  SceneSpec spec;
  spec.material = R"({"base_color": [0, 0, 0], "roughness": 0.3, "ior": 1.38})";
  spec.lights = "[]";
  spec.environment = R"({"cube": "cube"})";  // the IBL data computed on load
  fs::path scene = write_scene(dir, spec, sphere_mesh(0.05f, 64));
  const Image sampled = render(scene, Mode::kIblSampled, 0, true), split = render(scene, Mode::kIbl, 0, true);
  const Camera cam = load_scene(scene).camera;
  const float eta = 1.38f, alpha = 0.3f;
  double err_sampled = 0.0, err_split = 0.0, sum_expected = 0.0;
  int n = 0;
  for (int y = 0; y < sampled.height; ++y)
    for (int x = 0; x < sampled.width; ++x) {
      if (sampled.at(x, y, 3) < 0.5f) continue;
      glm::vec3 d = cam.ray_direction(x + 0.5f, y + 0.5f), o = cam.position;
      float b = glm::dot(o, d), c = glm::dot(o, o) - 0.05f * 0.05f, disc = b * b - c;
      if (disc <= 0.0f) continue;
      const glm::vec3 nrm = glm::normalize(o + (-b - std::sqrt(disc)) * d), v = -d;
      const float nv = glm::dot(nrm, v);
      if (nv < 0.15f || nv > 0.5f) continue;
      const glm::vec3 t = glm::normalize(v - nv * nrm), bt = glm::cross(nrm, t);  // v = (sin, 0, nv) in (t, bt, n)
      const int samples = 4096;
      double expected = 0.0;
      for (int k = 0; k < samples; ++k) {
        const float u1 = (k + 0.5f) / samples, u2 = std::fmod(k * 0.618034f, 1.0f);
        const float cos_h = std::sqrt((1.0f - u1) / (1.0f + (alpha * alpha - 1.0f) * u1)), sin_h = std::sqrt(1.0f - cos_h * cos_h);
        const float phi = 2.0f * kPi * u2;
        const glm::vec3 h = sin_h * std::cos(phi) * t + sin_h * std::sin(phi) * bt + cos_h * nrm;
        const float vh = glm::dot(v, h);
        const glm::vec3 l = 2.0f * vh * h - v;
        const float nl = glm::dot(nrm, l);
        if (nl <= 0.0f || vh <= 0.0f) continue;
        expected += fresnel_dielectric(vh, eta) * ggx_g2(nl, nv, alpha) * vh / (cos_h * nv) * sky(l);
      }
      expected /= samples;
      err_sampled += std::abs(sampled.at(x, y, 1) - expected);
      err_split += std::abs(split.at(x, y, 1) - expected);
      sum_expected += expected;
      ++n;
    }
  ASSERT_GT(n, 500);
  std::cout << "rim band (" << n << " pixels): mean expected " << sum_expected / n << ", mean |error| sampled " << err_sampled / n
            << ", split sum " << err_split / n << "\n";
  EXPECT_LT(err_sampled, 0.5 * err_split);
  EXPECT_LT(err_sampled, 0.03 * sum_expected);
}

// The same furnace with the data the real baker writes (`bake ibl` on a white cube, AO traced on
// the convex sphere, so 1): the contract between the two, end to end.
TEST(Render, IblFurnaceWithBakeIblOutput) {
  const fs::path bake = fs::path(ENVMAP_BIN_DIR) / "bake";
  if (!fs::exists(bake)) GTEST_SKIP() << bake << " is not built";
  fs::path dir = fresh_dir("furnace_bake");
  CubeMap white = constant_cubemap(glm::vec3(1.0f), 16);
  save_cubemap(dir / "cube", white);
  write_obj(dir / "mesh.obj", sphere_mesh(0.05f, 24));
  std::string cmd = bake.string() + " ibl " + (dir / "cube").string() + " --mesh " + (dir / "mesh.obj").string() + " --ao-out " +
                    (dir / "mesh.ao.json").string() + " --out " + (dir / "ibl").string() + " --samples 64 >/dev/null 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  SceneSpec spec;
  spec.material = R"({"base_color": [1, 1, 1], "roughness": 0.3, "ior": 1.0})";
  spec.lights = "[]";
  spec.environment = R"({"cube": "cube", "ibl": "ibl"})";
  write_text(dir / "scene.json", scene_text(spec));
  Image img = render(dir / "scene.json", Mode::kIbl);
  int mesh = 0;
  double worst = 0.0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x)
      if (img.at(x, y, 3) > 0.5f) {
        ++mesh;
        worst = std::max(worst, std::abs(double(img.at(x, y, 1)) - 1.0));
      }
  EXPECT_GT(mesh, 1000);
  EXPECT_LT(worst, 0.01);
}

TEST(Render, AmbientOcclusionScalesOnlyTheEnvironment) {
  fs::path dir = fresh_dir("ao");
  SceneSpec spec;
  spec.material = R"({"base_color": [1, 1, 1], "roughness": 0.3, "ior": 1.0})";
  spec.lights = "[]";
  spec.environment = R"({"constant": [1, 1, 1], "ibl": "ibl"})";
  fs::path scene = write_scene(dir, spec, sphere_mesh(0.05f, 24), 0.25f, glm::vec3(1.0f));
  Image ao = render(scene, Mode::kIbl), noao = render(scene, Mode::kIblNoAo);
  int x = 64, y = 64;
  ASSERT_GT(ao.at(x, y, 3), 0.5f);
  EXPECT_NEAR(ao.at(x, y, 0), 0.25f, 0.0025f);
  EXPECT_NEAR(noao.at(x, y, 0), 1.0f, 0.01f);
}

// A square facing the camera, lit by the scope light only: the centre pixel has n = l = v, so each
// mode's value follows from its formula at distance d.
TEST(Render, CentrePixelMatchesTheFormulas) {
  fs::path dir = fresh_dir("formulas");
  SceneSpec spec;
  spec.camera = {0.0f, 0.0f, 0.2f};
  spec.material = R"({"base_color": [0.6, 0.4, 0.2], "roughness": 0.2, "ior": 1.5,
                      "seed": {"ambient": 0.2, "diffuse": 0.4, "specular": 0.4, "phong_exponent": 80}})";
  spec.lights = R"([{"type": "scope", "intensity": [0.004, 0.004, 0.004]}])";
  spec.environment = R"({"constant": [0.1, 0.1, 0.1], "ibl": "ibl"})";
  spec.width = spec.height = 65;  // odd: one pixel centre lies exactly on the axis
  fs::path scene = write_scene(dir, spec, square_mesh(0, 0, 0, 0.1f), 1.0f, glm::vec3(0.0f));
  const float d = 0.2f, e = 0.004f / (d * d), eta = 1.5f, alpha = 0.2f;
  const glm::vec3 albedo(0.6f, 0.4f, 0.2f);
  const float f0 = std::pow((eta - 1) / (eta + 1), 2.0f);

  Image local = render(scene, Mode::kLocal);
  glm::vec3 expect_local = e * (albedo / kPi + glm::vec3(f0 * (80.0f + 8.0f) / (8.0f * kPi)));
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(local.at(32, 32, k), expect_local[k], 1e-3f * expect_local[k]) << "local " << k;

  // seed: the environment is 0.1 in every direction, so co = 0.1 + albedo; n.l = n.h = 1.
  Image seed = render(scene, Mode::kSeed);
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(seed.at(32, 32, k), (0.2f + 0.4f + 0.4f) * (0.1f + albedo[k]), 1e-3f) << "seed " << k;

  // ibl with zero IBL data: only the analytic light, the full brdf.h BRDF at n = l = v.
  Image ibl = render(scene, Mode::kIblNoAo);
  float f = fresnel_dielectric(1.0f, eta);
  float spec_term = ggx_d(1.0f, alpha) * ggx_g2(1.0f, 1.0f, alpha) * f / 4.0f;
  for (int k = 0; k < 3; ++k) {
    float expect = e * (spec_term + (1 - f) * (1 - f) * albedo[k] / kPi);
    EXPECT_NEAR(ibl.at(32, 32, k), expect, 2e-3f * expect) << "ibl " << k;
  }
}

// The deferred ibl path (a visibility buffer, then one shading pass over the mesh's pixels) runs the
// same shading code as the forward one on inputs rebuilt the way the rasteriser makes them (the
// pixel centre's ray on the triangle's plane; the texture's quad derivatives). So the two images
// agree up to float rounding, the mesh's coverage exactly. Checked on the golden scene (baked IBL of
// an HDR cube, two lights) and on a textured sphere under a rotated environment.
struct PathImages {
  Image forward, deferred, multisampled;
  bool deferred_taken = false, multisampled_deferred = true;
};
PathImages render_both_paths(const fs::path& scene_file, Mode mode) {
  SceneData data = load_scene_data(load_scene(scene_file));
  HeadlessContext context;
  Renderer renderer(data);
  renderer.prepare(mode);
  const Camera& cam = data.scene.camera;
  PathImages out;
  {
    Framebuffer fb(cam.width, cam.height, 0);
    renderer.set_deferred(false);
    renderer.draw(mode, cam, data.scene.background);
    out.forward = fb.read_rgba();
    renderer.set_deferred(true);
    renderer.draw(mode, cam, data.scene.background);
    out.deferred_taken = renderer.last_draw_deferred();
    out.deferred = fb.read_rgba();
  }
  Framebuffer msaa(cam.width, cam.height, 4);
  renderer.draw(mode, cam, data.scene.background);
  out.multisampled_deferred = renderer.last_draw_deferred();
  out.multisampled = msaa.read_rgba();
  return out;
}

void expect_paths_agree(const fs::path& scene_file) {
  for (Mode mode : {Mode::kIbl, Mode::kIblNoAo, Mode::kIblSampled}) {
    SCOPED_TRACE(to_string(mode));
    PathImages p = render_both_paths(scene_file, mode);
    EXPECT_TRUE(p.deferred_taken) << "a single-sampled framebuffer object must take the deferred path";
    EXPECT_FALSE(p.multisampled_deferred) << "a multisampled target must take the forward path";
    int mesh = 0;
    double worst = 0.0, scale = 0.0;
    for (int y = 0; y < p.forward.height; ++y)
      for (int x = 0; x < p.forward.width; ++x) {
        ASSERT_EQ(p.forward.at(x, y, 3), p.deferred.at(x, y, 3)) << "coverage differs at " << x << "," << y;
        if (p.forward.at(x, y, 3) > 0.5f) ++mesh;
        for (int k = 0; k < 3; ++k) {
          worst = std::max(worst, std::abs(double(p.forward.at(x, y, k)) - p.deferred.at(x, y, k)));
          scale = std::max(scale, double(p.forward.at(x, y, k)));
        }
      }
    EXPECT_GT(mesh, 500);
    EXPECT_GT(scale, 0.0);
    // Rounding only (measured: 1.6e-5 to 3.5e-5 of the brightest value): a real difference is far
    // larger (the texture read at level 0 instead of its own level: 3e-2).
    EXPECT_LT(worst, 1e-4 * scale) << "largest difference " << worst << " (brightest value " << scale << ")";
  }
}

TEST(Render, DeferredIblMatchesForwardOnTheGoldenScene) {
  expect_paths_agree(fs::path(ENVMAP_SOURCE_DIR) / "scenes" / "small" / "scene.json");
}

TEST(Render, DeferredIblMatchesForwardWithTextureAndRotation) {
  fs::path dir = fresh_dir("deferred");
  Image tex(16, 16, 3);
  for (int y = 0; y < 16; ++y)
    for (int x = 0; x < 16; ++x) tex.set_rgb(x, y, ((x / 4 + y / 4) % 2) ? glm::vec3(0.8f, 0.3f, 0.2f) : glm::vec3(0.2f, 0.5f, 0.7f));
  write_image(dir / "albedo.png", tex);
  write_gradient_cube(dir / "cube", 16);
  SceneSpec spec;
  spec.material = R"({"base_texture": "albedo.png", "roughness": 0.3, "ior": 1.45})";
  spec.lights = R"([{"type": "scope", "intensity": [0.01, 0.01, 0.01]},
                    {"type": "spot", "position": [0.1, 0.1, 0.1], "direction": [-1, -1, -1], "inner_deg": 10, "outer_deg": 30,
                     "intensity": [0.02, 0.02, 0.02]}])";
  spec.environment = R"({"cube": "cube", "rotation_deg": 40, "ibl": "ibl"})";
  fs::path scene = write_scene(dir, spec, sphere_mesh(0.05f, 24), 0.7f);
  expect_paths_agree(scene);
}

// The view makes a new target when the window changes: the deferred path must draw into each new
// target's depth (its visibility buffer shares it), also when the size stays the same and nothing
// else tells the renderer. (Whether GL hands the deleted renderbuffer's name back is up to the
// driver; Mesa did not here, so this does not prove the name-reuse case, which draw attaches for.)
TEST(Render, DeferredIblFollowsANewTargetOfTheSameSize) {
  SceneData data = load_scene_data(load_scene(fs::path(ENVMAP_SOURCE_DIR) / "scenes" / "small" / "scene.json"));
  HeadlessContext context;
  Renderer renderer(data);
  const Camera& cam = data.scene.camera;
  std::vector<Image> images;
  for (int i = 0; i < 3; ++i) {
    Framebuffer fb(cam.width, cam.height, 0);
    renderer.set_deferred(i < 2);
    renderer.draw(Mode::kIbl, cam, data.scene.background);
    EXPECT_EQ(renderer.last_draw_deferred(), i < 2) << "target " << i;
    images.push_back(fb.read_rgba());
  }
  int mesh = 0;
  for (size_t k = 3; k < images[2].pixels.size(); k += 4) mesh += images[2].pixels[k] > 0.5f;
  ASSERT_GT(mesh, 500);
  for (int i = 0; i < 2; ++i) {
    double worst = 0.0;
    for (size_t k = 0; k < images[2].pixels.size(); ++k) worst = std::max(worst, std::abs(double(images[i].pixels[k]) - images[2].pixels[k]));
    EXPECT_LT(worst, 1e-4) << "target " << i << " against forward";
  }
}

TEST(Culling, ClosedWindingOfClosedOpenAndInconsistentMeshes) {
  const Mesh sphere = sphere_mesh(0.05f, 12);  // UV seam and poles: split vertices, degenerate triangles
  EXPECT_EQ(closed_winding(sphere), 1);
  Mesh flipped = sphere;
  for (auto& t : flipped.triangles) std::swap(t.y, t.z);
  EXPECT_EQ(closed_winding(flipped), -1);
  Mesh holed = sphere;
  holed.triangles.erase(holed.triangles.begin() + long(holed.triangles.size() / 2));
  EXPECT_EQ(closed_winding(holed), 0);
  Mesh one_flipped = sphere;
  std::swap(one_flipped.triangles[100].y, one_flipped.triangles[100].z);
  EXPECT_EQ(closed_winding(one_flipped), 0);
  Mesh doubled = sphere;
  doubled.triangles.push_back(sphere.triangles[100]);
  EXPECT_EQ(closed_winding(doubled), 0);
  EXPECT_EQ(closed_winding(square_mesh(0, 0, 0, 1)), 0);
  // Two closed shells: the same winding passes, opposite windings do not (a smaller flipped shell,
  // so that the volumes' sum alone would still say +1).
  Mesh two = sphere, mixed = sphere;
  Mesh small_flipped = sphere_mesh(0.02f, 12);
  for (auto& t : small_flipped.triangles) std::swap(t.y, t.z);
  for (Mesh* m : {&two, &mixed}) {
    const Mesh& second = m == &two ? sphere : small_flipped;
    const uint32_t base = uint32_t(m->positions.size());
    for (const glm::vec3& p : second.positions) m->positions.push_back(p + glm::vec3(0.2f, 0.0f, 0.0f));
    m->normals.insert(m->normals.end(), second.normals.begin(), second.normals.end());
    m->uvs.insert(m->uvs.end(), second.uvs.begin(), second.uvs.end());
    for (const glm::uvec3& t : second.triangles) m->triangles.push_back(t + glm::uvec3(base));
  }
  EXPECT_EQ(closed_winding(two), 1);
  EXPECT_EQ(closed_winding(mixed), 0);
}

// Culling must not change a pixel of a closed mesh seen from outside, in either winding, on the
// deferred, forward and multisampled paths, also from close by and off the mesh's centre (where a
// near plane at the centre's distance minus the radius would cut the mesh open); from inside it
// must not cull (the inside shows, not the background).
TEST(Culling, ChangesNoPixelOfAClosedMeshAndStopsInsideIt) {
  for (bool flip : {false, true}) {
    SCOPED_TRACE(flip ? "clockwise" : "counter-clockwise");
    fs::path dir = fresh_dir(flip ? "cull_cw" : "cull_ccw");
    Mesh mesh = sphere_mesh(0.05f, 24);
    if (flip) {
      for (auto& t : mesh.triangles) std::swap(t.y, t.z);
    }
    SceneSpec spec;
    spec.lights = R"([{"type": "scope", "intensity": [0.01, 0.01, 0.01]}, {"type": "point", "position": [0.1, 0.1, 0.1], "intensity": [0.01, 0.01, 0.01]}])";
    SceneData data = load_scene_data(load_scene(write_scene(dir, spec, mesh, 0.8f)));
    ASSERT_EQ(data.closed_winding, flip ? -1 : 1);
    HeadlessContext context;
    Renderer renderer(data);
    Camera close = data.scene.camera;  // 0.012 from the surface, the centre 25 degrees off the axis
    close.position = glm::vec3(0.0f, 0.0f, 0.062f);
    close.target = close.position + glm::vec3(std::sin(glm::radians(25.0f)), 0.0f, -std::cos(glm::radians(25.0f)));
    struct Case {
      Mode mode;
      int msaa;
      bool ask_deferred, deferred;  // asked for, and the path a target with these samples takes
      Camera cam;
      const char* what;
    };
    for (const Case& c : {Case{Mode::kSeed, 0, false, false, data.scene.camera, "seed"}, Case{Mode::kIbl, 0, true, true, data.scene.camera, "ibl deferred"},
                          Case{Mode::kIbl, 0, false, false, data.scene.camera, "ibl forward"},
                          Case{Mode::kIbl, 4, true, false, data.scene.camera, "ibl 4x MSAA (forward)"},
                          Case{Mode::kIbl, 0, true, true, close, "ibl deferred, close and off-centre"},
                          Case{Mode::kSeed, 0, false, false, close, "seed, close and off-centre"}}) {
      SCOPED_TRACE(c.what);
      Image images[2];
      for (int culled = 0; culled < 2; ++culled) {
        Framebuffer fb(c.cam.width, c.cam.height, c.msaa);
        renderer.set_culling(culled == 1);
        renderer.set_deferred(c.ask_deferred);
        renderer.draw(c.mode, c.cam, data.scene.background);
        EXPECT_EQ(renderer.last_draw_culled(), culled == 1);
        EXPECT_EQ(renderer.last_draw_deferred(), c.deferred);
        images[culled] = fb.read_rgba();
      }
      EXPECT_GT(coverage(images[1]).mesh, 128 * 128 / 8);
      // From close by the sphere fills the view: a near plane that cut it would show background
      // through the hole once back faces are culled (and the inside without culling).
      if (c.cam.position == close.position) {
        EXPECT_EQ(coverage(images[1]).background, 0);
      }
      for (size_t k = 0; k < images[0].pixels.size(); ++k) ASSERT_EQ(images[0].pixels[k], images[1].pixels[k]) << "value " << k;
    }
    renderer.set_deferred(true);
    for (Mode mode : {Mode::kSeed, Mode::kIbl}) {
      SCOPED_TRACE(to_string(mode));
      // Inside the sphere every pixel sees its inner side.
      Camera cam = data.scene.camera;
      cam.position = glm::vec3(0.0f, 0.0f, 0.02f);
      cam.target = glm::vec3(0.0f);
      Framebuffer fb(cam.width, cam.height, 0);
      renderer.set_culling(true);
      renderer.draw(mode, cam, data.scene.background);
      EXPECT_FALSE(renderer.last_draw_culled());
      EXPECT_EQ(coverage(fb.read_rgba()).background, 0);
    }
  }
}

// The camera: a world point on the ray through pixel (x+.5, y+.5) projects back to that pixel,
// through the matrices the renderer draws with.
TEST(Projection, MatchesCoreCameraRays) {
  Camera cam;
  cam.position = {0.1f, 0.05f, 0.3f};
  cam.target = {0.0f, -0.01f, 0.0f};
  cam.fov_y_deg = 50.0f;
  cam.width = 160;
  cam.height = 90;
  float z_near, z_far;
  clip_planes(cam, glm::vec3(0.0f), 0.1f, z_near, z_far);
  for (auto [x, y] : {std::pair{0, 0}, {159, 0}, {0, 89}, {37, 71}, {80, 45}, {121, 3}}) {
    for (float t : {z_near * 1.5f, 0.3f, z_far * 0.9f}) {
      glm::vec3 p = cam.position + t * cam.ray_direction(x + 0.5f, y + 0.5f);
      glm::vec2 px = project_to_pixel(cam, p, z_near, z_far);
      EXPECT_NEAR(px.x, x + 0.5f, 2e-3f) << x << "," << y << " t " << t;
      EXPECT_NEAR(px.y, y + 0.5f, 2e-3f) << x << "," << y << " t " << t;
    }
  }
}

// End to end on the GPU: a square much smaller than a pixel, centred on the ray of pixel (37, 21)
// of a 64x48 image, lights exactly that pixel (row 0 at the top, as in rt-reference).
TEST(Projection, TinySquareLandsOnItsPixel) {
  fs::path dir = fresh_dir("pixel");
  SceneSpec spec;
  spec.camera = {0.02f, 0.01f, 0.3f};
  spec.width = 64;
  spec.height = 48;
  Camera cam;
  cam.position = spec.camera;
  cam.target = spec.target;
  cam.fov_y_deg = spec.fov;
  cam.width = 64;
  cam.height = 48;
  glm::vec3 dir_px = cam.ray_direction(37.5f, 21.5f);
  float t = (0.0f - cam.position.z) / dir_px.z;  // hit the z = 0 plane
  glm::vec3 p = cam.position + t * dir_px;
  float pixel_size = 2.0f * t * std::tan(glm::radians(spec.fov) / 2.0f) / 48.0f;
  fs::path scene = write_scene(dir, spec, square_mesh(p.x, p.y, 0.0f, 0.3f * pixel_size));
  Image img = render(scene, Mode::kSeed);
  int lit = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x)
      if (img.at(x, y, 3) > 0.5f) {
        ++lit;
        EXPECT_EQ(x, 37);
        EXPECT_EQ(y, 21);
      }
  EXPECT_EQ(lit, 1);
}

// Skybox and skydome show the environment exactly as the path tracer's escaping rays see it:
// core's cube-map lookup along ray_direction, with the scene's rotation and intensity.
// The background's mean and largest difference from core's cube lookup along each pixel's ray
// (from the camera, through the scene's proxy sphere when it has one).
struct LookupError {
  double mean = 0.0, max = 0.0;
  int n = 0;
};
LookupError background_lookup_error(const fs::path& scene) {
  Scene s = load_scene(scene);
  CubeMap cube = load_environment(s.environment);
  Image img = render(scene, Mode::kLocal);
  LookupError e;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      if (img.at(x, y, 3) > 0.5f) continue;
      const glm::vec3 ray = s.camera.ray_direction(x + 0.5f, y + 0.5f);
      glm::vec3 expect = cube.sample(environment_lookup_direction(s.environment, proxy_direction(s.environment, s.camera.position, ray)));
      for (int k = 0; k < 3; ++k) {
        double d = std::abs(img.at(x, y, k) - expect[k]);
        e.mean += d;
        e.max = std::max(e.max, d);
        ++e.n;
      }
    }
  if (e.n) e.mean /= e.n;
  return e;
}

// The largest difference along the middle row's background between the render and core's cube
// lookup by another world direction per pixel ray (a lookup the renderer should not be taking).
template <class Direction>
double middle_row_error(const fs::path& scene, Direction direction) {
  const Scene s = load_scene(scene);
  const CubeMap cube = load_environment(s.environment);
  const Image img = render(scene, Mode::kLocal);
  double far = 0.0;
  const int y = img.height / 2;
  for (int x = 0; x < img.width; ++x) {
    if (img.at(x, y, 3) > 0.5f) continue;
    const glm::vec3 w = direction(s, s.camera.ray_direction(x + 0.5f, y + 0.5f));
    far = std::max(far, double(std::abs(img.at(x, y, 0) - cube.sample(environment_lookup_direction(s.environment, w)).x)));
  }
  return far;
}

TEST(Render, BackgroundMatchesCoreCubeLookup) {
  fs::path dir = fresh_dir("background");
  write_gradient_cube(dir / "cube", 32);
  for (const char* bg : {"skybox", "skydome"}) {
    SceneSpec spec;
    spec.background = bg;
    spec.camera = {0.15f, 0.1f, 0.2f};
    spec.fov = 70.0f;
    spec.environment = R"({"cube": "cube", "intensity": 1.5, "rotation_deg": 30})";
    spec.mesh_extra = "";
    const LookupError e = background_lookup_error(write_scene(dir, spec, sphere_mesh(0.01f, 8)));
    EXPECT_GT(e.n, 3 * 128 * 100);
    // Radiance runs 0.15 .. 1.35. Away from face seams both are the same bilinear lookup (half-float
    // texels: ~1e-3). The skybox samples each face image on its own, clamped at its edges as core
    // does, so the seams agree too (measured max 4e-4). The skydome's cube lookup filters across
    // faces where core clamps to the edge texel: at most half a texel (1/32 of a face, 0.031 in
    // direction) of the gradient 1.5 * 0.4 = 0.019 (measured 6.8e-3).
    EXPECT_LT(e.mean, 1e-3) << bg;
    EXPECT_LT(e.max, std::string(bg) == "skybox" ? 2e-3 : 0.019 + 2e-3) << bg;
  }
}

// The dome with a proxy sphere and an orientation: the shaders' env_lookup is core's
// proxy_direction then environment_lookup_direction, for a camera away from the capture point.
// The bound is the skydome's above; without the proxy the same view is far off (the test could fail).
TEST(Render, BackgroundWithAProxySphereMatchesCoreLookup) {
  fs::path dir = fresh_dir("background_proxy");
  write_gradient_cube(dir / "cube", 32);
  SceneSpec spec;
  spec.background = "skydome";
  spec.camera = {0.15f, 0.1f, 0.2f};
  spec.fov = 70.0f;
  spec.mesh_extra = "";
  spec.environment = R"({"cube": "cube", "intensity": 1.5, "rotation_deg": 30, "orientation": [0, 0, 1, 0, 1, 0, -1, 0, 0],
                         "proxy": {"center": [0.05, 0, 0], "radius": 0.4, "capture": [-0.1, 0.05, 0]}})";
  const LookupError e = background_lookup_error(write_scene(dir, spec, sphere_mesh(0.01f, 8)));
  EXPECT_GT(e.n, 3 * 128 * 100);
  EXPECT_LT(e.mean, 1e-3);
  EXPECT_LT(e.max, 0.019 + 2e-3);
  // The same image looked up as if at infinity differs: the proxy is not ignored.
  EXPECT_GT(middle_row_error(dir / "scene.json", [](const Scene&, const glm::vec3& ray) { return ray; }), 0.05);
  // A camera outside a small proxy: rays that cross it are looked up where they leave it, the
  // others by their own direction (both branches of env_lookup against core's).
  spec.environment = R"({"cube": "cube", "intensity": 1.5, "orientation": [0, 0, 1, 0, 1, 0, -1, 0, 0],
                         "proxy": {"center": [0, 0, 0], "radius": 0.08, "capture": [0.02, 0, 0]}})";
  const LookupError outside = background_lookup_error(write_scene(dir, spec, sphere_mesh(0.01f, 8)));
  EXPECT_GT(outside.n, 3 * 128 * 100);
  EXPECT_LT(outside.mean, 1e-3);
  EXPECT_LT(outside.max, 0.019 + 2e-3);
}

// The dome with the proxy's distance cube (an ellipsoid about the camera, not the bounding sphere):
// the shaders' env_lookup steps to the same surface point as core's distance_proxy_point. The
// bound is the sphere's above plus what the cube's texels move a direction by; without the
// distance cube the same view is far off (the test could fail).
TEST(Render, BackgroundWithADistanceProxyMatchesCoreLookup) {
  fs::path dir = fresh_dir("background_distance");
  write_gradient_cube(dir / "cube", 32);
  SceneSpec spec;
  spec.background = "skydome";
  spec.camera = {0.05f, 0.04f, 0.06f};
  spec.fov = 70.0f;
  spec.mesh_extra = "";
  const std::string frame = R"("cube": "cube", "intensity": 1.5, "rotation_deg": 30, "orientation": [0, 0, 1, 0, 1, 0, -1, 0, 0],
                         "proxy": {"center": [0, 0, 0], "radius": 0.5, "capture": [-0.02, 0.01, 0])";
  spec.environment = "{" + frame + "}}";
  fs::path scene = write_scene(dir, spec, sphere_mesh(0.005f, 8));
  const Scene bare = load_scene(scene);
  // Distances from the capture point to the ellipsoid x^2/0.3^2 + y^2/0.2^2 + z^2/0.25^2 = 1, per
  // map direction (the cube is in the map's frame).
  const glm::mat3 to_world = glm::transpose(environment_to_map(bare.environment));
  const glm::vec3 c = bare.environment.proxy_capture, axes(0.3f, 0.2f, 0.25f);
  const CubeMap dist = cubemap_from_directions(64, [&](const glm::vec3& m) {
    const glm::vec3 o = c / axes, d = (to_world * m) / axes;
    const float a = glm::dot(d, d), b = glm::dot(o, d), cc = glm::dot(o, o) - 1.0f;
    return glm::vec3((-b + std::sqrt(b * b - a * cc)) / a);
  });
  save_cubemap(dir / "dist", dist, false);
  spec.environment = "{" + frame + R"(, "distance": "dist"}})";
  scene = write_scene(dir, spec, sphere_mesh(0.005f, 8));
  const LookupError e = background_lookup_error(scene);
  EXPECT_GT(e.n, 3 * 128 * 100);
  EXPECT_LT(e.mean, 1e-3);
  EXPECT_LT(e.max, 0.019 + 4e-3);
  // Looked up on the bounding sphere instead, the same pixels are far off.
  EXPECT_GT(middle_row_error(scene, [&](const Scene& sc, const glm::vec3& ray) { return proxy_direction(bare.environment, sc.camera.position, ray); }), 0.05);
}

// The ibl mode through a proxy sphere far away (capture at its centre) is the ibl mode at infinity:
// every lookup, the SH9 irradiance's included, must get a unit direction (an earlier env_lookup
// handed the SH polynomial the exit point's offset, metres long, and this test fails on it).
TEST(Render, IblThroughAFarProxyIsTheIblAtInfinity) {
  fs::path dir = fresh_dir("ibl_far_proxy");
  write_gradient_cube(dir / "cube", 32);
  SceneSpec spec;
  spec.mesh_extra = "";
  spec.environment = R"({"cube": "cube"})";
  // The IBL data computed on load (CPU prefilter), the same for both: only the lookup differs.
  auto render_ibl = [&](const fs::path& scene) {
    SceneData data = load_scene_data(load_scene(scene), true, PrefilterDevice::kCpu);
    HeadlessContext context;
    return render_image(data, Mode::kIbl, 0);
  };
  const Image far_away = render_ibl(write_scene(dir, spec, sphere_mesh(0.05f, 24)));
  spec.environment = R"({"cube": "cube", "proxy": {"center": [0, 0, 0], "radius": 1000}})";
  const Image proxied = render_ibl(write_scene(dir, spec, sphere_mesh(0.05f, 24)));
  double worst = 0.0, mean = 0.0;
  int n = 0;
  for (int y = 0; y < far_away.height; ++y)
    for (int x = 0; x < far_away.width; ++x) {
      if (far_away.at(x, y, 3) < 0.5f) continue;  // the mesh's pixels
      for (int k = 0; k < 3; ++k) {
        const double d = std::abs(far_away.at(x, y, k) - proxied.at(x, y, k));
        worst = std::max(worst, d);
        mean += far_away.at(x, y, k);
        ++n;
      }
    }
  ASSERT_GT(n, 3 * 1000);
  mean /= n;
  // A proxy 1000 m off moves no direction by more than 0.25 m / 1000 m: well under a texel.
  EXPECT_LT(worst, 0.01 * mean) << "mean " << mean;
}

// draw clears only depth when it draws the background: the skybox or the dome must then cover every
// pixel the mesh leaves. A target filled with a sentinel beforehand keeps none of it (no sample of
// it, under 4x MSAA), for both backgrounds, on the forward paths of every mode and on the deferred
// one, for ordinary, 175-degree and 64:1 views (a 0.05 near plane for the background failed those
// two).
int sentinel_pixels(const Image& img) {
  int n = 0;
  for (size_t k = 0; k < img.pixels.size(); k += 4) n += img.pixels[k] < 0.0f || img.pixels[k + 3] < 0.0f;
  return n;
}

Image draw_over_sentinel(Renderer& renderer, Mode mode, const Camera& cam, Background bg, int msaa) {
  Framebuffer fb(cam.width, cam.height, msaa);  // bound by its constructor
  glClearColor(-7.0f, -7.0f, -7.0f, -7.0f);
  glClear(GL_COLOR_BUFFER_BIT);
  renderer.draw(mode, cam, bg);
  return fb.read_rgba();
}

TEST(Render, BackgroundCoversEveryPixelTheMeshLeaves) {
  fs::path dir = fresh_dir("no_colour_clear");
  write_gradient_cube(dir / "cube", 16);
  struct View {
    float fov;
    int width, height;
  };
  for (const View& view : {View{40.0f, 128, 128}, View{120.0f, 128, 128}, View{175.0f, 64, 64}, View{45.0f, 1024, 16}}) {
    SceneSpec spec;
    spec.camera = {0.05f, 0.12f, 0.04f};
    spec.fov = view.fov;
    spec.width = view.width;
    spec.height = view.height;
    spec.environment = R"({"cube": "cube", "rotation_deg": 20})";
    spec.mesh_extra = "";
    SceneData data = load_scene_data(load_scene(write_scene(dir, spec, sphere_mesh(0.03f, 12))));
    HeadlessContext context;
    Renderer renderer(data);
    for (Background bg : {Background::kSkybox, Background::kSkydome})
      for (Mode mode : {Mode::kLocal, Mode::kSeed})
        for (int msaa : {0, 4}) {
          Image img = draw_over_sentinel(renderer, mode, data.scene.camera, bg, msaa);
          EXPECT_EQ(sentinel_pixels(img), 0) << (bg == Background::kSkybox ? "skybox" : "skydome") << " fov " << view.fov
                                             << " " << view.width << "x" << view.height << " mode " << to_string(mode)
                                             << " msaa " << msaa;
          if (view.fov < 150.0f) {  // at 175 degrees the ball is under a pixel
            EXPECT_GT(coverage(img).mesh, 0);
          }
        }
  }
}

TEST(Render, BackgroundCoversEveryPixelTheIblMeshLeaves) {
  SceneData data = load_scene_data(load_scene(fs::path(ENVMAP_SOURCE_DIR) / "scenes" / "small" / "scene.json"));
  HeadlessContext context;
  Renderer renderer(data);
  for (bool deferred : {true, false})
    for (Background bg : {Background::kSkybox, Background::kSkydome}) {
      renderer.set_deferred(deferred);
      Image img = draw_over_sentinel(renderer, Mode::kIbl, data.scene.camera, bg, 0);
      EXPECT_EQ(renderer.last_draw_deferred(), deferred);
      EXPECT_EQ(sentinel_pixels(img), 0) << (deferred ? "deferred" : "forward");
      EXPECT_GT(coverage(img).mesh, 0);
    }
}

// The background reads level 0 alone only where no pixel can minify: the bench's view of a 512 px
// cube (0.88 texels per pixel at most) but not a 90-degree view of it, nor a small window.
TEST(Render, BackgroundLevelZeroOnlyWhenMagnified) {
  Camera c;
  c.fov_y_deg = 45.0f;
  c.width = 1280;
  c.height = 720;
  EXPECT_TRUE(background_is_magnified(c, 512));
  EXPECT_FALSE(background_is_magnified(c, 1024));
  c.fov_y_deg = 90.0f;
  EXPECT_FALSE(background_is_magnified(c, 512));
  c.fov_y_deg = 45.0f;
  c.width = c.height = 128;
  EXPECT_TRUE(background_is_magnified(c, 32));
  EXPECT_FALSE(background_is_magnified(c, 512));
}

TEST(Render, ObjWithoutNormalsGetsComputedNormals) {
  fs::path dir = fresh_dir("no_normals");
  Mesh m = sphere_mesh(0.05f, 24);
  fs::path with = write_scene(dir / "with", SceneSpec(), m);
  // The same sphere written without vn lines: load_obj computes area-weighted normals.
  std::string obj;
  for (const auto& p : m.positions) obj += "v " + std::to_string(p.x) + " " + std::to_string(p.y) + " " + std::to_string(p.z) + "\n";
  for (const auto& t : m.triangles) obj += "f " + std::to_string(t.x + 1) + " " + std::to_string(t.y + 1) + " " + std::to_string(t.z + 1) + "\n";
  fs::path without = write_scene(dir / "without", SceneSpec(), m);
  write_text(dir / "without" / "mesh.obj", obj);
  Mesh loaded = load_obj(dir / "without" / "mesh.obj");
  write_ao(dir / "without" / "mesh.ao.json", "mesh.obj", loaded.vertex_count(), 1.0f);
  Image a = render(with, Mode::kIbl), b = render(without, Mode::kIbl);
  double diff = 0.0;
  int n = 0;
  for (int y = 0; y < 128; ++y)
    for (int x = 0; x < 128; ++x)
      if (a.at(x, y, 3) > 0.5f && b.at(x, y, 3) > 0.5f) {
        diff += std::abs(a.at(x, y, 0) - b.at(x, y, 0));
        ++n;
      }
  ASSERT_GT(n, 1000);
  EXPECT_LT(diff / n, 0.01);  // computed normals of a fine sphere are nearly radial
}

// A scene with an enclosure (issue 16) renders in every mode; realtime does not draw the enclosure,
// so the pixels are those of the same scene without it.
TEST(Render, EnclosureIsIgnoredNotFatal) {
  fs::path dir = fresh_dir("enclosure");
  fs::path plain = write_scene(dir, SceneSpec(), sphere_mesh(0.05f, 24), 0.8f);
  write_obj(dir / "room.obj", sphere_mesh(1.0f, 16));
  nlohmann::json j = read_json_file(plain);
  j["enclosure"] = {{"obj", "room.obj"}, {"base_color", {0.8, 0.8, 0.8}}, {"roughness", 0.06}};
  write_text(dir / "enclosed.json", j.dump());
  for (Mode mode : kModes) {
    SCOPED_TRACE(to_string(mode));
    Image a = render(plain, mode), b = render(dir / "enclosed.json", mode);
    EXPECT_EQ(a.pixels, b.pixels);
  }
}

TEST(BadInput, MissingOrMismatchedCubeFaces) {
  fs::path dir = fresh_dir("bad_cube");
  write_gradient_cube(dir / "cube", 16);
  SceneSpec spec;
  spec.environment = R"({"cube": "cube"})";
  spec.mesh_extra = "";
  fs::path scene = write_scene(dir, spec, sphere_mesh(0.05f, 8));
  fs::remove(dir / "cube" / "nz.exr");
  try {
    load_scene_data(load_scene(scene));
    FAIL() << "a missing face must be an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("'nz' is missing"), std::string::npos) << e.what();
  }
  write_image(dir / "cube" / "nz.exr", Image(8, 8, 3, 0.5f));
  try {
    load_scene_data(load_scene(scene));
    FAIL() << "mismatched face sizes must be an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("nz.exr"), std::string::npos) << e.what();
  }
}

TEST(BadInput, UnreadableTextureNamesTheFile) {
  fs::path dir = fresh_dir("bad_texture");
  SceneSpec spec;
  spec.material = R"({"base_texture": "albedo.png"})";
  fs::path scene = write_scene(dir, spec, sphere_mesh(0.05f, 8));
  write_text(dir / "albedo.png", "this is not a PNG file");
  try {
    load_scene_data(load_scene(scene));
    FAIL() << "an unreadable texture must be an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("albedo.png"), std::string::npos) << e.what();
  }
}

TEST(BadInput, IblModesNeedTheirData) {
  fs::path dir = fresh_dir("no_ibl");
  SceneSpec spec;
  spec.environment = R"({"constant": [0.3, 0.3, 0.3]})";
  spec.mesh_extra = "";
  fs::path scene = write_scene(dir, spec, sphere_mesh(0.05f, 8));
  SceneData data = load_scene_data(load_scene(scene));
  EXPECT_NE(missing_ibl_data(data, Mode::kIbl).find("bake ibl"), std::string::npos);
  EXPECT_NE(missing_ibl_data(data, Mode::kIblNoAo).find("environment.ibl"), std::string::npos);
  EXPECT_EQ(missing_ibl_data(data, Mode::kSeed), "");
  HeadlessContext context;
  EXPECT_THROW(render_image(data, Mode::kIbl, 0), Error);
  // With the IBL folder but no AO, ibl-noao works and ibl still refuses.
  spec.environment = R"({"constant": [0.3, 0.3, 0.3], "ibl": "ibl"})";
  write_text(scene, scene_text(spec));
  data = load_scene_data(load_scene(scene));
  EXPECT_NE(missing_ibl_data(data, Mode::kIbl).find("mesh.ao"), std::string::npos);
  EXPECT_NE(missing_ibl_data(data, Mode::kIblSampled).find("mesh.ao"), std::string::npos);
  EXPECT_EQ(missing_ibl_data(data, Mode::kIblNoAo), "");
}

TEST(BadInput, AoForAnotherMeshIsRefused) {
  fs::path dir = fresh_dir("bad_ao");
  fs::path scene = write_scene(dir, SceneSpec(), sphere_mesh(0.05f, 8));
  write_ao(dir / "mesh.ao.json", "mesh.obj", 7, 1.0f);
  EXPECT_THROW(load_scene_data(load_scene(scene)), Error);
  write_ao(dir / "mesh.ao.json", "other.obj", load_obj(dir / "mesh.obj").vertex_count(), 1.0f);
  EXPECT_THROW(load_scene_data(load_scene(scene)), Error);
}

TEST(BadInput, IblFolderIsChecked) {
  fs::path dir = fresh_dir("bad_ibl");
  write_constant_ibl(dir / "ibl", glm::vec3(1.0f));
  EXPECT_NO_THROW(load_ibl(dir / "ibl"));
  fs::remove(dir / "ibl" / "prefiltered_2_py.exr");
  try {
    load_ibl(dir / "ibl");
    FAIL() << "a missing prefiltered face must be an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("prefiltered_2_py.exr"), std::string::npos) << e.what();
  }
  write_image(dir / "ibl" / "prefiltered_2_py.exr", Image(3, 3, 3, 1.0f));  // level 2 of 16 px is 4 px
  EXPECT_THROW(load_ibl(dir / "ibl"), Error);
}

TEST(BadInput, BlackOrNanImagesAreNotSuccess) {
  EXPECT_THROW(check_rendered_image(Image(4, 4, 4, 0.0f), "x.exr"), Error);
  Image nan(4, 4, 4, 0.5f);
  nan.at(1, 2, 1) = std::nanf("");
  EXPECT_THROW(check_rendered_image(nan, "x.exr"), Error);
  EXPECT_NO_THROW(check_rendered_image(Image(4, 4, 4, 0.5f), "x.exr"));
}

}  // namespace
}  // namespace envmap
