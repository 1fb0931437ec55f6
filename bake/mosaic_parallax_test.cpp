// The scope's motion in 3D (mosaic_parallax.h): a scope pivoting about a trocar inside a lumpy
// closed wall, matches made exact from the geometry, and what the solve must recover.
#include <cmath>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "mosaic_local.h"
#include "mosaic_parallax.h"

namespace envmap {
namespace {

const cv::Size kSize(640, 480);
const cv::Matx33d kK(500, 0, 319.5, 0, 500, 239.5, 0, 0, 1);

// World = the reference camera's axes; the trocar one unit behind it on its axis (d_ref = 1).
// The wall: star-shaped about `centre`, radius 2.5 with smooth lumps, so that its depth varies
// over every view by a third.
struct Wall {
  cv::Vec3d centre{0, 0, 0.8};
  double radius(const cv::Vec3d& dir) const {
    return 2.5 * (1 + 0.15 * std::sin(3 * dir[0] + 1) * std::cos(2 * dir[1]) + 0.1 * dir[2]);
  }
  double inside(const cv::Vec3d& x) const { return cv::norm(x - centre) - radius(cv::normalize(x - centre)); }
  // Where the ray from `o` along `d` meets the wall (o inside): bisection on the sign change.
  cv::Vec3d hit(const cv::Vec3d& o, const cv::Vec3d& d) const {
    double lo = 0, hi = 20;
    for (int k = 0; k < 80; ++k) {
      const double m = 0.5 * (lo + hi);
      (inside(o + m * d) < 0 ? lo : hi) = m;
    }
    return o + 0.5 * (lo + hi) * d;
  }
};

struct Camera {
  cv::Matx33d R;  // world -> camera
  cv::Vec3d c;
  cv::Point2d project(const cv::Vec3d& X) const {
    const cv::Vec3d p = kK * (R * (X - c));
    return {p[0] / p[2], p[1] / p[2]};
  }
  bool sees(const cv::Vec3d& X) const {
    const cv::Vec3d p = R * (X - c);
    if (p[2] <= 0) return false;
    const cv::Point2d x = project(X);
    return x.x >= 0 && x.y >= 0 && x.x < kSize.width && x.y < kSize.height;
  }
  cv::Vec3d ray(const cv::Point2d& x) const { return cv::normalize(R.t() * (kK.inv() * cv::Vec3d(x.x, x.y, 1))); }
};

cv::Matx33d rotation(double yaw, double pitch, double roll) {
  cv::Matx33d a, b, c;
  cv::Rodrigues(cv::Vec3d(0, yaw, 0), a);
  cv::Rodrigues(cv::Vec3d(pitch, 0, 0), b);
  cv::Rodrigues(cv::Vec3d(0, 0, roll), c);
  return a * b * c;  // camera -> world
}

struct Scene {
  Wall wall;
  std::vector<Camera> cams;
  std::vector<double> insertion;
  std::vector<PairObservations> obs;
};

// Five frames of a yaw sweep about the trocar, the reference (2) in the middle, insertions
// changing by up to 30 %. Matches: the wall points on a grid of directions that both frames see.
Scene make_scene() {
  Scene s;
  const cv::Vec3d shaft(0, 0, 1), trocar = -shaft;
  const double yaw[5] = {-0.30, -0.15, 0, 0.14, 0.29}, pitch[5] = {0.03, -0.02, 0, 0.02, -0.03};
  s.insertion = {1.3, 0.85, 1.0, 1.15, 0.9};
  for (int i = 0; i < 5; ++i) {
    const cv::Matx33d to_world = i == 2 ? cv::Matx33d::eye() : rotation(yaw[i], pitch[i], 0.02 * (i - 2));
    s.cams.push_back({to_world.t(), trocar + s.insertion[i] * (to_world * shaft)});
  }
  for (auto [i, j] : {std::pair{0, 1}, {1, 2}, {2, 3}, {3, 4}, {0, 2}, {2, 4}}) {
    PairObservations o;
    o.i = i;
    o.j = j;
    for (int y = 8; y < kSize.height; y += 17)
      for (int x = 8; x < kSize.width; x += 17) {
        const cv::Vec3d X = s.wall.hit(s.cams[i].c, s.cams[i].ray({double(x), double(y)}));
        if (!s.cams[j].sees(X)) continue;
        const cv::Point2d q = s.cams[j].project(X);
        o.p.emplace_back(float(x), float(y));
        o.q.emplace_back(float(q.x), float(q.y));
      }
    s.obs.push_back(o);  // exact matches: none for the epipolar-only set (PairObservations::ep)
  }
  return s;
}

// The starting layout a 2D adjustment gives: each frame's rotation alone.
std::vector<cv::Matx33d> rotation_maps(const Scene& s) {
  std::vector<cv::Matx33d> h;
  for (const Camera& c : s.cams) h.push_back(kK * c.R.t() * kK.inv());
  return h;
}

// Per pixel of frame f on a grid that another frame also sees (so that it can be triangulated):
// how far from where the reference camera sees the same wall point its mapped position lies
// (reference px), as the median and the 95th percentile.
std::pair<double, double> reference_error(const Scene& s, int f, const cv::Matx33d& H, const LocalWarp& w) {
  std::vector<double> e;
  const Camera& ref = s.cams[2];
  for (int y = 5; y < kSize.height; y += 20)
    for (int x = 5; x < kSize.width; x += 20) {
      const cv::Vec3d X = s.wall.hit(s.cams[f].c, s.cams[f].ray({double(x), double(y)}));
      if ((ref.R * (X - ref.c))[2] <= 0) continue;
      bool seen = false;
      for (size_t j = 0; j < s.cams.size(); ++j) seen = seen || (int(j) != f && s.cams[j].sees(X));
      if (!seen) continue;
      e.push_back(cv::norm(map_to_reference(H, w, {double(x), double(y)}) - ref.project(X)));
    }
  std::sort(e.begin(), e.end());
  return {e[e.size() / 2], e[e.size() * 95 / 100]};
}

TEST(ScopeMotion, RecoversTheInsertionsAndTheShaft) {
  const Scene s = make_scene();
  const std::vector<bool> active(5, true);
  const ScopeMotion m = solve_scope_motion(rotation_maps(s), active, 2, s.obs, kK, kSize, ScopeMotionOptions{});
  ASSERT_TRUE(m.ok) << m.why;
  EXPECT_LT(m.rms_px, 0.05);
  for (int i = 0; i < 5; ++i) EXPECT_NEAR(m.insertion[i], s.insertion[i], 0.01 * s.insertion[i]) << "frame " << i;
  EXPECT_LT(std::acos(std::min(1.0, m.shaft[2])), 0.5 * CV_PI / 180) << m.shaft;
  for (int i = 0; i < 5; ++i) EXPECT_LT(cv::norm(m.centre[i] - s.cams[i].c), 0.01) << "frame " << i;
}

// The point of it: the far frames' pixels land where the reference camera sees the same tissue,
// also where the reference never saw it; the 2D fields alone, fitted to the same matches, cannot
// say where that is.
TEST(ScopeMotion, PlacesWhatTheReferenceNeverSawWhereItsDepthPutsIt) {
  const Scene s = make_scene();
  const std::vector<bool> active(5, true);
  const std::vector<cv::Matx33d> maps = rotation_maps(s);
  const ScopeMotion m = solve_scope_motion(maps, active, 2, s.obs, kK, kSize, ScopeMotionOptions{});
  ASSERT_TRUE(m.ok) << m.why;
  LocalRefineOptions lo;
  lo.outlier_px = 1e9;
  const LocalRefinement flat = refine_locally(maps, active, 2, s.obs, kSize, lo);
  for (int f : {0, 4}) {
    const auto [depth_med, depth_p95] = reference_error(s, f, m.to_ref[f], m.warps[f]);
    const auto [flat_med, flat_p95] = reference_error(s, f, maps[f], flat.warps[f]);
    std::printf("frame %d: depth %.3f / %.3f px, 2D fields %.3f / %.3f px (median / p95)\n", f, depth_med, depth_p95, flat_med,
                flat_p95);
    EXPECT_LT(depth_med, 0.2) << "frame " << f;
    EXPECT_LT(depth_p95, 0.5) << "frame " << f;
    EXPECT_GT(flat_p95, 3 * depth_p95) << "frame " << f << ": the case should need depth";
  }
}

// Pure rotation (the trocar at the camera): no baseline, no parallax to find.
TEST(ScopeMotion, NoBaselineGivesNoField) {
  Scene s = make_scene();
  for (Camera& c : s.cams) c.c = cv::Vec3d(0, 0, 0);
  for (auto& o : s.obs) {
    o.p.clear();
    o.q.clear();
    for (int y = 8; y < kSize.height; y += 17)
      for (int x = 8; x < kSize.width; x += 17) {
        const cv::Vec3d X = s.cams[o.i].ray({double(x), double(y)}) * 3.0;
        if (!s.cams[o.j].sees(X)) continue;
        const cv::Point2d q = s.cams[o.j].project(X);
        o.p.emplace_back(float(x), float(y));
        o.q.emplace_back(float(q.x), float(q.y));
      }
  }
  const std::vector<bool> active(5, true);
  const ScopeMotion m = solve_scope_motion(rotation_maps(s), active, 2, s.obs, kK, kSize, ScopeMotionOptions{});
  // Either outcome is safe: no solve (the insertions and the shaft are then unobservable, and the
  // fields alone are used), or one whose fields are flat. A spurious parallax is not.
  std::printf("pure rotation: %s\n", m.ok ? "solved" : m.why.c_str());
  if (!m.ok) {
    EXPECT_NE(m.why.find("convergence"), std::string::npos) << m.why;
    return;
  }
  EXPECT_LT(m.rms_px, 0.05);
  for (int i : {0, 1, 3, 4}) EXPECT_LT(m.warps[i].max_displacement(), 0.2) << "frame " << i;
}

TEST(ScopeMotion, TooFewMatchesAreRefusedByName) {
  Scene s = make_scene();
  for (auto& o : s.obs) {
    o.p.resize(2);
    o.q.resize(2);
    o.ep.clear();
    o.eq.clear();
  }
  const ScopeMotion m = solve_scope_motion(rotation_maps(s), std::vector<bool>(5, true), 2, {s.obs[0]}, kK, kSize,
                                           ScopeMotionOptions{});
  EXPECT_FALSE(m.ok);
  EXPECT_NE(m.why.find("too few"), std::string::npos) << m.why;
}

// Dense matches on a pair with a known motion: frame 1 is frame 0 shifted by the 2D layout's
// (40, 6) px plus a smooth 6 px bump the layout does not know (a near organ's parallax). The flow
// must find the bump where both frames see the texture, inside the masks (eroded, as the pipeline
// does before it calls dense_matches).
TEST(DenseMatches, FindWhatTheLayoutMisses) {
  cv::Mat1f noise(kSize.height + 200, kSize.width + 200);
  cv::randu(noise, 0, 1);
  cv::GaussianBlur(noise, noise, cv::Size(0, 0), 2.0);
  cv::Mat1b texture;
  cv::normalize(noise, noise, 0, 255, cv::NORM_MINMAX);
  noise.convertTo(texture, CV_8U);
  auto bump = [](double x, double y) { return 6.0 * std::exp(-((x - 380) * (x - 380) + (y - 240) * (y - 240)) / (2 * 90.0 * 90)); };
  // Frame 0 sees texture(x + 100, y + 100); frame 1's pixel x shows frame 0's x + (40, 6) + bump.
  cv::Mat1b f0 = texture(cv::Rect(100, 100, kSize.width, kSize.height)).clone(), f1(kSize);
  for (int y = 0; y < kSize.height; ++y)
    for (int x = 0; x < kSize.width; ++x) {
      const double b = bump(x, y), sx = x + 100 + 40 + b, sy = y + 100 + 6;
      cv::Mat patch;
      cv::getRectSubPix(texture, cv::Size(1, 1), cv::Point2f(float(sx), float(sy)), patch);
      f1(y, x) = patch.at<uchar>(0, 0);
    }
  cv::Mat1b mask(kSize, 0);
  cv::circle(mask, {320, 240}, 230, 255, -1);
  cv::Mat1b eroded;
  cv::erode(mask, eroded, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(33, 33)));
  // The layout: both frames on the reference (frame 0), frame 1 shifted by (40, 6).
  const std::vector<cv::Matx33d> maps = {cv::Matx33d::eye(), cv::Matx33d(1, 0, 40, 0, 1, 6, 0, 0, 1)};
  PairObservations o;
  o.i = 0;
  o.j = 1;
  o.p = {{100, 100}};
  o.q = {{60, 94}};
  const std::vector<PairObservations> d = dense_matches({f0, f1}, {eroded, eroded}, maps, {true, true}, {o});
  ASSERT_EQ(d.size(), 1u);
  ASSERT_GT(d[0].p.size(), 500u);
  std::vector<double> err;
  for (size_t k = 0; k < d[0].p.size(); ++k) {
    const cv::Point2d p = d[0].p[k], q = d[0].q[k];
    // Frame 0's p shows texture(p + 100); frame 1's q shows texture(q + (140, 106) + bump(q)).
    const double bx = q.x + 140 + bump(q.x, q.y) - (p.x + 100), by = q.y + 106 - (p.y + 100);
    err.push_back(std::hypot(bx, by));
  }
  std::sort(err.begin(), err.end());
  std::printf("dense matches: %zu, error median %.3f px, p99 %.3f px\n", err.size(), err[err.size() / 2], err[err.size() * 99 / 100]);
  EXPECT_LT(err[err.size() / 2], 0.2);
  EXPECT_LT(err[err.size() * 99 / 100], 1.0);
}

}  // namespace
}  // namespace envmap
