#include "frame_io.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <string>

#include <fcntl.h>
#include <unistd.h>

#include <opencv2/imgcodecs.hpp>

#include "color.h"
#include "error.h"
#include "image.h"

namespace fs = std::filesystem;

namespace envmap {

QuietStderr::QuietStderr() {
  std::fflush(stderr);
  saved_ = dup(2);
  if (saved_ < 0) return;  // could not keep stderr: leave it alone rather than lose our own error line
  const int devnull = open("/dev/null", O_WRONLY);
  if (devnull >= 0) {
    dup2(devnull, 2);
    close(devnull);
  }
}

QuietStderr::~QuietStderr() {
  std::fflush(stderr);
  if (saved_ >= 0) {
    dup2(saved_, 2);
    close(saved_);
  }
}

Image read_image_quietly(const fs::path& path, int channels) {
  ReadOptions ro;
  ro.decode_srgb = false;
  ro.channels = channels;
  QuietStderr quiet;
  return read_image(path, ro);
}

cv::Mat3b read_frame(const fs::path& path) {
  const Image img = read_image_quietly(path, 3);
  if (img.width < 32 || img.height < 32)
    throw Error(path.string(), "frame is " + std::to_string(img.width) + "x" + std::to_string(img.height) +
                                   ", too small for features (at least 32x32)");
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  const bool linear = ext == ".exr";
  cv::Mat3b out(img.height, img.width);
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x)
      for (int c = 0; c < 3; ++c) {
        float v = img.at(x, y, c);
        if (linear) v = linear_to_srgb(v);
        out(y, x)[2 - c] = cv::saturate_cast<uchar>(std::clamp(v, 0.0f, 1.0f) * 255.0f + 0.5f);
      }
  return out;
}

void write_png_atomic(const fs::path& path, const cv::Mat& img) {
  fs::path tmp = temp_path_for(path);
  if (!cv::imwrite(tmp.string(), img)) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw Error(path.string(), "cannot write image");
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw Error(path.string(), "cannot write: " + ec.message());
  }
}

}  // namespace envmap
