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

namespace {

// Canvas sums over `area` (a band of canvas rows, or the whole canvas): feather-weighted colours
// and their weights.
struct Sums {
  cv::Rect area;
  cv::Mat3f sum;
  cv::Mat1f wsum;
};

// Adds the part of a warped frame's feather-weighted colours inside s.area to the sums. With
// `mean` (earlier sums over the same area), each pixel's weight is multiplied by the Cauchy weight
// of its distance from that fused value (sigma 10 levels of 255, the largest channel difference),
// and instrument-like pixels count a fifth. Pixel by pixel, so the sums over a band equal those
// over the whole canvas there.
void accumulate(const FusionFrame& f, Sums& s, float inside, const Sums* mean = nullptr) {
  constexpr float kSigma = 10.0f;
  const cv::Rect r = f.roi & s.area;
  for (int cy = r.y; cy < r.br().y; ++cy) {
    const int y = cy - f.roi.y, sy = cy - s.area.y;
    for (int cx = r.x; cx < r.br().x; ++cx) {
      const int x = cx - f.roi.x, sx = cx - s.area.x;
      float w = f.w(y, x);
      if (w <= inside) continue;
      const cv::Vec3b px = f.img(y, x);
      const cv::Vec3f v(px[0], px[1], px[2]);
      // Instrument-like (grey metal: bright, unsaturated) counts a fifth: where a frame sees
      // tissue there, it wins even between two frames; where none does, the metal stays.
      const int hi = std::max({px[0], px[1], px[2]}), lo = std::min({px[0], px[1], px[2]});
      if (mean && hi > 60 && hi - lo < hi / 4) w *= 0.2f;
      if (mean) {
        const cv::Vec3f m = mean->sum(sy, sx) / mean->wsum(sy, sx);
        const float d = std::max({std::abs(v[0] - m[0]), std::abs(v[1] - m[1]), std::abs(v[2] - m[2])}) / kSigma;
        w *= 1.0f / (1.0f + d * d);
      }
      s.sum(sy, sx) += v * w;
      s.wsum(sy, sx) += w;
    }
  }
}

// The fused colour and coverage of s.area into the canvas-sized `raw` and `coverage`.
void write_fused(const Sums& s, cv::Mat3b& raw, cv::Mat1b& coverage) {
  for (int y = 0; y < s.area.height; ++y)
    for (int x = 0; x < s.area.width; ++x)
      if (s.wsum(y, x) > 0) {
        const cv::Vec3f v = s.sum(y, x) / s.wsum(y, x);
        raw(y + s.area.y, x + s.area.x) =
            cv::Vec3b(cv::saturate_cast<uchar>(v[0]), cv::saturate_cast<uchar>(v[1]), cv::saturate_cast<uchar>(v[2]));
        coverage(y + s.area.y, x + s.area.x) = 255;
      }
}

}  // namespace

FeatherFusion::FeatherFusion(cv::Size canvas, bool robust, float inside, bool remove_instruments)
    : canvas_(canvas), robust_(robust), inside_(inside), remove_(remove_instruments) {
  // Only the plain mean sums as the frames come, over the whole canvas; the others keep the frames
  // and sum band by band in resolve.
  if (!robust_ && !remove_) {
    sum_ = zeroed_canvas<cv::Vec3f>(canvas);
    wsum_ = zeroed_canvas<float>(canvas);
  }
}

void FeatherFusion::add(FusionFrame f) {
  if (robust_ || remove_) {
    kept_.push_back(std::move(f));
    return;
  }
  cv::parallel_for_(cv::Range(f.roi.y, f.roi.br().y), [&](const cv::Range& rows) {
    Sums band{cv::Rect(0, rows.start, canvas_.width, rows.end - rows.start), sum_.rowRange(rows.start, rows.end),
              wsum_.rowRange(rows.start, rows.end)};
    accumulate(f, band, inside_);
  });
}

void FeatherFusion::resolve(cv::Mat3b& raw, cv::Mat1b& coverage) {
  raw = zeroed_canvas<cv::Vec3b>(canvas_);
  coverage = zeroed_canvas<uchar>(canvas_);
  if (kept_.empty()) {
    if (!sum_.empty()) write_fused({cv::Rect(0, 0, canvas_.width, canvas_.height), sum_, wsum_}, raw, coverage);
    return;
  }
  if (remove_) {
    const InstrumentRemoval removal = find_moving_instruments(kept_, inside_);
    removed_pixels_ = removal.pixels;
    removed_regions_ = removal.regions;
    for (size_t i = 0; i < kept_.size(); ++i)
      if (!removal.masks[i].empty()) kept_[i].w.setTo(0, removal.masks[i]);  // (an empty mask would set all)
  }
  // Robust fusion: each frame's pixel re-weighted by its agreement with the fused value, a few
  // times over (iteratively re-weighted least squares, Cauchy weights). What moves on its own
  // between frames (an instrument, a sliding highlight) differs from the others where three or
  // more frames see a pixel, and fades out of the fused mosaic; a pixel one frame alone sees is
  // its own value, whatever its weight. Each pixel depends on the frames' pixels there alone, so
  // the canvas is fused a band of rows at a time: the sums of a band instead of four canvas-sized
  // float images (30 frames at 1080p: a 13000 x 1450 canvas, 300 MB each pair).
  constexpr int kBandRows = 16;
  const int bands = (canvas_.height + kBandRows - 1) / kBandRows;
  cv::parallel_for_(cv::Range(0, bands), [&](const cv::Range& range) {
    for (int b = range.start; b < range.end; ++b) {
      const int y0 = b * kBandRows, y1 = std::min(canvas_.height, y0 + kBandRows);
      const cv::Rect area(0, y0, canvas_.width, y1 - y0);
      Sums s{area, cv::Mat3f(area.size(), cv::Vec3f(0, 0, 0)), cv::Mat1f(area.size(), 0.0f)};
      for (const FusionFrame& f : kept_) accumulate(f, s, inside_);
      for (int it = 0; it < 3 && robust_; ++it) {
        const Sums mean{area, s.sum.clone(), s.wsum.clone()};
        s.sum.setTo(cv::Scalar::all(0));
        s.wsum.setTo(0);
        for (const FusionFrame& f : kept_) accumulate(f, s, inside_, &mean);
      }
      write_fused(s, raw, coverage);
    }
  });
  kept_.clear();
}

}  // namespace envmap
