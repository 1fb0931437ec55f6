#pragma once
// Mosaic stage 4b, the global method's bundle adjustment: every pair's observations
// (PairObservations, mosaic_pairs.h) and starting frame -> reference maps -> the maps that minimise
// the reprojection of every match (Levenberg-Marquardt, Huber loss), with their RMS residual.
#include <vector>

#include <opencv2/core.hpp>

#include "mosaic_pairs.h"
#include "mosaic_types.h"

namespace envmap {

// `obs` lists, per pair (i, j), matched pixels p in frame i and q in frame j. `to_ref` holds the
// starting maps (frame -> reference) and receives the result; frame `reference` stays fixed.
// Returns the RMS residual (px, in the frames' own pixels).
double bundle_adjust(std::vector<cv::Matx33d>& to_ref, const std::vector<bool>& active, int reference,
                     const std::vector<PairObservations>& obs, MotionModel model, const cv::Matx33d& K,
                     double huber_px, int iterations);

// RMS of a pair's matches in the two frames' own pixels (both directions), as the adjustment
// measures them.
double pair_rms(const PairObservations& o, const std::vector<cv::Matx33d>& to_ref);

}  // namespace envmap
