// `bake scene --cavity DIR [--enclosure]`: the liver placed inside a synthetic cavity, checked
// against the cavity's analytic surfaces (not the ray casts the placement itself uses).
#include <filesystem>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include "bake_test_util.h"
#include "mesh.h"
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

}  // namespace
}  // namespace envmap
