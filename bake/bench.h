#pragma once
// `bake bench`: times the mosaic methods against OpenCV's Stitcher (SCANS and PANORAMA) on the same
// synthetic frames, with registration errors against the exact truth, as one JSON line.
//
// The frames come from make_pan_sequence: a textured plane (multi-octave noise in tissue colours)
// seen by a camera that pans across it with a little roll and tilt. Every frame -> frame-0 map is
// an exact homography, whatever the resolution, and it costs a warp per frame to make.
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "image.h"
#include "intrinsics.h"

namespace envmap {

struct PanSequence {
  std::vector<Image> frames;          // linear RGB
  std::vector<cv::Matx33d> to_ref;    // frame pixel -> frame 0 pixel, exact
  Intrinsics camera;                  // pinhole, no distortion
};

// `step` is the pan per frame as a fraction of the width (overlap = 1 - step).
PanSequence make_pan_sequence(int frames, int width, int height, double step = 0.2, uint32_t seed = 1,
                              double noise = 0.01);

}  // namespace envmap
