// Regressions for what fuzzing and the hostile-input study found in core (issue 7). Each input
// must be rejected with envmap::Error, promptly: a pipe or a device is never opened.
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "error.h"
#include "image.h"
#include "intrinsics.h"
#include "json_reader.h"
#include "mesh.h"
#include "scene.h"

namespace fs = std::filesystem;

namespace envmap {
namespace {

class Hardening : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("envmap_hardening_test_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
    std::ofstream(dir_ / "mesh.obj") << "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string scene_with_camera(const std::string& position, const std::string& target) const {
    return R"({"camera": {"position": )" + position + R"(, "target": )" + target +
           R"(, "fov_y_deg": 45, "resolution": [8, 8]}, "mesh": {"obj": "mesh.obj"},
             "material": {"base_color": [0.5, 0.5, 0.5]}, "lights": [], "environment": {"constant": [1, 1, 1]}})";
  }
  // Expects `f` to throw envmap::Error whose message contains `part`.
  template <class F>
  static void expect_error(F f, const std::string& part) {
    try {
      f();
      ADD_FAILURE() << "accepted; expected an error containing '" << part << "'";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    }
  }
  fs::path dir_;
};

// scene_fuzz crash-329d69b0: nlohmann throws out_of_range (not parse_error) for 5E55555, which
// escaped as a non-Error exception whose message did not name the file.
TEST_F(Hardening, JsonNumberBeyondDoubleIsAnError) {
  expect_error([] { parse_json_text(R"({"fx": 5E55555})", "cam.json"); }, "cam.json: invalid JSON: a number is out of range");
  expect_error([&] { parse_scene(scene_with_camera("[0, 0, -1e999]", "[0, 0, 0]"), dir_ / "s.json"); }, "out of range");
}

// A double beyond float range became an infinite camera position, accepted as valid.
TEST_F(Hardening, NumberBeyondFloatInAVectorIsAnError) {
  expect_error([&] { parse_scene(scene_with_camera("[1e300, 0, 3]", "[0, 0, 0]"), dir_ / "s.json"); },
               "camera.position: expected an array of 3 numbers within float range");
}

// Finite float endpoints whose distance overflows (glm::length squares it) gave a NaN view direction.
TEST_F(Hardening, CameraWhoseViewDirectionOverflowsIsAnError) {
  expect_error([&] { parse_scene(scene_with_camera("[3e38, 0, 0]", "[-3e38, 0, 0]"), dir_ / "s.json"); }, "camera.target");
  Scene ok = parse_scene(scene_with_camera("[1e15, 0, 0]", "[-1e15, 0, 0]"), dir_ / "s.json");
  EXPECT_FLOAT_EQ(ok.camera.forward().x, -1.0f);
}

// `mtllib` naming /dev/zero made tinyobjloader read forever; materials are not read at all now.
TEST_F(Hardening, ObjMaterialLibraryIsNotRead) {
  std::ofstream(dir_ / "mtl.obj") << "mtllib ../../../../../../../../dev/zero\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl x\nf 1 2 3\n";
  Mesh m = load_obj(dir_ / "mtl.obj");
  EXPECT_EQ(m.triangle_count(), 1u);
}

// Devices and pipes: file_size fails on them, so the old checks let them through to a blocking open
// (a FIFO without writer) or an endless read (/dev/zero).
TEST_F(Hardening, PipesAndDevicesAreRejectedWithoutOpening) {
  const fs::path fifo = dir_ / "pipe";
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  for (const fs::path& p : {fifo, fs::path("/dev/zero")}) {
    SCOPED_TRACE(p.string());
    expect_error([&] { read_image(p); }, "not a regular file");
    expect_error([&] { load_obj(p); }, "not a regular file");
    expect_error([&] { read_json_file(p); }, "not a regular file");
    expect_error([&] { read_intrinsics(p); }, "not a regular file");
    expect_error([&] { load_scene(p); }, "not a regular file");
  }
  std::string text = scene_with_camera("[0, 0, 3]", "[0, 0, 0]");
  text.replace(text.find("mesh.obj"), 8, "pipe");
  expect_error([&] { parse_scene(text, dir_ / "s.json"); }, "mesh.obj: " + fifo.string() + " is not a regular file");
}

}  // namespace
}  // namespace envmap
