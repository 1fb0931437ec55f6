#include "postprocess.h"

#include <opencv2/imgproc.hpp>
#include <opencv2/photo.hpp>

namespace envmap {

cv::Rect reduce_margins(const cv::Mat1b& coverage) {
  int top = 0, bottom = coverage.rows, left = 0, right = coverage.cols;
  auto row_empty = [&](int y) { return cv::countNonZero(coverage(cv::Rect(left, y, right - left, 1))) == 0; };
  auto col_empty = [&](int x) { return cv::countNonZero(coverage(cv::Rect(x, top, 1, bottom - top))) == 0; };
  // Alternate sides until none moves, as the thesis's loop did.
  bool moved = true;
  while (moved && top < bottom && left < right) {
    moved = false;
    if (top < bottom && row_empty(top)) { ++top; moved = true; }
    if (top < bottom && row_empty(bottom - 1)) { --bottom; moved = true; }
    if (top >= bottom) break;
    if (left < right && col_empty(left)) { ++left; moved = true; }
    if (left < right && col_empty(right - 1)) { --right; moved = true; }
  }
  if (top >= bottom || left >= right) return {};
  return {left, top, right - left, bottom - top};
}

cv::Mat3b inpaint_holes(const cv::Mat3b& image, const cv::Mat1b& coverage, double radius) {
  cv::Mat1b holes = coverage == 0;
  if (cv::countNonZero(holes) == 0) return image.clone();
  // Telea marches inwards from the hole border; wide holes at full resolution cost
  // O(hole area * radius^2). Fill a downscaled copy first, so the full-resolution pass only has to
  // repair a thin band at the hole's border.
  cv::Mat3b base = image.clone();
  const int longest = std::max(image.cols, image.rows);
  if (longest > 256) {
    const double s = 256.0 / longest;
    cv::Mat3b small;
    cv::Mat1b small_holes;
    cv::resize(image, small, cv::Size(), s, s, cv::INTER_AREA);
    cv::resize(holes, small_holes, small.size(), 0, 0, cv::INTER_NEAREST);
    cv::Mat1b dilated;
    cv::dilate(small_holes, dilated, cv::Mat());  // the down-sampled border mixes hole and image
    cv::Mat3b small_filled;
    cv::inpaint(small, dilated, small_filled, radius, cv::INPAINT_TELEA);
    cv::Mat3b up;
    cv::resize(small_filled, up, image.size(), 0, 0, cv::INTER_LINEAR);
    up.copyTo(base, holes);
    // Only the band near the hole border is re-inpainted at full resolution.
    cv::Mat1b inner;
    cv::erode(holes, inner, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(9, 9)));
    cv::Mat1b band = holes & ~inner;
    cv::Mat3b out;
    cv::inpaint(base, band, out, radius, cv::INPAINT_TELEA);
    return out;
  }
  cv::Mat3b out;
  cv::inpaint(base, holes, out, radius, cv::INPAINT_TELEA);
  return out;
}

}  // namespace envmap
