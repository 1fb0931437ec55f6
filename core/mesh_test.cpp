#include "mesh.h"

#include <filesystem>
#include <fstream>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>

#include "error.h"
#include "raytrace.h"

namespace fs = std::filesystem;

namespace envmap {
namespace {

fs::path write_temp(const std::string& name, const std::string& text) {
  fs::path d = fs::temp_directory_path() / ("envmap_mesh_test_" + std::to_string(::getpid()));
  fs::create_directories(d);
  std::ofstream(d / name) << text;
  return d / name;
}

const char* kQuad =
    "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
    "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
    "f 1/1 2/2 3/3 4/4\n";

TEST(Mesh, LoadsTriangulatesAndComputesMissingNormals) {
  Mesh m = load_obj(write_temp("quad.obj", kQuad));
  EXPECT_EQ(m.triangle_count(), 2u);
  EXPECT_EQ(m.vertex_count(), 4u);
  ASSERT_EQ(m.uvs.size(), 4u);
  for (const auto& n : m.normals) EXPECT_NEAR(glm::dot(n, glm::vec3(0, 0, 1)), 1.0f, 1e-6f);
}

TEST(Mesh, ZeroLengthNormalsAreRecomputed) {
  Mesh m = load_obj(write_temp("zero_n.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 0\nf 1//1 2//1 3//1\n"));
  for (const auto& n : m.normals) EXPECT_NEAR(n.z, 1.0f, 1e-6f);
}

TEST(Mesh, RejectsBadFiles) {
  EXPECT_THROW(load_obj(write_temp("nan.obj", "v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")), Error);
  EXPECT_THROW(load_obj(write_temp("range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")), Error);
  EXPECT_THROW(load_obj(write_temp("empty_mesh.obj", "v 0 0 0\nv 1 0 0\n")), Error);
  EXPECT_THROW(load_obj(write_temp("zero.obj", "")), Error);
  EXPECT_THROW(load_obj(fs::temp_directory_path() / "no_such_mesh.obj"), Error);
}

TEST(Mesh, WriteObjRoundTrips) {
  Mesh m = load_obj(write_temp("quad2.obj", kQuad));
  fs::path out = write_temp("out.obj", "");
  write_obj(out, m);
  Mesh back = load_obj(out);
  ASSERT_EQ(back.vertex_count(), m.vertex_count());
  ASSERT_EQ(back.triangle_count(), m.triangle_count());
  for (size_t i = 0; i < m.vertex_count(); ++i) {
    EXPECT_NEAR(glm::length(back.positions[i] - m.positions[i]), 0.0f, 1e-6f);
    EXPECT_NEAR(glm::length(back.uvs[i] - m.uvs[i]), 0.0f, 1e-6f);
  }
}

TEST(RayTracer, HitsAndMissesTheQuad) {
  Mesh m = load_obj(write_temp("quad3.obj", kQuad));
  RayTracer rt(m);
  Hit hit;
  ASSERT_TRUE(rt.intersect({0.25f, 0.5f, 1.0f}, {0, 0, -1}, 0.0f, 10.0f, hit));
  EXPECT_NEAR(hit.t, 1.0f, 1e-6f);
  EXPECT_FALSE(rt.intersect({2.0f, 0.5f, 1.0f}, {0, 0, -1}, 0.0f, 10.0f, hit));
  EXPECT_TRUE(rt.occluded({0.5f, 0.5f, 1.0f}, {0, 0, -1}, 0.0f, 10.0f));
  EXPECT_FALSE(rt.occluded({0.5f, 0.5f, 1.0f}, {0, 0, -1}, 0.0f, 0.5f));
}

}  // namespace
}  // namespace envmap
