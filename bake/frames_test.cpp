#include "frames.h"

#include <cstdlib>
#include <fstream>
#include <random>
#include <sstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "bake_test_util.h"
#include "error.h"
#include "json_reader.h"
#include "masks.h"

using namespace envmap;
using namespace bake_test;
namespace fs = std::filesystem;

namespace {

// Reddish tissue-like texture: smoothed noise, deterministic.
cv::Mat3b tissue(cv::Size size, uint32_t seed) {
  cv::Mat1f n(size);
  cv::RNG rng(seed);
  rng.fill(n, cv::RNG::UNIFORM, 0.f, 1.f);
  cv::GaussianBlur(n, n, cv::Size(0, 0), 3.0);
  cv::normalize(n, n, 0, 1, cv::NORM_MINMAX);
  cv::Mat3b img(size);
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x) {
      float v = n(y, x);
      img(y, x) = cv::Vec3b(uchar(30 + 60 * v), uchar(40 + 80 * v), uchar(110 + 120 * v));  // BGR
    }
  return img;
}

cv::Mat3b with_rim(cv::Mat3b img, cv::Point c, int r) {
  cv::Mat1b inside(img.size(), uchar(0));
  cv::circle(inside, c, r, cv::Scalar(255), cv::FILLED);
  img.setTo(cv::Scalar(3, 3, 3), ~inside);
  return img;
}

double valid_fraction(const cv::Mat1b& m, cv::Rect r) { return double(cv::countNonZero(m(r))) / r.area(); }

}  // namespace

// ---- masks ------------------------------------------------------------------------------------

TEST(Masks, FieldStopCircleIsRecovered) {
  cv::Mat3b img = with_rim(tissue({640, 360}, 1), {322, 178}, 250);  // clipped at top and bottom, like endo.mp4
  FieldStop s = detect_field_stop(img);
  ASSERT_TRUE(s.found);
  EXPECT_NEAR(s.centre.x, 322, 3);
  EXPECT_NEAR(s.centre.y, 178, 3);
  EXPECT_NEAR(s.radius, 250, 3);
  cv::Mat1b m = validity_mask(img);
  EXPECT_EQ(valid_fraction(m, {0, 0, 40, 40}), 0.0);
  EXPECT_EQ(valid_fraction(m, {600, 320, 40, 40}), 0.0);
  EXPECT_GT(valid_fraction(m, {280, 140, 80, 80}), 0.99);
}

TEST(Masks, NoRimMeansWholeFrameValid) {
  cv::Mat3b img = tissue({320, 240}, 2);
  EXPECT_FALSE(detect_field_stop(img).found);
  // Dark tissue in one corner is not a rim.
  cv::rectangle(img, cv::Rect(0, 0, 60, 50), cv::Scalar(5, 5, 5), cv::FILLED);
  EXPECT_FALSE(detect_field_stop(img).found);
  cv::Mat1b m = validity_mask(tissue({320, 240}, 2));
  EXPECT_EQ(cv::countNonZero(m), 320 * 240);
}

TEST(Masks, DarkBandsAlongTheEdgesAreMasked) {
  // endo.mp4's frames end in four near-black rows: unmasked, they drew a dark line along the
  // mosaic's border and through its inpainting.
  cv::Mat3b img = tissue({320, 240}, 4);
  img.rowRange(236, 240).setTo(cv::Scalar(3, 1, 0));
  img.colRange(0, 3).setTo(cv::Scalar(0, 0, 0));
  cv::Mat1b m = validity_mask(img);
  EXPECT_EQ(valid_fraction(m, {0, 234, 320, 6}), 0.0);   // the band and its 2 px margin
  EXPECT_EQ(valid_fraction(m, {0, 0, 5, 240}), 0.0);
  EXPECT_EQ(valid_fraction(m, {5, 0, 315, 234}), 1.0);   // the picture is kept
  // An underexposed frame (every row below the dark level) has no bands.
  cv::Mat3b under = tissue({320, 240}, 4) * 0.05;
  EXPECT_EQ(cv::countNonZero(border_band_mask(under)), 320 * 240);
  // Dark tissue inside the picture is not a band.
  cv::Mat3b inner = tissue({320, 240}, 4);
  cv::rectangle(inner, cv::Rect(100, 10, 60, 200), cv::Scalar(5, 5, 5), cv::FILLED);
  EXPECT_EQ(cv::countNonZero(border_band_mask(inner)), 320 * 240);
}

