// Mosaic stage 8, blend: the canvas, each frame's warp and the feathered or multi-band blend (mosaic_blend.h).
#include "mosaic_blend.h"

#include <algorithm>
#include <cmath>
#include <optional>

#include <opencv2/imgproc.hpp>
#include <opencv2/stitching/detail/blenders.hpp>

#include "color.h"
#include "mosaic_fusion.h"
#include "mosaic_local.h"

namespace envmap {

namespace {
// The feather weight of a frame: the distance to its mask's edge (the frame border counts as an
// edge). Frames with equal masks (all valid, on footage without a rim or glare) share the map,
// the costliest step per frame.
class FeatherDistance {
 public:
  const cv::Mat1f& of(const cv::Mat1b& mask) {
    if (mask_.empty() || mask.size() != mask_.size() || cv::norm(mask, mask_, cv::NORM_INF) != 0) {
      mask_ = mask;
      cv::Mat1b m = mask.clone();
      m.row(0).setTo(0); m.row(m.rows - 1).setTo(0); m.col(0).setTo(0); m.col(m.cols - 1).setTo(0);
      cv::distanceTransform(m, dist_, cv::DIST_L2, 3);
    }
    return dist_;
  }

 private:
  cv::Mat1b mask_;  // the mask `dist_` was made from
  cv::Mat1f dist_;
};
}  // namespace

// The canvas: the box of every active frame's border in the reference, from its top left pixel.
// "" or why the frames span too much (canvas_blowup).
static std::string place_canvas(const BlendInput& in, cv::Size size, const MosaicOptions& o, cv::Size& canvas,
                                cv::Matx33d& canvas_from_ref) {
  double x0 = 1e18, y0 = 1e18, x1 = -1e18, y1 = -1e18;
  int used = 0;
  for (size_t i = 0; i < in.active.size(); ++i) {
    if (!in.active[i]) continue;
    ++used;
    const cv::Rect2d b = mapped_border_box(in.to_ref[i], in.local[i], size);
    x0 = std::min(x0, b.x); x1 = std::max(x1, b.x + b.width);
    y0 = std::min(y0, b.y); y1 = std::max(y1, b.y + b.height);
  }
  if ((x1 - x0) * (y1 - y0) > o.max_canvas_factor * used * double(size.area()) || x1 - x0 > 16384 || y1 - y0 > 16384)
    return "canvas_blowup: the registered frames span " + std::to_string(int(x1 - x0)) + "x" + std::to_string(int(y1 - y0)) + " px";
  canvas_from_ref = translation(-std::floor(x0), -std::floor(y0));
  canvas = cv::Size(int(std::ceil(x1 - std::floor(x0))) + 1, int(std::ceil(y1 - std::floor(y0))) + 1);
  return "";
}

// The frame with its gains applied in linear light, back to 8-bit sRGB: a table per channel.
static cv::Mat3b gain_corrected(const cv::Mat3b& image, const cv::Vec3d& gain, const std::vector<float>& to_linear) {
  cv::Mat gain_lut(1, 256, CV_8UC3);
  for (int v = 0; v < 256; ++v)
    for (int c = 0; c < 3; ++c)
      gain_lut.at<cv::Vec3b>(0, v)[c] = cv::saturate_cast<uchar>(linear_to_srgb(to_linear[v] * float(gain[c])) * 255.0f + 0.5f);
  cv::Mat3b corrected;
  cv::LUT(image, gain_lut, corrected);
  return corrected;
}

// A frame and its feather weights warped into `roi` of the canvas by H (canvas from frame) and its
// field; the weights are zero where `exclude` (optional, frame pixels) reaches, through the
// interpolation's footprint too.
static FusionFrame warp_frame(const cv::Mat3b& image, const cv::Mat1f& dist, const cv::Matx33d& H, const LocalWarp& w,
                              cv::Rect roi, const cv::Mat1b* exclude) {
  FusionFrame f{roi, {}, {}};
  // The field's maps in remap's own fixed-point form, made once for the colours, the weights and
  // the exclusion (remap would convert float maps on every call).
  cv::Mat map_xy, map_frac;
  if (!w.empty()) local_warp_tables(H, w, roi, map_xy, map_frac);
  const cv::Matx33d Hroi = translation(-roi.x, -roi.y) * H;
  auto warp = [&](const cv::Mat& src, cv::Mat& dst, int border) {
    if (w.empty()) cv::warpPerspective(src, dst, Hroi, roi.size(), cv::INTER_LINEAR, border, cv::Scalar::all(0));
    else cv::remap(src, dst, map_xy, map_frac, cv::INTER_LINEAR, border, cv::Scalar::all(0));
  };
  warp(image, f.img, cv::BORDER_REFLECT);
  warp(dist, f.w, cv::BORDER_CONSTANT);
  if (exclude && !exclude->empty()) {
    cv::Mat1b e;
    warp(*exclude, e, cv::BORDER_CONSTANT);
    f.w.setTo(0, e > 0);
  }
  return f;
}

BlendedMosaic blend_frames(const MosaicInput& input, const BlendInput& in, const MosaicOptions& o) {
  BlendedMosaic out;
  const cv::Size size = input.frames[0].image.size();
  cv::Size canvas;
  out.failure = place_canvas(in, size, o, canvas, out.canvas_from_ref);
  if (!out.failure.empty()) return out;
  std::vector<float> lut(256);
  for (int v = 0; v < 256; ++v) lut[v] = srgb_to_linear(v / 255.0f);
  constexpr float kInside = 2.0f;  // feather weight (px from the mask's edge) below which a pixel is left out
  std::optional<FeatherFusion> fusion;
  cv::Ptr<cv::detail::MultiBandBlender> mb;
  if (o.blend == BlendMode::kMultiband) {
    mb = cv::makePtr<cv::detail::MultiBandBlender>(false, 5);
    mb->prepare(cv::Rect(0, 0, canvas.width, canvas.height));
  } else {
    fusion.emplace(canvas, o.robust_fusion, kInside, o.remove_instruments);
  }
  FeatherDistance feather;
  for (size_t i = 0; i < in.active.size(); ++i) {
    if (!in.active[i]) continue;
    const cv::Matx33d H = out.canvas_from_ref * in.to_ref[i];
    const cv::Rect roi = local_canvas_bounds(H, in.local[i], size, canvas);
    if (roi.empty()) continue;
    // Only pixels whose bilinear footprint lies inside the mask count (the feather weight above
    // kInside): nearer the edge the warp mixes in the black rim (a dark line along the mosaic's
    // border, through the inpainting too).
    FusionFrame f = warp_frame(gain_corrected(input.frames[i].image, in.gains[i], lut), feather.of(input.frames[i].mask), H,
                               in.local[i], roi, in.exclude.empty() ? nullptr : &in.exclude[i]);
    if (mb) {
      cv::Mat1b wm = f.w > kInside;
      cv::Mat3s s16;
      f.img.convertTo(s16, CV_16S);
      mb->feed(s16, wm, roi.tl());
    } else {
      fusion->add(std::move(f));
    }
  }
  if (fusion) {
    fusion->resolve(out.raw, out.coverage);
    out.instrument_pixels = fusion->removed_pixels();
    out.instrument_regions = fusion->removed_regions();
    return out;
  }
  out.raw = zeroed_canvas<cv::Vec3b>(canvas);
  cv::Mat dst, dst_mask;
  mb->blend(dst, dst_mask);
  dst.convertTo(out.raw, CV_8U);
  out.coverage = dst_mask > 0;
  out.raw.setTo(cv::Scalar::all(0), ~out.coverage);
  return out;
}

}  // namespace envmap
