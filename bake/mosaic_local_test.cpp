// The global method's local refinement (mosaic_local.h): smooth per-frame fields that take up the
// parallax a global map leaves, solved from matches alone.
#include <cmath>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "mosaic_local.h"

namespace envmap {
namespace {

const cv::Size kSize(640, 480);

// A frame's true map to the reference: its homography after a smooth displacement `amp` px, the
// kind depth variation leaves when the camera also translates.
struct TrueFrame {
  cv::Matx33d H;
  double amp = 0, phase = 0;
  double waves = 1;  // half periods across the frame
  cv::Point2d field(const cv::Point2d& x) const {
    return {amp * std::sin(waves * CV_PI * x.x / kSize.width + phase), 0.6 * amp * std::cos(waves * CV_PI * x.y / kSize.height + phase)};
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

Case make_case(double amp, double waves = 1) {
  Case c;
  c.frames = {{cv::Matx33d::eye(), 0, 0}, {shift(150, 20, 0.03), amp, 0.4, waves}, {shift(300, -10, -0.02), amp, 1.1, waves}};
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

// A 13 x 10 field whose node at frame pixel (u, v) holds f(u, v).
template <typename F> LocalWarp field_of(F f) {
  LocalWarp w{kSize, 13, 10, std::vector<cv::Vec2d>(130)};
  for (int y = 0; y < 10; ++y)
    for (int x = 0; x < 13; ++x) w.d[y * 13 + x] = f(x * (kSize.width - 1.0) / 12, y * (kSize.height - 1.0) / 9);
  return w;
}

// Every (dx, dy)-th canvas pixel of `roi` whose remap-table entry `keep` accepts maps back onto
// itself within `tol` px; returns how many were checked.
// A prior (depth's parallax) is where a field starts and what holds it where no match reaches:
// frame 2 is matched only with frame 1, over part of it; beyond, it keeps the prior.
TEST(LocalRefine, APriorHoldsTheFieldWhereNoMatchReaches) {
  const Case c = make_case(4.0);
  const std::vector<PairObservations> obs = {c.obs[0], c.obs[1]};  // (0, 1) and (1, 2)
  std::vector<LocalWarp> prior(3);
  for (int i : {1, 2})
    prior[i] = field_of([&](double u, double v) {
      const cv::Point2d d = c.frames[i].field({u, v});
      return cv::Vec2d(d.x, d.y) + cv::Vec2d(6, -3);  // the truth, offset by a constant
    });
  const LocalRefinement without = refine_locally(c.global, c.active, 0, obs, kSize, LocalRefineOptions{});
  const LocalRefinement with = refine_locally(c.global, c.active, 0, obs, kSize, LocalRefineOptions{}, &prior);
  EXPECT_LT(with.rms, 0.1);  // the matches still decide where they reach
  // Frame 2's right edge: no frame sees it, its prior's offset stays; without a prior it stays near zero.
  const cv::Vec2d edge_with = with.warps[2].at(kSize.width - 1, kSize.height / 2);
  const cv::Vec2d edge_prior = prior[2].at(kSize.width - 1, kSize.height / 2);
  const cv::Vec2d edge_without = without.warps[2].at(kSize.width - 1, kSize.height / 2);
  EXPECT_LT(cv::norm(edge_with - edge_prior), 1.5) << edge_with << " against the prior " << edge_prior;
  EXPECT_GT(cv::norm(edge_without - edge_prior), 4.0) << edge_without;
}

template <typename Keep>
int check_tables_invert(const cv::Matx33d& H, const LocalWarp& w, const cv::Rect& roi, int dx, int dy, double tol, Keep keep) {
  cv::Mat1f mx, my;
  local_warp_maps(H, w, roi, mx, my);
  int checked = 0;
  for (int y = 0; y < roi.height; y += dy)
    for (int x = 0; x < roi.width; x += dx) {
      if (!keep(mx(y, x), my(y, x))) continue;
      const cv::Point2d back = map_to_reference(H, w, {mx(y, x), my(y, x)});
      EXPECT_NEAR(back.x, x + roi.x, tol);
      EXPECT_NEAR(back.y, y + roi.y, tol);
      ++checked;
    }
  return checked;
}

// Newton's inverse holds where the plain fixed point (6 steps) would not: a field of slope 0.8.
TEST(LocalRefine, RemapTablesInvertASteepField) {
  const LocalWarp w = field_of([](double u, double v) { return cv::Vec2d(0.8 * u - 200, -0.3 * v); });
  ASSERT_EQ(implausible_warp(w, 1.0, 0.9), "");
  const int checked = check_tables_invert(shift(10, 5), w, cv::Rect(0, 0, 700, 420), 31, 29, 0.02,
                                          [](float mx, float) { return mx >= 0; });
  EXPECT_GT(checked, 50);
}

// The fixed-point tables the compositing remaps through are convertMaps' conversion of the float
// maps, entry for entry (outside the frame included), and remap gives the same image through both.
TEST(LocalRefine, FixedPointTablesEqualTheConvertedMaps) {
  const LocalWarp w = field_of([](double u, double v) { return cv::Vec2d(0.02 * u + 3 * std::sin(v / 50), -0.01 * v + 2); });
  const cv::Matx33d H = shift(40.3, -12.7, 0.05);
  const cv::Rect roi(-20, -30, 720, 560);  // reaches past the frame: -1 entries too
  cv::Mat1f mx, my;
  local_warp_maps(H, w, roi, mx, my);
  cv::Mat xy_ref, frac_ref, xy, frac;
  cv::convertMaps(mx, my, xy_ref, frac_ref, CV_16SC2);
  local_warp_tables(H, w, roi, xy, frac);
  ASSERT_EQ(xy.type(), xy_ref.type());
  ASSERT_EQ(frac.type(), frac_ref.type());
  EXPECT_EQ(cv::norm(xy, xy_ref, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(frac, frac_ref, cv::NORM_INF), 0);
  EXPECT_GT(cv::countNonZero(mx < 0), 1000);  // the outside was exercised
  // and the frame's edge half pixel, where rounding toward zero and the table's floor differ
  EXPECT_GT(cv::countNonZero((mx >= -0.5f) & (mx < 0)), 0);
  cv::Mat1b src(kSize);
  cv::randu(src, 0, 256);
  cv::Mat a, b;
  cv::remap(src, a, mx, my, cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
  cv::remap(src, b, xy, frac, cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0);
}

// A field along both axes at once: D = A x with A a rotation-like shear (spectral radius 0.58,
// det(I + A) = 0.74). Newton holds; the plain fixed point would still be 4 % of the way off.
TEST(LocalRefine, RemapTablesInvertAShearingField) {
  const LocalWarp w = field_of([](double u, double v) {
    u -= 320;
    v -= 240;
    return cv::Vec2d(-0.3 * u + 0.5 * v, -0.5 * u - 0.3 * v);
  });
  ASSERT_EQ(implausible_warp(w, 1.0, 0.9), "");
  // Within 8 px of the frame's border the field is clamped (constant beyond it), and the
  // tables, exact on a 4 px lattice, interpolate across that bend.
  const int checked = check_tables_invert(cv::Matx33d::eye(), w, cv::Rect(-200, -200, 1000, 900), 29, 23, 0.02, [](float mx, float my) {
    return !(mx < 8 || my < 8 || mx > kSize.width - 9 || my > kSize.height - 9);
  });
  EXPECT_GT(checked, 50);
}

// Each axis' slope under the bound, the frame folded all the same: two columns (-0.6, -0.6) of
// length 0.85 make det(I + J) = 0.16 - 0.36 < 0.
TEST(LocalRefine, AFoldWithinTheSlopeBoundIsNamed) {
  const LocalWarp w = field_of([](double u, double v) { return cv::Vec2d(-0.6 * (u + v), -0.6 * (u + v)); });
  const std::string why = implausible_warp(w, 10.0, 0.9);
  EXPECT_NE(why.find("fold"), std::string::npos) << why;
  EXPECT_NE(why.find("determinant"), std::string::npos) << why;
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


// A frame seen through a strongly perspective map (its right edge near the horizon line) whose
// field must move it towards that line: the linearised step overshoots where the map steepens.
Case perspective_case(double dx) {
  Case c;
  const cv::Matx33d P(1, 0, 0, 0, 1, 0, -0.0014, 0, 1);  // the horizon at x = 714 px
  c.frames = {{cv::Matx33d::eye(), 0, 0}, {P, 0, 0}};
  PairObservations o;
  o.i = 0;
  o.j = 1;
  for (int y = 10; y < kSize.height; y += 20)
    for (int x = 10; x < kSize.width; x += 20) {
      const cv::Vec3d q = P * cv::Vec3d(x + dx, y, 1);
      o.p.emplace_back(float(q[0] / q[2]), float(q[1] / q[2]));  // in the reference
      o.q.emplace_back(float(x), float(y));
    }
  c.obs = {o};
  c.global = {cv::Matx33d::eye(), P};
  c.active.assign(2, true);
  return c;
}

TEST(LocalRefine, StepsThatRaiseTheCostAreNotTaken) {
  const Case c = perspective_case(60);
  const LocalRefinement r = refine_locally(c.global, c.active, 0, c.obs, kSize, LocalRefineOptions{});
  std::printf("rms %.3f px under the global map, %.3f px with the field; %zu rounds taken, %d steps rejected\n",
              r.rms_before, r.rms, r.costs.size() - 1, r.rejected_steps);
  EXPECT_GT(r.rejected_steps, 0) << "the case should make a full step overshoot";
  ASSERT_GE(r.costs.size(), 2u) << "a halved step still lowers the cost";
  for (size_t k = 1; k < r.costs.size(); ++k) EXPECT_LT(r.costs[k], r.costs[k - 1]) << "round " << k;
  EXPECT_LT(r.rms, r.rms_before);  // without the descent test the full steps left 451 px from 332
}

TEST(LocalRefine, UnconvergedConjugateGradientsAreCountedAndStillDescend) {
  const Case c = make_case(4.0);
  LocalRefineOptions o;
  o.cg_max_iterations = 3;
  const LocalRefinement r = refine_locally(c.global, c.active, 0, c.obs, kSize, o);
  EXPECT_GT(r.costs.size(), 1u);
  EXPECT_GE(r.cg_unconverged, int(r.costs.size()) - 1) << "every round stopped at the cap";
  for (size_t k = 1; k < r.costs.size(); ++k) EXPECT_LT(r.costs[k], r.costs[k - 1]) << "round " << k;
  EXPECT_LT(r.rms, r.rms_before);
  // At the default cap the same case converges every round.
  const LocalRefinement full = refine_locally(c.global, c.active, 0, c.obs, kSize, LocalRefineOptions{});
  EXPECT_EQ(full.cg_unconverged, 0);
  EXPECT_EQ(full.rejected_steps, 0);
}

// Parallax with finer structure than the default grid follows (five half periods across the
// frame): the finer grid fits it closer, and refine_to_bounds takes it where only an RMS bound
// is missed, and only there.
TEST(LocalRefine, AFinerGridIsTriedBeforeAFrameIsDroppedForItsRms) {
  const Case c = make_case(3.0, 5.0);
  const LocalRefineOptions o;
  LocalRefineOptions fine_grid = o;
  fine_grid.nodes_x = o.fine_nodes_x;
  fine_grid.nodes_y = o.fine_nodes_y;
  const LocalRefinement coarse = refine_locally(c.global, c.active, 0, c.obs, kSize, o);
  const LocalRefinement fine = refine_locally(c.global, c.active, 0, c.obs, kSize, fine_grid);
  const double coarse_worst = std::max(coarse.frame_rms[1], coarse.frame_rms[2]);
  const double fine_worst = std::max(fine.frame_rms[1], fine.frame_rms[2]);
  std::printf("worst frame RMS: %.3f px on %d x %d nodes, %.3f px on %d x %d\n", coarse_worst, o.nodes_x, o.nodes_y, fine_worst,
              o.fine_nodes_x, o.fine_nodes_y);
  ASSERT_LT(fine_worst, 0.8 * coarse_worst);
  // A bound between the two: the finer grid is taken, and its verdict is clean.
  const double between = 0.5 * (coarse_worst + fine_worst);
  FieldVerdict v;
  LocalRefinement r = refine_to_bounds(c.global, c.active, 0, c.obs, kSize, o, FieldBounds{0.05, 0.3, 1e9, between}, v);
  EXPECT_EQ(v.frame, -1) << v.why;
  EXPECT_EQ(r.warps[1].nx, o.fine_nodes_x);
  EXPECT_NEAR(r.rms, fine.rms, 1e-12);
  // A bound neither grid meets: the coarse refinement and its verdict stay.
  const FieldBounds tight{0.05, 0.3, 1e9, 0.5 * fine_worst};
  r = refine_to_bounds(c.global, c.active, 0, c.obs, kSize, o, tight, v);
  const FieldVerdict coarse_verdict = worst_field(coarse, c.active, 0, tight);
  EXPECT_EQ(v.frame, coarse_verdict.frame);
  EXPECT_EQ(v.why, coarse_verdict.why);
  EXPECT_TRUE(v.rms_only);
  EXPECT_EQ(r.warps[1].nx, o.nodes_x);
  // Too many matches past the outlier distance on the coarse grid: the frame is not given the
  // finer grid, though that one alone would meet every bound.
  LocalRefineOptions strict = o;
  strict.outlier_px = between;
  LocalRefineOptions strict_fine = fine_grid;
  strict_fine.outlier_px = between;
  const LocalRefinement cs = refine_locally(c.global, c.active, 0, c.obs, kSize, strict);
  const LocalRefinement fs = refine_locally(c.global, c.active, 0, c.obs, kSize, strict_fine);
  const double coarse_out = std::max(cs.frame_outliers[1], cs.frame_outliers[2]);
  const double fine_out = std::max(fs.frame_outliers[1], fs.frame_outliers[2]);
  ASSERT_GT(coarse_out, fine_out);
  const FieldBounds ob{0.05, 0.5 * (coarse_out + fine_out), between, 1e9};
  ASSERT_EQ(worst_field(fs, c.active, 0, ob).frame, -1);
  r = refine_to_bounds(c.global, c.active, 0, c.obs, kSize, strict, ob, v);
  EXPECT_GE(v.frame, 1);
  EXPECT_FALSE(v.rms_only);
  EXPECT_NE(v.why.find("inconsistent"), std::string::npos) << v.why;
  EXPECT_EQ(r.warps[1].nx, o.nodes_x);
}

// A refinement's figures for three frames besides the reference (frame 0), as refine_locally
// leaves them: plausible empty fields, no outliers, RMS within the bound.
LocalRefinement refined(int frames) {
  LocalRefinement r;
  r.warps.assign(frames, LocalWarp{});
  for (int i = 1; i < frames; ++i) r.warps[i] = LocalWarp{kSize, 3, 3, std::vector<cv::Vec2d>(9)};
  r.frame_rms.assign(frames, 0.5);
  r.frame_rms_before.assign(frames, 2.0);
  r.frame_outliers.assign(frames, 0.0);
  return r;
}

TEST(LocalRefine, TheWorstFrameIsDroppedNotTheFirst) {
  const std::vector<bool> active(4, true);
  const FieldBounds b{0.05, 0.3, 3.0, 1.0};
  LocalRefinement r = refined(4);
  EXPECT_EQ(worst_field(r, active, 0, b).frame, -1);
  // Outliers: frame 1 just over the bound, frame 3 far over it.
  r.frame_outliers[1] = 0.35;
  r.frame_outliers[3] = 0.6;
  FieldVerdict v = worst_field(r, active, 0, b);
  EXPECT_EQ(v.frame, 3) << v.why;
  EXPECT_NE(v.why.find("inconsistent: 60%"), std::string::npos) << v.why;
  // Not the reference, however bad, and not an inactive frame.
  std::vector<bool> without3 = active;
  without3[3] = false;
  EXPECT_EQ(worst_field(r, without3, 0, b).frame, 1);
  EXPECT_EQ(worst_field(r, active, 3, b).frame, 1);
  // An implausible field comes before any outlier fraction; of two, the one further past its bound.
  r.warps[1].d[4] = cv::Vec2d(40, 0);  // 40 px against 32
  r.warps[2].d[4] = cv::Vec2d(60, 0);
  v = worst_field(r, active, 0, b);
  EXPECT_EQ(v.frame, 2) << v.why;
  EXPECT_NE(v.why.find("implausible_warp"), std::string::npos) << v.why;
  // Residuals last: the largest RMS over the bound.
  r = refined(4);
  r.frame_rms[1] = 1.2;
  r.frame_rms[2] = 1.8;
  v = worst_field(r, active, 0, b);
  EXPECT_EQ(v.frame, 2) << v.why;
  EXPECT_NE(v.why.find("residual_too_high: 1.80 px"), std::string::npos) << v.why;
}

}  // namespace
}  // namespace envmap
