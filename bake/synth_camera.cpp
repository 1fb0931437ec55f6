// The default synthetic laparoscope and its (OpenCV) distortion model, plus the row-parallel
// loop the generators share.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <thread>

#include "error.h"
#include "synth.h"

namespace envmap {

Intrinsics default_laparoscope(int width, int height) {
  Intrinsics k;
  k.width = width;
  k.height = height;
  k.fx = k.fy = 0.78125 * width;  // 500 px at 640: about 65 degrees across
  k.cx = 0.5 * width + 1.5 * width / 640.0;
  k.cy = 0.5 * height - 1.0 * height / 480.0;
  k.distortion = {-0.18, 0.03, 0.0, 0.0, 0.0};
  return k;
}

static double radial_factor(const Intrinsics& k, double r2) {
  return 1.0 + r2 * (k.distortion[0] + r2 * (k.distortion[1] + r2 * k.distortion[4]));
}

cv::Vec2d project_point(const Intrinsics& k, const cv::Vec3d& p) {
  double x = p[0] / p[2], y = p[1] / p[2], r2 = x * x + y * y;
  double f = radial_factor(k, r2), p1 = k.distortion[2], p2 = k.distortion[3];
  double xd = x * f + 2 * p1 * x * y + p2 * (r2 + 2 * x * x);
  double yd = y * f + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y;
  return {k.fx * xd + k.cx, k.fy * yd + k.cy};
}

cv::Vec3d pixel_to_ray(const Intrinsics& k, double px, double py) {
  double xd = (px - k.cx) / k.fx, yd = (py - k.cy) / k.fy;
  double rd = std::sqrt(xd * xd + yd * yd);
  // Solve rd = r * factor(r^2) for the undistorted radius r (radial terms; tangential are zero
  // for every camera this generator makes).
  double r = rd;
  for (int i = 0; i < 30 && rd > 0; ++i) {
    double r2 = r * r;
    double g = r * radial_factor(k, r2) - rd;
    double dg = 1.0 + r2 * (3 * k.distortion[0] + r2 * (5 * k.distortion[1] + r2 * 7 * k.distortion[4]));
    double step = g / dg;
    r -= step;
    if (std::abs(step) < 1e-15) break;
  }
  double s = rd > 0 ? r / rd : 1.0;
  cv::Vec3d d(xd * s, yd * s, 1.0);
  return d / cv::norm(d);
}

void parallel_rows(int h, int threads, const std::function<void(int)>& f) {
  int n = threads > 0 ? threads : int(std::max(1u, std::thread::hardware_concurrency()));
  n = std::min(n, std::max(h, 1));
  std::atomic<int> next{0};
  auto work = [&] {
    for (int y; (y = next.fetch_add(1)) < h;) f(y);
  };
  std::vector<std::thread> pool;
  for (int i = 1; i < n; ++i) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
}

}  // namespace envmap
