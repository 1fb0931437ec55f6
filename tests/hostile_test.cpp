// Hostile inputs across the three programs (issue 7): every case runs a program in ENVMAP_BIN_DIR
// under `timeout`, and expects a non-zero exit (not a signal, not the timeout), exactly one line on
// stderr that names the culprit (file or option) and the cause, and no file left in the output
// folder. A case whose subcommand is not built yet is skipped with a message naming it.
#include <gtest/gtest.h>

#include <sys/stat.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <map>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/videoio.hpp>

#include "cubemap.h"
#include "image.h"
#include "intrinsics.h"
#include "json_reader.h"

namespace fs = std::filesystem;

namespace {

const fs::path kBin = ENVMAP_BIN_DIR;
constexpr int kTimeoutSeconds = 60;

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

void put(const fs::path& p, const std::string& bytes) {
  std::ofstream f(p, std::ios::binary | std::ios::trunc);
  f << bytes;
}

std::string quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

// Whether `program --help` lists `command` (the same test as ./envmap's has()).
bool has_command(const std::string& program, const std::string& command) {
  static std::map<std::string, std::string> help;
  if (!help.count(program)) {
    std::string cmd = "timeout 20 " + quote((kBin / program).string()) + " --help 2>/dev/null";
    std::string out;
    if (FILE* p = popen(cmd.c_str(), "r")) {
      char buf[4096];
      size_t n;
      while ((n = fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
      pclose(p);
    }
    help[program] = out;
  }
  return std::regex_search(help[program], std::regex("(^|\n)  " + command + "( |\n)"));
}

// Files a test gave the program, its output folder, and what the one error line must contain.
struct Case {
  std::string program, command;     // e.g. "rt-reference", "render"; command "" = none (dispatch)
  std::vector<std::string> args;    // after the subcommand
  std::string culprit;              // must appear in the message (file name or option)
  std::string cause;                // regex (case-insensitive) the message must match
};

class Hostile : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("envmap_hostile_" + std::to_string(getpid())) / info->name();
    fs::remove_all(dir_);
    fs::create_directories(in());
    fs::create_directories(out());
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  fs::path in() const { return dir_ / "in"; }
  fs::path out() const { return dir_ / "out"; }

  // Runs the case and checks the contract. Skips when the subcommand is missing.
  void expect_rejected(const Case& c) {
    if (!c.command.empty() && !has_command(c.program, c.command))
      GTEST_SKIP() << c.program << " " << c.command << " is not built yet";
    std::string cmd = "cd " + quote(dir_.string()) + " && timeout -s KILL " + std::to_string(kTimeoutSeconds) + " " +
                      quote((kBin / c.program).string());
    if (!c.command.empty()) cmd += " " + c.command;
    for (const auto& a : c.args) cmd += " " + quote(a);
    const fs::path err = dir_ / "stderr.txt";
    cmd += " </dev/null >" + quote((dir_ / "stdout.txt").string()) + " 2>" + quote(err.string());
    int status = std::system(cmd.c_str());
    ASSERT_TRUE(WIFEXITED(status)) << cmd;
    int rc = WEXITSTATUS(status);
    std::string message = slurp(err);
    SCOPED_TRACE(cmd + "\nstderr: " + message);
    EXPECT_NE(rc, 0) << "accepted a hostile input";
    EXPECT_NE(rc, 137) << "hung: killed after " << kTimeoutSeconds << " s";
    EXPECT_LT(rc, 128) << "died of a signal (crash or sanitizer)";
    ASSERT_FALSE(message.empty()) << "no error message";
    EXPECT_EQ(message.back(), '\n');
    EXPECT_EQ(std::count(message.begin(), message.end(), '\n'), 1) << "the error must be ONE line";
    EXPECT_NE(message.find(c.culprit), std::string::npos) << "the message does not name " << c.culprit;
    EXPECT_TRUE(std::regex_search(message, std::regex(c.cause, std::regex::icase)))
        << "the message does not give the cause /" << c.cause << "/";
    std::vector<std::string> left;
    for (const auto& e : fs::recursive_directory_iterator(out()))
      if (!e.is_directory()) left.push_back(e.path().string());
    EXPECT_TRUE(left.empty()) << "partial output left behind: " << (left.empty() ? "" : left[0]);
  }

  // --- input makers ---------------------------------------------------------------------------

  fs::path image(const std::string& name, int w = 16, int h = 16, int c = 3, float v = 0.5f) {
    envmap::Image img(w, h, c, v);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) img.at(x, y, 0) = float((x * 7 + y * 3) % 16) / 15.0f;  // some texture
    fs::path p = in() / name;
    envmap::write_image(p, img);
    return p;
  }
  fs::path truncated(const std::string& name, int w = 64, int h = 64) {
    fs::path p = image(name, w, h);
    std::string bytes = slurp(p);
    put(p, bytes.substr(0, bytes.size() / 2));
    return p;
  }
  fs::path file(const std::string& name, const std::string& bytes) {
    fs::path p = in() / name;
    put(p, bytes);
    return p;
  }
  // A PNG whose header declares 20000 x 20000 pixels (valid signature, IHDR CRC, tiny IDAT).
  fs::path huge_png(const std::string& name) {
    auto be32 = [](uint32_t v) {
      return std::string{char(v >> 24), char(v >> 16), char(v >> 8), char(v)};
    };
    auto crc = [](const std::string& s) {
      uint32_t c = 0xffffffffu;
      for (unsigned char b : s) {
        c ^= b;
        for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1u)));
      }
      return c ^ 0xffffffffu;
    };
    auto chunk = [&](const std::string& type, const std::string& data) {
      return be32(uint32_t(data.size())) + type + data + be32(crc(type + data));
    };
    std::string ihdr = be32(20000) + be32(20000) + std::string{8, 2, 0, 0, 0};
    std::string idat("\x78\x9c\x63\x00\x00\x00\x01\x00\x01", 9);
    return file(name, std::string("\x89PNG\r\n\x1a\n", 8) + chunk("IHDR", ihdr) + chunk("IDAT", idat) + chunk("IEND", ""));
  }
  fs::path cube(const std::string& name, int size = 8, int odd_face = -1) {
    fs::path d = in() / name;
    fs::create_directories(d);
    for (int f = 0; f < 6; ++f) {
      int n = f == odd_face ? size * 2 : size;
      envmap::write_image(d / (std::string(envmap::kFaceNames[f]) + ".exr"), envmap::Image(n, n, 3, 0.5f));
    }
    return d;
  }
  fs::path obj(const std::string& name, const std::string& text) { return file(name, text); }
  fs::path good_obj() { return obj("mesh.obj", "v -1 -1 0\nv 1 -1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0.5 1\nf 1/1 2/2 3/3\n"); }
  // A camera for 64 x 64 frames.
  fs::path camera_file(const std::string& name, double fx, double cx = 32) {
    envmap::Intrinsics k;
    k.width = 64;
    k.height = 64;
    k.fx = fx;
    k.fy = 60;
    k.cx = cx;
    k.cy = 32;
    fs::path p = in() / name;
    envmap::write_json_file(p, k.to_json());
    return p;
  }
  // bake mosaic of two frames a.png, b.png of size n x n.
  Case mosaic(const fs::path& cam, const std::string& method, int n, const std::string& culprit, const std::string& cause) {
    fs::path a = image("a.png", n, n), b = image("b.png", n, n);
    return {"bake", "mosaic", {"--camera", cam.string(), "--method", method, "--out", (out() / "m").string(), a.string(), b.string()}, culprit, cause};
  }
  fs::path video_without_frames(const std::string& name) {
    fs::path p = in() / name;
    cv::VideoWriter w(p.string(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10, cv::Size(64, 64));
    w.release();
    if (!fs::exists(p)) put(p, "");  // the writer may leave nothing: a zero-byte "video" then
    return p;
  }

  // A valid scene in in(), with `patch` applied: {"mesh": {"obj": "x"}} replaces keys; a key
  // with value null is removed.
  fs::path scene(const std::string& patch = "{}", const std::string& name = "scene.json") {
    good_obj();
    image("albedo.png");
    nlohmann::json s = {
        {"camera", {{"position", {0, 0, 3}}, {"target", {0, 0, 0}}, {"up", {0, 1, 0}}, {"fov_y_deg", 50}, {"resolution", {16, 16}}}},
        {"mesh", {{"obj", "mesh.obj"}}},
        {"material", {{"base_texture", "albedo.png"}}},
        {"lights", {{{"type", "scope"}, {"intensity", {0.1, 0.1, 0.1}}}}},
        {"environment", {{"constant", {1, 1, 1}}}}};
    s.merge_patch(nlohmann::json::parse(patch));
    fs::path p = in() / name;
    put(p, s.dump());
    return p;
  }

  fs::path dir_;
};

