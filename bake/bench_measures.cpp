// The bench's measures (bench_measures.h).
#include "bench_measures.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <opencv2/imgproc.hpp>

#include "mosaic_local.h"
#include "synth.h"

namespace envmap {

double masked_ncc(const cv::Mat1f& a, const cv::Mat1f& b, const cv::Mat1b& mask, long long* pixels) {
  double sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
  long long n = 0;
  for (int y = 0; y < mask.rows; ++y)
    for (int x = 0; x < mask.cols; ++x) {
      if (!mask(y, x)) continue;
      const double u = a(y, x), v = b(y, x);
      sa += u; sb += v; saa += u * u; sbb += v * v; sab += u * v;
      ++n;
    }
  if (pixels) *pixels = n;
  if (n < 2) return std::numeric_limits<double>::quiet_NaN();
  const double va = saa - sa * sa / n, vb = sbb - sb * sb / n, cab = sab - sa * sb / n;
  // Flat within rounding (a uniform patch): no correlation to speak of.
  if (va <= 1e-9 * n || vb <= 1e-9 * n) return std::numeric_limits<double>::quiet_NaN();
  return cab / std::sqrt(va * vb);
}

std::vector<PairConsistency> overlap_consistency(const std::vector<WarpedFrame>& frames, long long min_pixels) {
  std::vector<PairConsistency> out;
  for (size_t p = 0; p < frames.size(); ++p)
    for (size_t q = p + 1; q < frames.size(); ++q) {
      const WarpedFrame& a = frames[p].frame < frames[q].frame ? frames[p] : frames[q];
      const WarpedFrame& b = frames[p].frame < frames[q].frame ? frames[q] : frames[p];
      const cv::Rect ra(a.corner, a.mask.size()), rb(b.corner, b.mask.size());
      const cv::Rect both = ra & rb;
      if (both.area() < min_pixels) continue;
      const cv::Rect ia = both - a.corner, ib = both - b.corner;
      const cv::Mat1b mask = a.mask(ia) & b.mask(ib);
      PairConsistency c;
      c.i = a.frame;
      c.j = b.frame;
      c.ncc = masked_ncc(a.grey(ia), b.grey(ib), mask, &c.pixels);
      if (c.pixels >= min_pixels && std::isfinite(c.ncc)) out.push_back(c);
    }
  std::sort(out.begin(), out.end(), [](const PairConsistency& l, const PairConsistency& r) {
    return std::make_pair(l.i, l.j) < std::make_pair(r.i, r.j);
  });
  return out;
}

static double median_of(std::vector<double> v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(v.begin(), v.end());
  const size_t m = v.size() / 2;
  return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}

double median_ncc(const std::vector<PairConsistency>& pairs) {
  std::vector<double> v;
  for (const auto& p : pairs) v.push_back(p.ncc);
  return median_of(v);
}

double coverage_in_frames(const std::vector<WarpedFrame>& frames) {
  if (frames.empty()) return 0;
  cv::Rect all(frames[0].corner, frames[0].mask.size());
  for (const auto& f : frames) all |= cv::Rect(f.corner, f.mask.size());
  cv::Mat1b cover(all.size(), uchar(0));
  double sum = 0;
  for (const auto& f : frames) {
    cv::Mat1b c = cover(cv::Rect(f.corner - all.tl(), f.mask.size()));
    c |= f.mask;
    sum += cv::countNonZero(f.mask);
  }
  return sum > 0 ? cv::countNonZero(cover) / (sum / frames.size()) : 0.0;
}

double plane_solid_angle(const cv::Mat1b& coverage, const cv::Matx33d& M) {
  const double det = std::abs(cv::determinant(M));
  double sum = 0;
  for (int y = 0; y < coverage.rows; ++y)
    for (int x = 0; x < coverage.cols; ++x) {
      if (!coverage(y, x)) continue;
      const cv::Vec3d q = M * cv::Vec3d(x, y, 1);
      if (q[2] <= 0) continue;  // behind the camera: no pixel of a mosaic in its plane lies there
      sum += det / std::pow(cv::norm(q), 3);
    }
  return sum;
}

double spherical_solid_angle(const cv::Mat1b& coverage, cv::Point corner, double scale) {
  double sum = 0;
  for (int y = 0; y < coverage.rows; ++y) {
    const double w = std::abs(std::sin((y + corner.y) / scale)) / (scale * scale);
    sum += w * cv::countNonZero(coverage.row(y));
  }
  return sum;
}

AngleStats angle_stats(std::vector<float> d) {
  AngleStats s;
  s.samples = (long long)d.size();
  if (d.empty()) return s;
  auto at = [&](double q) {
    const size_t k = std::min(d.size() - 1, size_t(q * (d.size() - 1) + 0.5));
    std::nth_element(d.begin(), d.begin() + k, d.end());
    return double(d[k]);
  };
  s.median_deg = at(0.5);
  s.p95_deg = at(0.95);
  s.max_deg = *std::max_element(d.begin(), d.end());
  return s;
}

// local_warp_maps' tables for a frame without a field (its map alone), as warpPerspective samples.
static void homography_maps(const cv::Matx33d& canvas_from_frame, cv::Size size, cv::Rect roi, cv::Mat1f& map_x,
                            cv::Mat1f& map_y) {
  map_x.create(roi.size());
  map_y.create(roi.size());
  const cv::Matx33d inv = canvas_from_frame.inv();
  for (int y = 0; y < roi.height; ++y)
    for (int x = 0; x < roi.width; ++x) {
      const cv::Vec3d q = inv * cv::Vec3d(x + roi.x, y + roi.y, 1);
      const double px = q[0] / q[2], py = q[1] / q[2];
      const bool inside = q[2] > 0 && px >= -0.5 && py >= -0.5 && px <= size.width - 0.5 && py <= size.height - 0.5;
      map_x(y, x) = inside ? float(px) : -1.0f;
      map_y(y, x) = inside ? float(py) : -1.0f;
    }
}

std::vector<FrameMaps> frame_maps(const MosaicResult& r, cv::Size size) {
  std::vector<FrameMaps> out;
  for (size_t i = 0; i < r.dropped.size(); ++i) {
    if (!r.dropped[i].empty()) continue;
    FrameMaps m;
    m.frame = int(i);
    const LocalWarp none;
    const LocalWarp& w = i < r.local.size() ? r.local[i] : none;  // the seed method has no fields
    const cv::Matx33d H = r.canvas_from_ref * r.to_ref[i];
    m.roi = local_canvas_bounds(H, w, size, r.raw.size());
    if (m.roi.empty()) continue;
    if (!w.empty()) local_warp_maps(H, w, m.roi, m.map_x, m.map_y);
    else homography_maps(H, size, m.roi, m.map_x, m.map_y);
    out.push_back(std::move(m));
  }
  return out;
}

cv::Mat1b inner_mask(const cv::Mat1b& mask) {
  cv::Mat1b m = mask.clone();
  m.row(0).setTo(0); m.row(m.rows - 1).setTo(0); m.col(0).setTo(0); m.col(m.cols - 1).setTo(0);
  cv::erode(m, m, cv::Mat(), cv::Point(-1, -1), 2);
  return m;
}

std::vector<WarpedFrame> warp_frames(const MosaicInput& in, const std::vector<FrameMaps>& maps) {
  std::vector<WarpedFrame> out;
  for (const FrameMaps& m : maps) {
    const MosaicFrame& f = in.frames[m.frame];
    cv::Mat1b grey8;
    cv::cvtColor(f.image, grey8, cv::COLOR_BGR2GRAY);
    cv::Mat1f grey;
    grey8.convertTo(grey, CV_32F);
    WarpedFrame w;
    w.frame = m.frame;
    w.corner = m.roi.tl();
    cv::remap(grey, w.grey, m.map_x, m.map_y, cv::INTER_LINEAR, cv::BORDER_REFLECT);
    cv::remap(inner_mask(f.mask), w.mask, m.map_x, m.map_y, cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
    out.push_back(std::move(w));
  }
  return out;
}

AngleStats direction_error(const MosaicInput& in, const MosaicResult& r, const cv::Matx33d& K, const TrueDirection& truth,
                           int step, bool with_reference, std::vector<AngleStats>* per_frame) {
  const cv::Matx33d Kinv = K.inv();
  std::vector<float> deg;
  if (per_frame) per_frame->assign(r.dropped.size(), AngleStats());
  for (size_t i = 0; i < r.dropped.size(); ++i) {
    if (!r.dropped[i].empty() || (!with_reference && int(i) == r.reference)) continue;
    const size_t first = deg.size();
    const cv::Mat1b mask = inner_mask(in.frames[i].mask);
    const LocalWarp empty;
    const LocalWarp& w = i < r.local.size() ? r.local[i] : empty;
    for (int y = 0; y < mask.rows; y += step)
      for (int x = 0; x < mask.cols; x += step) {
        if (!mask(y, x)) continue;
        const cv::Vec3d t = truth(int(i), {double(x), double(y)});
        if (t == cv::Vec3d()) continue;
        const cv::Point2d p = map_to_reference(r.to_ref[i], w, {double(x), double(y)});
        const cv::Vec3d e = cv::normalize(Kinv * cv::Vec3d(p.x, p.y, 1));
        // atan2 of |cross| and dot: accurate at the small angles that matter here.
        const double a = std::atan2(cv::norm(e.cross(t)), e.dot(t));
        deg.push_back(float(a * 180.0 / CV_PI));
      }
    if (per_frame) (*per_frame)[i] = angle_stats(std::vector<float>(deg.begin() + first, deg.end()));
  }
  return angle_stats(std::move(deg));
}

TrueDirection pose_truth(const SequenceTruth& truth, int reference, const std::vector<Image>* depth,
                         const std::vector<Image>* skip) {
  const Intrinsics cam = truth.camera;
  const cv::Matx33d Kinv = cv::Matx33d(cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1).inv();
  std::vector<cv::Matx33d> R;
  std::vector<cv::Vec3d> t;
  for (const FramePose& f : truth.frames) {
    R.emplace_back(f.R.data());
    t.emplace_back(f.t[0], f.t[1], f.t[2]);
  }
  return [=](int i, const cv::Point2d& x) -> cv::Vec3d {
    const cv::Vec3d ray = Kinv * cv::Vec3d(x.x, x.y, 1);  // z = 1
    if (!depth) return cv::normalize(R[reference] * R[i].t() * ray);
    // The distorted pixel the truth images hold for this undistorted pixel.
    const cv::Vec2d d = project_point(cam, ray);
    const int px = int(std::lround(d[0])), py = int(std::lround(d[1]));
    const Image& z = (*depth)[i];
    if (px < 0 || py < 0 || px >= z.width || py >= z.height) return {};
    if (skip && (*skip)[i].at(px, py, 0) > 0.5f) return {};
    const double zc = z.at(px, py, 0);
    if (zc <= 0) return {};
    const cv::Vec3d world = R[i].t() * (ray * zc - t[i]);
    return cv::normalize(R[reference] * world + t[reference]);
  };
}

cv::Mat1b flagged_map(const MosaicInput& in, const MosaicResult& r, const std::vector<FrameMaps>& maps,
                      const std::vector<cv::Mat1b>& flags) {
  cv::Mat1b hit(r.raw.size(), 0);
  for (const FrameMaps& m : maps) {
    cv::Mat1b valid = inner_mask(in.frames[m.frame].mask) & (flags[m.frame] > 0), wv;
    cv::remap(valid, wv, m.map_x, m.map_y, cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
    cv::Mat1b h = hit(m.roi);
    h |= wv;
  }
  return hit;
}

double flagged_fraction(const MosaicInput& in, const MosaicResult& r, const std::vector<FrameMaps>& maps,
                        const std::vector<cv::Mat1b>& flags) {
  const int covered = cv::countNonZero(r.coverage);
  return covered ? double(cv::countNonZero(flagged_map(in, r, maps, flags) & r.coverage)) / covered : 0.0;
}

cv::Mat1b differing_pixels(const cv::Mat3b& raw, const cv::Mat1b& coverage, const cv::Mat3b& oracle,
                           const cv::Mat1b& oracle_coverage, int threshold) {
  cv::Mat1b out(raw.size(), 0);
  for (int y = 0; y < raw.rows; ++y)
    for (int x = 0; x < raw.cols; ++x) {
      if (!coverage(y, x)) continue;
      const cv::Vec3b a = raw(y, x), b = oracle(y, x);
      const int d = std::max({std::abs(a[0] - b[0]), std::abs(a[1] - b[1]), std::abs(a[2] - b[2])});
      if (!oracle_coverage(y, x) || d > threshold) out(y, x) = 255;
    }
  return out;
}

}  // namespace envmap
