#pragma once
// Mosaic stage 9, crop and inpaint: the raw canvas and its coverage -> the canvas cut to the
// frames' extent (the margin reduction of postprocess.h) and that cut with its holes inpainted.
#include <string>

#include <opencv2/core.hpp>

namespace envmap {

struct CroppedMosaic {
  std::string failure;  // "" when cropped, else the named reason (empty_mosaic)
  cv::Rect crop;        // of the raw canvas
  cv::Mat3b cropped, inpainted;
};

// `inpaint_radius`: Telea's radius (px).
CroppedMosaic crop_and_inpaint(const cv::Mat3b& raw, const cv::Mat1b& coverage, double inpaint_radius);

}  // namespace envmap
