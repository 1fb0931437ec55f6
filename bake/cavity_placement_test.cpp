// `bake scene --cavity DIR [--enclosure]`: the liver placed inside a synthetic cavity, checked
// against the cavity's analytic surfaces (not the ray casts the placement itself uses).
#include <algorithm>
#include <cstdio>
#include <cmath>
#include <filesystem>
#include <utility>
#include <vector>

#include <glm/geometric.hpp>
#include <glm/matrix.hpp>
#include <gtest/gtest.h>

#include "bake_test_util.h"
#include "cubemap.h"
#include "environment.h"
#include "footage_frame.h"
#include "json_reader.h"
#include "mesh.h"
#include "poses.h"
#include "scene.h"
#include "synth_cavity.h"
#include "synth_cavity_scene.h"

namespace fs = std::filesystem;

namespace envmap {
namespace {

CavityOptions tiny_cavity() {
  CavityOptions o;
  o.frames = 2;
  o.noise = 0;
  o.width = 160;
  o.height = 120;
  o.cube_size = 16;
  o.grid = 24;
  o.atlas_tile = 8;
  o.threads = 2;
  return o;
}

// Inside the wall (closer to the origin than the wall along the same direction) and in no organ.
bool in_free_space(const cavity::Scene& sc, const glm::vec3& p) {
  const float r = glm::length(p);
  if (r > 1e-9f && !(r < glm::length(cavity::wall_surface(sc.seed, p / r)))) return false;
  for (size_t k = 0; k < sc.organs.size(); ++k)
    if (cavity::inside_organ(sc, int(k), p)) return false;
  return true;
}

TEST(BakeSceneCavity, PlacesTheLiverInsideTheCavityWithTheScopeLight) {
  const fs::path base = fs::path(ENVMAP_SOURCE_DIR) / "scenes/liver/scene.json";
  if (!fs::exists(base)) GTEST_SKIP() << "scenes/liver/scene.json not generated yet";
  const fs::path d = bake_test::fresh_dir("scene_cavity");
  const CavityOptions o = tiny_cavity();
  fs::create_directories(d / "cav");
  write_cavity_sequence((d / "cav").string(), make_cavity_sequence(o));
  auto r = bake_test::run_bake("scene '" + base.string() + "' --cavity '" + (d / "cav").string() + "' --enclosure --cube '" +
                                   (d / "cav" / "truth_lit").string() + "' --out '" + (d / "truth.json").string() + "'", d);
  ASSERT_EQ(r.code, 0) << r.err;
  const Scene s = load_scene(d / "truth.json");
  ASSERT_TRUE(s.enclosure.has_value());
  EXPECT_EQ(s.enclosure->mesh.obj, fs::weakly_canonical(d / "cav" / "cavity.obj"));
  EXPECT_EQ(s.enclosure->material.base_texture, fs::weakly_canonical(d / "cav" / "cavity_albedo.png"));
  EXPECT_FLOAT_EQ(s.enclosure->material.roughness, cavity::kCoatAlpha);
  ASSERT_EQ(s.lights.size(), 1u);
  EXPECT_EQ(s.lights[0].type, LightType::kScope);
  EXPECT_FLOAT_EQ(s.lights[0].intensity.x, cavity::kLightIntensity);
  EXPECT_EQ(s.environment.path, fs::weakly_canonical(d / "cav" / "truth_lit"));

  // Every liver vertex and the camera lie in the cavity's free space; the liver is centred at the
  // environment point and is no toy (over 3 cm across).
  const cavity::Scene sc = cavity::make_scene(o.seed, o.grid);
  Mesh liver = load_obj(s.mesh.obj);
  transform_mesh(liver, s.mesh.transform());
  glm::vec3 lo(1e9f), hi(-1e9f);
  int outside = 0;
  for (const glm::vec3& p : liver.positions) {
    outside += !in_free_space(sc, p);
    lo = glm::min(lo, p);
    hi = glm::max(hi, p);
  }
  EXPECT_EQ(outside, 0) << "liver vertices inside the wall or an organ";
  EXPECT_LT(glm::length(0.5f * (lo + hi) - sc.env_point), 1e-4f);
  EXPECT_GT(hi.x - lo.x, 0.03f);
  EXPECT_TRUE(in_free_space(sc, s.camera.position));
  EXPECT_LT(glm::length(s.camera.target - sc.env_point), 1e-6f);
  // The camera is on the scope's side: nearer the trocar than the liver is.
  EXPECT_LT(glm::length(s.camera.position - sc.trocar), glm::length(sc.env_point - sc.trocar));

  // Without --enclosure the same view has no enclosure (the environment-at-infinity approximation).
  r = bake_test::run_bake("scene '" + base.string() + "' --cavity '" + (d / "cav").string() + "' --out '" + (d / "approx.json").string() + "'", d);
  ASSERT_EQ(r.code, 0) << r.err;
  const Scene a = load_scene(d / "approx.json");
  EXPECT_FALSE(a.enclosure.has_value());
  EXPECT_EQ(a.camera.position, s.camera.position);
  EXPECT_EQ(a.mesh.scale, s.mesh.scale);

  // Derived from the truth scene itself, --cavity without --enclosure drops the enclosure.
  r = bake_test::run_bake("scene '" + (d / "truth.json").string() + "' --cavity '" + (d / "cav").string() + "' --out '" +
                              (d / "approx2.json").string() + "'", d);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_FALSE(load_scene(d / "approx2.json").enclosure.has_value());

  // Bad input: one line naming the problem.
  r = bake_test::run_bake("scene '" + base.string() + "' --enclosure --out '" + (d / "x.json").string() + "'", d);
  EXPECT_NE(r.code, 0);
  EXPECT_EQ(bake_test::line_count(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("--enclosure"), std::string::npos) << r.err;
  r = bake_test::run_bake("scene '" + base.string() + "' --cavity '" + d.string() + "' --out '" + (d / "x.json").string() + "'", d);
  EXPECT_NE(r.code, 0);
  EXPECT_EQ(bake_test::line_count(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("not a `bake synth --cavity` output"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(d / "x.json"));
  fs::remove_all(d);
}

// A tiny cavity in d/cav and a white cube in d/cube that names its frame_001 as the reference, its
// axes a quarter turn about the camera's x: the start of `bake scene` on a footage cube.
std::string footage_cube_command(const fs::path& base, const fs::path& d) {
  fs::create_directories(d / "cav");
  write_cavity_sequence((d / "cav").string(), make_cavity_sequence(tiny_cavity()));
  fs::create_directories(d / "cube");
  save_cubemap(d / "cube", constant_cubemap(glm::vec3(1.0f), 32), false);
  write_text_file(d / "cube" / "orientation.json", R"({"camera_from_cube": [1, 0, 0, 0, 0, -1, 0, 1, 0], "reference_frame": "frame_001.png"})");
  return "scene '" + base.string() + "' --cavity '" + (d / "cav").string() + "' --cube '" + (d / "cube").string() + "'";
}

// A cube baked from the cavity's frames (orientation.json names its reference frame): bake scene
// turns it into the world by that frame's pose, keeps it on a proxy sphere about the liver, and
// relights its texels for the scene's scope light. Checked against poses.json and against the
// relighting's physics worked out here for the texel the scope light's axis meets.
TEST(BakeSceneCavity, FootageCubeInTheWorldAtADistanceAndRelit) {
  const fs::path base = fs::path(ENVMAP_SOURCE_DIR) / "scenes/liver/scene.json";
  if (!fs::exists(base)) GTEST_SKIP() << "scenes/liver/scene.json not generated yet";
  const fs::path d = bake_test::fresh_dir("scene_footage_cube");
  const std::string cmd = footage_cube_command(base, d);
  auto r = bake_test::run_bake(cmd + " --proxy liver --relight --direct-only --out '" + (d / "relit.json").string() + "'", d);
  ASSERT_EQ(r.code, 0) << r.err;
  const Scene s = load_scene(d / "relit.json");
  const SequenceTruth truth = read_poses(d / "cav" / "poses.json");
  const FramePose& f = truth.frames[1];
  glm::mat3 R, C(glm::vec3(1, 0, 0), glm::vec3(0, 0, 1), glm::vec3(0, -1, 0));  // C: columns of the file's rows
  for (int i = 0; i < 9; ++i) R[i % 3][i / 3] = float(f.R[i]);
  const glm::mat3 expect = glm::transpose(R) * C;
  for (int c = 0; c < 3; ++c) EXPECT_LT(glm::length(s.environment.orientation[c] - expect[c]), 1e-5f) << "column " << c;
  const glm::vec3 capture = -(glm::transpose(R) * glm::vec3(float(f.t[0]), float(f.t[1]), float(f.t[2])));
  EXPECT_LT(glm::length(s.environment.proxy_capture - capture), 1e-5f);
  EXPECT_LT(glm::length(s.environment.proxy_center - s.camera.target), 1e-5f);  // about the liver
  EXPECT_GT(s.environment.proxy_radius, glm::length(capture - s.camera.target));
  EXPECT_EQ(s.environment.path, fs::weakly_canonical(d / "relit.relit"));
  EXPECT_EQ(s.background, Background::kSkydome);

  // The scope light's axis meets the proxy at q: its texel's gain is the scope's irradiance there
  // over the filming scope's (at the capture point), both inverse-square with their cosines.
  const EnvironmentDesc& e = s.environment;
  const glm::vec3 p = s.light_position(s.lights[0]), axis = glm::normalize(s.light_direction(s.lights[0]));
  const glm::vec3 o = p - e.proxy_center;
  const float b = glm::dot(o, axis), t = -b + std::sqrt(b * b - glm::dot(o, o) + e.proxy_radius * e.proxy_radius);
  const glm::vec3 q = p + t * axis, n = -glm::normalize(q - e.proxy_center);
  auto irradiance = [&](const glm::vec3& from) {
    const glm::vec3 v = from - q;
    return std::max(0.0f, glm::dot(n, glm::normalize(v))) / glm::dot(v, v);
  };
  const float filmed = std::max(irradiance(capture), 0.2f / glm::dot(q - capture, q - capture));
  const float gain = irradiance(p) / filmed;
  const CubeMap relit = load_cubemap(d / "relit.relit");
  const glm::vec3 lit = relit.sample(environment_lookup_direction(e, glm::normalize(q - capture)));
  EXPECT_NEAR(lit.x, gain, 0.05f * gain) << "gain " << gain;
  EXPECT_GT(gain, 0.0f);
  // Behind the scope, outside its cone, nothing lights the wall directly.
  EXPECT_EQ(relit.sample(environment_lookup_direction(e, -axis)).x, 0.0f);
  // The default adds the cavity's interreflection (relight.h): the same bounced irradiance at
  // every texel, so each texel gains its albedo times it, none loses, and the wall behind the
  // scope is lit.
  r = bake_test::run_bake(cmd + " --proxy liver --relight --out '" + (d / "bounce.json").string() + "'", d);
  ASSERT_EQ(r.code, 0) << r.err;
  const CubeMap bounce = load_cubemap(d / "bounce.relit");
  for (const glm::vec3& w : {glm::normalize(q - capture), -axis}) {
    const glm::vec3 u = environment_lookup_direction(e, w);
    EXPECT_GT(bounce.sample(u).x, relit.sample(u).x);
  }
  for (int f = 0; f < 6; ++f)
    for (size_t i = 0; i < bounce.faces[f].pixels.size(); ++i) ASSERT_GE(bounce.faces[f].pixels[i], relit.faces[f].pixels[i]);

  // Bad input: one line naming the problem, nothing written.
  for (const auto& [args, expected] : std::vector<std::pair<std::string, std::string>>{
           {" --relight", "--relight"},
           {" --proxy liver --direct-only", "--direct-only"},
           {" --proxy box", "--proxy"},
           {" --proxy liver --relight --ibl '" + d.string() + "'", "--ibl"},
       }) {
    r = bake_test::run_bake(cmd + args + " --out '" + (d / "x.json").string() + "'", d);
    EXPECT_NE(r.code, 0) << args;
    EXPECT_EQ(bake_test::line_count(r.err), 1) << r.err;
    EXPECT_NE(r.err.find(expected), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(d / "x.json") || fs::exists(d / "x.relit")) << args;
  }
  // A scope light of no intensity (the cavity's own, which bake scene gives the scene) cannot stand
  // for the filming scope: refused, no folder left.
  nlohmann::json poses = read_json_file(d / "cav" / "poses.json");
  poses["scene"]["light_intensity_w_sr"] = 0;
  write_json_file(d / "cav" / "poses.json", poses);
  r = bake_test::run_bake(cmd + " --proxy liver --relight --out '" + (d / "x.json").string() + "'", d);
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("no intensity"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(d / "x.json") || fs::exists(d / "x.relit"));
  r = bake_test::run_bake("scene '" + base.string() + "' --cavity '" + (d / "cav").string() + "' --cube '" +
                              (d / "cav" / "truth_lit").string() + "' --proxy liver --out '" + (d / "x.json").string() + "'", d);
  EXPECT_NE(r.code, 0);
  EXPECT_EQ(bake_test::line_count(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("orientation.json"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(d / "x.json"));
  fs::remove_all(d);
}

// --proxy depth: the proxy is the surface the frames' depth maps saw, as distances from the
// reference camera (NEW.distance/). The surface it holds passes through what the frames saw: from
// the capture point towards each seen point, the proxy point lies at that point's distance (the
// median texel of 32 per face mixes nearby depths: within 5% for nine points in ten).
TEST(BakeSceneCavity, FootageCubeOnTheFramesDepth) {
  const fs::path base = fs::path(ENVMAP_SOURCE_DIR) / "scenes/liver/scene.json";
  if (!fs::exists(base)) GTEST_SKIP() << "scenes/liver/scene.json not generated yet";
  const fs::path d = bake_test::fresh_dir("scene_footage_depth");
  const std::string cmd = footage_cube_command(base, d);
  auto r = bake_test::run_bake(cmd + " --proxy depth --relight --out '" + (d / "depth.json").string() + "'", d);
  ASSERT_EQ(r.code, 0) << r.err;
  const Scene s = load_scene(d / "depth.json");
  const EnvironmentDesc& e = s.environment;
  ASSERT_TRUE(e.proxy_distance_map);
  EXPECT_EQ(e.proxy_distance, fs::weakly_canonical(d / "depth.distance"));
  EXPECT_EQ(e.path, fs::weakly_canonical(d / "depth.relit"));
  const FootageFrame f = footage_frame(d / "cube", d / "cav");
  EXPECT_LT(glm::length(e.proxy_capture - f.capture), 1e-5f);
  std::vector<double> rel;
  for (size_t i = 0; i < f.seen.size(); i += 7) {
    const glm::vec3 q = f.seen[i] - f.capture;
    const float dist = glm::length(q);
    const glm::vec3 p = distance_proxy_point(e, e.proxy_capture, q / dist);
    rel.push_back(std::abs(glm::length(p - e.proxy_capture) - dist) / dist);
    EXPECT_LT(dist, e.proxy_radius);  // the bounding sphere holds the surface
  }
  ASSERT_GT(rel.size(), 50u);
  std::nth_element(rel.begin(), rel.begin() + rel.size() * 9 / 10, rel.end());
  std::printf("depth proxy: 90th percentile relative distance error %.4f over %zu seen points\n", rel[rel.size() * 9 / 10], rel.size());
  EXPECT_LT(rel[rel.size() * 9 / 10], 0.05);
  fs::remove_all(d);
}

}  // namespace
}  // namespace envmap
