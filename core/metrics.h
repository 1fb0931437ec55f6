#pragma once
// Image error metrics between a reference and a test image: RMSE, relative RMSE, PSNR, SSIM and
// FLIP (LDR-FLIP, Andersson et al., HPG 2020; HDR-FLIP, Andersson et al., 2021), implemented from
// the papers. Inputs are linear RGB images with 3 channels (row 0 at the top); a mask selects the
// pixels that enter a statistic (empty = every pixel). Spatial filters always see the whole image,
// so a mask changes only which pixels are averaged, never the per-pixel error.
#include <cstdint>
#include <vector>

#include "image.h"

namespace envmap {

using Mask = std::vector<uint8_t>;  // width * height, non-zero = pixel counts

// Order statistics of a one-channel error map over the masked pixels.
struct ErrorSummary {
  double mean = 0, median = 0, q1 = 0, q3 = 0, min = 0, max = 0;
  size_t pixels = 0;
};
ErrorSummary summarize(const Image& map, const Mask& mask = {});

// Mean squared error over the R, G, B channels of the masked pixels (linear values).
double mse(const Image& ref, const Image& test, const Mask& mask = {});
double rmse(const Image& ref, const Image& test, const Mask& mask = {});
// sqrt(mean((test - ref)^2 / (ref^2 + 0.01))): the 0.01 keeps black reference pixels from
// dominating (as pbrt's MRSE does).
double relative_rmse(const Image& ref, const Image& test, const Mask& mask = {});
// 10 log10(peak^2 / mse); +infinity for identical images.
double psnr(double mse_value, double peak = 1.0);

// SSIM (Wang et al. 2004) on luminance, sRGB-encoded so that it weighs errors as a display does:
// 11x11 Gaussian window, sigma 1.5, K1 0.01, K2 0.03, dynamic range 1, borders clamped. One channel.
Image ssim_map(const Image& ref, const Image& test);

// FLIP: one-channel per-pixel error in [0, 1].
constexpr double kFlipPixelsPerDegree = 67.0;  // 0.7 m wide 3840-pixel monitor seen from 0.7 m
// LDR-FLIP on linear RGB in [0, 1] (values outside are clamped).
Image flip_ldr(const Image& ref, const Image& test, double pixels_per_degree = kFlipPixelsPerDegree);

// HDR-FLIP: LDR-FLIP of both images tone mapped at `count` exposures 2^c, c evenly spaced in
// [start, stop], and the per-pixel maximum.
struct ExposureRange {
  double start = 0, stop = 0;
  int count = 2;
};
// The paper's automatic range from the reference's luminance over the masked pixels: at `start` the
// brightest pixel, and at `stop` the median one, tone maps to 0.85; count = max(2, ceil(stop - start)).
ExposureRange flip_exposure_range(const Image& ref, const Mask& mask = {});
Image flip_hdr(const Image& ref, const Image& test, const ExposureRange& range,
               double pixels_per_degree = kFlipPixelsPerDegree);
// The ACES filmic curve (Narkowicz's fit, input scaled by 0.6) that HDR-FLIP tone maps with.
float flip_tone_map(float linear);

// A colour-mapped RGB picture of a [0, 1] error map (black, purple, orange, pale yellow), for PNG.
Image error_color_map(const Image& map);

}  // namespace envmap
