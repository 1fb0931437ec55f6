#pragma once
// Mosaic stage 3a, descriptor matching: two frames' Features -> PointPairs, by brute force
// (match_frames) or guided by a predicted map (match_frames_guided). The global method's fitted
// pairs (tracks, RANSAC, refinement) build on it: mosaic_pairs.h.
#include <vector>

#include <opencv2/core.hpp>

#include "features.h"

namespace envmap {

// Matched keypoint positions of a pair (a in frame i, b in frame j).
struct PointPairs {
  std::vector<cv::Point2f> a, b;
};
PointPairs match_frames(const Features& fi, const Features& fj, const FeatureOptions& options);
// Guided matching: j's keypoints are compared only with i's within `radius_px` of where `j_to_i`
// (a prediction, e.g. the chain's) puts them: mutual best, Lowe's ratio among those candidates,
// and a descriptor distance within the band rule's floor (options.match is not consulted).
PointPairs match_frames_guided(const Features& fi, const Features& fj, const cv::Matx33d& j_to_i, double radius_px,
                              const FeatureOptions& options);

}  // namespace envmap
