#pragma once
// Mosaic stage 3b, pairwise matches (global method): frames i and j's DetectedFeatures -> PairFit,
// the pair's homography j -> i and the inlier observations the bundle adjustment and the local
// refinement use. Descriptor matches (mosaic_match.h: guided by a prediction when there is one)
// are joined by Lucas-Kanade corner tracks, fitted by RANSAC, subsampled, and optionally refined.
#include <optional>
#include <vector>

#include <opencv2/core.hpp>

#include "mosaic_features.h"
#include "mosaic_types.h"

namespace envmap {

// Per pair (i, j), matched pixels p in frame i and q in frame j.
struct PairObservations {
  int i = 0, j = 0;
  std::vector<cv::Point2f> p, q;
  // The matches the homography left out that fit the pair's epipolar geometry (a fundamental
  // matrix by RANSAC; with MosaicOptions::depth): depth's poses are solved from these and p, q
  // (mosaic_parallax.h). The homography leaves out exactly the points with the most parallax, a
  // near organ's.
  std::vector<cv::Point2f> ep, eq;
};

struct PairFit {
  int matches = 0, inliers = 0;
  // Inliers the refinement confirmed (all inliers without it). A homography fits a handful of
  // points whatever they are, so a pair needs min_inliers of these too: on heavy noise a few
  // tracked points gave 9 px wrong successes with a small residual.
  int confirmed = 0;
  int tried = 0;  // the inliers the refinement was given (the subsample)
  bool usable(const MosaicOptions& o) const { return inliers >= o.min_inliers && confirmed >= o.min_inliers; }
  cv::Matx33d H;  // frame j -> frame i
  PairObservations obs;
};

// `predicted` (j -> i), when given, guides the matching within `radius_px` (see
// match_frames_guided); without it a coarse match of the strongest features makes the prediction,
// and without that the pair is matched by brute force. `px_scale`: the frame width / 640, at least 1.
PairFit fit_pair(int i, int j, const DetectedFeatures& d, const MosaicOptions& o, double px_scale,
                 const std::optional<cv::Matx33d>& predicted = std::nullopt, double radius_px = 0);

}  // namespace envmap
