// The frame geometry the stages share and the plausibility checks of a frame's map (mosaic_types.h).
#include "mosaic_types.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <opencv2/stitching/detail/autocalib.hpp>

namespace envmap {

std::string implausible_transform(const cv::Matx33d& H, cv::Size size, const MosaicOptions& o) {
  const double w = size.width, h = size.height;
  const auto corners = frame_corners(size);
  cv::Point2d q[4];
  for (int k = 0; k < 4; ++k) {
    const cv::Vec3d p = H * corners[k];
    if (!(p[2] > 1e-9) || !std::isfinite(p[0]) || !std::isfinite(p[1])) return "folds_back: a frame corner maps behind the reference view";
    q[k] = {p[0] / p[2], p[1] / p[2]};
  }
  double area = 0;
  for (int k = 0; k < 4; ++k) {
    const cv::Point2d a = q[(k + 1) % 4] - q[k], b = q[(k + 2) % 4] - q[(k + 1) % 4];
    if (a.x * b.y - a.y * b.x <= 0) return "folds_back: the frame's outline folds over itself";
    area += q[k].x * q[(k + 1) % 4].y - q[(k + 1) % 4].x * q[k].y;
  }
  area *= 0.5;
  const double ratio = area / (w * h);
  const double s2 = o.max_scale_change * o.max_scale_change;
  if (ratio > s2 || ratio < 1.0 / s2) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "scale_blowup: frame area %.2fx the reference's (bound %.2f)", ratio, s2);
    return buf;
  }
  // Local linear map at the frame centre.
  const double cx = w / 2, cy = h / 2, e = 1.0;
  auto map = [&](double x, double y) {
    const cv::Vec3d p = H * cv::Vec3d(x, y, 1);
    return cv::Point2d(p[0] / p[2], p[1] / p[2]);
  };
  const cv::Point2d c0 = map(cx, cy), dx = (map(cx + e, cy) - c0) / e, dy = (map(cx, cy + e) - c0) / e;
  cv::Matx22d J(dx.x, dy.x, dx.y, dy.y);
  cv::Matx21d sv;
  cv::SVD::compute(J, sv);
  const double aniso = sv(0) / std::max(sv(1), 1e-12);
  if (aniso > o.max_anisotropy) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "shear_blowup: the frame is stretched %.2f:1 (bound %.2f)", aniso, o.max_anisotropy);
    return buf;
  }
  return "";
}

double corner_error(const std::vector<cv::Matx33d>& est, const std::vector<cv::Matx33d>& truth, cv::Size size,
                    const std::vector<std::string>& dropped) {
  const auto corners = frame_corners(size);
  double sum = 0;
  int n = 0;
  for (size_t i = 0; i < est.size() && i < truth.size(); ++i) {
    if (i < dropped.size() && !dropped[i].empty()) continue;
    for (const auto& c : corners) {
      const cv::Vec3d a = est[i] * c, b = truth[i] * c;
      sum += std::hypot(a[0] / a[2] - b[0] / b[2], a[1] / a[2] - b[1] / b[2]);
      ++n;
    }
  }
  return n ? sum / n : -1;
}

double estimate_focal(const std::vector<cv::Matx33d>& hs, cv::Size size, std::string& how) {
  std::vector<double> f;
  for (const auto& H : hs) {
    double f0 = 0, f1 = 0;
    bool ok0 = false, ok1 = false;
    cv::detail::focalsFromHomography(cv::Mat(H), f0, f1, ok0, ok1);
    if (ok0 && ok1 && f0 > 0 && f1 > 0) f.push_back(std::sqrt(f0 * f1));
  }
  const double w = size.width;
  if (!f.empty()) {
    std::nth_element(f.begin(), f.begin() + f.size() / 2, f.end());
    const double m = f[f.size() / 2];
    if (m > 0.3 * w && m < 5 * w) {
      how = "focal length estimated from " + std::to_string(f.size()) + " inter-frame homographies (no --camera): " +
            std::to_string(int(std::lround(m))) + " px";
      return m;
    }
  }
  const double assumed = 0.5 * w / std::tan(35.0 * CV_PI / 180.0);
  how = "focal length not determined by the homographies (too little rotation): assumed a 70 degree field of view, " +
        std::to_string(int(std::lround(assumed))) + " px (no --camera)";
  return assumed;
}

cv::Matx33d camera_matrix(const MosaicInput& input, double focal_px) {
  if (input.camera_known) return {input.camera.fx, 0, input.camera.cx, 0, input.camera.fy, input.camera.cy, 0, 0, 1};
  return {focal_px, 0, input.camera.width / 2.0, 0, focal_px, input.camera.height / 2.0, 0, 0, 1};
}

cv::Matx33d translation(double dx, double dy) { return cv::Matx33d(1, 0, dx, 0, 1, dy, 0, 0, 1); }

std::array<cv::Vec3d, 4> frame_corners(cv::Size size) {
  const double w = size.width, h = size.height;
  return {cv::Vec3d(0, 0, 1), cv::Vec3d(w, 0, 1), cv::Vec3d(w, h, 1), cv::Vec3d(0, h, 1)};
}

cv::Rect warped_bounds(const cv::Matx33d& H, cv::Size size, cv::Size canvas) {
  double x0 = 1e18, y0 = 1e18, x1 = -1e18, y1 = -1e18;
  for (const cv::Vec3d& c : frame_corners(size)) {
    const cv::Vec3d p = H * c;
    x0 = std::min(x0, p[0] / p[2]); x1 = std::max(x1, p[0] / p[2]);
    y0 = std::min(y0, p[1] / p[2]); y1 = std::max(y1, p[1] / p[2]);
  }
  return clipped_rect(x0 - 1, y0 - 1, x1 + 2, y1 + 2, canvas);
}

cv::Rect clipped_rect(double x0, double y0, double x1, double y1, cv::Size canvas) {
  // Clamped as doubles first: a frame whose edge nears the horizon line maps tens of thousands of
  // pixels out, and int arithmetic on such a box overflowed into a rectangle outside the canvas.
  auto clamp = [](double v, int hi) { return std::isfinite(v) ? int(std::clamp(v, 0.0, double(hi))) : (v > 0 ? hi : 0); };
  const int a = clamp(std::floor(x0), canvas.width), b = clamp(std::floor(y0), canvas.height);
  const int c = clamp(std::ceil(x1), canvas.width), d = clamp(std::ceil(y1), canvas.height);
  return c > a && d > b ? cv::Rect(a, b, c - a, d - b) : cv::Rect();
}

}  // namespace envmap
