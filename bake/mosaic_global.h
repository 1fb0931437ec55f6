#pragma once
// The better mosaic ("global"): a homography between neighbouring frames gives a first chain;
// every other pair that the chain predicts to overlap is matched too; then one bundle adjustment
// (Levenberg-Marquardt, Huber loss) over all frames minimises the reprojection of every inlier
// match in the reference frame, so that drift does not accumulate. With a known camera the model
// is a rotation per frame (H = K R K^-1: the laparoscope pivots about the trocar), else a full
// homography (or affine) per frame. Then per-frame gain compensation (Brown & Lowe) and feathered
// (or multi-band) blending inside the validity masks.
#include "mosaic.h"

namespace envmap {

MosaicResult register_global(const MosaicInput& input, const MosaicOptions& options);

// One bundle adjustment, exposed for tests: `obs` lists, per pair (i, j), matched pixels p in frame
// i and q in frame j. `to_ref` holds the starting maps (frame -> reference) and receives the
// result; frame `reference` stays fixed. Returns the RMS residual (px, in the frames' own pixels).
struct PairObservations {
  int i = 0, j = 0;
  std::vector<cv::Point2f> p, q;
};
double bundle_adjust(std::vector<cv::Matx33d>& to_ref, const std::vector<bool>& active, int reference,
                     const std::vector<PairObservations>& obs, MotionModel model, const cv::Matx33d& K,
                     double huber_px, int iterations);

}  // namespace envmap