TEST(Masks, HighlightsAreMaskedWithAHaloButBrightTissueIsNot) {
  cv::Mat3b img = tissue({320, 240}, 3);
  cv::circle(img, {100, 120}, 6, cv::Scalar(255, 255, 255), cv::FILLED);       // glare
  cv::circle(img, {220, 120}, 12, cv::Scalar(120, 160, 255), cv::FILLED);      // bright red tissue
  cv::Mat1b m = highlight_mask(img);
  EXPECT_EQ(m(120, 100), 0);
  EXPECT_EQ(m(120, 107), 0);  // the halo just outside the blob
  EXPECT_EQ(m(120, 220), 255);
  EXPECT_EQ(m(20, 20), 255);
}

// ---- selection on a synthetic clip ------------------------------------------------------------

// A camera panning over a large texture: 24 frames, one blurred, one dark, one blown out.
class FramesSynthetic : public ::testing::Test {
 protected:
  void SetUp() override {
    dir = fresh_dir(::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir / "in");
    cv::Mat3b world = tissue({900, 300}, 7);
    for (int i = 0; i < 24; ++i) {
      cv::Mat3b f = world(cv::Rect(10 + 24 * i, 30, 320, 240)).clone();
      if (i == 5) cv::GaussianBlur(f, f, cv::Size(0, 0), 4.0);
      if (i == 11) f = f * 0.1;
      if (i == 17) f.setTo(cv::Scalar(255, 255, 255));
      char name[32];
      std::snprintf(name, sizeof name, "img_%02d.png", i);
      ASSERT_TRUE(cv::imwrite((dir / "in" / name).string(), f));
    }
  }
  void TearDown() override { fs::remove_all(dir); }
  fs::path dir;
};

TEST_F(FramesSynthetic, RejectsArtefactsAndSpreadsTheChoice) {
  FramesOptions o;
  o.count = 8;
  FramesResult r = extract_frames(dir / "in", dir / "out", o);
  ASSERT_EQ(r.frames.size(), 8u);
  std::map<int, std::string> why;
  for (const auto& x : r.rejected) why[x.source_index] = x.reason;
  EXPECT_EQ(why.size(), 3u);
  EXPECT_NE(why[5].find("blurred"), std::string::npos) << why[5];
  EXPECT_NE(why[11].find("too dark"), std::string::npos) << why[11];
  EXPECT_NE(why[17].find("saturated"), std::string::npos) << why[17];
  for (const auto& f : r.frames) {
    EXPECT_TRUE(f.source_index != 5 && f.source_index != 11 && f.source_index != 17);
    EXPECT_TRUE(fs::exists(dir / "out" / f.file));
    cv::Mat1b m = cv::imread((dir / "out" / f.mask).string(), cv::IMREAD_GRAYSCALE);
    ASSERT_EQ(m.size(), cv::Size(320, 240));
    EXPECT_GT(cv::countNonZero(m), 0.95 * m.total());
  }
  // Spread: from the first quarter to the last; increasing, no duplicate.
  EXPECT_LE(r.frames.front().source_index, 5);
  EXPECT_GE(r.frames.back().source_index, 18);
  for (size_t i = 1; i < r.frames.size(); ++i) EXPECT_GT(r.frames[i].source_index, r.frames[i - 1].source_index);
  // The camera moved 23 x 24 px: the phase correlation saw it (blur and dark frames break a few pairs).
  EXPECT_GT(r.travel_px, 0.6 * 23 * 24);
  EXPECT_LT(r.travel_px, 1.1 * 23 * 24);
  auto j = read_json_file(dir / "out" / "frames.json");
  EXPECT_EQ(j["frames"].size(), 8u);
  EXPECT_EQ(j["rejected"].size(), 3u);
  EXPECT_EQ(j["frames"][0]["file"], "frame_000.png");
  EXPECT_EQ(j["frames"][0]["mask"], "mask_000.png");
}

TEST_F(FramesSynthetic, CountAboveAvailableUsesAllAndSaysSo) {
  FramesOptions o;
  o.count = 40;
  FramesResult r = extract_frames(dir / "in", dir / "out", o);
  EXPECT_EQ(r.frames.size(), 21u);
  EXPECT_NE(r.note.find("using all"), std::string::npos) << r.note;
  // A later, shorter run leaves no stale frames behind.
  o.count = 4;
  r = extract_frames(dir / "in", dir / "out", o);
  EXPECT_EQ(r.frames.size(), 4u);
  EXPECT_FALSE(fs::exists(dir / "out" / "frame_004.png"));
  EXPECT_FALSE(fs::exists(dir / "out" / "mask_004.png"));
}

