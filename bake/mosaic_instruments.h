#pragma once
// Mosaic stage 7a, instrument removal (global method, feathered fusion; issue 15 §3): the frames
// warped onto the canvas -> per frame, the pixels to leave out of the fusion. A simulator draws
// its own instruments, so they must not be in the environment: where a frame shows grey,
// unsaturated content (metal) and another frame sees tissue colour at the same canvas place, the
// grey content moved against the camera's motion. Such a region is grown over the frame's grey
// pixels that no other frame confirms and dilated; the fusion then fills it from the frames that
// see the tissue, and what none sees is left uncovered (inpainted from the surrounding tissue by
// the crop stage). A grey thing that every frame sees in one place (fascia, a still object) is
// confirmed by the others and kept. A grey region that no other frame sees has no motion to go
// by: it is taken for an instrument only when it is large and enters across the frame's outer edge.
#include <vector>

#include <opencv2/core.hpp>

#include "mosaic_fusion.h"

namespace envmap {

// Grey metal as the fusion sees it: not dark, saturation under 0.2 (the synthetic cavity's
// instruments: 98 % under 0.1; its tissue: 94 % above 0.3).
bool instrument_like(const cv::Vec3b& bgr);
// Clearly tissue-coloured: saturation 0.3 or more, not dark.
bool tissue_like(const cv::Vec3b& bgr);

struct InstrumentRemoval {
  // Per frame, its roi's size: 255 = leave the pixel out; empty where none is (all frames held at
  // once: 30 frames at 1080p, 60 MB of zeros otherwise).
  std::vector<cv::Mat1b> masks;
  long long pixels = 0;          // left out, over all frames
  int regions = 0;               // regions found, over all frames
};

// `inside`: the feather weight below which a frame's pixel does not count (as in the fusion).
// Deterministic: each frame's masks depend on the frames alone, not on the thread count.
InstrumentRemoval find_moving_instruments(const std::vector<FusionFrame>& frames, float inside);

}  // namespace envmap
