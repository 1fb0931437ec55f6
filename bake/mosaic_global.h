#pragma once
// Mosaic stage 4, registration, the better method ("global"): a homography between neighbouring
// frames gives a first chain (mosaic_pairs.h); every other pair that the chain predicts to overlap
// is matched too; then one bundle adjustment (mosaic_adjust.h) over all frames minimises the
// reprojection of every inlier match, so that drift does not accumulate. With a known camera the
// model is a rotation per frame (H = K R K^-1: the laparoscope pivots about the trocar), else a
// full homography (or affine) per frame. Then the local refinement (mosaic_local.h), the gains
// (mosaic_exposure.h) and the feathered or multi-band blend (mosaic_blend.h).
#include "mosaic_adjust.h"
#include "mosaic_types.h"

namespace envmap {

// MosaicInput -> MosaicResult with the raw composite (crop and inpainting are build_mosaic's).
MosaicResult register_global(const MosaicInput& input, const MosaicOptions& options);

}  // namespace envmap
