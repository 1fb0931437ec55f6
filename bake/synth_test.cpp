// Tests of `bake synth`: the committed default scene, determinism, the ground truth's geometry.
#include <map>
#include <tuple>

#include <gtest/gtest.h>

#include "mesh.h"
#include "scene.h"
#include "synth.h"

namespace fs = std::filesystem;
using namespace envmap;

namespace {

// Every edge shared by exactly two triangles, counting vertices by position (seams duplicate them).
bool closed_by_position(const Mesh& m, std::string* why) {
  std::map<std::tuple<float, float, float>, int> ids;
  std::vector<int> id(m.positions.size());
  for (size_t i = 0; i < m.positions.size(); ++i) {
    auto key = std::make_tuple(m.positions[i].x, m.positions[i].y, m.positions[i].z);
    id[i] = ids.emplace(key, int(ids.size())).first->second;
  }
  std::map<std::pair<int, int>, int> edges;
  for (const auto& t : m.triangles)
    for (int k = 0; k < 3; ++k) {
      int a = id[t[k]], b = id[t[(k + 1) % 3]];
      if (a == b) { *why = "degenerate triangle"; return false; }
      edges[{std::min(a, b), std::max(a, b)}]++;
    }
  for (const auto& [e, n] : edges)
    if (n != 2) { *why = "an edge used by " + std::to_string(n) + " triangles"; return false; }
  return true;
}

}  // namespace

TEST(SynthLiver, CommittedSceneLoadsAndMeshIsClosed) {
  fs::path scene_file = fs::path(ENVMAP_SOURCE_DIR) / "scenes/liver/scene.json";
  Scene s = load_scene(scene_file);
  EXPECT_FALSE(s.material.base_texture.empty());
  Mesh m = load_obj(s.mesh.obj);
  EXPECT_GE(m.triangle_count(), 5000u);
  EXPECT_LE(m.triangle_count(), 20000u);
  EXPECT_EQ(m.uvs.size(), m.positions.size());
  std::string why;
  EXPECT_TRUE(closed_by_position(m, &why)) << why;
}

TEST(SynthLiver, MeshShapeAndDeterminism) {
  Mesh a = make_liver_mesh(3, 12), b = make_liver_mesh(3, 12), c = make_liver_mesh(4, 12);
  ASSERT_EQ(a.positions.size(), b.positions.size());
  EXPECT_TRUE(a.positions == b.positions && a.normals == b.normals && a.uvs == b.uvs);
  EXPECT_FALSE(a.positions == c.positions);
  std::string why;
  EXPECT_TRUE(closed_by_position(a, &why)) << why;
  // About 0.2 m across, centred, wider than thick; outward normals.
  glm::vec3 lo(1e9f), hi(-1e9f);
  for (const auto& p : a.positions) { lo = glm::min(lo, p); hi = glm::max(hi, p); }
  EXPECT_NEAR(hi.x - lo.x, 0.2f, 0.04f);
  EXPECT_LT(hi.y - lo.y, 0.6f * (hi.x - lo.x));
  EXPECT_NEAR(glm::length(lo + hi), 0.0f, 1e-5f);
  int outward = 0;
  for (size_t i = 0; i < a.positions.size(); ++i) outward += glm::dot(a.normals[i], a.positions[i]) > 0;
  EXPECT_GT(outward, int(0.9 * a.positions.size()));
}

TEST(SynthLiver, AlbedoDeterministicAndDarkRed) {
  Image a = make_liver_albedo(5, 24), b = make_liver_albedo(5, 24), c = make_liver_albedo(6, 24);
  EXPECT_EQ(a.pixels, b.pixels);
  EXPECT_NE(a.pixels, c.pixels);
  glm::vec3 mean(0.0f);
  for (int y = 0; y < a.height; ++y)
    for (int x = 0; x < a.width; ++x) mean += a.rgb(x, y);
  mean /= float(a.width * a.height);
  EXPECT_GT(mean.r, 2.0f * mean.g);
  EXPECT_GT(mean.r, 2.0f * mean.b);
  EXPECT_LT(mean.r, 0.5f);
}
