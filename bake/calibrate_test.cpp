#include "calibrate.h"

#include <cstdlib>
#include <fstream>
#include <random>
#include <sstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "bake_test_util.h"
#include "error.h"
#include "frames.h"
#include "intrinsics.h"
#include "json_reader.h"

using namespace envmap;
using namespace bake_test;
namespace fs = std::filesystem;

namespace {

// A fronto-parallel board of (cols+1) x (rows+1) squares on white: enough for the detector. The
// bad-input cases fail before any calibration, so no pose variety is needed.
cv::Mat3b board_photo(cv::Size inner, int square, cv::Size image, cv::Point offset) {
  cv::Mat3b img(image, cv::Vec3b(235, 235, 235));
  for (int r = 0; r <= inner.height; ++r)
    for (int c = 0; c <= inner.width; ++c)
      if ((r + c) % 2 == 0)
        cv::rectangle(img, cv::Rect(offset.x + c * square, offset.y + r * square, square, square), cv::Scalar(20, 20, 20), cv::FILLED);
  cv::GaussianBlur(img, img, cv::Size(3, 3), 0.8);
  return img;
}

}  // namespace

TEST(Calibrate, ParseBoard) {
  EXPECT_EQ(parse_board("9x6"), cv::Size(9, 6));
  EXPECT_EQ(parse_board("7X6"), cv::Size(7, 6));
  EXPECT_THROW(parse_board("9"), Error);
  EXPECT_THROW(parse_board("9x6x2"), Error);
  EXPECT_THROW(parse_board("1x6"), Error);
  EXPECT_THROW(parse_board("axb"), Error);
}

TEST(Calibrate, OutlierRuleFlagsOnlyTheViewFarAboveTheRest) {
  // One blown view among tight ones.
  auto out = outlier_views({0.30, 0.35, 0.40, 0.32, 0.38, 2.0});
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0], 5u);
  // A widely spread but continuous set: 1.1 < 3 x median 0.7, nothing is an outlier.
  EXPECT_TRUE(outlier_views({0.3, 0.5, 0.7, 0.9, 1.1}).empty());
  // Two bad views among five, the worst first.
  out = outlier_views({0.1, 0.1, 0.12, 5.0, 6.0});
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0], 4u);
  EXPECT_EQ(out[1], 3u);
  // Half the set bad: no robust majority, nothing can be called an outlier.
  EXPECT_TRUE(outlier_views({0.1, 0.1, 5.0, 6.0}).empty());
  // Three views: all are needed.
  EXPECT_TRUE(outlier_views({0.1, 0.1, 9.0}).empty());
}

TEST(Calibrate, FindsDrawnBoard) {
  cv::Mat3b img = board_photo({9, 6}, 24, {320, 240}, {30, 30});
  cv::Mat1b g;
  cv::cvtColor(img, g, cv::COLOR_BGR2GRAY);
  auto c = find_board(g, {9, 6});
  ASSERT_EQ(c.size(), 54u);
  // Corners lie on the square grid (inner corner (i, j) at offset + (i + 1, j + 1) * square).
  std::vector<cv::Point2f> expect;
  for (int j = 0; j < 6; ++j)
    for (int i = 0; i < 9; ++i) expect.emplace_back(30 + (i + 1) * 24.f, 30 + (j + 1) * 24.f);
  double worst = 0;
  for (const auto& p : c) {
    double best = 1e9;
    for (const auto& e : expect) best = std::min(best, double(cv::norm(p - e)));
    worst = std::max(worst, best);
  }
  EXPECT_LT(worst, 1.0);  // pixel-edge convention: corners sit at x - 0.5 in OpenCV's centres
  EXPECT_TRUE(find_board(g, {12, 11}).empty());
}