// ---- scene inputs, for both renderers -------------------------------------------------------

struct Renderer {
  std::string program;
  std::vector<std::string> extra;  // options besides --out
};

const Renderer kRenderers[] = {{"rt-reference", {"--spp", "1", "--threads", "1"}}, {"realtime", {"--mode", "local"}}};

class HostileScene : public Hostile, public ::testing::WithParamInterface<int> {
 protected:
  void expect_render_rejected(const fs::path& scene_file, const std::string& culprit, const std::string& cause,
                              std::vector<std::string> more = {}, std::string out_file = "") {
    const Renderer& r = kRenderers[GetParam()];
    std::vector<std::string> args = {scene_file.string(), "--out", out_file.empty() ? (out() / "img.exr").string() : out_file};
    args.insert(args.end(), r.extra.begin(), r.extra.end());
    args.insert(args.end(), more.begin(), more.end());
    expect_rejected({r.program, "render", args, culprit, cause});
  }
};

INSTANTIATE_TEST_SUITE_P(Renderers, HostileScene, ::testing::Values(0, 1),
                         [](const auto& info) { return std::string(info.param == 0 ? "rt_reference" : "realtime"); });

TEST_P(HostileScene, ZeroByteScene) { expect_render_rejected(file("scene.json", ""), "scene.json", "empty|0 bytes"); }

