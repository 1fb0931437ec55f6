#include "scene.h"

#include <filesystem>
#include <fstream>

#include <glm/geometric.hpp>
#include <glm/trigonometric.hpp>
#include <gtest/gtest.h>

#include "environment.h"
#include "error.h"

namespace fs = std::filesystem;

namespace envmap {
namespace {

class SceneTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("envmap_scene_test_" + std::to_string(::getpid()));
    fs::create_directories(dir_ / "env");
    std::ofstream(dir_ / "mesh.obj") << "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    std::ofstream(dir_ / "albedo.png") << "x";
  }
  void TearDown() override { fs::remove_all(dir_); }

  // A valid scene in which `patch` replaces one line.
  static std::string valid() {
    return R"({
  "camera": {"position": [0, 0.1, 0.3], "target": [0, 0, 0], "up": [0, 1, 0], "fov_y_deg": 45, "resolution": [64, 32]},
  "mesh": {"obj": "mesh.obj", "translate": [0.1, 0, 0], "rotate_deg": [0, 90, 0], "scale": 2},
  "material": {"base_texture": "albedo.png", "roughness": 0.2, "ior": 1.4,
               "seed": {"ambient": 0.2, "diffuse": 0.4, "specular": 0.4, "phong_exponent": 80}},
  "lights": [{"type": "scope", "intensity": [1, 1, 1], "outer_deg": 40},
             {"type": "point", "position": [0, 1, 0], "intensity": [2, 2, 2]},
             {"type": "spot", "position": [0, 1, 1], "direction": [0, -1, -1], "intensity": [3, 3, 3], "inner_deg": 10, "outer_deg": 20}],
  "environment": {"cube": "env", "intensity": 1.5, "rotation_deg": 30},
  "background": "skydome"
})";
  }

  Scene parse(const std::string& text) { return parse_scene(text, dir_ / "scene.json"); }

  // Expects an error whose message contains `expected` and names the scene file.
  void expect_error(const std::string& text, const std::string& expected) {
    try {
      parse(text);
      ADD_FAILURE() << "accepted a bad scene; expected: " << expected;
    } catch (const Error& e) {
      std::string msg = e.what();
      EXPECT_NE(msg.find(expected), std::string::npos) << "message: " << msg;
      EXPECT_NE(msg.find("scene.json"), std::string::npos) << "message: " << msg;
    }
  }

  static std::string replace(std::string s, const std::string& from, const std::string& to) {
    size_t p = s.find(from);
    EXPECT_NE(p, std::string::npos) << from;
    if (p != std::string::npos) s.replace(p, from.size(), to);
    return s;
  }

  fs::path dir_;
};

TEST_F(SceneTest, ParsesEveryField) {
  Scene s = parse(valid());
  EXPECT_EQ(s.camera.width, 64);
  EXPECT_EQ(s.camera.height, 32);
  EXPECT_FLOAT_EQ(s.camera.fov_y_deg, 45.0f);
  EXPECT_EQ(s.mesh.obj, fs::weakly_canonical(dir_ / "mesh.obj"));
  EXPECT_FLOAT_EQ(s.mesh.scale, 2.0f);
  EXPECT_EQ(s.material.base_texture, fs::weakly_canonical(dir_ / "albedo.png"));
  EXPECT_FLOAT_EQ(s.material.roughness, 0.2f);
  EXPECT_FLOAT_EQ(s.material.seed.phong_exponent, 80.0f);
  ASSERT_EQ(s.lights.size(), 3u);
  EXPECT_EQ(s.lights[0].type, LightType::kScope);
  EXPECT_EQ(s.light_position(s.lights[0]), s.camera.position);
  EXPECT_EQ(s.lights[2].type, LightType::kSpot);
  EXPECT_NEAR(glm::length(s.lights[2].direction), 1.0f, 1e-6f);
  EXPECT_EQ(s.environment.kind, EnvironmentKind::kCube);
  EXPECT_FLOAT_EQ(s.environment.intensity, 1.5f);
  EXPECT_EQ(s.background, Background::kSkydome);
}