TEST(Calibrate, MirocamEndoscopeSet) {
  fs::path dir = fs::path(ENVMAP_SHARED_DIR) / "data/chessboard/mirocam";
  if (!fs::exists(dir)) GTEST_SKIP() << "shared data absent: " << dir;
  fs::path scratch = fresh_dir("calib_mirocam");
  fs::path cam = scratch / "camera.json", sum = scratch / "summary.json";
  auto r = run_bake("calibrate --board 7x6 --square 2 --out '" + cam.string() + "' --json '" + sum.string() + "' '" + dir.string() + "'", scratch);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("RMS"), std::string::npos);
  Intrinsics k = read_intrinsics(cam);
  std::cout << "mirocam: fx " << k.fx << " fy " << k.fy << " cx " << k.cx << " cy " << k.cy << " k1 " << k.distortion[0]
            << " k2 " << k.distortion[1] << " rms " << k.rms_px << "\n";
  EXPECT_EQ(k.width, 320);
  EXPECT_EQ(k.height, 320);
  EXPECT_GE(k.fx, 150);
  EXPECT_LE(k.fx, 172);
  EXPECT_GE(k.fy, 150);
  EXPECT_LE(k.fy, 172);
  EXPECT_NEAR(k.cx, 0.5 * k.width, 6);
  EXPECT_NEAR(k.cy, 0.5 * k.height, 6);
  EXPECT_GT(k.rms_px, 0);
  EXPECT_LT(k.rms_px, 2);  // a robustness set, not a sub-pixel one
  EXPECT_LT(k.distortion[0], 0);  // barrel
  auto j = read_json_file(cam);
  // Every photo is accounted for: found (with an error) or named as not found.
  EXPECT_EQ(j["per_view_error_px"].size() + j["not_found"].size(), 10u);
  EXPECT_GE(j["per_view_error_px"].size(), 8u);
  EXPECT_EQ(j["board"], nlohmann::json({7, 6}));
  auto s = read_json_file(sum);
  EXPECT_GE(s["views_used"].get<int>(), 3);
  fs::remove_all(scratch);
}

// The synthetic laparoscope from `bake synth --chessboard` (9x6, 10 mm) with its true camera.json.
TEST(Calibrate, SyntheticBoardsRecoverTheKnownCamera) {
  fs::path scratch = fresh_dir("calib_synth");
  fs::path boards = scratch / "boards";
  auto g = run_bake("synth --chessboard --out '" + boards.string() + "'", scratch);
  if (g.code != 0 && g.err.find("unknown command") != std::string::npos) GTEST_SKIP() << "bake synth not built";
  ASSERT_EQ(g.code, 0) << g.err;
  ASSERT_TRUE(fs::exists(boards / "camera.json"));
  Intrinsics truth = read_intrinsics(boards / "camera.json");
  fs::path cam = scratch / "camera.json";
  auto r = run_bake("calibrate --board 9x6 --square 10 --out '" + cam.string() + "' '" + boards.string() + "'", scratch);
  ASSERT_EQ(r.code, 0) << r.err;
  Intrinsics k = read_intrinsics(cam);
  std::cout << "synthetic: fx " << k.fx << " (true " << truth.fx << ") fy " << k.fy << " (" << truth.fy << ") cx " << k.cx << " ("
            << truth.cx << ") cy " << k.cy << " (" << truth.cy << ") k1 " << k.distortion[0] << " (" << truth.distortion[0]
            << ") rms " << k.rms_px << "\n";
  EXPECT_EQ(k.width, truth.width);
  EXPECT_EQ(k.height, truth.height);
  EXPECT_NEAR(k.fx, truth.fx, 0.005 * truth.fx);
  EXPECT_NEAR(k.fy, truth.fy, 0.005 * truth.fy);
  // The principal point to 0.5% of the focal length (the scale of K's entries).
  EXPECT_NEAR(k.cx, truth.cx, 0.005 * truth.fx);
  EXPECT_NEAR(k.cy, truth.cy, 0.005 * truth.fx);
  EXPECT_NEAR(k.distortion[0], truth.distortion[0], 0.02);
  fs::remove_all(scratch);
}