TEST_P(HostileScene, SceneIsADirectory) {
  fs::create_directories(in() / "scene.json");
  expect_render_rejected(in() / "scene.json", "scene.json", "director|folder");
}

TEST_P(HostileScene, MissingScene) { expect_render_rejected(in() / "nothing.json", "nothing.json", "no such|not found|does not exist"); }

TEST_P(HostileScene, TruncatedJson) {
  std::string text = slurp(scene());
  expect_render_rejected(file("scene.json", text.substr(0, text.size() / 2)), "scene.json", "invalid JSON");
}

TEST_P(HostileScene, WrongType) {
  expect_render_rejected(scene(R"({"camera": {"fov_y_deg": "wide"}})"), "fov_y_deg", "expected a number");
}

TEST_P(HostileScene, LightsNotAnArray) {
  expect_render_rejected(scene(R"({"lights": {"type": "scope"}})"), "lights", "expected an array");
}

TEST_P(HostileScene, NumberBeyondDouble) {  // fuzz finding: nlohmann threw out_of_range, not a parse error
  std::string text = slurp(scene());
  text.replace(text.find("50"), 2, "5e999");
  expect_render_rejected(file("scene.json", text), "scene.json", "out of range");
}

TEST_P(HostileScene, NumberBeyondFloat) {
  expect_render_rejected(scene(R"({"camera": {"position": [1e300, 0, 3]}})"), "camera.position", "number");
}

TEST_P(HostileScene, PathIsTheSceneItself) {
  expect_render_rejected(scene(R"({"mesh": {"obj": "scene.json"}})"), "mesh.obj", "itself");
}

TEST_P(HostileScene, SymlinkCycle) {
  fs::create_symlink("loop_b.obj", in() / "loop_a.obj");
  fs::create_symlink("loop_a.obj", in() / "loop_b.obj");
  expect_render_rejected(scene(R"({"mesh": {"obj": "loop_a.obj"}})"), "loop_a.obj", "cycle|loop|symbolic");
}

TEST_P(HostileScene, DirectoryWhereAMeshIsExpected) {
  fs::create_directories(in() / "folder.obj");
  expect_render_rejected(scene(R"({"mesh": {"obj": "folder.obj"}})"), "folder.obj", "folder|director");
}

TEST_P(HostileScene, DeviceWhereAMeshIsExpected) {
  expect_render_rejected(scene(R"({"mesh": {"obj": "/dev/zero"}})"), "/dev/zero", "regular file|device");
}

TEST_P(HostileScene, FifoAsScene) {
  ASSERT_EQ(mkfifo((in() / "pipe.json").c_str(), 0600), 0);
  expect_render_rejected(in() / "pipe.json", "pipe.json", "regular file|device|pipe");
}

TEST_P(HostileScene, ObjWithNaNVertex) {
  obj("nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n");
  expect_render_rejected(scene(R"({"mesh": {"obj": "nan.obj"}})"), "nan.obj", "NaN|infinite|finite|number");
}

