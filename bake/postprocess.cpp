#include "postprocess.h"

#include <opencv2/imgproc.hpp>
#include <opencv2/photo.hpp>

#include <algorithm>
#include <cmath>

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

cv::Mat3b inpaint_band(const cv::Mat3b& image, const cv::Mat1b& band, double radius, int band_width) {
  // Telea fills the band in order of distance from its edge, each pixel from the pixels within
  // `radius` that are known or already filled. Along a band `band_width` px wide, influence travels
  // only through those weighted averages, a radius per hop, each hop damped by its weight: across
  // the margin below it falls far under rounding, so a tile inpainted with that margin around it
  // (the margin's band pixels masked too, filled as in the whole image) keeps the whole image's
  // pixels but for rare off-by-one roundings. The margin and that bound are empirical: none
  // differed in the test, and a margin of radius + 2 gave up to 3 levels. cv::inpaint on the whole
  // canvas allocates and scans several image-sized buffers, which cost far more than the marching
  // over a thin band.
  const int range = std::clamp(int(std::lround(radius)), 1, 100);
  const int margin = 2 * (band_width + 1) * (range + 1) + 2;
  constexpr int kTile = 128;
  const cv::Rect whole(0, 0, image.cols, image.rows);
  cv::Mat3b out = image.clone();
  for (int y = 0; y < image.rows; y += kTile)
    for (int x = 0; x < image.cols; x += kTile) {
      const cv::Rect core = cv::Rect(x, y, kTile, kTile) & whole;
      if (cv::countNonZero(band(core)) == 0) continue;
      const cv::Rect box = cv::Rect(x - margin, y - margin, kTile + 2 * margin, kTile + 2 * margin) & whole;
      cv::Mat3b filled;
      cv::inpaint(image(box), band(box), filled, radius, cv::INPAINT_TELEA);
      filled(core - box.tl()).copyTo(out(core));
    }
  return out;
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
    constexpr int kBandWidth = 4;
    cv::Mat1b inner;
    cv::erode(holes, inner, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * kBandWidth + 1, 2 * kBandWidth + 1)));
    return inpaint_band(base, holes & ~inner, radius, kBandWidth);
  }
  cv::Mat3b out;
  cv::inpaint(base, holes, out, radius, cv::INPAINT_TELEA);
  return out;
}

}  // namespace envmap
