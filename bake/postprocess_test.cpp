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

// The tiled band inpainting must give cv::inpaint's pixels exactly: a band 4 px wide around
// holes that cross tile edges, reach the border, and lie near each other.
TEST(Postprocess, TiledBandInpaintingEqualsWholeImageTelea) {
  cv::Mat3b img(300, 420);
  cv::randu(img, cv::Scalar::all(0), cv::Scalar::all(255));
  cv::GaussianBlur(img, img, cv::Size(0, 0), 3);
  cv::Mat1b holes(img.size(), uchar(0));
  cv::circle(holes, {120, 130}, 60, 255, -1);
  cv::circle(holes, {200, 130}, 30, 255, -1);
  cv::rectangle(holes, {0, 250}, {300, 299}, 255, -1);
  cv::ellipse(holes, {380, 60}, {60, 25}, 30, 0, 360, 255, -1);
  for (int k = 0; k < 40; ++k) cv::circle(holes, {(37 * k) % 420, (53 * k) % 300}, 1 + k % 5, 255, -1);
  cv::Mat1b inner;
  cv::erode(holes, inner, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(9, 9)));
  const cv::Mat1b band = holes & ~inner;
  for (double radius : {3.0, 5.0, 7.5}) {
    cv::Mat3b whole;
    cv::inpaint(img, band, whole, radius, cv::INPAINT_TELEA);
    const cv::Mat3b tiled = inpaint_band(img, band, radius, 4);
    EXPECT_EQ(cv::norm(whole, tiled, cv::NORM_INF), 0) << "radius " << radius;
    EXPECT_GT(cv::norm(whole, img, cv::NORM_INF), 0) << "nothing was inpainted";
  }
}

}  // namespace
}  // namespace envmap