TEST_P(HostileScene, ObjIndexOutOfRange) {
  obj("range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n");
  expect_render_rejected(scene(R"({"mesh": {"obj": "range.obj"}})"), "range.obj", "vertex|index|range");
}

TEST_P(HostileScene, EmptyMesh) {
  obj("empty.obj", "# vertices but no faces\nv 0 0 0\nv 1 0 0\n");
  expect_render_rejected(scene(R"({"mesh": {"obj": "empty.obj"}})"), "empty.obj", "no triangles|empty");
}

TEST_P(HostileScene, ZeroByteObj) {
  obj("zero.obj", "");
  expect_render_rejected(scene(R"({"mesh": {"obj": "zero.obj"}})"), "zero.obj", "empty|0 bytes");
}

// tinyobjloader read `mtllib` files, and ../../dev/zero forever. Materials come from the scene, so
// the OBJ is fine: the render must succeed, promptly.
TEST_P(HostileScene, ObjMaterialLibraryIsADevice) {
  const Renderer& r = kRenderers[GetParam()];
  if (!has_command(r.program, "render")) GTEST_SKIP() << r.program << " render is not built yet";
  obj("mtl.obj", "mtllib ../../../../../../../../../dev/zero\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1\n");
  std::string cmd = "timeout -s KILL 60 " + quote((kBin / r.program).string()) + " render " +
                    quote(scene(R"({"mesh": {"obj": "mtl.obj"}})").string()) + " --out " + quote((out() / "img.exr").string());
  for (const auto& a : r.extra) cmd += " " + quote(a);
  int status = std::system((cmd + " >/dev/null 2>&1").c_str());
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << cmd;
  EXPECT_TRUE(fs::exists(out() / "img.exr"));
}

TEST_P(HostileScene, TruncatedPngTexture) {
  truncated("half.png");
  expect_render_rejected(scene(R"({"material": {"base_texture": "half.png"}})"), "half.png", "truncat|corrupt|cannot open");
}

TEST_P(HostileScene, TextFileNamedPng) {
  file("notes.png", "this is not an image\n");
  expect_render_rejected(scene(R"({"material": {"base_texture": "notes.png"}})"), "notes.png", "cannot open|not a|corrupt|invalid");
}

TEST_P(HostileScene, HugePngHeader) {
  huge_png("huge.png");
  expect_render_rejected(scene(R"({"material": {"base_texture": "huge.png"}})"), "huge.png", "20000|larger|too large");
}

TEST_P(HostileScene, TruncatedExrEnvironment) {
  truncated("env.exr", 64, 32);
  expect_render_rejected(scene(R"({"environment": {"constant": null, "equirect": "env.exr"}})"), "env.exr", "truncat|corrupt|cannot open");
}

TEST_P(HostileScene, TruncatedJpegEnvironment) {
  truncated("env.jpg", 64, 32);
  expect_render_rejected(scene(R"({"environment": {"constant": null, "equirect": "env.jpg"}})"), "env.jpg", "truncat|corrupt|cannot open|premature");
}

TEST_P(HostileScene, CubeFolderMissingAFace) {
  fs::path c = cube("cube");
  fs::remove(c / "nz.exr");
  expect_render_rejected(scene(R"({"environment": {"constant": null, "cube": "cube"}})"), "nz", "missing|no such|not found");
}

TEST_P(HostileScene, CubeFacesOfDifferentSizes) {
  cube("cube", 8, 3);
  expect_render_rejected(scene(R"({"environment": {"constant": null, "cube": "cube"}})"), "ny", "size|square|mismatch|differ");
}

TEST_P(HostileScene, NaNInEnvironmentImage) {
  envmap::Image env(16, 8, 3, 1.0f);
  env.at(3, 3, 1) = std::nanf("");
  envmap::write_image(in() / "nan.exr", env);
  expect_render_rejected(scene(R"({"environment": {"constant": null, "equirect": "nan.exr"}})"), "nan.exr", "NaN|infinite");
}

TEST_P(HostileScene, OutputUnderARegularFile) {  // fails as root too: ENOTDIR
  file("plain.txt", "x");
  expect_render_rejected(scene(), "plain.txt", "not a directory|does not exist|folder|writ",
                         {}, (in() / "plain.txt" / "img.exr").string());
}

TEST_P(HostileScene, OutputInProc) {  // root cannot create files in /proc either
  expect_render_rejected(scene(), "/proc", "writ|permission|denied|not permitted|cannot", {}, "/proc/envmap_hostile.exr");
}

