#pragma once
// Validity masks for laparoscope frames (255 = usable pixel, 0 = field-stop rim or specular glare).
// Used by `bake frames` (it writes them as mask_XXX.png) and by the mosaic when it reads raw images.
#include <opencv2/core.hpp>

namespace envmap {

// The circular field stop of the laparoscope: the dark rim outside the optics' image circle.
struct FieldStop {
  bool found = false;  // false: no rim, the whole frame is valid
  cv::Point2f centre;  // pixels
  float radius = 0;    // pixels
};

// Fits a circle to the boundary between the dark rim and the lit image. Robust to frames without a
// rim (returns found = false) and to dark tissue inside the circle.
FieldStop detect_field_stop(const cv::Mat3b& frame);

// 255 inside the field stop (shrunk by a small margin so the blurred edge is excluded), or
// everywhere when there is no rim.
cv::Mat1b field_stop_mask(const cv::Size& size, const FieldStop& stop);

// 0 on saturated specular highlights (near-white, low saturation), dilated so that their halo is
// excluded too; 255 elsewhere.
cv::Mat1b highlight_mask(const cv::Mat3b& frame);

// 0 on dark bands along the frame's edges (a video's black bottom rows, letterboxing), which the
// circular field stop does not cover; 255 elsewhere.
cv::Mat1b border_band_mask(const cv::Mat3b& frame);

// All three combined: the mask `bake frames` writes. `frame` is BGR, 8-bit (as cv::imread gives).
cv::Mat1b validity_mask(const cv::Mat3b& frame);

}  // namespace envmap
