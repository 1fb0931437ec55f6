#include "masks.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/imgproc.hpp>

namespace envmap {

namespace {

// Rim pixels are near-black; compressed video lifts them a little, so a fixed low threshold above
// the codec's noise floor separates them from even dark tissue inside the circle.
constexpr int kDarkLevel = 28;

struct Circle {
  cv::Point2d c;
  double r = 0;
};

bool circle_from_3(const cv::Point2d& a, const cv::Point2d& b, const cv::Point2d& c, Circle& out) {
  double d = 2 * (a.x * (b.y - c.y) + b.x * (c.y - a.y) + c.x * (a.y - b.y));
  if (std::abs(d) < 1e-9) return false;
  double a2 = a.dot(a), b2 = b.dot(b), c2 = c.dot(c);
  out.c.x = (a2 * (b.y - c.y) + b2 * (c.y - a.y) + c2 * (a.y - b.y)) / d;
  out.c.y = (a2 * (c.x - b.x) + b2 * (a.x - c.x) + c2 * (b.x - a.x)) / d;
  out.r = std::hypot(a.x - out.c.x, a.y - out.c.y);
  return true;
}

// Algebraic (Kasa) least-squares circle: x^2 + y^2 + D x + E y + F = 0.
bool fit_circle(const std::vector<cv::Point2d>& pts, Circle& out) {
  if (pts.size() < 3) return false;
  cv::Mat A(int(pts.size()), 3, CV_64F), b(int(pts.size()), 1, CV_64F);
  for (int i = 0; i < int(pts.size()); ++i) {
    A.at<double>(i, 0) = pts[i].x;
    A.at<double>(i, 1) = pts[i].y;
    A.at<double>(i, 2) = 1;
    b.at<double>(i) = -(pts[i].x * pts[i].x + pts[i].y * pts[i].y);
  }
  cv::Mat x;
  if (!cv::solve(A, b, x, cv::DECOMP_SVD)) return false;
  double D = x.at<double>(0), E = x.at<double>(1), F = x.at<double>(2);
  out.c = {-D / 2, -E / 2};
  double r2 = out.c.dot(out.c) - F;
  if (!(r2 > 0)) return false;
  out.r = std::sqrt(r2);
  return true;
}

}  // namespace

FieldStop detect_field_stop(const cv::Mat3b& frame) {
  FieldStop none;
  if (frame.empty()) return none;
  // Analyse at about 640 px on the long side: the edge lands within ~1 px of full resolution on
  // 720p, and a ray walk at this size is cheap enough for every frame of a clip.
  double scale = std::min(1.0, 640.0 / std::max(frame.cols, frame.rows));
  cv::Mat3b small;
  cv::resize(frame, small, cv::Size(), scale, scale, cv::INTER_AREA);
  cv::Mat1b gray;
  cv::cvtColor(small, gray, cv::COLOR_BGR2GRAY);
  cv::Mat1b dark = gray < kDarkLevel;
  const int w = gray.cols, h = gray.rows;

  // A rim darkens the corners; without dark corners there is nothing to fit.
  int dark_corners = 0;
  const int cs = std::max(2, std::min(w, h) / 20);
  for (int cy : {0, h - cs})
    for (int cx : {0, w - cs}) {
      cv::Mat1b patch = dark(cv::Rect(cx, cy, cs, cs));
      if (cv::countNonZero(patch) > 0.8 * cs * cs) ++dark_corners;
    }
  if (dark_corners < 2) return none;

  // Walk rays from the border towards the centre; the first run of lit pixels is the rim edge.
  // Rays that leave the image while still lit (circle clipped by the frame) give no point.
  const cv::Point2d centre(w / 2.0, h / 2.0);
  const int rays = 180, run = 3;
  std::vector<cv::Point2d> pts;
  for (int i = 0; i < rays; ++i) {
    double a = 2 * CV_PI * i / rays;
    cv::Point2d d(std::cos(a), std::sin(a));
    double tx = std::abs(d.x) > 1e-9 ? ((d.x > 0 ? w - 1 : 0) - centre.x) / d.x : 1e9;
    double ty = std::abs(d.y) > 1e-9 ? ((d.y > 0 ? h - 1 : 0) - centre.y) / d.y : 1e9;
    int tmax = int(std::floor(std::min(tx, ty)));
    auto is_dark = [&](int t) {
      int x = std::clamp(int(std::lround(centre.x + d.x * t)), 0, w - 1);
      int y = std::clamp(int(std::lround(centre.y + d.y * t)), 0, h - 1);
      return dark(y, x) != 0;
    };
    if (!is_dark(tmax)) continue;
    int lit = 0;
    for (int t = tmax; t >= 0; --t) {
      if (is_dark(t)) {
        lit = 0;
        continue;
      }
      if (++lit == run) {
        double te = t + run - 0.5;  // edge between the last dark and the first lit pixel
        pts.push_back(centre + d * te);
        break;
      }
    }
  }
  if (pts.size() < 12) return none;

  // RANSAC over deterministic triples (fixed seed): instruments and dark tissue touching the rim
  // give outlying edge points.
  cv::RNG rng(12345);
  const double tol = std::max(1.5, 0.01 * std::max(w, h));
  Circle best;
  size_t best_inliers = 0;
  for (int it = 0; it < 300; ++it) {
    int i = rng.uniform(0, int(pts.size())), j = rng.uniform(0, int(pts.size())), k = rng.uniform(0, int(pts.size()));
    if (i == j || j == k || i == k) continue;
    Circle c;
    if (!circle_from_3(pts[i], pts[j], pts[k], c)) continue;
    if (c.r < 0.2 * std::min(w, h) || c.r > 1.5 * std::max(w, h)) continue;
    size_t n = 0;
    for (const auto& p : pts) n += std::abs(std::hypot(p.x - c.c.x, p.y - c.c.y) - c.r) < tol;
    if (n > best_inliers) {
      best_inliers = n;
      best = c;
    }
  }
  // Dark tissue touching the rim pulls some rays inwards, so a third of the rays on the circle is
  // enough, provided they surround it (3 of 4 quadrants): a short arc could fit anything.
  if (best_inliers < std::max<size_t>(12, pts.size() * 35 / 100)) return none;
  std::vector<cv::Point2d> inl;
  int quadrants[4] = {0, 0, 0, 0};
  for (const auto& p : pts)
    if (std::abs(std::hypot(p.x - best.c.x, p.y - best.c.y) - best.r) < tol) {
      inl.push_back(p);
      ++quadrants[(p.x >= best.c.x ? 1 : 0) + (p.y >= best.c.y ? 2 : 0)];
    }
  int covered = 0;
  for (int q : quadrants) covered += q >= 3;
  if (covered < 3) return none;
  Circle fine;
  if (fit_circle(inl, fine)) best = fine;

  // Confirm: what lies outside the circle must be mostly dark, or this is not a field stop.
  cv::Mat1b outside(h, w, uchar(255));
  cv::circle(outside, cv::Point(int(std::lround(best.c.x)), int(std::lround(best.c.y))), int(std::lround(best.r)), cv::Scalar(0), cv::FILLED);
  int n_out = cv::countNonZero(outside);
  if (n_out < 0.02 * w * h) return none;  // the circle covers (nearly) the whole frame
  cv::Mat1b dark_out;
  cv::bitwise_and(dark, outside, dark_out);
  if (cv::countNonZero(dark_out) < 0.85 * n_out) return none;

  FieldStop s;
  s.found = true;
  s.centre = cv::Point2f(float((best.c.x + 0.5) / scale - 0.5), float((best.c.y + 0.5) / scale - 0.5));
  s.radius = float(best.r / scale);
  return s;
}

cv::Mat1b field_stop_mask(const cv::Size& size, const FieldStop& stop) {
  if (!stop.found) return cv::Mat1b(size, uchar(255));
  cv::Mat1b m(size, uchar(0));
  // The rim edge is blurred and carries a bright flare ring a few pixels wide: keep a margin of
  // 1.5% of the radius (at least 3 px), which also covers the fit's own error.
  float r = stop.radius - std::max(3.0f, 0.015f * stop.radius);
  if (r > 0) cv::circle(m, cv::Point(int(std::lround(stop.centre.x)), int(std::lround(stop.centre.y))), int(std::lround(r)), cv::Scalar(255), cv::FILLED);
  return m;
}

cv::Mat1b highlight_mask(const cv::Mat3b& frame) {
  if (frame.empty()) return cv::Mat1b();
  // Specular glare clips all three channels: its darkest channel is near white. Tissue is red, so
  // bright tissue keeps a low blue/green and is not taken.
  std::vector<cv::Mat1b> ch;
  cv::split(frame, ch);
  cv::Mat1b lo = cv::min(ch[0], cv::min(ch[1], ch[2]));
  cv::Mat1b glare = lo >= 230;
  // Dilate: the halo around a highlight is blown out too and would mislead features and blending.
  int r = std::max(2, int(std::lround(0.008 * std::max(frame.cols, frame.rows))));
  cv::dilate(glare, glare, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * r + 1, 2 * r + 1)));
  cv::Mat1b m;
  cv::bitwise_not(glare, m);
  return m;
}

