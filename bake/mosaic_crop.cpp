// Mosaic stage 9, crop and inpaint (mosaic_crop.h).
#include "mosaic_crop.h"

#include "postprocess.h"

namespace envmap {

CroppedMosaic crop_and_inpaint(const cv::Mat3b& raw, const cv::Mat1b& coverage, double inpaint_radius) {
  CroppedMosaic out;
  out.crop = reduce_margins(coverage);
  if (out.crop.empty()) {
    out.failure = "empty_mosaic: no frame drew any pixel";
    return out;
  }
  out.cropped = raw(out.crop).clone();
  out.inpainted = inpaint_holes(out.cropped, coverage(out.crop), inpaint_radius);
  return out;
}

}  // namespace envmap