TEST_P(HostileScene, OutputWithUnknownExtension) {
  expect_render_rejected(scene(), "img.txt", "extension|exr|format", {}, (out() / "img.txt").string());
}

TEST_P(HostileScene, OutputOverwritesItsInput) {
  image("env.exr", 16, 8);
  fs::path s = scene(R"({"environment": {"constant": null, "equirect": "env.exr"}})");
  expect_render_rejected(s, "env.exr", "input|overwrite", {}, (in() / "env.exr").string());
}

TEST_P(HostileScene, UnknownOption) { expect_render_rejected(scene(), "--bogus", "unknown option", {"--bogus", "1"}); }

TEST_P(HostileScene, MissingOutOption) {
  const Renderer& r = kRenderers[GetParam()];
  std::vector<std::string> args = {scene().string()};
  args.insert(args.end(), r.extra.begin(), r.extra.end());
  expect_rejected({r.program, "render", args, "--out", "missing|required"});
}

TEST_F(Hostile, ReferenceWithZeroSamples) {
  expect_rejected({"rt-reference", "render", {scene().string(), "--out", (out() / "img.exr").string(), "--spp", "0"}, "--spp", "expected an integer|spp"});
}

TEST_F(Hostile, ReferenceWithNonNumericSeed) {
  expect_rejected({"rt-reference", "render", {scene().string(), "--out", (out() / "img.exr").string(), "--spp", "1", "--seed", "abc"}, "--seed", "integer"});
}

TEST_F(Hostile, RealtimeWithUnknownMode) {
  expect_rejected({"realtime", "render", {scene().string(), "--mode", "raytraced", "--out", (out() / "img.exr").string()}, "--mode", "local|seed|ibl|mode"});
}

TEST_F(Hostile, CompareImagesOfDifferentSizes) {
  fs::path a = image("a.exr", 16, 16), b = image("b.exr", 16, 8);
  expect_rejected({"rt-reference", "compare", {a.string(), b.string(), "--map", (out() / "map.png").string()}, "b.exr", "size|resolution|differ|match"});
}

TEST_F(Hostile, CompareTruncatedImage) {
  fs::path a = image("a.exr", 64, 64), b = truncated("b.exr");
  expect_rejected({"rt-reference", "compare", {a.string(), b.string(), "--map", (out() / "map.png").string()}, "b.exr", "truncat|corrupt|cannot open"});
}

// ---- program dispatch ---------------------------------------------------------------------------

TEST_F(Hostile, UnknownSubcommandInEveryProgram) {
  for (const char* p : {"bake", "rt-reference", "realtime"}) expect_rejected({p, "", {"frobnicate"}, "frobnicate", "unknown command"});
}

// ---- bake inputs ------------------------------------------------------------------------------

TEST_F(Hostile, CameraWithNonPositiveFocalLength) {
  expect_rejected(mosaic(camera_file("camera.json", 0.0), "seed", 64, "camera.json", "fx"));
}

TEST_F(Hostile, CameraWithNegativeFocalLength) {
  fs::path cam = camera_file("camera.json", -300.0);
  fs::path a = image("a.png", 64, 64);
  expect_rejected({"bake", "cubemap", {a.string(), "--camera", cam.string(), "--mapping", "sphere", "--out", (out() / "c").string()}, "camera.json", "fx"});
}

TEST_F(Hostile, CameraPrincipalPointOutsideTheImage) {
  expect_rejected(mosaic(camera_file("camera.json", 60.0, 500.0), "global", 64, "camera.json", "cx"));
}

TEST_F(Hostile, CameraFileIsNotJson) {
  expect_rejected(mosaic(file("camera.json", "fx = 500\n"), "seed", 64, "camera.json", "JSON"));
}

TEST_F(Hostile, VideoWithZeroFrames) {
  fs::path v = video_without_frames("empty.avi");
  expect_rejected({"bake", "frames", {v.string(), "--out", (out() / "f").string()}, "empty.avi", "frame|empty|0 bytes|cannot open"});
}

TEST_F(Hostile, FramesFromAnEmptyFolder) {
  fs::create_directories(in() / "nothing");
  expect_rejected({"bake", "frames", {(in() / "nothing").string(), "--out", (out() / "f").string()}, "nothing", "no image|empty|no frames"});
}

