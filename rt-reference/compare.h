#pragma once
// `rt-reference compare`: the error of a test image against a reference, as a library the chart
// and the image-diff tests share. Exit codes follow OIIO idiff: 0 OK, 1 warn, 2 fail, 3 size or
// channel mismatch, 4 file error.
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "image.h"
#include "metrics.h"

namespace envmap {

constexpr int kCompareWarn = 1, kCompareFail = 2, kCompareMismatch = 3, kCompareFileError = 4;

struct CompareOptions {
  bool mask = false;  // only the object's pixels: the reference's depth.Z > 0
  // With mask: the object's pixels are this image's depth.Z > 0 instead (the reference inside an
  // enclosure sees a surface at every pixel; the same view without it tells the liver's pixels).
  std::filesystem::path mask_from;
  // With mask: outside it, TEST takes REF's pixels before any figure is computed. FLIP's and SSIM's
  // filters reach several pixels, so a background that differs (an environment against the cavity
  // it stands for) would otherwise bleed into the object's figures near its outline.
  bool object_only = false;
  bool hdr = true;    // HDR-FLIP (linear renders); false: LDR-FLIP on values clamped to [0, 1]
  double pixels_per_degree = kFlipPixelsPerDegree;
};

struct CompareResult {
  int width = 0, height = 0;
  size_t pixels = 0;  // pixels that entered the statistics
  bool masked = false, hdr = true;
  double rmse = 0, relative_rmse = 0, psnr = 0, ssim = 0;
  ErrorSummary flip;
  ExposureRange exposures;  // HDR only
  Image flip_map;           // one channel, every pixel
  Mask mask;                // empty unless masked
};

// Reads an image, turning any read problem into exit code 4.
Image read_compare_input(const std::filesystem::path& file);
// The R, G, B channels (by name, else the first three); exit 3 when there are none.
Image rgb_channels(const Image& img, const std::string& file);
// depth.Z > 0; exit 4 when the image has no depth.Z channel.
Mask object_mask(const Image& img, const std::string& file);

CompareResult compare_images(const Image& ref, const Image& test, const std::string& ref_file,
                             const std::string& test_file, const CompareOptions& options);
// Reads both files (HDR unless `ldr`) and compares them.
CompareResult compare_files(const std::filesystem::path& ref, const std::filesystem::path& test, const CompareOptions& options);

nlohmann::json to_json(const CompareResult& r);
// The FLIP map colour-mapped; pixels outside the mask are shown at a quarter brightness.
Image flip_picture(const CompareResult& r);

}  // namespace envmap