TEST_F(SceneTest, TransformAppliesScaleRotationTranslation) {
  Scene s = parse(valid());
  glm::vec4 p = s.mesh.transform() * glm::vec4(1, 0, 0, 1);
  // scale 2, then 90 degrees about +y takes +x to -z, then translate +0.1 in x.
  EXPECT_NEAR(p.x, 0.1f, 1e-5f);
  EXPECT_NEAR(p.z, -2.0f, 1e-5f);
}

TEST_F(SceneTest, ConeFalloff) {
  LightDesc l;
  l.inner_deg = 10;
  l.outer_deg = 20;
  EXPECT_FLOAT_EQ(cone_falloff(l, 1.0f), 1.0f);
  EXPECT_FLOAT_EQ(cone_falloff(l, std::cos(glm::radians(25.0f))), 0.0f);
  float mid = cone_falloff(l, std::cos(glm::radians(15.0f)));
  EXPECT_GT(mid, 0.0f);
  EXPECT_LT(mid, 1.0f);
}

TEST_F(SceneTest, MalformedScenesNameTheKey) {
  std::string v = valid();
  expect_error(replace(v, "\"fov_y_deg\": 45", "\"fov_y_deg\": 180"), "camera.fov_y_deg: expected a number in (0, 180)");
  expect_error(replace(v, "\"fov_y_deg\": 45", "\"fov_y_deg\": \"wide\""), "camera.fov_y_deg: expected a number");
  expect_error(replace(v, "\"resolution\": [64, 32]", "\"resolution\": [64]"), "camera.resolution: expected [width, height]");
  expect_error(replace(v, "\"resolution\": [64, 32]", "\"resolution\": [0, 32]"), "camera.resolution");
  expect_error(replace(v, "\"target\": [0, 0, 0]", "\"target\": [0, 0.1, 0.3]"), "camera.target: must differ");
  expect_error(replace(v, "\"obj\": \"mesh.obj\"", "\"obj\": \"nope.obj\""), "mesh.obj: no such file");
  expect_error(replace(v, "\"obj\": \"mesh.obj\"", "\"obj\": 3"), "mesh.obj: expected a non-empty string");
  expect_error(replace(v, "\"obj\": \"mesh.obj\"", "\"obj\": \"env\""), "mesh.obj: ");
  expect_error(replace(v, "\"roughness\": 0.2", "\"roughness\": -1"), "material.roughness: expected a number in (0, 1]");
  expect_error(replace(v, "\"ior\": 1.4", "\"ior\": 0.5"), "material.ior");
  expect_error(replace(v, "\"type\": \"point\"", "\"type\": \"area\""), "lights[1].type: expected \"point\", \"spot\" or \"scope\"");
  expect_error(replace(v, "\"intensity\": [2, 2, 2]", "\"intensity\": [2, -2, 2]"), "lights[1].intensity: expected 3 non-negative numbers");
  expect_error(replace(v, "\"inner_deg\": 10", "\"inner_deg\": 30"), "lights[2].inner_deg: must not exceed outer_deg");
  expect_error(replace(v, "\"cube\": \"env\"", "\"cube\": \"env\", \"constant\": [1, 1, 1]"), "environment.cube: give exactly one of");
  expect_error(replace(v, "\"background\": \"skydome\"", "\"background\": \"sky\""), "background: expected \"skybox\" or \"skydome\"");
  expect_error(replace(v, "\"scale\": 2", "\"scale\": 2, \"colour\": 1"), "mesh.colour: unknown key");
  expect_error(replace(v, "\"background\": \"skydome\"", "\"background\": \"skydome\", \"extra\": {}"), "extra: unknown key");
  expect_error(replace(v, "\"phong_exponent\": 80", "\"phong_exponent\": 80, \"shininess\": 3"), "material.seed.shininess: unknown key");
  expect_error(replace(v, "\"camera\": {", "\"camera\": 7, \"x\": {"), "camera: expected an object");
  expect_error("[1, 2]", "top level: expected an object");
  expect_error("{\"camera\": ", "invalid JSON at line 1");
  expect_error(replace(v, "\"obj\": \"mesh.obj\"", "\"obj\": \"scene.json\""), "mesh.obj");
}

