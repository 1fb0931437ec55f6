#pragma once
// Mosaic stage 2, features: MosaicInput -> DetectedFeatures (keypoints and descriptors per frame,
// and for the global method the grey work images, refinement masks and corners to track).
#include <vector>

#include <opencv2/core.hpp>

#include "features.h"
#include "mosaic_types.h"

namespace envmap {

// Features of every frame inside its (slightly eroded) mask, detected at the work resolution
// of `options` but with keypoints in full-resolution pixels. The grey work images and refinement
// masks are kept for the global method (its corner tracks and its refinement of matches).
struct DetectedFeatures {
  std::vector<Features> frames;
  std::vector<cv::Mat1b> work_gray;
  // Where a refinement window (radius kRefineRadius) centred on a pixel lies inside the frame's
  // validity mask: the black rim and the glare do not move with the tissue, and a window touching
  // them is pulled towards zero motion. (Tested at the window's centre in each frame; where the
  // pair's scale differs much, the warped window can still reach a little further into frame j.)
  std::vector<cv::Mat1b> refine_mask;
  // Corners (work pixels) that the global method tracks between frames (options.track_corners).
  std::vector<std::vector<cv::Point2f>> corners;
  // Each frame's Lucas-Kanade pyramid, with its derivatives, for the corner tracks (kTrackWindow,
  // kTrackLevels), built once: calcOpticalFlowPyrLK given images builds the same pyramids of
  // both and the first's derivatives on every call, and the chain and loop closures track each
  // frame against several others, both ways (the tracks are the same: mosaics byte-identical).
  std::vector<std::vector<cv::Mat>> track_pyramid;
  static constexpr int kMaxCorners = 500;
  static constexpr int kTrackWindow = 21;
  static constexpr int kTrackLevels = 4;
  static constexpr int kRefineRadius = 5;
  cv::Size size;          // the frames' full size
  double sx = 1, sy = 1;  // work / full size per axis: work x = (full x + 0.5) sx - 0.5
};
DetectedFeatures detect_frame_features(const MosaicInput& input, const MosaicOptions& options);

}  // namespace envmap
