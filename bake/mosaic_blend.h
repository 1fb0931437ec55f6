#pragma once
// Mosaic stage 8, blend (global method): the placed frames (maps to the reference, fields, gains)
// -> the raw canvas and its coverage. Each frame is gain-corrected, warped with its feather weights
// and handed to the fusion (mosaic_fusion.h) or to OpenCV's multi-band blender.
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "mosaic_load.h"
#include "mosaic_types.h"

namespace envmap {

struct BlendInput {
  std::vector<cv::Matx33d> to_ref;  // per input frame: its pixels -> reference frame pixels
  std::vector<LocalWarp> local;     // per input frame: its field (empty: the global map alone)
  std::vector<bool> active;         // the frames to draw
  std::vector<cv::Vec3d> gains;     // per input frame (mosaic_exposure.h)
  // Optional, per input frame (empty: none): 255 on the frame's pixels to leave out of the blend,
  // whatever the fusion would do with them (the bench's oracle: the true instrument masks).
  std::vector<cv::Mat1b> exclude;
};

struct BlendedMosaic {
  std::string failure;  // "" when blended, else the named reason (canvas_blowup)
  cv::Mat3b raw;
  cv::Mat1b coverage;   // 255 where a frame contributed
  cv::Matx33d canvas_from_ref = cv::Matx33d::eye();
  long long instrument_pixels = 0;  // frame pixels the instrument removal left out (mosaic_instruments.h)
  int instrument_regions = 0;
};

BlendedMosaic blend_frames(const MosaicInput& input, const BlendInput& in, const MosaicOptions& o);

}  // namespace envmap