TEST_F(FramesSynthetic, ReadsAVideoToo) {
  fs::path video = dir / "clip.avi";
  cv::VideoWriter w(video.string(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 25, cv::Size(320, 240));
  if (!w.isOpened()) GTEST_SKIP() << "no MJPG writer in this OpenCV";
  for (const auto& p : list_images(dir / "in")) w.write(cv::imread(p.string()));
  w.release();
  FramesOptions o;
  o.count = 6;
  FramesResult r = extract_frames(video, dir / "vout", o);
  EXPECT_EQ(r.source_frames, 24);
  EXPECT_EQ(r.frames.size(), 6u);
  EXPECT_EQ(r.rejected.size(), 3u);
}

// ---- the real clips -----------------------------------------------------------------------------

TEST(FramesReal, LapcholeVideoSpreadAndRimMasked) {
  fs::path video = fs::path(ENVMAP_SHARED_DIR) / "data/endo/lapchole/endo.mp4";
  if (!fs::exists(video)) GTEST_SKIP() << "shared data absent: " << video;
  fs::path dir = fresh_dir("frames_lapchole_mp4");
  auto r = run_bake("frames '" + video.string() + "' --out '" + (dir / "out").string() + "' --json '" + (dir / "s.json").string() + "'", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  std::cout << r.out;
  auto j = read_json_file(dir / "out" / "frames.json");
  ASSERT_GE(j["frames"].size(), 8u);
  EXPECT_TRUE(j["field_stop"].get<bool>());
  int n = j["source_frames"].get<int>();
  EXPECT_EQ(n, 250);  // 10 s at 25 fps
  int first = j["frames"].front()["source_index"], last = j["frames"].back()["source_index"];
  EXPECT_GT(last - first, n / 2) << "frames not spread over the clip";
  for (const auto& f : j["frames"]) {
    cv::Mat3b img = cv::imread((dir / "out" / f["file"].get<std::string>()).string());
    cv::Mat1b m = cv::imread((dir / "out" / f["mask"].get<std::string>()).string(), cv::IMREAD_GRAYSCALE);
    ASSERT_EQ(img.size(), cv::Size(1280, 720));
    ASSERT_EQ(m.size(), img.size());
    for (cv::Rect c : {cv::Rect(0, 0, 60, 60), cv::Rect(1220, 0, 60, 60), cv::Rect(0, 660, 60, 60), cv::Rect(1220, 660, 60, 60)})
      EXPECT_EQ(valid_fraction(m, c), 0.0) << f["mask"];
    EXPECT_GT(valid_fraction(m, {540, 260, 200, 200}), 0.8) << f["mask"];
    // The mask's edge follows the rim: along the middle rows the outermost valid pixel is lit (not
    // rim), and 20 px beyond it is the near-black rim (the safety margin is narrower than that).
    cv::Mat1b gray;
    cv::cvtColor(img, gray, cv::COLOR_BGR2GRAY);
    double edge_level = 0, outside_level = 0;
    int n_rows = 0;
    for (int y = 300; y < 420; y += 10) {
      int xl = 0, xr = img.cols - 1;
      while (xl < img.cols && !m(y, xl)) ++xl;
      while (xr >= 0 && !m(y, xr)) --xr;
      ASSERT_GT(xl, 20);
      ASSERT_LT(xr, img.cols - 21);
      edge_level += gray(y, xl) + gray(y, xr);
      outside_level += gray(y, xl - 20) + gray(y, xr + 20);
      n_rows += 2;
    }
    EXPECT_GT(edge_level / n_rows, 15) << f["mask"];
    EXPECT_LT(outside_level / n_rows, 10) << f["mask"];
  }
  fs::remove_all(dir);
}

TEST(FramesReal, LapcholeFramesWithoutRimKeepMostOfTheFrame) {
  fs::path in = fs::path(ENVMAP_SHARED_DIR) / "data/endo/lapchole/frames";
  if (!fs::exists(in)) GTEST_SKIP() << "shared data absent: " << in;
  fs::path dir = fresh_dir("frames_lapchole_frames");
  FramesResult r = extract_frames(in, dir / "out", FramesOptions{});
  EXPECT_FALSE(r.rim_found);
  ASSERT_EQ(r.frames.size(), 10u);
  EXPECT_EQ(r.source_frames, 20);
  for (const auto& f : r.frames) {
    cv::Mat1b m = cv::imread((dir / "out" / f.mask).string(), cv::IMREAD_GRAYSCALE);
    EXPECT_GT(cv::countNonZero(m), 0.85 * m.total()) << f.mask;  // only the glare is cut out
    EXPECT_LT(cv::countNonZero(m), m.total()) << f.mask;         // and there is glare in this clip
  }
  fs::remove_all(dir);
}

// ---- bad input ---------------------------------------------------------------------------------

class FramesBadInput : public ::testing::Test {
 protected:
  void SetUp() override { dir = fresh_dir(::testing::UnitTest::GetInstance()->current_test_info()->name()); }
  void TearDown() override { fs::remove_all(dir); }
  void expect_refused(const std::string& input, const std::vector<std::string>& needles, const std::string& extra = "") {
    fs::path out = dir / "out";
    auto r = run_bake("frames '" + input + "' --out '" + out.string() + "'" + extra, dir);
    EXPECT_NE(r.code, 0);
    EXPECT_EQ(line_count(r.err), 1) << r.err;
    EXPECT_NE(r.err.find("bake frames: error: "), std::string::npos) << r.err;
    for (const auto& n : needles) EXPECT_NE(r.err.find(n), std::string::npos) << "missing '" << n << "' in: " << r.err;
    EXPECT_FALSE(fs::exists(out / "frames.json"));
  }
  fs::path dir;
};

TEST_F(FramesBadInput, VideoThatDoesNotOpen) {
  std::ofstream(dir / "broken.mp4") << "this is not a video at all";
  expect_refused((dir / "broken.mp4").string(), {(dir / "broken.mp4").string(), "cannot open as a video"});
}

TEST_F(FramesBadInput, VideoWithZeroFrames) {
  fs::path video = dir / "empty.avi";
  {
    cv::VideoWriter w(video.string(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 25, cv::Size(320, 240));
    if (!w.isOpened()) GTEST_SKIP() << "no MJPG writer in this OpenCV";
  }
  ASSERT_TRUE(fs::exists(video));
  fs::path out = dir / "out";
  auto r = run_bake("frames '" + video.string() + "' --out '" + out.string() + "'", dir);
  EXPECT_NE(r.code, 0);
  EXPECT_EQ(line_count(r.err), 1) << r.err;
  EXPECT_NE(r.err.find(video.string()), std::string::npos) << r.err;
  // Depending on the demuxer, an empty container either does not open or yields no frame.
  EXPECT_TRUE(r.err.find("holds no frames") != std::string::npos || r.err.find("cannot open") != std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out / "frames.json"));
}

TEST_F(FramesBadInput, MissingInputAndEmptyFolder) {
  expect_refused((dir / "nope.mp4").string(), {(dir / "nope.mp4").string(), "no such"});
  fs::create_directories(dir / "empty");
  expect_refused((dir / "empty").string(), {(dir / "empty").string(), "no images"});
}

TEST_F(FramesBadInput, MixedSizesAndCorruptImages) {
  fs::create_directories(dir / "mixed");
  cv::imwrite((dir / "mixed" / "a.png").string(), tissue({320, 240}, 1));
  cv::imwrite((dir / "mixed" / "b.png").string(), tissue({300, 200}, 2));
  expect_refused((dir / "mixed").string(), {(dir / "mixed" / "b.png").string(), "300x200", "320x240"});
  fs::create_directories(dir / "corrupt");
  cv::imwrite((dir / "corrupt" / "a.png").string(), tissue({320, 240}, 1));
  std::ofstream(dir / "corrupt" / "b.png") << "\x89PNG truncated";
  expect_refused((dir / "corrupt").string(), {(dir / "corrupt" / "b.png").string(), "cannot open image"});
}

TEST_F(FramesBadInput, OneFrameOnlyAndBadCount) {
  fs::create_directories(dir / "one");
  cv::imwrite((dir / "one" / "a.png").string(), tissue({320, 240}, 1));
  expect_refused((dir / "one").string(), {(dir / "one").string(), "at least 2"});
  cv::imwrite((dir / "one" / "b.png").string(), tissue({320, 240}, 2));
  expect_refused((dir / "one").string(), {"--count"}, " --count 0");
}

TEST_F(FramesBadInput, OutputIsTheInputFolder) {
  fs::create_directories(dir / "in");
  cv::imwrite((dir / "in" / "a.png").string(), tissue({320, 240}, 1));
  cv::imwrite((dir / "in" / "b.png").string(), tissue({320, 240}, 2));
  auto r = run_bake("frames '" + (dir / "in").string() + "' --out '" + (dir / "in").string() + "'", dir);
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.err.find("overwrite"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "in" / "frame_000.png"));
}
