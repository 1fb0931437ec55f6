// Mosaic stage 7, fusion: feathered, optionally robust, means of the warped frames (mosaic_fusion.h).
#include "mosaic_fusion.h"

#include <sys/mman.h>

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "mosaic_instruments.h"

namespace envmap {

// This VM takes about 11 us per 4 KiB page on first touch: for the 35 MB accumulators of an
// 8-frame 1280x720 pan that was 0.1 s, a seventh of the whole bake. The advice may be refused;
// nothing depends on it.
template <typename T> cv::Mat_<T> zeroed_canvas(cv::Size size) {
  cv::Mat_<T> m(size);
  constexpr uintptr_t kHuge = uintptr_t(1) << 21;
  const uintptr_t a = (uintptr_t(m.datastart) + kHuge - 1) & ~(kHuge - 1), b = uintptr_t(m.dataend) & ~(kHuge - 1);
  if (b > a) madvise(reinterpret_cast<void*>(a), b - a, MADV_HUGEPAGE);
  m.setTo(cv::Scalar::all(0));
  return m;
}
template cv::Mat_<cv::Vec3f> zeroed_canvas<cv::Vec3f>(cv::Size);
template cv::Mat_<float> zeroed_canvas<float>(cv::Size);
template cv::Mat_<cv::Vec3b> zeroed_canvas<cv::Vec3b>(cv::Size);
template cv::Mat_<uchar> zeroed_canvas<uchar>(cv::Size);

// Adds a warped frame's feather-weighted colours to the canvas sums. With `mean` (earlier sums
// and their weights), each pixel's weight is multiplied by the Cauchy weight of its distance from
// that fused value (sigma 10 levels of 255, the largest channel difference), and instrument-like
// pixels count a fifth.
static void accumulate(const FusionFrame& f, cv::Mat3f& sum, cv::Mat1f& wsum, const cv::Mat3f* mean, float inside,
                       const cv::Mat1f* mean_w = nullptr) {
  constexpr float kSigma = 10.0f;
  cv::Mat3f s = sum(f.roi);
  cv::Mat1f ws = wsum(f.roi);
  cv::parallel_for_(cv::Range(0, f.roi.height), [&](const cv::Range& rows) {
    for (int y = rows.start; y < rows.end; ++y)
      for (int x = 0; x < f.roi.width; ++x) {
        float w = f.w(y, x);
        if (w <= inside) continue;
        const cv::Vec3b px = f.img(y, x);
        const cv::Vec3f v(px[0], px[1], px[2]);
        // Instrument-like (grey metal: bright, unsaturated) counts a fifth: where a frame sees
        // tissue there, it wins even between two frames; where none does, the metal stays.
        const int hi = std::max({px[0], px[1], px[2]}), lo = std::min({px[0], px[1], px[2]});
        if (mean && hi > 60 && hi - lo < hi / 4) w *= 0.2f;
        if (mean) {
          const cv::Vec3f m = (*mean)(y + f.roi.y, x + f.roi.x) / (*mean_w)(y + f.roi.y, x + f.roi.x);
          const float d = std::max({std::abs(v[0] - m[0]), std::abs(v[1] - m[1]), std::abs(v[2] - m[2])}) / kSigma;
          w *= 1.0f / (1.0f + d * d);
        }
        s(y, x) += v * w;
        ws(y, x) += w;
      }
  });
}

FeatherFusion::FeatherFusion(cv::Size canvas, bool robust, float inside, bool remove_instruments)
    : canvas_(canvas), robust_(robust), inside_(inside), remove_(remove_instruments), sum_(zeroed_canvas<cv::Vec3f>(canvas)),
      wsum_(zeroed_canvas<float>(canvas)) {}

void FeatherFusion::add(FusionFrame f) {
  // With instrument removal the sums wait for resolve: a frame's pixels may still be left out.
  if (!remove_) accumulate(f, sum_, wsum_, nullptr, inside_);
  if (robust_ || remove_) kept_.push_back(std::move(f));
}

void FeatherFusion::resolve(cv::Mat3b& raw, cv::Mat1b& coverage) {
  if (remove_) {
    const InstrumentRemoval removal = find_moving_instruments(kept_, inside_);
    removed_pixels_ = removal.pixels;
    removed_regions_ = removal.regions;
    for (size_t i = 0; i < kept_.size(); ++i) {
      kept_[i].w.setTo(0, removal.masks[i]);
      accumulate(kept_[i], sum_, wsum_, nullptr, inside_);
    }
    if (!robust_) kept_.clear();
  }
  // Robust fusion: each frame's pixel re-weighted by its agreement with the fused value, a few
  // times over (iteratively re-weighted least squares, Cauchy weights). What moves on its own
  // between frames (an instrument, a sliding highlight) differs from the others where three or
  // more frames see a pixel, and fades out of the fused mosaic; a pixel one frame alone sees is
  // its own value, whatever its weight.
  for (int it = 0; it < 3 && !kept_.empty(); ++it) {
    cv::Mat3f mean = sum_.clone();
    cv::Mat1f mean_w = wsum_.clone();
    sum_.setTo(cv::Scalar::all(0));
    wsum_.setTo(0);
    for (const FusionFrame& wf : kept_) accumulate(wf, sum_, wsum_, &mean, inside_, &mean_w);
  }
  raw = zeroed_canvas<cv::Vec3b>(canvas_);
  coverage = zeroed_canvas<uchar>(canvas_);
  for (int y = 0; y < canvas_.height; ++y)
    for (int x = 0; x < canvas_.width; ++x)
      if (wsum_(y, x) > 0) {
        const cv::Vec3f v = sum_(y, x) / wsum_(y, x);
        raw(y, x) = cv::Vec3b(cv::saturate_cast<uchar>(v[0]), cv::saturate_cast<uchar>(v[1]), cv::saturate_cast<uchar>(v[2]));
        coverage(y, x) = 255;
      }
}

}  // namespace envmap
