// Regressions for what fuzzing and the hostile-input study found in core (issue 7). Each input
// must be rejected with envmap::Error, promptly: a pipe or a device is never opened.
#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>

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

// An EXR header with 9000 channels of 256 x 256 pixels: within the pixel limit, but 2.4 GB of
// floats; the reader must refuse before allocating.
TEST_F(Hardening, ExrHeaderWithThousandsOfChannelsIsRefused) {
  std::string h("\x76\x2f\x31\x01\x02\x00\x00\x00", 8);  // magic, version 2, scanline
  auto i32 = [](int v) { return std::string{char(v), char(v >> 8), char(v >> 16), char(v >> 24)}; };
  auto attr = [&](const std::string& name, const std::string& type, const std::string& value) {
    h += name + '\0' + type + '\0' + i32(int(value.size())) + value;
  };
  std::string channels;
  char cname[8];
  for (int c = 0; c < 9000; ++c) {
    std::snprintf(cname, sizeof cname, "c%04d", c);
    channels += std::string(cname) + '\0' + i32(2) + std::string(4, '\0') + i32(1) + i32(1);  // FLOAT
  }
  channels += '\0';
  std::string box = i32(0) + i32(0) + i32(255) + i32(255);
  attr("channels", "chlist", channels);
  attr("compression", "compression", std::string(1, '\0'));
  attr("dataWindow", "box2i", box);
  attr("displayWindow", "box2i", box);
  attr("lineOrder", "lineOrder", std::string(1, '\0'));
  attr("pixelAspectRatio", "float", std::string("\x00\x00\x80\x3f", 4));
  attr("screenWindowCenter", "v2f", std::string(8, '\0'));
  attr("screenWindowWidth", "float", std::string("\x00\x00\x80\x3f", 4));
  h += '\0';
  h += std::string(256 * 8, '\0');  // an offset table of zeros: no pixel data follows
  std::ofstream(dir_ / "wide.exr", std::ios::binary) << h;
  expect_error([&] { read_image(dir_ / "wide.exr"); }, "9000 channels");
}

// image_fuzz timeout-25ae65c1 (and -6371c453, -8dc9df2e): a malformed channel list made OpenEXR's
// C++ reader misparse the rest of the header and allocate (and clear) 3.5 GB for a 437-byte file.
TEST_F(Hardening, ExrHeaderThatAsksForGigabytesIsRefused) {
  const std::string hex =
      "762f3101020000006361704461746500737472696e670013000000323032363a31323a31332031303a32383a35346368"
      "616e6e656c730063686c69737400490000004100010000000000000001004d4d4d4d0000420001000000000000000100"
      "000001000000470001000000000000000100000001696e654f72646572006c696e654f7264657200000000000000000f"
      "656c4173706563745261ffffff61666c6f617400040000000000803f73637265656e0100007457696e646f7743656e74"
      "657200763201000074660008000000000000000000000073637265656e57696e646f77576964ffffffffffffffffffff"
      "ffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffff"
      "ffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffffff"
      "ffffffffffffffff746800666c6f617400040000000000803f007901000000000000000000003b000000785e6368b8aa"
      "7df5dad5ab0d0dda60568316840524c12c1013c44af6d8da5edae9b6b3a1a21dcc6aa86e01b31a6a9ac0ac869dcd6016"
      "00255326b2";
  std::string bytes;
  for (size_t i = 0; i + 1 < hex.size(); i += 2) bytes += char(std::stoi(hex.substr(i, 2), nullptr, 16));
  std::ofstream(dir_ / "claims.exr", std::ios::binary) << bytes;
  expect_error([&] { read_image(dir_ / "claims.exr"); }, "claims.exr: corrupt EXR header");
}

// Truncated files: libpng printed its own stderr line before the error; libjpeg only warned
// ("Premature end of JPEG file") and OIIO returned a grey-filled image as a success.
TEST_F(Hardening, TruncatedPngAndJpegAreErrors) {
  Image img(64, 32, 3);
  for (size_t i = 0; i < img.pixels.size(); ++i) img.pixels[i] = float((i * 7919) % 101) / 100.0f;
  for (const char* name : {"t.png", "t.jpg"}) {
    write_image(dir_ / name, img);
    std::ifstream f(dir_ / name, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    f.close();
    std::ofstream(dir_ / name, std::ios::binary | std::ios::trunc) << bytes.substr(0, bytes.size() / 2);
  }
  expect_error([&] { read_image(dir_ / "t.png"); }, "truncated PNG");
  expect_error([&] { read_image(dir_ / "t.jpg"); }, "t.jpg: corrupt or truncated image");
}

// As root, access(W_OK) is true even for /proc; the writability check must really create a file.
TEST_F(Hardening, UnwritableOutputFolderIsCaughtUpFront) {
  expect_error([] { require_writable_parent("/proc/envmap_out.exr"); }, "is not writable");
  std::ofstream(dir_ / "plain") << "x";
  expect_error([&] { require_writable_parent(dir_ / "plain" / "out.exr"); }, "does not exist");
  require_writable_parent(dir_ / "fine.exr");
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_), fs::directory_iterator()), 2) << "the probe file was left behind";
}

}  // namespace
}  // namespace envmap