cv::Mat1b border_band_mask(const cv::Mat3b& frame) {
  if (frame.empty()) return cv::Mat1b();
  cv::Mat1b gray;
  cv::cvtColor(frame, gray, cv::COLOR_BGR2GRAY);
  const int w = gray.cols, h = gray.rows;
  cv::Mat1b m(gray.size(), uchar(255));
  // Rows (columns) from each edge whose central half is all but entirely dark, at most a quarter
  // of the frame; then 2 px more, for the blurred step into the picture. (Along a field stop's
  // sides the first lit pixels end the band: the circle's own mask covers the rest.) Dark means
  // dark against the picture, too: in an underexposed frame every row is below kDarkLevel, and
  // without that the band would take a quarter of the frame from each side.
  if (w < 4 || h < 4) return m;
  const double picture = cv::mean(gray(cv::Rect(w / 4, h / 4, std::max(1, w / 2), std::max(1, h / 2))))[0];
  const cv::Mat1b dark = gray < std::min(double(kDarkLevel), 0.5 * picture);
  auto mostly_dark = [&](const cv::Mat1b& line) { return cv::countNonZero(line) >= 0.95 * double(line.total()); };
  auto dark_row = [&](int y) { return mostly_dark(dark(cv::Rect(w / 4, y, std::max(1, w / 2), 1))); };
  auto dark_col = [&](int x) { return mostly_dark(dark(cv::Rect(x, h / 4, 1, std::max(1, h / 2)))); };
  int top = 0, bottom = 0, left = 0, right = 0;
  while (top < h / 4 && dark_row(top)) ++top;
  while (bottom < h / 4 && dark_row(h - 1 - bottom)) ++bottom;
  while (left < w / 4 && dark_col(left)) ++left;
  while (right < w / 4 && dark_col(w - 1 - right)) ++right;
  auto band = [](int n) { return n > 0 ? n + 2 : 0; };
  if (top) m.rowRange(0, std::min(h, band(top))).setTo(0);
  if (bottom) m.rowRange(std::max(0, h - band(bottom)), h).setTo(0);
  if (left) m.colRange(0, std::min(w, band(left))).setTo(0);
  if (right) m.colRange(std::max(0, w - band(right)), w).setTo(0);
  return m;
}

cv::Mat1b validity_mask(const cv::Mat3b& frame) {
  if (frame.empty()) return cv::Mat1b();
  cv::Mat1b m = field_stop_mask(frame.size(), detect_field_stop(frame));
  cv::bitwise_and(m, highlight_mask(frame), m);
  cv::bitwise_and(m, border_band_mask(frame), m);
  return m;
}

}  // namespace envmap