TEST_F(SceneTest, EnclosureIsOptionalAndParsedWithItsOwnMaterial) {
  EXPECT_FALSE(parse(valid()).enclosure.has_value());
  std::ofstream(dir_ / "wall.obj") << "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
  const std::string enc = R"("enclosure": {"obj": "wall.obj", "translate": [0, 0.5, 0], "scale": 3, "base_color": [0.8, 0.7, 0.6], "roughness": 0.06, "ior": 1.5},
  "lights")";
  Scene s = parse(replace(valid(), "\"lights\"", enc));
  ASSERT_TRUE(s.enclosure.has_value());
  EXPECT_EQ(s.enclosure->mesh.obj, fs::weakly_canonical(dir_ / "wall.obj"));
  EXPECT_FLOAT_EQ(s.enclosure->mesh.scale, 3.0f);
  EXPECT_FLOAT_EQ(s.enclosure->mesh.translate.y, 0.5f);
  EXPECT_TRUE(s.enclosure->material.base_texture.empty());
  EXPECT_FLOAT_EQ(s.enclosure->material.base_color.x, 0.8f);
  EXPECT_FLOAT_EQ(s.enclosure->material.roughness, 0.06f);
  EXPECT_FLOAT_EQ(s.enclosure->material.ior, 1.5f);
  EXPECT_FLOAT_EQ(s.material.roughness, 0.2f);  // the liver's own material is untouched
  Scene t = parse(replace(valid(), "\"lights\"", R"("enclosure": {"obj": "wall.obj", "base_texture": "albedo.png"}, "lights")"));
  EXPECT_EQ(t.enclosure->material.base_texture, fs::weakly_canonical(dir_ / "albedo.png"));
  EXPECT_FLOAT_EQ(t.enclosure->material.roughness, 0.15f);  // the material's defaults

  auto bad = [&](const std::string& body, const std::string& expected) {
    expect_error(replace(valid(), "\"lights\"", "\"enclosure\": " + body + ", \"lights\""), expected);
  };
  bad("7", "enclosure: expected an object");
  bad(R"({"base_color": [1, 1, 1]})", "enclosure.obj: missing");
  bad(R"({"obj": "none.obj", "base_color": [1, 1, 1]})", "enclosure.obj: no such file");
  bad(R"({"obj": "wall.obj"})", "enclosure.base_color: missing");
  bad(R"({"obj": "wall.obj", "base_color": [1, 2, 1]})", "enclosure.base_color: albedo must lie in [0, 1]");
  bad(R"({"obj": "wall.obj", "base_color": [1, 1, 1], "roughness": 0})", "enclosure.roughness: expected a number in (0, 1]");
  bad(R"({"obj": "wall.obj", "base_color": [1, 1, 1], "scale": -1})", "enclosure.scale");
  bad(R"({"obj": "wall.obj", "base_color": [1, 1, 1], "ao": "albedo.png"})", "enclosure.ao: unknown key");
  bad(R"({"obj": "wall.obj", "base_color": [1, 1, 1], "seed": {}})", "enclosure.seed: unknown key");
}