// ---- bad input: non-zero exit, one line naming the file and the problem, no output -------------

class CalibrateBadInput : public ::testing::Test {
 protected:
  void SetUp() override { dir = fresh_dir(::testing::UnitTest::GetInstance()->current_test_info()->name()); }
  void TearDown() override { fs::remove_all(dir); }
  void write_board(const std::string& name, cv::Size image = {320, 240}, cv::Point offset = {30, 30}) {
    ASSERT_TRUE(cv::imwrite((dir / name).string(), board_photo({9, 6}, 24, image, offset)));
  }
  // Runs calibrate on `inputs`; expects failure with one stderr line containing every `needles`.
  void expect_refused(const std::string& board, const std::string& inputs, const std::vector<std::string>& needles) {
    fs::path cam = dir / "out_camera.json";
    auto r = run_bake("calibrate --board " + board + " --square 10 --out '" + cam.string() + "' " + inputs, dir);
    EXPECT_NE(r.code, 0);
    EXPECT_EQ(line_count(r.err), 1) << r.err;
    EXPECT_NE(r.err.find("bake calibrate: error: "), std::string::npos) << r.err;
    for (const auto& n : needles) EXPECT_NE(r.err.find(n), std::string::npos) << "missing '" << n << "' in: " << r.err;
    EXPECT_FALSE(fs::exists(cam));
  }
  fs::path dir;
};

TEST_F(CalibrateBadInput, FewerThanThreeUsableViews) {
  write_board("a.png");
  write_board("b.png", {320, 240}, {50, 40});
  ASSERT_TRUE(cv::imwrite((dir / "c.png").string(), cv::Mat3b(240, 320, cv::Vec3b(128, 128, 128))));
  expect_refused("9x6", "'" + dir.string() + "'", {dir.string(), "only 2", "at least 3"});
}

TEST_F(CalibrateBadInput, MixedSizes) {
  write_board("a.png");
  write_board("b.png");
  write_board("c.png", {300, 220});
  expect_refused("9x6", "'" + dir.string() + "'", {(dir / "c.png").string(), "300x220", "320x240"});
}

TEST_F(CalibrateBadInput, CorruptImage) {
  write_board("a.png");
  write_board("b.png");
  std::ofstream(dir / "c.png") << "\x89PNG this is not an image";
  expect_refused("9x6", "'" + dir.string() + "'", {(dir / "c.png").string(), "cannot open image"});
}

TEST_F(CalibrateBadInput, BoardSizeMatchesNoPhoto) {
  write_board("a.png");
  write_board("b.png", {320, 240}, {40, 36});
  write_board("c.png", {320, 240}, {20, 44});
  expect_refused("8x5", "'" + dir.string() + "'", {dir.string(), "8x5", "none of the 3"});
}

TEST_F(CalibrateBadInput, EmptyFolder) {
  fs::create_directories(dir / "empty");
  expect_refused("9x6", "'" + (dir / "empty").string() + "'", {(dir / "empty").string(), "no images"});
}

TEST_F(CalibrateBadInput, MissingFileAndNoInputs) {
  expect_refused("9x6", "'" + (dir / "nope.png").string() + "'", {(dir / "nope.png").string(), "no such file"});
  expect_refused("9x6", "", {"no chessboard photos"});
}

TEST_F(CalibrateBadInput, OutputWouldOverwriteAnInput) {
  write_board("a.png");
  auto r = run_bake("calibrate --board 9x6 --square 10 --out '" + (dir / "a.png").string() + "' '" + (dir / "a.png").string() + "'", dir);
  EXPECT_NE(r.code, 0);
  EXPECT_EQ(line_count(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("overwrite"), std::string::npos) << r.err;
  EXPECT_FALSE(cv::imread((dir / "a.png").string()).empty());
}