TEST_F(Hostile, FramesFromATruncatedJpeg) {
  fs::create_directories(in() / "shots");
  fs::path j = truncated("shot.jpg");
  fs::rename(j, in() / "shots" / "shot.jpg");
  expect_rejected({"bake", "frames", {(in() / "shots").string(), "--out", (out() / "f").string()}, "shot", "truncat|corrupt|cannot open|premature|no usable|rejected"});
}

TEST_F(Hostile, MosaicOfOneByOneFrames) {
  expect_rejected(mosaic(camera_file("camera.json", 60.0), "seed", 1, "a.png", "small|size|1x1|match"));
}

TEST_F(Hostile, MosaicWithUnknownMethod) {
  expect_rejected(mosaic(camera_file("camera.json", 60.0), "magic", 64, "--method", "seed|global"));
}

TEST_F(Hostile, CubemapOfAOneByOneMosaic) {
  fs::path a = image("tiny.png", 1, 1);
  expect_rejected({"bake", "cubemap", {a.string(), "--out", (out() / "c").string()}, "tiny.png", "small|size|1x1"});
}

TEST_F(Hostile, CubemapOfAHugeHeader) {
  fs::path a = huge_png("huge.png");
  expect_rejected({"bake", "cubemap", {a.string(), "--out", (out() / "c").string()}, "huge.png", "20000|larger|too large"});
}

TEST_F(Hostile, CubemapOfATruncatedPng) {
  fs::path a = truncated("half.png");
  expect_rejected({"bake", "cubemap", {a.string(), "--out", (out() / "c").string()}, "half.png", "truncat|corrupt|cannot open"});
}

TEST_F(Hostile, CubemapOfAZeroByteFile) {
  fs::path a = file("zero.png", "");
  expect_rejected({"bake", "cubemap", {a.string(), "--out", (out() / "c").string()}, "zero.png", "empty|0 bytes"});
}

TEST_F(Hostile, CubemapOutputUnderARegularFile) {
  fs::path a = image("m.png", 64, 32);
  file("plain.txt", "x");
  expect_rejected({"bake", "cubemap", {a.string(), "--mapping", "seed-crop", "--out", (in() / "plain.txt" / "c").string()}, "plain.txt", "not a directory|folder|exist|writ"});
}

TEST_F(Hostile, CalibrateWithoutAnyChessboard) {
  fs::path a = image("a.png", 64, 64), b = image("b.png", 64, 64), c = image("c.png", 64, 64);
  expect_rejected({"bake", "calibrate", {"--board", "9x6", "--square", "10", "--out", (out() / "camera.json").string(), a.string(), b.string(), c.string()}, in().string(), "chessboard|corners|board|not found"});
}

TEST_F(Hostile, CalibrateWithABadBoardSize) {
  fs::path a = image("a.png", 64, 64);
  expect_rejected({"bake", "calibrate", {"--board", "0x6", "--square", "10", "--out", (out() / "camera.json").string(), a.string()}, "--board", "board|x"});
}

TEST_F(Hostile, CalibrateTextFileNamedPng) {
  fs::path a = file("a.png", "hello\n");
  expect_rejected({"bake", "calibrate", {"--board", "9x6", "--square", "10", "--out", (out() / "camera.json").string(), a.string()}, "a.png", "cannot open|not a|corrupt|invalid"});
}

TEST_F(Hostile, IblOfACubeWithNaN) {
  fs::path c = cube("cube");
  envmap::Image face(8, 8, 3, 0.5f);
  face.at(1, 1, 0) = std::numeric_limits<float>::infinity();
  envmap::write_image(c / "px.exr", face);
  expect_rejected({"bake", "ibl", {c.string(), "--out", (out() / "ibl").string()}, "px.exr", "NaN|infinite"});
}

TEST_F(Hostile, IblWithZeroSamples) {
  fs::path c = cube("cube");
  good_obj();
  expect_rejected({"bake", "ibl", {c.string(), "--mesh", (in() / "mesh.obj").string(), "--samples", "0", "--out", (out() / "ibl").string()}, "--samples", "integer|samples"});
}

TEST_F(Hostile, IblOfAFolderWithoutFaces) {
  fs::create_directories(in() / "cube");
  expect_rejected({"bake", "ibl", {(in() / "cube").string(), "--out", (out() / "ibl").string()}, "px", "missing|no such|not found"});
}

TEST_F(Hostile, SynthWithUnknownOption) {
  expect_rejected({"bake", "synth", {"--out", (out() / "s").string(), "--bogus", "3"}, "--bogus", "unknown option"});
}

}  // namespace