// The environment's orientation (a baked cube's axes in the world) and proxy sphere: parsed,
// composed with rotation_deg, and the proxy's lookup geometry.
TEST_F(SceneTest, EnvironmentOrientationAndProxy) {
  const std::string env = R"("rotation_deg": 30, "orientation": [1, 0, 0, 0, 0, -1, 0, 1, 0],
    "proxy": {"center": [0, 0, 0], "radius": 1, "capture": [0.5, 0, 0]}})";
  Scene s = parse(replace(valid(), "\"rotation_deg\": 30}", env));
  EXPECT_FLOAT_EQ(s.environment.proxy_radius, 1.0f);
  EXPECT_FLOAT_EQ(s.environment.proxy_capture.x, 0.5f);
  // world = Ry(30) * orientation * map: the lookup undoes both, in that order.
  const glm::vec3 map(0.3f, -0.4f, 0.866f);
  const glm::mat3 O(glm::vec3(1, 0, 0), glm::vec3(0, 0, 1), glm::vec3(0, -1, 0));  // columns: rows 1 0 0 / 0 0 -1 / 0 1 0
  const float a = glm::radians(30.0f);
  const glm::vec3 o = O * map, world(std::cos(a) * o.x + std::sin(a) * o.z, o.y, -std::sin(a) * o.x + std::cos(a) * o.z);
  const glm::vec3 back = environment_lookup_direction(s.environment, world);
  EXPECT_NEAR(glm::length(back - map), 0.0f, 1e-5f);
  EXPECT_NEAR(glm::length(environment_to_map(s.environment) * world - map), 0.0f, 1e-5f);

  // A ray from the centre along -z leaves the unit sphere at (0, 0, -1), seen from the capture
  // point (0.5, 0, 0) along (-0.5, 0, -1) / |.|; one that starts at the capture point along its
  // own direction is looked up by that direction; at infinity the direction is unchanged.
  const glm::vec3 d = proxy_direction(s.environment, glm::vec3(0.0f), glm::vec3(0, 0, -1));
  EXPECT_NEAR(glm::length(d - glm::normalize(glm::vec3(-0.5f, 0, -1))), 0.0f, 1e-5f);
  const glm::vec3 u = glm::normalize(glm::vec3(0.2f, 0.7f, -0.3f));
  EXPECT_NEAR(glm::length(proxy_direction(s.environment, s.environment.proxy_capture, u) - u), 0.0f, 1e-5f);
  EXPECT_EQ(proxy_direction(parse(valid()).environment, glm::vec3(0.3f), u), u);
  // From outside, a ray that misses keeps its direction.
  EXPECT_EQ(proxy_direction(s.environment, glm::vec3(0, 5, 0), glm::vec3(1, 0, 0)), glm::vec3(1, 0, 0));

  auto bad = [&](const std::string& body, const std::string& expected) {
    expect_error(replace(valid(), "\"rotation_deg\": 30}", "\"rotation_deg\": 30, " + body + "}"), expected);
  };
  bad(R"("orientation": [1, 0, 0, 0, 1, 0])", "environment.orientation: expected 9 numbers");
  bad(R"("orientation": [2, 0, 0, 0, 1, 0, 0, 0, 1])", "environment.orientation: not a rotation");
  bad(R"("orientation": [-1, 0, 0, 0, 1, 0, 0, 0, 1])", "environment.orientation: not a rotation");
  bad(R"("orientation": [1, 0, 0, 0, 1, 0, 0, 0, "x"])", "environment.orientation: expected 9 finite numbers");
  bad(R"("proxy": {"center": [0, 0, 0], "radius": 0})", "environment.proxy.radius");
  bad(R"("proxy": {"center": [0, 0, 0]})", "environment.proxy.radius: missing");
  bad(R"("proxy": {"center": [0, 0, 0], "radius": 1, "capture": [2, 0, 0]})", "environment.proxy.capture: must lie inside");
  bad(R"("proxy": {"center": [0, 0, 0], "radius": 1, "shape": "box"})", "environment.proxy.shape: unknown key");
}

