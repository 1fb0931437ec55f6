#pragma once
// Mosaic stage 7, fusion (global method, feathered): frames warped onto the canvas, each with its
// feather weights -> one colour per canvas pixel, the weighted mean, or with robust fusion the
// mean re-weighted by each pixel's agreement with it, so that what moves on its own between frames
// (instruments, highlights) fades out where other frames see the tissue.
#include <vector>

#include <opencv2/core.hpp>

namespace envmap {

// A zeroed canvas-sized image whose pages are advised as transparent huge pages (instantiated for
// the fusion's and the blend's canvases: Vec3f, float, Vec3b, uchar).
template <typename T> cv::Mat_<T> zeroed_canvas(cv::Size size);

// One frame warped into its canvas rectangle: colours and feather weights (px from its mask's edge).
struct FusionFrame {
  cv::Rect roi;
  cv::Mat3b img;
  cv::Mat1f w;
};

// The plain mean sums the frames as they come (one frame's warp in memory at a time, and two
// canvas-sized float sums). Robust fusion and instrument removal keep the warped frames instead
// and fuse them band by band in resolve (no canvas-sized sums).
class FeatherFusion {
 public:
  // `inside`: the feather weight below which a pixel is left out. `remove_instruments`: before
  // fusing, leave out what mosaic_instruments.h finds in each frame.
  FeatherFusion(cv::Size canvas, bool robust, float inside, bool remove_instruments = false);
  void add(FusionFrame f);
  // The fused canvas and where any frame contributed (255).
  void resolve(cv::Mat3b& raw, cv::Mat1b& coverage);
  // After resolve, with remove_instruments: the frame pixels left out, and the regions found.
  long long removed_pixels() const { return removed_pixels_; }
  int removed_regions() const { return removed_regions_; }

 private:
  cv::Size canvas_;
  bool robust_;
  float inside_;
  bool remove_;
  long long removed_pixels_ = 0;
  int removed_regions_ = 0;
  cv::Mat3f sum_;  // the plain mean's sums (empty otherwise)
  cv::Mat1f wsum_;
  std::vector<FusionFrame> kept_;
};

}  // namespace envmap
