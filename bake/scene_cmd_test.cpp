// `bake scene` end to end: the derived file loads and names the same files as the base.
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "cubemap.h"
#include "scene.h"

namespace fs = std::filesystem;

namespace envmap {
namespace {

TEST(BakeScene, RebasesPathsAndReplacesEnvironment) {
  fs::path d = fs::temp_directory_path() / ("envmap_bake_scene_" + std::to_string(::getpid()));
  fs::create_directories(d / "a");
  fs::create_directories(d / "b" / "cube");
  std::ofstream(d / "a" / "m.obj") << "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
  std::ofstream(d / "b" / "m.ao.json") << "{}";
  std::ofstream(d / "a" / "scene.json") << R"({
    "camera": {"position": [0, 0, 1], "target": [0, 0, 0], "fov_y_deg": 40, "resolution": [8, 8]},
    "mesh": {"obj": "m.obj"}, "material": {"base_color": [0.5, 0.5, 0.5]}, "lights": [],
    "environment": {"constant": [1, 1, 1], "intensity": 2}})";
  std::string cmd = std::string(ENVMAP_BIN_DIR) + "/bake scene " + (d / "a" / "scene.json").string() + " --cube " +
                    (d / "b" / "cube").string() + " --ao " + (d / "b" / "m.ao.json").string() + " --out " +
                    (d / "b" / "derived.json").string() + " > /dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  Scene s = load_scene(d / "b" / "derived.json");
  EXPECT_EQ(s.mesh.obj, fs::weakly_canonical(d / "a" / "m.obj"));
  EXPECT_EQ(s.mesh.ao, fs::weakly_canonical(d / "b" / "m.ao.json"));
  EXPECT_EQ(s.environment.kind, EnvironmentKind::kCube);
  EXPECT_EQ(s.environment.path, fs::weakly_canonical(d / "b" / "cube"));
  EXPECT_FLOAT_EQ(s.environment.intensity, 2.0f);  // kept from the base

  // Refuses to overwrite its input, and leaves it untouched.
  std::string again = std::string(ENVMAP_BIN_DIR) + "/bake scene " + (d / "a" / "scene.json").string() + " --out " +
                      (d / "a" / "scene.json").string() + " 2> /dev/null";
  EXPECT_NE(std::system(again.c_str()), 0);
  EXPECT_EQ(load_scene(d / "a" / "scene.json").environment.kind, EnvironmentKind::kConstant);
  fs::remove_all(d);
}

// A base whose environment sits on a distance proxy (bake scene --proxy depth): deriving from it
// elsewhere keeps the distance folder found, as every other path of the base; replacing its cube
// drops the proxy and the orientation with it.
TEST(BakeScene, RebasesTheProxyDistance) {
  fs::path d = fs::temp_directory_path() / ("envmap_bake_scene_proxy_" + std::to_string(::getpid()));
  fs::create_directories(d / "a");
  fs::create_directories(d / "b");
  std::ofstream(d / "a" / "m.obj") << "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
  save_cubemap(d / "a" / "cube", constant_cubemap(glm::vec3(1.0f), 4), false);
  save_cubemap(d / "a" / "dist", constant_cubemap(glm::vec3(0.5f), 4), false);
  std::ofstream(d / "a" / "scene.json") << R"({
    "camera": {"position": [0, 0, 1], "target": [0, 0, 0], "fov_y_deg": 40, "resolution": [8, 8]},
    "mesh": {"obj": "m.obj"}, "material": {"base_color": [0.5, 0.5, 0.5]}, "lights": [],
    "environment": {"cube": "cube", "orientation": [1, 0, 0, 0, 0, -1, 0, 1, 0],
                    "proxy": {"center": [0, 0, 0], "radius": 2, "distance": "dist"}}})";
  ASSERT_NO_THROW(load_scene(d / "a" / "scene.json"));
  std::string cmd = std::string(ENVMAP_BIN_DIR) + "/bake scene " + (d / "a" / "scene.json").string() + " --out " +
                    (d / "b" / "derived.json").string() + " > /dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  Scene s = load_scene(d / "b" / "derived.json");
  EXPECT_EQ(s.environment.proxy_distance, fs::weakly_canonical(d / "a" / "dist"));
  EXPECT_EQ(s.environment.path, fs::weakly_canonical(d / "a" / "cube"));
  // Another cube replaces the map: the proxy and orientation, which placed the old one, go with it.
  save_cubemap(d / "b" / "other", constant_cubemap(glm::vec3(0.25f), 4), false);
  cmd = std::string(ENVMAP_BIN_DIR) + "/bake scene " + (d / "b" / "derived.json").string() + " --cube " + (d / "b" / "other").string() +
        " --out " + (d / "b" / "other.json").string() + " > /dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  const Scene o = load_scene(d / "b" / "other.json");
  EXPECT_EQ(o.environment.path, fs::weakly_canonical(d / "b" / "other"));
  EXPECT_EQ(o.environment.proxy_radius, 0.0f);
  EXPECT_TRUE(o.environment.proxy_distance.empty());
  EXPECT_EQ(o.environment.orientation, glm::mat3(1.0f));
  fs::remove_all(d);
}

}  // namespace
}  // namespace envmap
