#pragma once
// Where each kept frame lands in a mosaic, as a picture for people (bake mosaic's
// mosaic_seams.png, shown in the demo report): the raw mosaic, scaled down, with each frame's
// footprint outlined in a colour of its own and labelled with its input index. The outlines are
// the edges of the feathered blend: inside several outlines the frames are mixed, and the
// mosaic's seams lie there.
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "mosaic.h"

namespace envmap {

struct SeamsPicture {
  cv::Mat3b image;
  nlohmann::json frames = nlohmann::json::array();  // per outlined frame: index, file, colour_rgb
};

// The footprints are those of the warps the compositing used (the global map after the frame's
// field; bench_measures.h's frame_maps), computed at the picture's size. `max_side` bounds the
// picture's longer side (px); a smaller mosaic keeps its size.
SeamsPicture seams_picture(const MosaicInput& input, const MosaicResult& r, int max_side = 800);

}  // namespace envmap
