#pragma once
// Mosaic stage 6, exposure (global method): the frames, the pairs' observations and which frames
// are placed -> one gain per frame and channel (Brown & Lowe), applied in linear light when blending.
#include <vector>

#include <opencv2/core.hpp>

#include "mosaic_load.h"
#include "mosaic_pairs.h"

namespace envmap {

// Per input frame, its gains (B, G, R; 1 for frames not `active`), from the colours at the inlier
// matches: the same scene points seen by both frames, inside both masks.
std::vector<cv::Vec3d> compensate_gains(const MosaicInput& input, const std::vector<PairObservations>& obs,
                                        const std::vector<bool>& active);

}  // namespace envmap
