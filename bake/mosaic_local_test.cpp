// The global method's local refinement (mosaic_local.h): smooth per-frame fields that take up the
// parallax a global map leaves, solved from matches alone.
#include <cmath>

#include <gtest/gtest.h>

#include "mosaic_local.h"

namespace envmap {
namespace {

const cv::Size kSize(640, 480);

// A frame's true map to the reference: its homography after a smooth displacement `amp` px, the
// kind depth variation leaves when the camera also translates.
struct TrueFrame {
  cv::Matx33d H;
  double amp = 0, phase = 0;
  cv::Point2d field(const cv::Point2d& x) const {
    return {amp * std::sin(CV_PI * x.x / kSize.width + phase), 0.6 * amp * std::cos(CV_PI * x.y / kSize.height + phase)};
  }
  cv::Point2d to_ref(const cv::Point2d& x) const {
    const cv::Point2d d = field(x);
    const cv::Vec3d p = H * cv::Vec3d(x.x + d.x, x.y + d.y, 1);
    return {p[0] / p[2], p[1] / p[2]};
  }
  // The frame pixel that lands on reference pixel r (fixed point of x = H^-1 r - field(x)).
  cv::Point2d from_ref(const cv::Point2d& r) const {
    const cv::Vec3d u = H.inv() * cv::Vec3d(r.x, r.y, 1);
    cv::Point2d x(u[0] / u[2], u[1] / u[2]);
    const cv::Point2d u2 = x;
    for (int k = 0; k < 50; ++k) x = u2 - field(x);
    return x;
  }
};

cv::Matx33d shift(double dx, double dy, double rot = 0) {
  const double c = std::cos(rot), s = std::sin(rot);
  return {c, -s, dx, s, c, dy, 0, 0, 1};
}

// Matches on a grid over frame i that frame j also sees, exact under the true maps.
PairObservations observe(int i, int j, const std::vector<TrueFrame>& f) {
  PairObservations o;
  o.i = i;
  o.j = j;
  for (int y = 10; y < kSize.height; y += 23)
    for (int x = 10; x < kSize.width; x += 23) {
      const cv::Point2d q = f[j].from_ref(f[i].to_ref({double(x), double(y)}));
      if (q.x < 0 || q.y < 0 || q.x >= kSize.width || q.y >= kSize.height) continue;
      o.p.emplace_back(float(x), float(y));
      o.q.emplace_back(float(q.x), float(q.y));
    }
  return o;
}

struct Case {
  std::vector<TrueFrame> frames;
  std::vector<PairObservations> obs;
  std::vector<cv::Matx33d> global;
  std::vector<bool> active;
};

Case make_case(double amp) {
  Case c;
  c.frames = {{cv::Matx33d::eye(), 0, 0}, {shift(150, 20, 0.03), amp, 0.4}, {shift(300, -10, -0.02), amp, 1.1}};
  for (auto [i, j] : {std::pair{0, 1}, {1, 2}, {0, 2}}) c.obs.push_back(observe(i, j, c.frames));
  for (const auto& f : c.frames) c.global.push_back(f.H);
  c.active.assign(3, true);
  return c;
}

TEST(LocalRefine, FieldsTakeUpParallaxTheGlobalMapsLeave) {
  const Case c = make_case(4.0);
  const LocalRefinement r = refine_locally(c.global, c.active, 0, c.obs, kSize, LocalRefineOptions{});
  std::printf("rms %.3f px under the global maps, %.3f px with fields\n", r.rms_before, r.rms);
  EXPECT_GT(r.rms_before, 1.5);  // the case really has parallax
  EXPECT_LT(r.rms, 0.1);
  for (int i : {1, 2}) EXPECT_LT(r.frame_rms[i], 0.1) << "frame " << i;
  // The maps found are the true ones, up to what bilinear nodes can represent, where matched:
  // frame 1 at its matches with frame 0 (obs[0] is the pair (0, 1)), frame 2 at those with frame 1.
  for (auto [frame, pair] : {std::pair{1, 0}, {2, 1}}) {
    double worst = 0;
    for (size_t k = 0; k < c.obs[pair].q.size(); k += 7) {
      const cv::Point2d q(c.obs[pair].q[k]);
      worst = std::max(worst, cv::norm(map_to_reference(c.global[frame], r.warps[frame], q) - c.frames[frame].to_ref(q)));
    }
    EXPECT_LT(worst, 0.5) << "frame " << frame;
  }
  EXPECT_TRUE(r.warps[0].empty());  // the reference fixes the gauge
}

TEST(LocalRefine, ExactGlobalMapsGetNoField) {
  const Case c = make_case(0.0);
  const LocalRefinement r = refine_locally(c.global, c.active, 0, c.obs, kSize, LocalRefineOptions{});
  EXPECT_LT(r.rms_before, 1e-3);
  for (int i : {1, 2}) EXPECT_LT(r.warps[i].max_displacement(), 1e-3);
}

TEST(LocalRefine, OutlierMatchesDoNotBendTheField) {
  Case c = make_case(0.0);
  // A tenth of one pair's matches moved 15 px (a moving instrument, a sliding highlight).
  auto& o = c.obs[0];
  for (size_t k = 0; k < o.q.size(); k += 10) o.q[k] += cv::Point2f(15, -8);
  const LocalRefinement r = refine_locally(c.global, c.active, 0, c.obs, kSize, LocalRefineOptions{});
  EXPECT_LT(r.warps[1].max_displacement(), 1.0) << "the Huber loss should leave the outliers unfitted";
}

TEST(LocalRefine, RemapTablesInvertTheFrameMap) {
  const Case c = make_case(4.0);
  const LocalRefinement r = refine_locally(c.global, c.active, 0, c.obs, kSize, LocalRefineOptions{});
  const cv::Matx33d canvas_from_ref = shift(40, 30);
  const cv::Rect roi(150, 40, 600, 480);
  cv::Mat1f mx, my;
  local_warp_maps(canvas_from_ref * c.global[1], r.warps[1], roi, mx, my);
  int checked = 0;
  for (int y = 0; y < roi.height; y += 37)
    for (int x = 0; x < roi.width; x += 41) {
      if (mx(y, x) < 0) continue;
      const cv::Point2d back = map_to_reference(canvas_from_ref * c.global[1], r.warps[1], {mx(y, x), my(y, x)});
      // Within a third of cv::remap's own resolution (it quantises map coordinates to 1/32 px);
      // the tables are exact on a 4 px lattice and interpolated between.
      EXPECT_NEAR(back.x, x + roi.x, 0.01);
      EXPECT_NEAR(back.y, y + roi.y, 0.01);
      ++checked;
    }
  EXPECT_GT(checked, 50);
}

TEST(LocalRefine, ImplausibleFieldsAreNamed) {
  LocalWarp w{kSize, 3, 3, std::vector<cv::Vec2d>(9)};
  EXPECT_EQ(implausible_warp(w, 0.05), "");
  w.d[4] = cv::Vec2d(40, 0);  // 40 px > 5% of 640
  EXPECT_NE(implausible_warp(w, 0.05).find("implausible_warp"), std::string::npos);
  w.d[4] = cv::Vec2d(0, 0);
  w.d[1] = cv::Vec2d(170, 0);  // within a generous bound, but its slope folds the frame
  EXPECT_NE(implausible_warp(w, 0.5).find("fold"), std::string::npos);
}

}  // namespace
}  // namespace envmap