// The proxy's distance cube: a surface known in closed form (a sphere of radius 1 about the
// origin, seen from a capture point 0.4 off its centre) written as distances from the capture
// point; rays from points inside meet it where the closed form says, to what the cube's bilinear
// texels allow (0.5% of the radius at 64 px), and a bad distance is refused by name.
TEST_F(SceneTest, ProxyDistanceCubeIsTheSurfaceItHolds) {
  const glm::vec3 c(0.4f, 0.0f, 0.0f);
  auto exit_of_unit_sphere = [](const glm::vec3& o, const glm::vec3& d) {
    const float b = glm::dot(o, d), cc = glm::dot(o, o) - 1.0f;
    return o + (-b + std::sqrt(b * b - cc)) * d;
  };
  // The cube is in the map's frame: with a rotation and an orientation, texel direction m holds
  // the distance along the world direction map_to_world * m.
  const std::string env = R"("rotation_deg": 30, "orientation": [1, 0, 0, 0, 0, -1, 0, 1, 0],
    "proxy": {"center": [0.4, 0, 0], "radius": 2, "capture": [0.4, 0, 0], "distance": "dist"}})";
  const std::string no_distance = R"("rotation_deg": 30, "orientation": [1, 0, 0, 0, 0, -1, 0, 1, 0],
    "proxy": {"center": [0.4, 0, 0], "radius": 2, "capture": [0.4, 0, 0]}})";
  const glm::mat3 map_to_world = glm::transpose(environment_to_map(parse(replace(valid(), "\"rotation_deg\": 30}", no_distance)).environment));
  CubeMap cube = cubemap_from_directions(64, [&](const glm::vec3& m) { return glm::vec3(glm::length(exit_of_unit_sphere(c, map_to_world * m) - c)); });
  save_cubemap(dir_ / "dist", cube, false);
  Scene s = parse(replace(valid(), "\"rotation_deg\": 30}", env));
  ASSERT_TRUE(s.environment.proxy_distance_map);
  double worst = 0.0;
  const glm::vec3 origins[] = {c, glm::vec3(0.0f), glm::vec3(-0.3f, 0.2f, 0.1f), glm::vec3(0.5f, -0.4f, 0.3f)};
  for (const glm::vec3& o : origins)
    for (int k = 0; k < 200; ++k) {
      const float z = 1.0f - 2.0f * (k + 0.5f) / 200.0f, phi = 2.39996f * k, r = std::sqrt(1.0f - z * z);
      const glm::vec3 d(r * std::cos(phi), r * std::sin(phi), z);
      const glm::vec3 expected = exit_of_unit_sphere(o, d);
      worst = std::max(worst, double(glm::length(distance_proxy_point(s.environment, o, d) - expected)));
      const glm::vec3 w = proxy_direction(s.environment, o, d);
      EXPECT_LT(glm::length(w - glm::normalize(expected - c)), 0.02f) << "origin " << o.x << "," << o.y << "," << o.z;
    }
  std::printf("distance proxy: worst point off by %.4f of the radius\n", worst);
  EXPECT_LT(worst, 0.005);

  cube.faces[2].set_rgb(3, 3, glm::vec3(-1.0f));
  save_cubemap(dir_ / "dist", cube, false);
  expect_error(replace(valid(), "\"rotation_deg\": 30}", env), "environment.proxy.distance");
  fs::remove(dir_ / "dist" / "nz.exr");  // a face missing (or 8-bit): refused by name
  expect_error(replace(valid(), "\"rotation_deg\": 30}", env), "nz.exr is missing");
}

TEST_F(SceneTest, PathCyclesAreRejected) {
  // A symbolic link that points at itself.
  fs::create_symlink(dir_ / "loop.obj", dir_ / "loop.obj");
  expect_error(replace(valid(), "\"obj\": \"mesh.obj\"", "\"obj\": \"loop.obj\""), "mesh.obj");
  // The scene naming itself as its mesh.
  std::ofstream(dir_ / "scene.json") << valid();
  expect_error(replace(valid(), "\"obj\": \"mesh.obj\"", "\"obj\": \"scene.json\""), "mesh.obj: refers to the scene file itself");
}

TEST_F(SceneTest, LoadSceneRejectsBadFiles) {
  EXPECT_THROW(load_scene(dir_ / "absent.json"), Error);
  EXPECT_THROW(load_scene(dir_), Error);
  std::ofstream(dir_ / "empty.json").close();
  EXPECT_THROW(load_scene(dir_ / "empty.json"), Error);
}

TEST(DefaultScene, Loads) {
  fs::path p = fs::path(ENVMAP_SOURCE_DIR) / "scenes/liver/scene.json";
  if (!fs::exists(p)) GTEST_SKIP() << "scenes/liver/scene.json not generated yet";
  Scene s = load_scene(p);
  EXPECT_FALSE(s.lights.empty());
  EXPECT_TRUE(fs::exists(s.mesh.obj));
}

}  // namespace
}  // namespace envmap
