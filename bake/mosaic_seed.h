#pragma once
// The thesis's mosaic ("seed"), faithful with one repair: consecutive frames get a relative pose
// from F (RANSAC) and E = K^T F K, decomposed by SVD (pose.h) with the cheirality test choosing
// among the four (R, t). Each frame is placed by its translation relative to the first, scaled to
// pixels by the image flow of the F inliers, drawn as a textured quad and alpha-blended over
// the frames before it.
//
// Where E's translation does not explain the image motion (pure rotation and planar scenes make E
// degenerate), the frame is placed by the median flow instead, and the note says so. A frame that
// neither explains within the residual bound is dropped, with the reason.
#include "mosaic.h"

namespace envmap {

// Registration and the raw composite (crop and inpainting are build_mosaic's).
MosaicResult register_seed(const MosaicInput& input, const MosaicOptions& options);

}  // namespace envmap
