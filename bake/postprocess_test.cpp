#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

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

}  // namespace
}  // namespace envmap
