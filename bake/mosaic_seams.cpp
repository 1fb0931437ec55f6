#include "mosaic_seams.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "bench_measures.h"

namespace envmap {

namespace {

// Distinct colours for n frames: hues spread around the circle, full saturation (BGR).
cv::Scalar frame_colour(int k, int n) {
  cv::Mat3b hsv(1, 1, cv::Vec3b(uchar(180 * k / std::max(n, 1)), 255, 255)), bgr;
  cv::cvtColor(hsv, bgr, cv::COLOR_HSV2BGR);
  const cv::Vec3b c = bgr(0, 0);
  return {double(c[0]), double(c[1]), double(c[2])};
}

// Text readable on any tissue: black under, the colour on top.
void label(cv::Mat3b& img, const std::string& text, cv::Point at, const cv::Scalar& colour) {
  constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
  int base = 0;
  const cv::Size s = cv::getTextSize(text, kFont, 0.5, 1, &base);
  at -= cv::Point(s.width / 2, -s.height / 2);
  cv::putText(img, text, at, kFont, 0.5, cv::Scalar::all(0), 3, cv::LINE_AA);
  cv::putText(img, text, at, kFont, 0.5, colour, 1, cv::LINE_AA);
}

}  // namespace

SeamsPicture seams_picture(const MosaicInput& input, const MosaicResult& r, int max_side) {
  SeamsPicture out;
  if (r.raw.empty()) return out;
  const double s = std::min(1.0, double(max_side) / std::max(r.raw.cols, r.raw.rows));
  // The result as if the canvas had been drawn at the picture's scale: frame_maps then yields the
  // footprints at that size directly (a fraction of the full-size remap tables' cost).
  MosaicResult small;
  small.to_ref = r.to_ref;
  small.dropped = r.dropped;
  small.local = r.local;
  small.canvas_from_ref = cv::Matx33d(s, 0, 0, 0, s, 0, 0, 0, 1) * r.canvas_from_ref;
  cv::resize(r.raw, small.raw, cv::Size(std::max(1, int(std::lround(r.raw.cols * s))), std::max(1, int(std::lround(r.raw.rows * s)))),
             0, 0, cv::INTER_AREA);
  out.image = small.raw.clone();
  const std::vector<FrameMaps> maps = frame_maps(small, input.frames[0].image.size());
  const int n = int(input.frames.size());
  std::vector<std::pair<cv::Point, int>> labels;  // drawn last, over every outline
  for (const FrameMaps& m : maps) {
    cv::Mat1b warped;
    cv::remap(inner_mask(input.frames[m.frame].mask), warped, m.map_x, m.map_y, cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(warped, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE, m.roi.tl());
    if (contours.empty()) continue;
    const cv::Scalar colour = frame_colour(m.frame, n);
    cv::polylines(out.image, contours, true, colour, 1, cv::LINE_8);  // exact colours: the legend matches them
    const cv::Moments mo = cv::moments(warped, true);
    if (mo.m00 > 0) labels.emplace_back(m.roi.tl() + cv::Point(int(mo.m10 / mo.m00), int(mo.m01 / mo.m00)), m.frame);
    out.frames.push_back({{"index", m.frame}, {"file", input.frames[m.frame].name},
                          {"colour_rgb", {int(colour[2]), int(colour[1]), int(colour[0])}}});
  }
  for (const auto& [at, frame] : labels) label(out.image, std::to_string(frame), at, frame_colour(frame, n));
  return out;
}

}  // namespace envmap
