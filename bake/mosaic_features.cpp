// Mosaic stage 2, features: every frame's features at the work resolution (mosaic_features.h).
#include "mosaic_features.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

namespace envmap {

DetectedFeatures detect_frame_features(const MosaicInput& input, const MosaicOptions& options) {
  DetectedFeatures d;
  std::vector<Features>& out = d.frames;
  out.resize(input.frames.size());
  d.work_gray.resize(input.frames.size());
  d.refine_mask.resize(input.frames.size());
  d.corners.resize(input.frames.size());
  d.track_pyramid.resize(input.frames.size());
  const cv::Size size = input.frames[0].image.size();
  const double scale = std::min(1.0, std::sqrt(options.work_megapixels * 1e6 / (double(size.width) * size.height)));
  // The work size is a multiple of 32 px on each side, and the way back uses each axis's own
  // factor. Detectors with an image pyramid (AKAZE's octaves, ORB's levels) scale their keypoints
  // by the level factor, which is exact only when the level sizes divide evenly: a 789 px wide work
  // image made every octave-1 keypoint 0.13% too far from the origin, and mixed-octave matches
  // drifted a 25-frame AKAZE pan by 9 px.
  const cv::Size work = scale < 1 ? cv::Size(std::max(32, int(std::lround(size.width * scale / 32)) * 32),
                                             std::max(32, int(std::lround(size.height * scale / 32)) * 32))
                                  : size;
  const double sx = double(work.width) / size.width, sy = double(work.height) / size.height;
  d.sx = sx;
  d.sy = sy;
  d.size = size;
  // Descriptors straddling the rim or a highlight would describe the mask's edge, not tissue.
  const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(7, 7));
  // Frames are independent: one per worker (each result depends on its frame only).
  cv::parallel_for_(cv::Range(0, int(input.frames.size())), [&](const cv::Range& range) {
    for (int i = range.start; i < range.end; ++i) {
      cv::Mat gray, mask;
      cv::cvtColor(input.frames[i].image, gray, cv::COLOR_BGR2GRAY);
      cv::erode(input.frames[i].mask, mask, kernel, cv::Point(-1, -1), 1, cv::BORDER_CONSTANT, 0);
      if (work != size) {
        cv::resize(gray, gray, work, 0, 0, cv::INTER_AREA);
        cv::resize(mask, mask, work, 0, 0, cv::INTER_NEAREST);
      }
      out[i] = detect_features(gray, mask, options.features);
      if (work != size)
        for (auto& k : out[i].keypoints) k.pt = cv::Point2f(float((k.pt.x + 0.5) / sx - 0.5), float((k.pt.y + 0.5) / sy - 0.5));
      if (options.method != MosaicMethod::kGlobal) continue;
      d.work_gray[i] = gray;
      cv::Mat1b full_mask = input.frames[i].mask, work_mask;
      if (work != size) cv::resize(full_mask, work_mask, work, 0, 0, cv::INTER_NEAREST);
      else work_mask = full_mask;
      const int r = DetectedFeatures::kRefineRadius + 1;
      cv::erode(work_mask, d.refine_mask[i], cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * r + 1, 2 * r + 1)),
                cv::Point(-1, -1), 1, cv::BORDER_CONSTANT, 0);
      if (!options.track_corners) continue;
      cv::goodFeaturesToTrack(gray, d.corners[i], DetectedFeatures::kMaxCorners, 0.005, 7, d.refine_mask[i], 5);
      const int w = DetectedFeatures::kTrackWindow;
      cv::buildOpticalFlowPyramid(gray, d.track_pyramid[i], cv::Size(w, w), DetectedFeatures::kTrackLevels, true);
    }
  });
  return d;
}

}  // namespace envmap
