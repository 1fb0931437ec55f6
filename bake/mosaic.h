#pragma once
// `bake mosaic`: laparoscope frames -> one mosaic image plus summary.json, as a pipeline of stages
// (bake/README.md, "pipeline"), each with its own header and plain input and output types:
//   load (mosaic_load.h) -> features (mosaic_features.h) -> pairwise matches (mosaic_match.h,
//   mosaic_pairs.h) -> registration: seed (mosaic_seed.h) | global (mosaic_global.h, with the
//   bundle adjustment of mosaic_adjust.h) -> local refinement (mosaic_local.h) -> exposure
//   (mosaic_exposure.h) -> fusion and blend (mosaic_blend.h) -> crop and inpaint (mosaic_crop.h).
// The types the stages share: mosaic_types.h.
#include "mosaic_features.h"
#include "mosaic_load.h"
#include "mosaic_match.h"
#include "mosaic_types.h"

namespace envmap {

// Runs the chosen method, the margin reduction and the inpainting. Never throws for a registration
// that fails: ok = false with a named failure.
MosaicResult build_mosaic(const MosaicInput& input, const MosaicOptions& options);

}  // namespace envmap
