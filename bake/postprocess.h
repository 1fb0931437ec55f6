#pragma once
// The seed's finishing steps, used by both mosaic methods: margin reduction (shrink each border
// while its row or column holds no pixel) and Telea inpainting of the holes that remain.
#include <opencv2/core.hpp>

namespace envmap {

// The largest rectangle obtained by moving each border inwards while the row/column there is
// entirely empty (coverage 0). Empty coverage gives an empty rectangle.
cv::Rect reduce_margins(const cv::Mat1b& coverage);

// cv::inpaint (INPAINT_TELEA) of a band of masked pixels at most `band_width` px from known ones,
// run tile by tile rather than over the whole image: the same pixels but for rare +-1 roundings.
cv::Mat3b inpaint_band(const cv::Mat3b& image, const cv::Mat1b& band, double radius, int band_width);

// Fills every pixel where `coverage` is 0 with cv::inpaint (INPAINT_TELEA). Large holes are
// inpainted at a reduced scale first so that the cost stays bounded, then refined at full scale.
cv::Mat3b inpaint_holes(const cv::Mat3b& image, const cv::Mat1b& coverage, double radius);

}  // namespace envmap
