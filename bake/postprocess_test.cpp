#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>
#include <opencv2/photo.hpp>

#include "postprocess.h"

namespace envmap {
namespace {

TEST(Postprocess, MarginReductionStopsAtTheFirstCoveredRowAndColumn) {
  cv::Mat1b cov(100, 120, uchar(0));
  cov(cv::Rect(10, 20, 50, 30)).setTo(255);
  cov(cv::Rect(40, 45, 60, 40)).setTo(255);  // a second, overlapping quad: an L-shaped hole stays
  const cv::Rect r = reduce_margins(cov);
  EXPECT_EQ(r, cv::Rect(10, 20, 90, 65));
  EXPECT_TRUE(reduce_margins(cv::Mat1b(10, 10, uchar(0))).empty());
}

TEST(Postprocess, TeleaFillsEveryHoleSmoothly) {
  for (int size : {120, 400}) {  // the small path and the downscaled path
    cv::Mat3b img(size, size);
    for (int y = 0; y < size; ++y)
      for (int x = 0; x < size; ++x) img(y, x) = cv::Vec3b(uchar(60 + 100 * x / size), uchar(80), uchar(60 + 100 * y / size));
    cv::Mat1b cov(size, size, uchar(255));
    cv::circle(cov, {size / 2, size / 2}, size / 5, 0, -1);
    cov(cv::Rect(0, 0, size / 3, size / 6)).setTo(0);
    cv::Mat3b holed = img.clone();
    holed.setTo(cv::Scalar::all(0), cov == 0);
    const cv::Mat3b out = inpaint_holes(holed, cov, 5);
    // Inside the holes the fill is close to the smooth gradient around them, never black.
    double worst = 0;
    for (int y = 0; y < size; ++y)
      for (int x = 0; x < size; ++x)
        if (!cov(y, x)) {
          for (int c = 0; c < 3; ++c) worst = std::max(worst, std::abs(double(out(y, x)[c]) - img(y, x)[c]));
        } else {
          ASSERT_EQ(out(y, x), holed(y, x)) << "a covered pixel changed";
        }
    EXPECT_LT(worst, 40) << "size " << size;
  }
}

// The tiled band inpainting against whole-image cv::inpaint: bands 4 px wide around holes that
// cross tile edges, reach the border, lie near each other, and run for many tiles along a long
// strip (where influence could travel along the band from tile to tile), on several images.
// Allowed: off-by-one roundings in at most 0.1% of the band (none were seen). A margin of only
// radius + 2 fails it: up to 3 levels, in 0.2-0.5% of the band.
TEST(Postprocess, TiledBandInpaintingMatchesWholeImageTelea) {
  int compared = 0;
  for (int seed = 1; seed <= 3; ++seed) {
    cv::Mat3b img(600, 900);
    cv::RNG rng(seed);
    rng.fill(img, cv::RNG::UNIFORM, cv::Scalar::all(0), cv::Scalar::all(255));
    cv::GaussianBlur(img, img, cv::Size(0, 0), 2 + seed);
    cv::Mat1b holes(img.size(), uchar(0));
    cv::circle(holes, {120, 130}, 60, 255, -1);
    cv::circle(holes, {200, 130}, 30, 255, -1);
    cv::rectangle(holes, {0, 520}, {300, 599}, 255, -1);
    cv::rectangle(holes, {20, 300 + 10 * seed}, {880, 330 + 10 * seed}, 255, -1);  // a long strip
    cv::ellipse(holes, {700, 100}, {90, 35}, 30, 0, 360, 255, -1);
    cv::circle(holes, {895, 450}, 14, 255, -1);  // into the last, 4 px wide column of tiles
    for (int k = 0; k < 60; ++k) cv::circle(holes, {(37 * k * seed) % 900, (53 * k) % 600}, 1 + k % 6, 255, -1);
    cv::Mat1b inner;
    cv::erode(holes, inner, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(9, 9)));
    const cv::Mat1b band = holes & ~inner;
    for (double radius : {3.0, 5.0, 7.5}) {
      cv::Mat3b whole;
      cv::inpaint(img, band, whole, radius, cv::INPAINT_TELEA);
      const cv::Mat3b tiled = inpaint_band(img, band, radius, 4);
      cv::Mat diff;
      cv::absdiff(whole, tiled, diff);
      cv::Mat1b differs;
      cv::transform(diff, differs, cv::Matx13f(1, 1, 1));
      const int n_diff = cv::countNonZero(differs), n_band = cv::countNonZero(band);
      EXPECT_LE(cv::norm(diff, cv::NORM_INF), 1) << "seed " << seed << " radius " << radius;
      EXPECT_LE(n_diff, n_band / 1000) << "seed " << seed << " radius " << radius << ": " << n_diff << " of " << n_band << " band pixels differ";
      EXPECT_GT(cv::norm(whole, img, cv::NORM_INF), 0) << "nothing was inpainted";
      ++compared;
    }
  }
  EXPECT_EQ(compared, 9);
}

}  // namespace
}  // namespace envmap
