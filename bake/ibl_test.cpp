#include "ibl_bake.h"

#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <functional>
#include <random>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include "brdf.h"
#include "cli.h"
#include "ibl_cache.h"
#include "json_reader.h"

namespace fs = std::filesystem;
using namespace envmap;

namespace {

// A smooth map with content above band 2: a wide lobe plus a gradient.
glm::vec3 smooth_sky(const glm::vec3& w) {
  float lobe = std::exp(2.0f * (glm::dot(w, glm::normalize(glm::vec3(0.3f, 0.8f, -0.5f))) - 1.0f));
  return glm::vec3(0.2f + 1.5f * lobe, 0.3f + 1.0f * lobe, 0.4f + 0.5f * lobe + 0.1f * w.x);
}

// A sky with a bright region: dim ground, blue sky gradient and a sun 10x the sky around 60 deg up.
glm::vec3 bright_sky(const glm::vec3& w) {
  glm::vec3 sun_dir = glm::normalize(glm::vec3(0.4f, 0.85f, 0.3f));
  float sun = 10.0f * std::exp(20.0f * (glm::dot(w, sun_dir) - 1.0f));
  glm::vec3 sky = w.y > 0.0f ? glm::vec3(0.4f, 0.6f, 1.0f) * (0.5f + 0.5f * w.y) : glm::vec3(0.15f, 0.12f, 0.1f);
  return sky + glm::vec3(sun);
}

double lum(const glm::dvec3& c) { return 0.2126 * c.r + 0.7152 * c.g + 0.0722 * c.b; }

// Mean over the 384 texel directions of an 8 px cube of |E_sh - E| / E (luminance).
double sh_mean_relative_error(const CubeMap& cube, double* max_err = nullptr) {
  Sh9 sh = sh9_irradiance(cube);
  double sum = 0.0, mx = 0.0;
  int count = 0;
  for (int f = 0; f < 6; ++f)
    for (int y = 0; y < 8; ++y)
      for (int x = 0; x < 8; ++x) {
        glm::dvec3 n = cube_texel_direction(f, x, y, 8);
        double ref = lum(irradiance_brute_force(cube, n));
        EXPECT_GT(ref, 0.0);
        double e = std::abs(lum(sh9_eval(sh, n)) - ref) / ref;
        sum += e;
        mx = std::max(mx, e);
        ++count;
      }
  if (max_err) *max_err = mx;
  return sum / count;
}

// The smallest mean relative error any 9 coefficients can give on the same 384 directions: the
// polynomial fit of the brute-force irradiance with weights 1 / E^2, i.e. least squares on the
// relative error (the metric averages its absolute value, so this fit can come out a little above
// the projection's figure). SH9's projection is the L2 optimum over the sphere; this fit is tuned
// to the metric, so a projection error near it is what nine terms can hold on that map.
double best_relative_fit_error(const CubeMap& cube) {
  std::vector<std::array<double, 9>> p;
  std::vector<double> e;
  for (int f = 0; f < 6; ++f)
    for (int y = 0; y < 8; ++y)
      for (int x = 0; x < 8; ++x) {
        glm::dvec3 n = cube_texel_direction(f, x, y, 8);
        p.push_back(sh9_basis(n));
        e.push_back(lum(irradiance_brute_force(cube, n)));
      }
  double a[9][10] = {};
  for (size_t k = 0; k < e.size(); ++k)
    for (int i = 0; i < 9; ++i) {
      for (int j = 0; j < 9; ++j) a[i][j] += p[k][i] * p[k][j] / (e[k] * e[k]);
      a[i][9] += p[k][i] / e[k];
    }
  for (int i = 0; i < 9; ++i) {  // Gauss-Jordan with partial pivoting
    int piv = i;
    for (int r = i + 1; r < 9; ++r)
      if (std::abs(a[r][i]) > std::abs(a[piv][i])) piv = r;
    for (int c = 0; c < 10; ++c) std::swap(a[i][c], a[piv][c]);
    for (int r = 0; r < 9; ++r)
      if (r != i) {
        double m = a[r][i] / a[i][i];
        for (int c = i; c < 10; ++c) a[r][c] -= m * a[i][c];
      }
  }
  double sum = 0.0;
  for (size_t k = 0; k < e.size(); ++k) {
    double fit = 0.0;
    for (int i = 0; i < 9; ++i) fit += a[i][9] / a[i][i] * p[k][i];
    sum += std::abs(fit - e[k]) / e[k];
  }
  return sum / double(e.size());
}

fs::path temp_dir(const std::string& name) {
  fs::path d = fs::temp_directory_path() / ("envmap_ibl_test_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// Runs `bake ARGS...` in-process; returns the exit code and the captured stderr.
int run_bake(std::vector<std::string> args, std::string* err = nullptr) {
  args.insert(args.begin(), "bake");
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  testing::internal::CaptureStdout();
  testing::internal::CaptureStderr();
  int rc = run_program("bake", "test", int(argv.size()), argv.data());
  testing::internal::GetCapturedStdout();
  std::string e = testing::internal::GetCapturedStderr();
  if (err) *err = e;
  return rc;
}

std::string file_bytes(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

}  // namespace

// ---------------------------------------------------------------- SH9

TEST(IblSh9, WhiteFurnace) {
  for (int n : {16, 37, 64}) {
    Sh9 sh = sh9_irradiance(constant_cubemap(glm::vec3(1.0f), n));
    // Stored as float in ibl.json: check after the conversion.
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(float(sh[0][c]), kPi, 1e-5f) << "size " << n;
    for (int i = 1; i < 9; ++i)
      for (int c = 0; c < 3; ++c) EXPECT_LT(std::abs(float(sh[i][c])), 1e-5f) << "size " << n << " coefficient " << i;
  }
}

TEST(IblSh9, ExactForBandLimitedRadiance) {
  // Radiance within bands 0-2 is reproduced exactly by the SH9 convolution, so only the
  // texel discretisation separates SH from brute force.
  CubeMap cube = cubemap_from_directions(64, [](const glm::vec3& w) { return glm::vec3(1.0f + 0.5f * w.y + 0.3f * w.x * w.z + 0.2f * w.z * w.z); });
  Sh9 sh = sh9_irradiance(cube);
  for (glm::dvec3 n : {glm::dvec3(0, 1, 0), glm::dvec3(0, -1, 0), glm::normalize(glm::dvec3(1, 0.3, -0.7)), glm::normalize(glm::dvec3(-0.2, -0.5, 0.9))}) {
    glm::dvec3 ref = irradiance_brute_force(cube, n), e = sh9_eval(sh, n);
    EXPECT_NEAR(e.r, ref.r, 2e-3 * ref.r);
  }
}

TEST(IblSh9, SmoothMapWithinOnePercent) {
  double mx = 0.0;
  double mean = sh_mean_relative_error(cubemap_from_directions(64, smooth_sky), &mx);
  EXPECT_LE(mean, 0.01) << "max " << mx;
}

// Convolution commutes with projection: the SH9 projection of the brute-force irradiance must give
// the same coefficients as projecting the radiance and applying the clamped-cosine factors. This
// checks the coefficients on maps where 9 terms cannot fit the irradiance itself. Returns the fit
// error (mean relative, the metric of sh_mean_relative_error) and checks that no other 9 terms do
// much better on the same map (best_relative_fit_error): what is left is beyond nine terms.
double expect_projection_identity_and_print_fit(const CubeMap& cube, const std::string& label) {
  const double k2[9] = {1 / (4 * M_PI), 3 / (4 * M_PI), 3 / (4 * M_PI), 3 / (4 * M_PI), 15 / (4 * M_PI),
                        15 / (4 * M_PI), 5 / (16 * M_PI), 15 / (4 * M_PI), 15 / (16 * M_PI)};
  Sh9 sh = sh9_irradiance(cube), proj{};
  const int n = 16;
  for (int f = 0; f < 6; ++f)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        glm::dvec3 w = cube_texel_direction(f, x, y, n);
        glm::dvec3 e = irradiance_brute_force(cube, w) * cube_texel_solid_angle(x, y, n);
        auto p = sh9_basis(w);
        for (int i = 0; i < 9; ++i) proj[i] += e * p[i] * k2[i];
      }
  for (int i = 0; i < 9; ++i)
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(proj[i][c], sh[i][c], 2e-3 * sh[0][c]) << "coefficient " << i;
  double mx = 0.0;
  double mean = sh_mean_relative_error(cube, &mx);
  double best = best_relative_fit_error(cube);
  testing::Test::RecordProperty("sh9_mean_relative_error", std::to_string(mean));
  testing::Test::RecordProperty("best_9_term_mean_relative_error", std::to_string(best));
  std::cout << label << ": SH9 mean relative error " << mean << ", max " << mx << "; the best 9-term fit for this metric: " << best << "\n";
  EXPECT_LE(mean, 1.15 * best + 1e-3) << label << ": SH9 is far from the best 9-term fit";
  return mean;
}

// Where 9 terms cannot reach 1%: a sun 10x the sky. Checked through the projection identity; the
// fit error is printed, not asserted (about 5.6% mean, see the report).
TEST(IblSh9, BrightRegionSkyCoefficients) {
  expect_projection_identity_and_print_fit(cubemap_from_directions(32, bright_sky), "bright sky");
}

// Maps whose irradiance nine terms cannot hold to 1%, measured (13 Dec 2026; the same to 1e-4 with
// the brute force on 64 px faces, 1536 directions, solid-angle weights or luminance-weighted
// errors, so the metric and its reference are not the cause; the error is largest where the
// irradiance is lowest, 2-4x the brightest quarter's):
//   map                                   SH9 projection   best 9 terms for the metric
//   real frame as equirect                1.52%            1.53%
//   seed-crop cube of the real frame      1.32%            1.31%
//   the synthetic cavity's panorama       2.34%            2.14%
// No choice of nine coefficients reaches 1% there; the bound below is a regression bound on what
// SH9 gives. The brief's 1% is met by the baked mosaic cube (BakedCubeMaps, 0.34%).

// A real laparoscope frame spread over the sphere as an equirect (high contrast: irradiance varies 7x).
TEST(IblSh9, RealFrameAsEquirect) {
  fs::path frame = fs::path(ENVMAP_SHARED_DIR) / "data/endo/lapchole/frames/frame_00.png";
  if (!fs::exists(fs::path(ENVMAP_SHARED_DIR) / "data") || !fs::exists(frame)) GTEST_SKIP() << "no shared data at " << frame;
  EXPECT_LE(expect_projection_identity_and_print_fit(cubemap_from_equirect(read_image(frame, {true, 3}), 32), "real frame as equirect"), 0.017);
}

// The default scene's environment (scenes/liver/cavity.exr, the synthetic cavity's true panorama,
// irradiance varies 3.8x): always present, so this one never skips.
TEST(IblSh9, CavityPanorama) {
  fs::path pano = fs::path(ENVMAP_SOURCE_DIR) / "scenes/liver/cavity.exr";
  EXPECT_LE(expect_projection_identity_and_print_fit(cubemap_from_equirect(read_image(pano, {true, 3}), 32), "cavity panorama"), 0.026);
}

// Baked cube maps: the demo's mosaic cube (bake mosaic --method global, bake cubemap --mapping
// sphere) when the demo has run and the real lapchole mosaic's sphere cube when the data exist,
// where the brief's 1% is asserted; and `bake cubemap --mapping seed-crop` of a real frame (1.3%,
// see above).
TEST(IblSh9, BakedCubeMaps) {
  std::vector<std::tuple<std::string, fs::path, double>> cubes;
  fs::path demo = fs::path(ENVMAP_SOURCE_DIR) / "out/demo/cube";
  if (fs::exists(demo / "px.exr")) cubes.push_back({"demo mosaic cube", demo, 0.01});
  fs::path frames = fs::path(ENVMAP_SHARED_DIR) / "data/endo/lapchole/frames";
  fs::path frame = frames / "frame_00.png";
  fs::path dir = temp_dir("seedcrop");
  std::string err;
  // The real chain: the 20 lapchole stills through the global mosaic and the sphere mapping
  // (0.68% on the demo's endo.mp4 mosaic too; the thesis's seed-crop of its own mosaic gives
  // 1.44%, best nine terms 1.40%: its faces are cut from unrelated parts of the mosaic).
  if (fs::exists(frame) &&
      run_bake({"mosaic", "--method", "global", "--out", (dir / "mosaic").string(), frames.string()}, &err) == 0 &&
      run_bake({"cubemap", (dir / "mosaic" / "mosaic_inpainted.png").string(), "--mapping", "sphere", "--face", "32", "--out",
                (dir / "sphere").string()}, &err) == 0)
    cubes.push_back({"sphere cube of the real lapchole mosaic", dir / "sphere", 0.01});
  if (fs::exists(frame) &&
      run_bake({"cubemap", frame.string(), "--out", (dir / "cube").string(), "--mapping", "seed-crop", "--face", "32"}, &err) == 0)
    cubes.push_back({"seed-crop cube of a real frame", dir / "cube", 0.015});
  if (cubes.empty()) GTEST_SKIP() << "no baked cube map: no demo output at " << demo << " and no `bake cubemap` or shared data (" << err << ")";
  for (const auto& [label, path, bound] : cubes)
    EXPECT_LE(expect_projection_identity_and_print_fit(resample_cubemap(load_cubemap(path), 32), label), bound) << label;
  fs::remove_all(dir);
}

// ---------------------------------------------------------------- prefilter

TEST(IblPrefilter, LevelsAndAlphas) {
  EXPECT_EQ(prefilter_level_count(128), 5);  // 128 64 32 16 8
  EXPECT_EQ(prefilter_level_count(16), 2);
  EXPECT_EQ(prefilter_level_count(100), 4);  // 100 50 25 12
  EXPECT_DOUBLE_EQ(prefilter_alpha(0, 5), 0.0);
  EXPECT_DOUBLE_EQ(prefilter_alpha(2, 5), 0.25);
  EXPECT_DOUBLE_EQ(prefilter_alpha(4, 5), 1.0);
}

TEST(IblPrefilter, LevelZeroIsTheInputAndSizesHalve) {
  CubeMap cube = cubemap_from_directions(32, bright_sky);
  auto mips = prefilter_ggx(cube, {64, 2});
  ASSERT_EQ(mips.size(), 3u);
  for (int l = 0; l < 3; ++l) EXPECT_EQ(mips[l].size, 32 >> l);
  for (int f = 0; f < 6; ++f) EXPECT_EQ(mips[0].faces[f].pixels, cube.faces[f].pixels);
}

TEST(IblPrefilter, ConstantStaysConstant) {
  auto mips = prefilter_ggx(constant_cubemap(glm::vec3(0.5f, 1.0f, 2.0f), 64), {128, 2});
  for (const auto& m : mips)
    for (int f = 0; f < 6; ++f)
      for (int y = 0; y < m.size; ++y)
        for (int x = 0; x < m.size; ++x) {
          glm::vec3 c = m.texel(f, x, y);
          ASSERT_NEAR(c.r, 0.5f, 0.5e-3f);
          ASSERT_NEAR(c.g, 1.0f, 1e-3f);
          ASSERT_NEAR(c.b, 2.0f, 2e-3f);
        }
}

TEST(IblPrefilter, MatchesBruteForceGgxConvolution) {
  // The split-sum prefilter with n = v = r: E(r) = int L(l) D(h) (n.l) dl / int D(h) (n.l) dl,
  // here summed over every texel of the source instead of importance-sampled.
  CubeMap cube = cubemap_from_directions(32, bright_sky);
  auto mips = prefilter_ggx(cube, {512, 2});
  for (int level = 1; level < int(mips.size()); ++level) {
    const float alpha = float(prefilter_alpha(level, int(mips.size())));
    const int n = mips[level].size;
    double err_sum = 0.0;
    int count = 0;
    for (int f = 0; f < 6; ++f)
      for (int y = 0; y < n; y += 3)
        for (int x = 0; x < n; x += 3) {
          glm::vec3 r = cube_texel_direction(f, x, y, n);
          glm::dvec3 sum(0.0);
          double wsum = 0.0;
          for (int g = 0; g < 6; ++g)
            for (int v = 0; v < 32; ++v)
              for (int u = 0; u < 32; ++u) {
                glm::vec3 l = cube_texel_direction(g, u, v, 32);
                float nl = glm::dot(r, l);
                if (nl <= 0.0f) continue;
                double w = ggx_d(glm::dot(r, glm::normalize(r + l)), alpha) * nl * cube_texel_solid_angle(u, v, 32);
                sum += glm::dvec3(cube.texel(g, u, v)) * w;
                wsum += w;
              }
          double ref = lum(sum / wsum), got = lum(glm::dvec3(mips[level].texel(f, x, y)));
          err_sum += std::abs(got - ref) / ref;
          ++count;
        }
    // Filtered importance sampling blurs slightly more than the exact lobe: allow 3% mean.
    EXPECT_LT(err_sum / count, 0.03) << "level " << level << " alpha " << alpha;
    std::cout << "prefilter level " << level << " (alpha " << alpha << "): mean relative error " << err_sum / count << "\n";
  }
}

TEST(IblPrefilter, OneSampleStaysFinite) {
  // A single Hammersley sample at alpha = 1 reflects exactly onto the horizon.
  auto mips = prefilter_ggx(constant_cubemap(glm::vec3(0.5f), 16), {1, 1});
  for (const auto& m : mips)
    for (int f = 0; f < 6; ++f)
      for (float v : m.faces[f].pixels) ASSERT_NEAR(v, 0.5f, 1e-6f);
}

TEST(IblPrefilter, ResampleKeepsConstantAndIdentity) {
  CubeMap c = constant_cubemap(glm::vec3(0.25f), 40);
  CubeMap r = resample_cubemap(c, 16);
  EXPECT_EQ(r.size, 16);
  for (int f = 0; f < 6; ++f)
    for (float v : r.faces[f].pixels) ASSERT_NEAR(v, 0.25f, 1e-6f);
  CubeMap s = cubemap_from_directions(16, smooth_sky);
  EXPECT_EQ(resample_cubemap(s, 16).faces[3].pixels, s.faces[3].pixels);
}

TEST(IblPrefilter, DeterministicAcrossThreads) {
  CubeMap cube = cubemap_from_directions(32, bright_sky);
  auto a = prefilter_ggx(cube, {128, 1}), b = prefilter_ggx(cube, {128, 2});
  for (size_t l = 0; l < a.size(); ++l)
    for (int f = 0; f < 6; ++f) EXPECT_EQ(a[l].faces[f].pixels, b[l].faces[f].pixels);
}

// ---------------------------------------------------------------- DFG

// Both tables: the fast product rule (dfg_lut, the default) and the sampled reference.
std::vector<std::pair<std::string, Image>> dfg_tables(int samples) {
  return {{"fast", dfg_lut(128, 2)}, {"reference", dfg_lut_reference(128, samples, 2)}};
}

TEST(IblDfg, SmoothLimitIsSchlick) {
  // alpha -> 0: D is a delta at h = n, so v.h = n.v and G2 = 1: R = 1 - (1-n.v)^5, G = (1-n.v)^5.
  for (const auto& [name, lut] : dfg_tables(256))
    for (int i = 0; i < 128; i += 7) {
      double nv = (i + 0.5) / 128, fc = std::pow(1.0 - nv, 5.0);
      EXPECT_NEAR(lut.at(i, 0, 0), 1.0 - fc, 2e-3) << name << " n.v " << nv;
      EXPECT_NEAR(lut.at(i, 0, 1), fc, 2e-3) << name << " n.v " << nv;
    }
}

TEST(IblDfg, EnergyBoundAndDeterminism) {
  for (const auto& [name, lut] : dfg_tables(256)) {
    // R + G is the directional albedo of the coat with F = 1: never above 1. Each sample's (or
    // node's) weight G2 / G1(v) is itself <= 1 and the weights sum to 1, so only rounding is allowed.
    for (int j = 0; j < 128; ++j)
      for (int i = 0; i < 128; ++i) {
        ASSERT_GE(lut.at(i, j, 0), 0.0f) << name;
        ASSERT_GE(lut.at(i, j, 1), 0.0f) << name;
        ASSERT_LE(lut.at(i, j, 0) + lut.at(i, j, 1), 1.0f + 1e-6f) << name << " " << i << "," << j;
      }
    // A mirror keeps everything; the roughest row loses energy to masking and to rays leaving below
    // the horizon at every view angle.
    for (int i = 0; i < 128; ++i) {
      EXPECT_GT(lut.at(i, 0, 0) + lut.at(i, 0, 1), 0.999f) << name << " " << i;
      EXPECT_LT(lut.at(i, 127, 0) + lut.at(i, 127, 1), lut.at(i, 0, 0) + lut.at(i, 0, 1) - 0.01f) << name << " " << i;
    }
  }
  EXPECT_EQ(dfg_lut_reference(128, 256, 2).pixels, dfg_lut_reference(128, 256, 1).pixels);
  EXPECT_EQ(dfg_lut(128, 2).pixels, dfg_lut(128, 1).pixels);
}

TEST(IblDfg, MatchesGridIntegration) {
  // An independent integration: a midpoint grid over (theta_l, phi_l) instead of GGX sampling.
  const auto tables = dfg_tables(1024);
  const int pairs[][2] = {{10, 50}, {64, 64}, {120, 100}, {30, 127}, {90, 40}, {5, 90}};
  for (auto [i, j] : pairs) {
    const double nv = (i + 0.5) / 128, s = (j + 0.5) / 128;
    const float alpha = float(s * s);
    const glm::dvec3 v(std::sqrt(1.0 - nv * nv), 0.0, nv);
    const int nt = 512, np = 1024;
    double a = 0.0, b = 0.0;
    for (int it = 0; it < nt; ++it) {
      double th = (it + 0.5) / nt * M_PI / 2, st = std::sin(th), ct = std::cos(th);
      for (int ip = 0; ip < np; ++ip) {
        double ph = (ip + 0.5) / np * 2 * M_PI;
        glm::dvec3 l(st * std::cos(ph), st * std::sin(ph), ct);
        glm::dvec3 h = glm::normalize(l + v);
        double f = ggx_d(float(h.z), alpha) * ggx_g2(float(ct), float(nv), alpha) / (4.0 * nv);  // x n.l / n.l
        double fc = std::pow(1.0 - glm::dot(v, h), 5.0);
        double dw = st * (M_PI / 2 / nt) * (2 * M_PI / np);
        a += (1.0 - fc) * f * dw;
        b += fc * f * dw;
      }
    }
    for (const auto& [name, lut] : tables) {
      EXPECT_NEAR(lut.at(i, j, 0), a, 5e-3) << name << " n.v " << nv << " alpha " << alpha;
      EXPECT_NEAR(lut.at(i, j, 1), b, 5e-3) << name << " n.v " << nv << " alpha " << alpha;
    }
  }
}

TEST(IblDfg, FastIsAsAccurateAsTheSampledTable) {
  // Against a converged reference (2^18 visible-normal Hammersley samples per entry: its own error
  // is far below the 1024-sample table's, so the two errors below are each measured, not masked),
  // on entries spread over the 128 x 128 table including its grazing column 0 (n.v = 0.004) and
  // its mirror and roughest rows. The fast table must be no less accurate than the 1024-sample one
  // (the table `bake ibl` wrote before), both in its worst entry and on average.
  const Image fast = dfg_lut(128, 2), old = dfg_lut_reference(128, 1024, 2);
  double fast_max = 0.0, old_max = 0.0, fast_sum = 0.0, old_sum = 0.0;
  int n = 0;
  for (int i : {0, 1, 3, 10, 32, 64, 100, 127})
    for (int j : {0, 20, 50, 80, 100, 120, 127}) {
      const float s = (j + 0.5f) / 128;
      const glm::dvec2 ref = dfg_reference_entry((i + 0.5f) / 128, s * s, 1 << 18);
      for (int c = 0; c < 2; ++c) {
        const double ef = std::abs(fast.at(i, j, c) - ref[c]), eo = std::abs(old.at(i, j, c) - ref[c]);
        fast_max = std::max(fast_max, ef);
        old_max = std::max(old_max, eo);
        fast_sum += ef;
        old_sum += eo;
        ++n;
      }
    }
  std::cout << "DFG error against 2^18 samples: fast max " << fast_max << " mean " << fast_sum / n << "; 1024 samples max "
            << old_max << " mean " << old_sum / n << "\n";
  EXPECT_LE(fast_max, old_max);
  EXPECT_LE(fast_sum, old_sum);
}

// int coat_specular(l, v) n.l dl by a midpoint grid over the hemisphere of l (brdf.h's lobe as it
// is, no sampling); good to 0.1% where the grid resolves the lobe (alpha >= 0.1).
double coat_albedo_by_grid(double nv, float alpha, float eta) {
  const glm::dvec3 v(std::sqrt(1.0 - nv * nv), 0.0, nv);
  const int nt = 1024, np = 1024;
  double e = 0.0;
  for (int it = 0; it < nt; ++it) {
    const double th = (it + 0.5) / nt * M_PI / 2, st = std::sin(th), ct = std::cos(th);
    for (int ip = 0; ip < np; ++ip) {
      const double ph = (ip + 0.5) / np * 2 * M_PI;
      const glm::dvec3 l(st * std::cos(ph), st * std::sin(ph), ct), h = glm::normalize(l + v);
      e += coat_specular(float(ct), float(nv), float(h.z), float(glm::dot(v, h)), alpha, eta) * ct * st *
           (M_PI / 2 / nt) * (2 * M_PI / np);
    }
  }
  return e;
}

// The same by 2^18 visible-normal samples on a random (seeded) point set: for lobes too narrow for
// the grid. The weight f n.l / pdf of that sampler is F(v.h) G2 / G1(v). Returns the mean and its
// standard error (from the samples' own spread).
glm::dvec2 coat_albedo_by_sampling(double nv, float alpha, float eta) {
  const glm::vec3 v(float(std::sqrt(1.0 - nv * nv)), 0.0f, float(nv));
  std::mt19937 rng(5);
  const int n = 1 << 18;
  double e = 0.0, e2 = 0.0;
  for (int k = 0; k < n; ++k) {
    const float u1 = float(rng() >> 8) * 0x1p-24f, u2 = float(rng() >> 8) * 0x1p-24f;  // in this order on every compiler
    const glm::vec3 h = sample_ggx_vndf(v, alpha, u1, u2);
    const float vh = glm::dot(v, h);
    const glm::vec3 l = 2.0f * vh * h - v;
    if (l.z <= 0.0f || vh <= 0.0f) continue;
    const double w = fresnel_dielectric(vh, eta) * ggx_g2(l.z, v.z, alpha) / ggx_g1(v.z, alpha);
    e += w;
    e2 += w * w;
  }
  const double mean = e / n;
  return {mean, std::sqrt(std::max(0.0, e2 / n - mean * mean) / n)};
}

TEST(IblDfg, CoatSpecularAlbedoIsTheIntegralOfTheCoatsLobe) {
  // The realtime ibl mode's specular weight, int coat_specular(l, v) n.l dl with brdf.h's exact
  // Fresnel, against two integrations that share nothing with the table's product rule. The DFG's
  // Schlick split F0 R + F90 G (F90 = 1 here) is off by more than 10% at mid angles, so the test
  // tells the two apart.
  const float eta = 1.38f, f0 = std::pow((eta - 1.0f) / (eta + 1.0f), 2.0f);
  const Image dfg = dfg_lut(128, 1);
  for (float alpha : {0.0225f, 0.1f, 0.4f}) {
    const std::vector<float> table = coat_specular_albedo(alpha, eta, 64);
    ASSERT_EQ(table.size(), 64u);
    for (int i : {2, 12, 32, 44, 63}) {
      const double nv = (i + 0.5) / 64;
      if (alpha >= 0.1f) {
        const double e = coat_albedo_by_grid(nv, alpha, eta);
        EXPECT_NEAR(table[i], e, 2e-3 * e + 1e-4) << "grid: alpha " << alpha << " n.v " << nv;
      }
      // Four standard errors of the sampled mean (measured from its samples), plus float rounding.
      const glm::dvec2 sampled = coat_albedo_by_sampling(nv, alpha, eta);
      const double s = sampled.x;
      EXPECT_NEAR(table[i], s, 4 * sampled.y + 1e-5) << "sampled: alpha " << alpha << " n.v " << nv << " (se " << sampled.y << ")";
      if (alpha == 0.1f && i == 44) {  // n.v = 0.70
        const int col = int(nv * 128), row = int(std::sqrt(alpha) * 128);
        const double schlick = f0 * dfg.at(col, row, 0) + dfg.at(col, row, 1);
        std::cout << "n.v 0.70, alpha 0.1: exact " << s << ", Schlick split " << schlick << "\n";
        EXPECT_GT(std::abs(schlick - s), 0.1 * s);
      }
    }
  }
  for (float a : coat_specular_albedo(0.1f, 1.0f, 16)) EXPECT_LT(a, 1e-9f);  // no coat reflects nothing
}

// ---------------------------------------------------------------- AO

namespace {

void add_quad(Mesh& m, glm::vec3 a, glm::vec3 b, glm::vec3 c, glm::vec3 d, glm::vec3 n) {
  uint32_t k = uint32_t(m.positions.size());
  for (auto p : {a, b, c, d}) {
    m.positions.push_back(p);
    m.normals.push_back(n);
  }
  m.triangles.push_back({k, k + 1, k + 2});
  m.triangles.push_back({k, k + 2, k + 3});
}

Mesh uv_sphere(int stacks, int slices, float normal_sign) {
  Mesh m;
  for (int i = 0; i <= stacks; ++i)
    for (int j = 0; j < slices; ++j) {
      float th = float(M_PI) * i / stacks, ph = 2.0f * float(M_PI) * j / slices;
      glm::vec3 p(std::sin(th) * std::cos(ph), std::cos(th), std::sin(th) * std::sin(ph));
      m.positions.push_back(p);
      m.normals.push_back(normal_sign * p);
    }
  for (int i = 0; i < stacks; ++i)
    for (int j = 0; j < slices; ++j) {
      uint32_t a = i * slices + j, b = i * slices + (j + 1) % slices, c = a + slices, d = b + slices;
      if (i > 0) m.triangles.push_back({a, b, c});
      if (i < stacks - 1) m.triangles.push_back({b, d, c});
    }
  return m;
}

}  // namespace

TEST(IblAo, FlatPlaneIsOpen) {
  Mesh m;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j)
      add_quad(m, {i, 0, j}, {i, 0, j + 1}, {i + 1, 0, j + 1}, {i + 1, 0, j}, {0, 1, 0});
  for (float a : vertex_ao(m, {64, 1, 2, 1.0})) EXPECT_EQ(a, 1.0f);
}

TEST(IblAo, ClosedSphereOpenOutsideShutInside) {
  for (float a : vertex_ao(uv_sphere(12, 24, 1.0f), {64, 1, 2, 1.0})) EXPECT_GE(a, 0.999f);
  for (float a : vertex_ao(uv_sphere(12, 24, -1.0f), {64, 1, 2, 1.0})) EXPECT_EQ(a, 0.0f);
}

TEST(IblAo, BottomOfDeepBoxMatchesFormFactor) {
  // An open box, 1 wide and 2 deep. The bottom centre sees the sky only through the opening: AO is
  // the form factor from a point to a parallel square, 4 quadrants of
  // F = 1/(2 pi) [X/sqrt(1+X^2) atan(Y/sqrt(1+X^2)) + Y/sqrt(1+Y^2) atan(X/sqrt(1+Y^2))], X = Y = a/h.
  const float a = 0.5f, h = 2.0f;
  Mesh m;
  // Bottom as 4 triangles around a centre vertex (index 0).
  m.positions = {{0, 0, 0}, {-a, 0, -a}, {a, 0, -a}, {a, 0, a}, {-a, 0, a}};
  m.normals.assign(5, {0, 1, 0});
  m.triangles = {{0, 2, 1}, {0, 3, 2}, {0, 4, 3}, {0, 1, 4}};
  add_quad(m, {-a, 0, -a}, {a, 0, -a}, {a, h, -a}, {-a, h, -a}, {0, 0, 1});
  add_quad(m, {-a, 0, a}, {a, 0, a}, {a, h, a}, {-a, h, a}, {0, 0, -1});
  add_quad(m, {-a, 0, -a}, {-a, 0, a}, {-a, h, a}, {-a, h, -a}, {1, 0, 0});
  add_quad(m, {a, 0, -a}, {a, 0, a}, {a, h, a}, {a, h, -a}, {-1, 0, 0});
  const int rays = 1024;
  auto ao = vertex_ao(m, {rays, 7, 2, 1.0});
  const double x = a / h, q = x / std::sqrt(1 + x * x) * std::atan(x / std::sqrt(1 + x * x));
  const double expected = 4.0 * (2.0 * q) / (2.0 * M_PI);
  const double sigma = std::sqrt(expected * (1 - expected) / rays);
  EXPECT_NEAR(ao[0], expected, 4.0 * sigma) << "expected " << expected;
  EXPECT_LT(ao[0], 0.15f);
}

TEST(IblAo, DeterministicAcrossThreadsAndSeedMatters) {
  Mesh m = uv_sphere(8, 16, -1.0f);
  // Open the sphere: drop the top cap so that AO varies over the vertices.
  m.triangles.erase(m.triangles.begin(), m.triangles.begin() + 16 * 2);
  auto a = vertex_ao(m, {32, 3, 1, 1.0}), b = vertex_ao(m, {32, 3, 2, 1.0}), c = vertex_ao(m, {32, 4, 2, 1.0});
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
}

// ---------------------------------------------------------------- the command

TEST(IblCommand, WritesTheContractAndIsDeterministic) {
  fs::path dir = temp_dir("cmd");
  save_cubemap(dir / "cube", cubemap_from_directions(32, bright_sky), true);
  Mesh sphere = uv_sphere(6, 12, 1.0f);
  write_obj(dir / "sphere.obj", sphere);
  std::string err;
  ASSERT_EQ(run_bake({"ibl", (dir / "cube").string(), "--out", (dir / "a").string(), "--mesh", (dir / "sphere.obj").string(),
                      "--samples", "64", "--ao-rays", "16", "--dfg-samples", "32", "--threads", "1", "--json", (dir / "summary.json").string()}, &err), 0) << err;
  ASSERT_EQ(run_bake({"ibl", (dir / "cube").string(), "--out", (dir / "b").string(), "--mesh", (dir / "sphere.obj").string(),
                      "--ao-out", (dir / "b/s.ao.json").string(), "--samples", "64", "--ao-rays", "16", "--dfg-samples", "32", "--threads", "2"}, &err), 0) << err;

  nlohmann::json j = read_json_file(dir / "a/ibl.json");
  EXPECT_EQ(j.size(), 6u);
  EXPECT_EQ(j["levels"], 3);
  EXPECT_EQ(j["face_size"], 32);
  EXPECT_EQ(j["alpha"], nlohmann::json({0.0, 0.25, 1.0}));
  EXPECT_EQ(j["prefiltered"], "prefiltered_{level}_{face}.exr");
  EXPECT_EQ(j["dfg"], "dfg.exr");
  ASSERT_EQ(j["sh9"].size(), 9u);
  EXPECT_EQ(j["sh9"][0].size(), 3u);
  Image dfg = read_image(dir / "a/dfg.exr");
  EXPECT_EQ(dfg.width, 128);
  EXPECT_EQ(dfg.height, 128);
  for (int l = 0; l < 3; ++l)
    for (const char* f : kFaceNames) {
      std::string name = "prefiltered_" + std::to_string(l) + "_" + f + ".exr";
      Image img = read_image(dir / "a" / name);
      EXPECT_EQ(img.width, 32 >> l) << name;
      EXPECT_TRUE(file_bytes(dir / "a" / name) == file_bytes(dir / "b" / name)) << name;
    }
  // Level 0 is the input (both half float).
  EXPECT_EQ(read_image(dir / "a/prefiltered_0_nz.exr").pixels, read_image(dir / "cube/nz.exr").pixels);
  EXPECT_EQ(file_bytes(dir / "a/ibl.json"), file_bytes(dir / "b/ibl.json"));
  EXPECT_TRUE(file_bytes(dir / "a/dfg.exr") == file_bytes(dir / "b/dfg.exr"));
  EXPECT_EQ(file_bytes(dir / "sphere.obj.ao.json"), file_bytes(dir / "b/s.ao.json"));
  nlohmann::json ao = read_json_file(dir / "sphere.obj.ao.json");
  EXPECT_EQ(ao["obj"], "sphere.obj");
  EXPECT_EQ(ao["rays"], 16);
  EXPECT_EQ(ao["vertex_count"], ao["ao"].size());
  EXPECT_EQ(ao["vertex_count"], load_obj(dir / "sphere.obj").vertex_count());
  EXPECT_TRUE(fs::exists(dir / "summary.json"));
  fs::remove_all(dir);
}

TEST(IblCommand, BadInputIsOneLine) {
  fs::path dir = temp_dir("bad");
  CubeMap cube = constant_cubemap(glm::vec3(1.0f), 16);
  save_cubemap(dir / "ok", cube);
  auto expect_error = [&](std::vector<std::string> args, const std::string& needle) {
    std::string err;
    EXPECT_NE(run_bake(args, &err), 0) << needle;
    EXPECT_NE(err.find(needle), std::string::npos) << err;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
    EXPECT_FALSE(fs::exists(dir / "out/ibl.json"));
  };
  save_cubemap(dir / "missing", cube);
  fs::remove(dir / "missing/ny.exr");
  expect_error({"ibl", (dir / "missing").string(), "--out", (dir / "out").string()}, "'ny' is missing");
  save_cubemap(dir / "mismatch", cube);
  write_image(dir / "mismatch/pz.exr", constant_cubemap(glm::vec3(1.0f), 32).faces[0]);
  expect_error({"ibl", (dir / "mismatch").string(), "--out", (dir / "out").string()}, "pz.exr");
  save_cubemap(dir / "small", constant_cubemap(glm::vec3(1.0f), 8));
  expect_error({"ibl", (dir / "small").string(), "--out", (dir / "out").string()}, "at least 16 px");
  write_text_file(dir / "points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n");
  expect_error({"ibl", (dir / "ok").string(), "--out", (dir / "out").string(), "--mesh", (dir / "points.obj").string()}, "points.obj");
  expect_error({"ibl", (dir / "ok").string(), "--out", (dir / "out").string(), "--samples", "0"}, "--samples");
  fs::remove_all(dir);
}

// ---------------------------------------------------------------- computed on load (core/ibl_cache.h)

namespace {

// A scene whose environment is the cube folder dir/cube (the scene file itself is not read here).
Scene cube_scene(const fs::path& dir) {
  Scene s;
  s.file = dir / "scene.json";
  s.environment.kind = EnvironmentKind::kCube;
  s.environment.path = dir / "cube";
  return s;
}

bool same_ibl(const IblData& a, const IblData& b) { return hash_ibl_data(a) == hash_ibl_data(b); }

}  // namespace

TEST(IblOnLoad, EqualsTheBakeIblOutput) {
  // The same maths and defaults as `bake ibl`: SH9 and the DFG table bit for bit (bake ibl writes
  // the DFG in 32-bit floats and SH9 as the floats' decimal expansion), the prefiltered levels
  // within half-float rounding (bake ibl writes halves: relative error <= 2^-11).
  fs::path dir = temp_dir("onload_bake");
  save_cubemap(dir / "cube", cubemap_from_directions(32, bright_sky), false);
  ASSERT_EQ(run_bake({"ibl", (dir / "cube").string(), "--out", (dir / "baked").string(), "--threads", "2"}), 0);
  const IblData baked = load_ibl(dir / "baked");
  std::ostringstream log;
  const IblData onload = scene_ibl(cube_scene(dir), load_cubemap(dir / "cube"), log);
  EXPECT_NE(log.str().find("computed"), std::string::npos) << log.str();
  EXPECT_EQ(onload.sh9, baked.sh9);
  EXPECT_EQ(onload.dfg.pixels, baked.dfg.pixels);
  ASSERT_EQ(onload.prefiltered.size(), baked.prefiltered.size());
  double worst = 0.0;
  for (size_t l = 0; l < baked.prefiltered.size(); ++l)
    for (int f = 0; f < 6; ++f) {
      const auto &a = onload.prefiltered[l].faces[f].pixels, &b = baked.prefiltered[l].faces[f].pixels;
      ASSERT_EQ(a.size(), b.size());
      for (size_t k = 0; k < a.size(); ++k) worst = std::max(worst, std::abs(double(a[k]) - b[k]) / std::max(1e-6, double(a[k])));
    }
  EXPECT_LE(worst, std::ldexp(1.0, -11)) << "prefiltered texels differ by more than half-float rounding";
}

TEST(IblOnLoad, CacheIsReusedAndFollowsTheEnvironment) {
  fs::path dir = temp_dir("onload_cache");
  CubeMap cube = cubemap_from_directions(32, smooth_sky);
  const Scene scene = cube_scene(dir);
  std::ostringstream first, second, third;
  const IblData a = scene_ibl(scene, cube, first);
  EXPECT_NE(first.str().find("computed"), std::string::npos) << first.str();
  const fs::path entry = ibl_cache_dir(scene) / ("ibl-" + ibl_cache_key(cube, on_load_ibl_settings(cube.size)));
  ASSERT_TRUE(fs::exists(entry / "ibl.json")) << entry;
  EXPECT_TRUE(fs::exists(ibl_cache_dir(scene) / ".gitignore"));
  // Served from the cache: nothing computed, nothing said, the same data.
  const IblData b = scene_ibl(scene, cube, second);
  EXPECT_EQ(second.str(), "");
  EXPECT_TRUE(same_ibl(a, b));
  // One texel changed: another key, computed again, and the data moves with it.
  cube.faces[kPY].set_rgb(3, 4, glm::vec3(50.0f));
  const IblData c = scene_ibl(scene, cube, third);
  EXPECT_NE(third.str().find("computed"), std::string::npos) << third.str();
  EXPECT_FALSE(same_ibl(a, c));
  EXPECT_NE(ibl_cache_key(cube, on_load_ibl_settings(cube.size)), entry.filename().string().substr(4));
  EXPECT_TRUE(same_ibl(c, compute_ibl(cube, on_load_ibl_settings(cube.size))));
}

TEST(IblOnLoad, BrokenEntryIsRebuiltNeverServed) {
  fs::path dir = temp_dir("onload_broken");
  const CubeMap cube = cubemap_from_directions(32, smooth_sky);
  const Scene scene = cube_scene(dir);
  std::ostringstream log0;
  const IblData good = scene_ibl(scene, cube, log0);
  const fs::path entry = ibl_cache_dir(scene) / ("ibl-" + ibl_cache_key(cube, on_load_ibl_settings(cube.size)));
  const std::vector<std::pair<std::string, std::function<void()>>> breakages = {
      {"truncated face", [&] { fs::resize_file(entry / "prefiltered_1_px.exr", 100); }},
      {"valid file, other values", [&] { write_image(entry / "prefiltered_2_nz.exr", Image(8, 8, 3, 0.25f)); }},
      {"ibl.json not JSON", [&] { std::ofstream(entry / "ibl.json") << "{ not json"; }},
      {"ibl.json of another key", [&] {
         nlohmann::json j = read_json_file(entry / "ibl.json");
         j["cache_key"] = "0000000000000000";
         write_json_file(entry / "ibl.json", j);
       }},
      {"dfg missing", [&] { fs::remove(entry / "dfg.exr"); }},
  };
  for (const auto& [name, breakage] : breakages) {
    breakage();
    std::ostringstream log, after;
    const IblData got = scene_ibl(scene, cube, log);
    EXPECT_NE(log.str().find("ignoring a broken entry"), std::string::npos) << name << ": " << log.str();
    EXPECT_TRUE(same_ibl(got, good)) << name;
    // Rebuilt in place: the next load is served quietly.
    EXPECT_TRUE(same_ibl(scene_ibl(scene, cube, after), good)) << name;
    EXPECT_EQ(after.str(), "") << name;
  }
}

TEST(IblOnLoad, UnwritableFolderComputesInMemoryAndSaysSoOnce) {
  // A file where the cache folder would go: no folder can be made there, even for root.
  fs::path dir = temp_dir("onload_readonly");
  const CubeMap cube = cubemap_from_directions(16, smooth_sky);
  const Scene scene = cube_scene(dir);
  std::ofstream(ibl_cache_dir(scene)) << "in the way";
  std::ostringstream log;
  const IblData a = scene_ibl(scene, cube, log);
  const IblData b = scene_ibl(scene, cube, log);
  EXPECT_TRUE(same_ibl(a, compute_ibl(cube, on_load_ibl_settings(cube.size))));
  EXPECT_TRUE(same_ibl(a, b));
  const std::string text = log.str();
  size_t count = 0;
  for (size_t p = text.find("not writable"); p != std::string::npos; p = text.find("not writable", p + 1)) ++count;
  EXPECT_EQ(count, 1u) << text;
  EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 1) << text;
}

TEST(IblOnLoad, SmallConstantEnvironmentIsRaisedTo16Px) {
  const IblSettings s = on_load_ibl_settings(8);
  EXPECT_EQ(s.face, 16);
  EXPECT_EQ(on_load_ibl_settings(512).face, 256);
  const IblData d = compute_ibl(constant_cubemap(glm::vec3(0.5f), 8), s);
  EXPECT_NEAR(d.sh9[0].r, 0.5f * kPi, 1e-4f);
  for (const CubeMap& level : d.prefiltered)
    for (float v : level.faces[kNY].pixels) ASSERT_NEAR(v, 0.5f, 1e-3f);
}
