#pragma once
// Reading laparoscope frames and photos for the bake stages: one decoder (core read_image), so a
// truncated or corrupt file is an error everywhere instead of a grey-filled "frame".
#include <filesystem>

#include <opencv2/core.hpp>

#include "image.h"

namespace envmap {

// The decoders (libpng, libjpeg, FFmpeg) print their own complaints on stderr; while one of these
// is alive they go to /dev/null, and the tool's one-line error says what happened instead.
class QuietStderr {
 public:
  QuietStderr();
  ~QuietStderr();
  QuietStderr(const QuietStderr&) = delete;
  QuietStderr& operator=(const QuietStderr&) = delete;

 private:
  int saved_ = -1;
};

// core read_image with the sRGB values as stored (no decoding) and `channels` channels, the
// decoders' own stderr complaints silenced (QuietStderr): the read of frames and masks.
Image read_image_quietly(const std::filesystem::path& path, int channels);

// 8-bit sRGB BGR (OpenCV's order) from any image core read_image accepts; EXR (linear) is
// encoded to sRGB. Frames smaller than 32x32 are refused: no feature detector works on them.
cv::Mat3b read_frame(const std::filesystem::path& path);

// An 8-bit image (BGR, or grey) to a PNG, written to a temporary name and renamed, so that a
// failed write leaves no partial file under `path`.
void write_png_atomic(const std::filesystem::path& path, const cv::Mat& img);

}  // namespace envmap
