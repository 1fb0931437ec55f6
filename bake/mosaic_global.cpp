// Mosaic stage 4, the global registration: chain, loop closures, adjustment and the frames it
// drops, then the local refinement, gains and blend (mosaic_global.h).
#include "mosaic_global.h"

#include <malloc.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <optional>
#include <tuple>

#include <opencv2/imgproc.hpp>

#include "mosaic_blend.h"
#include "mosaic_exposure.h"
#include "mosaic_features.h"
#include "mosaic_local.h"
#include "mosaic_parallax.h"
#include "mosaic_pairs.h"

namespace envmap {

using Clock = std::chrono::steady_clock;
static double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// Fraction of a grid over frame j that lands inside frame i under the current chain.
static double predicted_overlap(const cv::Matx33d& j_to_i, cv::Size size) {
  int inside = 0, total = 0;
  for (int gy = 0; gy < 5; ++gy)
    for (int gx = 0; gx < 5; ++gx) {
      const cv::Vec3d p = j_to_i * cv::Vec3d((gx + 0.5) * size.width / 5, (gy + 0.5) * size.height / 5, 1);
      ++total;
      if (p[2] > 0 && p[0] / p[2] >= 0 && p[0] / p[2] < size.width && p[1] / p[2] >= 0 && p[1] / p[2] < size.height) ++inside;
    }
  return double(inside) / total;
}

static std::string model_name(MotionModel m) {
  return m == MotionModel::kRotation ? "rotation" : m == MotionModel::kRotationZoom ? "rotation+zoom" : m == MotionModel::kAffine ? "affine" : "homography";
}

// The reference becomes the registered frame nearest the middle of the chain's layout. The mosaic
// is drawn in the reference's image plane, where a frame turned by theta from it is stretched by
// about 1/cos^2 theta: from the first frame of a one-way sweep the far frames are stretched twice as
// much (on a 25-frame cavity sweep they folded behind the plane), from the middle half as far.
static void rebase_on_central_frame(MosaicResult& r, cv::Size size) {
  const cv::Vec3d centre(size.width / 2.0, size.height / 2.0, 1);
  cv::Point2d mean(0, 0);
  int count = 0;
  std::vector<cv::Point2d> at(r.to_ref.size());
  for (size_t i = 0; i < r.to_ref.size(); ++i) {
    if (!r.dropped[i].empty()) continue;
    const cv::Vec3d p = r.to_ref[i] * centre;
    if (!(p[2] > 0)) continue;  // folded behind the old reference: no place in its plane
    at[i] = {p[0] / p[2], p[1] / p[2]};
    mean += at[i];
    ++count;
  }
  if (count == 0) return;
  mean *= 1.0 / count;
  int best = r.reference;
  for (size_t i = 0; i < r.to_ref.size(); ++i)
    if (r.dropped[i].empty() && (r.to_ref[i] * centre)[2] > 0 && cv::norm(at[i] - mean) < cv::norm(at[best] - mean)) best = int(i);
  const cv::Matx33d to_new = r.to_ref[best].inv();
  for (auto& h : r.to_ref) h = to_new * h;
  r.reference = best;
}

// What the fields may start from: depth (mosaic_parallax.h) needs the camera.
struct LocalPlacement {
  bool use_depth = false;
  std::string why_not;  // with --depth on, why it is not tried ("" when it is, or when off)
  cv::Matx33d K;
  const std::vector<cv::Mat1b>* grey = nullptr;   // the frames, for dense_matches
  const std::vector<cv::Mat1b>* masks = nullptr;
};

// How depth went: what summary.json's `depth` reports.
struct DepthOutcome {
  std::string note;  // "" when not tried
  bool used = false;
  std::vector<double> insertion;  // per input frame, the reference's = 1 (empty unless solved)
  cv::Vec3d shaft;
};

static ScopeMotionOptions depth_options(double bound) {
  ScopeMotionOptions so;
  so.huber_px = bound;
  return so;
}

// The scope's motion in 3D (mosaic_parallax.h), for the fields to follow where no match reaches;
// none (empty fields) without a known camera, for a homography layout, or where it cannot be solved.
static std::vector<LocalWarp> depth_prior(const std::vector<cv::Matx33d>& est, const std::vector<bool>& active, int reference,
                                          const std::vector<PairObservations>& obs, cv::Size size, const LocalPlacement& p,
                                          double bound, const MosaicOptions& o, DepthOutcome& d) {
  d = DepthOutcome{};
  if (!p.use_depth) {
    if (!p.why_not.empty()) d.note = "depth: not tried (" + p.why_not + ")";
    return {};
  }
  const ScopeMotionOptions so = depth_options(bound);
  const std::vector<PairObservations> dense = dense_matches(*p.grey, *p.masks, est, active, obs);
  const ScopeMotion m = solve_scope_motion(est, active, reference, obs, p.K, size, so, &dense);
  char buf[300];
  if (!m.ok) {
    d.note = "depth: not solved (" + m.why + ")";
    return {};
  }
  std::snprintf(buf, sizeof buf, "depth: %d points reproject to %.3f px RMS, %.1f%% beyond (%d iterations), the shaft at (%.3f, %.3f, %.3f) in camera axes",
                m.points, m.rms_px, 100 * m.outlier_fraction, m.iterations, m.shaft[0], m.shaft[1], m.shaft[2]);
  d.note = buf;
  // The matches must hold the solve itself, not only the fields that follow it: a motion the
  // scope cannot make (a planar slide) can fit a few px off everywhere.
  if (!(m.rms_px <= bound) || !(m.outlier_fraction <= o.max_outlier_fraction)) {
    d.note += "; not used: the reprojection misses the bounds";
    return {};
  }
  if (std::all_of(m.warps.begin(), m.warps.end(), [](const LocalWarp& w) { return w.empty(); })) {
    d.note += "; not used: no frame had a depth field";
    return {};
  }
  d.insertion = m.insertion;
  for (size_t i = 0; i < active.size(); ++i)
    if (!active[i]) d.insertion[i] = 0;
  d.shaft = m.shaft;
  return m.warps;
}

// After the adjustment, the per-frame fields (into `local`) and the worst frame they leave above
// the bounds, with why; (-1, "") when every frame fits. With depth the fields start from it and
// are held to it; where that misses any bound, the fields are solved again alone (refine_to_bounds:
// on the finer grid too, where only an RMS is missed).
static std::pair<int, std::string> worst_after_local(const std::vector<cv::Matx33d>& est, const std::vector<bool>& active,
                                                     int reference, const std::vector<PairObservations>& obs, cv::Size size,
                                                     const MosaicOptions& o, double bound, const LocalPlacement& p,
                                                     LocalRefinement& local, DepthOutcome& d) {
  LocalRefineOptions lo;
  lo.huber_px = bound;
  lo.outlier_px = 3 * bound;
  const FieldBounds fb{o.max_warp_fraction, o.max_outlier_fraction, lo.outlier_px, bound};
  const std::vector<LocalWarp> prior = depth_prior(est, active, reference, obs, size, p, bound, o, d);
  if (!prior.empty()) {
    LocalRefineOptions dl = lo;
    dl.nodes_x = depth_options(bound).nodes_x;  // the prior's grid
    dl.nodes_y = depth_options(bound).nodes_y;
    local = refine_locally(est, active, reference, obs, size, dl, &prior);
    // The bound on how far a field moves pixels is for what the matches bend it by, off the
    // depth's parallax (tens of pixels on the cavity); folding is checked on the whole field.
    LocalRefinement off = local;
    std::string folds;
    for (size_t i = 0; i < prior.size(); ++i) {
      if (prior[i].empty() || off.warps[i].empty()) continue;
      for (size_t k = 0; k < prior[i].d.size(); ++k) off.warps[i].d[k] -= prior[i].d[k];
      const std::string f = implausible_warp(local.warps[i], 1.0, kDepthFoldSlope);
      if (folds.empty() && !f.empty()) folds = f;
    }
    const FieldVerdict v = worst_field(off, active, reference, fb);
    if (v.frame < 0 && folds.empty()) {
      d.used = true;
      return {-1, ""};
    }
    d.note += "; not used: with it " + (v.frame >= 0 ? v.why : folds);
  }
  FieldVerdict v;
  local = refine_to_bounds(est, active, reference, obs, size, lo, fb, v);
  return {v.frame, v.why};
}

namespace {
// What the chain and the loop closures build: the pairs' observations for the adjustment, the
// chain's own homographies (for the focal length), and which pairs the chain already tried.
struct PairGraph {
  std::vector<PairObservations> obs;
  std::vector<cv::Matx33d> chain_h;
  std::vector<std::vector<bool>> tried;
};
}  // namespace

// Why the chain cannot link a frame through `fit` with frame j ("" if it can).
static std::string chain_rejection(const PairFit& fit, const MosaicOptions& o, cv::Size size, const std::string& j_name) {
  if (fit.inliers < o.min_inliers) return "too_few_inliers: " + std::to_string(fit.inliers) + " homography inliers with " + j_name;
  if (fit.confirmed < o.min_inliers)
    return "too_few_confirmed: the refinement confirmed " + std::to_string(fit.confirmed) + " of the " + std::to_string(fit.tried) +
           " homography inliers it tried with " + j_name;
  return implausible_transform(fit.H, size, o);
}

// 1. The chain: each frame against the nearest earlier registered frame that fits (of the three
// before it). False, with the failure named, when fewer than two frames are registered.
static bool link_chain(const MosaicInput& input, const DetectedFeatures& features, const MosaicOptions& o, double px_scale,
                       MosaicResult& r, PairGraph& g) {
  const int n = int(input.frames.size());
  const cv::Size size = input.frames[0].image.size();
  g.tried.assign(n, std::vector<bool>(n, false));
  // Neighbours (i-1, i) are what the chain almost always takes: all fitted at once, in parallel.
  std::vector<PairFit> neighbour(n);
  cv::parallel_for_(cv::Range(1, std::max(n, 1)), [&](const cv::Range& range) {
    for (int i = range.start; i < range.end; ++i) neighbour[i] = fit_pair(i - 1, i, features, o, px_scale);
  });
  r.reference = 0;
  for (int i = 1; i < n; ++i) {
    std::string why;
    bool linked = false;
    for (int back = 1; back <= 3 && i - back >= 0 && !linked; ++back) {
      const int j = i - back;
      if (!r.dropped[j].empty()) continue;
      g.tried[j][i] = true;
      PairFit fit = back == 1 ? std::move(neighbour[i]) : fit_pair(j, i, features, o, px_scale);
      PairReport pr{j, i, fit.matches, fit.inliers, -1, "chain", int(fit.obs.p.size())};
      const std::string bad = chain_rejection(fit, o, size, input.frames[j].name);
      if (bad.empty()) {
        r.to_ref[i] = r.to_ref[j] * fit.H;
        g.chain_h.push_back(fit.H);
        g.obs.push_back(fit.obs);
        linked = true;
      } else {
        pr.note = "rejected: " + bad;
        if (why.empty()) why = bad;
      }
      r.pairs.push_back(pr);
    }
    if (!linked) r.dropped[i] = why.empty() ? "no_registration: no earlier frame to match" : why;
  }
  if (r.used_count() >= 2) return true;
  r.failure = "too_few_frames: fewer than 2 frames could be registered (" +
              (n > 1 && !r.dropped[1].empty() ? r.dropped[1] : std::string("see frames_rejected")) + ")";
  return false;
}

// The loop-closure pairs: every other pair the chain says overlaps, at power-of-two spacings only
// (2, 4, 8, ...): they hold the drift at every scale with n log n pairs, where a scope that hovers
// over one spot makes every pair overlap (190 pairs for the 20 lapchole stills: 5.5 s of matching).
static std::vector<std::pair<int, int>> loop_candidates(const MosaicResult& r, const PairGraph& g, cv::Size size) {
  const int n = int(r.to_ref.size());
  std::vector<std::pair<int, int>> loops;
  for (int i = 0; i < n; ++i)
    for (int j = i + 2; j < n; j = i + 2 * (j - i)) {
      if (!r.dropped[i].empty() || !r.dropped[j].empty() || g.tried[i][j]) continue;
      if (predicted_overlap(r.to_ref[i].inv() * r.to_ref[j], size) >= 0.3) loops.emplace_back(i, j);
    }
  return loops;
}

// A loop pair's note: "" when its fit is usable and its own homography agrees with the chain's
// `j_to_i` (else the match is a false one), or why it is unused.
static std::string loop_rejection(const PairFit& fit, const cv::Matx33d& j_to_i, const MosaicOptions& o, cv::Size size) {
  if (!fit.usable(o)) return fit.inliers < o.min_inliers ? "unused: too few inliers" : "unused: too few inliers confirmed by the refinement";
  double dev = 0;
  for (const cv::Vec3d& c : frame_corners(size)) {
    const cv::Vec3d a = fit.H * c, b = j_to_i * c;
    dev = std::max(dev, std::hypot(a[0] / a[2] - b[0] / b[2], a[1] / a[2] - b[1] / b[2]));
  }
  if (dev > 0.15 * size.width) return "unused: disagrees with the chain by " + std::to_string(int(dev)) + " px";
  return "";
}

// 2. Loop closures: they hold the chain's drift. The chain predicts where each feature lands, so
// their matching is guided (and runs in parallel).
static void close_loops(const DetectedFeatures& features, const MosaicOptions& o, double px_scale, MosaicResult& r,
                        PairGraph& g) {
  const cv::Size size = features.size;
  const std::vector<std::pair<int, int>> loops = loop_candidates(r, g, size);
  std::vector<PairFit> loop_fits(loops.size());
  cv::parallel_for_(cv::Range(0, int(loops.size())), [&](const cv::Range& range) {
    for (int k = range.start; k < range.end; ++k) {
      const auto [i, j] = loops[k];
      // The chain's prediction drifts with the number of links between the two frames: the
      // radius grows with it. A pair it cannot find is matched on its own, so that a pair can
      // still contradict the chain (the check in loop_rejection).
      const cv::Matx33d j_to_i = r.to_ref[i].inv() * r.to_ref[j];
      loop_fits[k] = fit_pair(i, j, features, o, px_scale, j_to_i, 20.0 * px_scale * std::sqrt(double(j - i)));
      if (!loop_fits[k].usable(o)) loop_fits[k] = fit_pair(i, j, features, o, px_scale);
    }
  });
  for (size_t k = 0; k < loops.size(); ++k) {
    const auto [i, j] = loops[k];
    const PairFit& fit = loop_fits[k];
    PairReport pr{i, j, fit.matches, fit.inliers, -1, "overlap", int(fit.obs.p.size())};
    const std::string bad = loop_rejection(fit, r.to_ref[i].inv() * r.to_ref[j], o, size);
    if (bad.empty()) g.obs.push_back(fit.obs);
    else pr.note = bad;
    r.pairs.push_back(pr);
  }
}

// 3. The focal length (the camera's, or estimated from the chain) and K.
static cv::Matx33d camera_of(const MosaicInput& input, const PairGraph& g, MosaicResult& r) {
  if (input.camera_known) {
    r.focal_px = input.camera.fx;
  } else {
    std::string how;
    r.focal_px = estimate_focal(g.chain_h, input.frames[0].image.size(), how);
    r.focal_estimated = true;
    r.notes.push_back(how);
  }
  return camera_matrix(input, r.focal_px);
}

namespace {
// What the adjustment leaves: the maps, the model they use, the frames still placed, and (with
// local refinement) the fields of the last round.
struct Adjustment {
  std::vector<cv::Matx33d> est;
  MotionModel model = MotionModel::kHomography;
  std::vector<bool> active;
  LocalRefinement local;
  DepthOutcome depth;  // the last round's
};
}  // namespace

// Where the rotation misses the bound under --model auto, the numbers decide: a pivoting scope
// fits a rotation; a translating one may need the homography. Only for a clearly better fit:
// with its eight degrees of freedom a homography always fits at least as well, and along a long
// pan that extra freedom is where drift lives. With the local fields, the scope's own motion
// (rotation + zoom) comes first: it places frames without the homography's freedom to tip them,
// and the fields take the parallax.
static void try_other_models(const std::vector<PairObservations>& obs, const cv::Matx33d& K, double huber, double placement,
                             const MosaicOptions& o, MosaicResult& r, Adjustment& a) {
  for (MotionModel next : {MotionModel::kRotationZoom, MotionModel::kHomography}) {
    if (next == MotionModel::kRotationZoom && !o.local_refine) continue;
    if (next == MotionModel::kHomography && a.model == MotionModel::kRotationZoom && r.residual_px <= placement) break;
    std::vector<cv::Matx33d> alt = r.to_ref;  // from the chain: the rotation fit is a poor start
    const double alt_rms = bundle_adjust(alt, a.active, r.reference, obs, next, K, huber, 50);
    if (alt_rms < 0.5 * r.residual_px) {
      r.notes.push_back(model_name(a.model) + " model residual " + std::to_string(r.residual_px) + " px; " + model_name(next) +
                        " model " + std::to_string(alt_rms) + " px: using the " + model_name(next) + " model");
      a.model = next;
      a.est = alt;
      r.residual_px = alt_rms;
    }
  }
}

// The worst frame under the global maps alone: the first implausible one, else the one whose own
// RMS exceeds `placement` most; (-1, "") when none.
static std::pair<int, std::string> worst_global_fit(const Adjustment& a, int reference, const std::vector<PairObservations>& obs,
                                                    cv::Size size, const MosaicOptions& o, double placement) {
  const int n = int(a.est.size());
  for (int i = 0; i < n; ++i) {
    if (!a.active[i] || i == reference) continue;
    const std::string bad = implausible_transform(a.est[i], size, o);
    if (!bad.empty()) return {i, bad};
  }
  std::vector<double> sq(n, 0), cnt(n, 0);
  for (const auto& ob : obs) {
    if (!a.active[ob.i] || !a.active[ob.j]) continue;
    const double e = pair_rms(ob, a.est);
    for (int f : {ob.i, ob.j}) { sq[f] += e * e * ob.p.size(); cnt[f] += ob.p.size(); }
  }
  int worst = -1;
  double worst_rms = placement;
  for (int i = 0; i < n; ++i) {
    if (!a.active[i] || i == reference || cnt[i] == 0) continue;
    const double e = std::sqrt(sq[i] / cnt[i]);
    if (e > worst_rms) { worst_rms = e; worst = i; }
  }
  if (worst < 0) return {-1, ""};
  char buf[160];
  std::snprintf(buf, sizeof buf, "residual_too_high: %.2f px RMS after adjustment (bound %.2f px)", worst_rms, placement);
  return {worst, buf};
}

// Drops frame `worst` for `why`, and with it the frames registered only through it.
static void drop_frame(int worst, const std::string& why, const std::vector<PairObservations>& obs, MosaicResult& r,
                       std::vector<bool>& active) {
  const int n = int(active.size());
  r.dropped[worst] = why;
  active[worst] = false;
  std::vector<bool> reached(n, false);
  reached[r.reference] = true;
  for (bool grew = true; grew;) {
    grew = false;
    for (const auto& ob : obs)
      if (active[ob.i] && active[ob.j] && reached[ob.i] != reached[ob.j]) { reached[ob.i] = reached[ob.j] = true; grew = true; }
  }
  for (int i = 0; i < n; ++i)
    if (active[i] && !reached[i]) {
      active[i] = false;
      r.dropped[i] = "disconnected: registered only through a dropped frame";
    }
}

// The RMS, under the global maps, of the epipolar matches the homographies left out (0: none, or
// fewer than 5 % of the homographies' inliers).
static double epipolar_misfit(const std::vector<PairObservations>& obs, const Adjustment& a) {
  double sq = 0, n = 0;
  for (const auto& ob : obs) {
    if (ob.ep.empty() || !a.active[ob.i] || !a.active[ob.j]) continue;
    PairObservations e{ob.i, ob.j, ob.ep, ob.eq, {}, {}};
    const double rms = pair_rms(e, a.est);
    sq += rms * rms * ob.ep.size();
    n += ob.ep.size();
  }
  // These are matches the homography's RANSAC refused at 2-3 px, so their RMS is nearly always
  // over the bound: in effect their count decides. A few strays that a fundamental matrix happens
  // to fit are no parallax: on bake synth's pure rotation 78 of them beside 6740 homography
  // inliers (read 1.07 px). A near organ gives more.
  double np = 0;
  for (const auto& ob : obs)
    if (a.active[ob.i] && a.active[ob.j]) np += ob.p.size();
  return n >= 0.05 * np && n > 0 ? std::sqrt(sq / n) : 0.0;
}

// Whether the depth stage can run: asked for, with the fields, and a camera (not an estimated focal).
static bool depth_can_run(const MosaicInput& input, const MosaicOptions& o) {
  return o.depth && o.local_refine && input.camera_known;
}

// 4. Bundle adjustment; frames that stay implausible or misfit (with local refinement: after
// their fields) are dropped and it runs again. False, with the failure named, when fewer than two
// frames are left.
static bool adjust_and_drop(const std::vector<PairObservations>& obs, const cv::Matx33d& K, const MosaicInput& input, MotionModel model,
                            cv::Size size, double px_scale, double bound, const MosaicOptions& o, MosaicResult& r, Adjustment& a) {
  const int n = int(r.to_ref.size());
  // Depth's dense matches need the frames in grey, and masks eroded by the flow's patch reach:
  // next to the black rim the patches lock onto its edge, both ways alike (22 px off on a
  // synthetic pair, with the forward-backward check passed).
  const bool depth = depth_can_run(input, o);
  std::vector<cv::Mat1b> grey, masks;
  const cv::Mat disk = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(33, 33));
  for (const MosaicFrame& f : input.frames) {
    if (!depth) break;
    grey.emplace_back();
    cv::cvtColor(f.image, grey.back(), cv::COLOR_BGR2GRAY);
    masks.emplace_back();
    cv::erode(f.mask, masks.back(), disk, cv::Point(-1, -1), 1, cv::BORDER_CONSTANT, 0);  // the image's edge is an edge too
  }
  a.model = model;
  a.active.assign(n, false);
  for (int i = 0; i < n; ++i) a.active[i] = r.dropped[i].empty();
  const double huber = 2.0 * px_scale;
  // With local refinement the global maps only place the frames (parallax leaves them a few px
  // off); the fields must then bring every frame within the tight bound.
  const double placement = o.local_refine ? std::max(o.max_placement_px * px_scale, bound) : bound;
  for (int round = 0; round < n; ++round) {
    a.est = r.to_ref;
    r.residual_px = bundle_adjust(a.est, a.active, r.reference, obs, a.model, K, huber, 50);
    if (o.model == MotionModel::kAuto && a.model == MotionModel::kRotation && r.residual_px > bound)
      try_other_models(obs, K, huber, placement, o, r, a);
    auto [worst, why] = worst_global_fit(a, r.reference, obs, size, o, placement);
    const bool rotations = a.model == MotionModel::kRotation || a.model == MotionModel::kRotationZoom;
    // Where the global maps alone fit within the bound, the matches show no parallax to model:
    // the homography's inliers, and the epipolar matches it left out (a near organ's).
    const bool parallax = r.residual_px > bound || epipolar_misfit(obs, a) > bound;
    const LocalPlacement lp{depth && rotations && parallax,
                            !o.depth                ? ""
                            : !input.camera_known   ? "no --camera: the focal length is estimated"
                            : !rotations            ? "the " + model_name(a.model) + " model"
                            : !parallax             ? "the global maps fit within the bound: no parallax to model"
                                                    : "",
                            K, &grey, &masks};
    if (worst < 0 && o.local_refine)
      std::tie(worst, why) = worst_after_local(a.est, a.active, r.reference, obs, size, o, bound, lp, a.local, a.depth);
    if (worst < 0) break;
    drop_frame(worst, why, obs, r, a.active);
    if (r.used_count() < 2) {
      r.failure = "too_few_frames: " + std::to_string(r.used_count()) + " frame left after dropping implausible ones (last: " + why + ")";
      return false;
    }
  }
  return true;
}

// " (N x M nodes)": the grid of the fields (refine_to_bounds may take its finer one), or "".
static std::string field_grid(const LocalRefinement& local) {
  for (const LocalWarp& w : local.warps)
    if (!w.empty()) return " (" + std::to_string(w.nx) + " x " + std::to_string(w.ny) + " nodes)";
  return "";
}

// The adjusted layout into the result: maps, model, each pair's residual, the fields. False, with
// the failure named, when the residual misses the bound.
static bool take_adjustment(const Adjustment& a, const std::vector<PairObservations>& obs, double bound,
                            const MosaicOptions& o, MosaicResult& r) {
  r.to_ref = a.est;
  r.model = model_name(a.model);
  for (auto& pr : r.pairs)
    for (const auto& ob : obs)
      if (ob.i == pr.i && ob.j == pr.j && a.active[ob.i] && a.active[ob.j]) pr.residual_px = pair_rms(ob, a.est);
  r.residual_global_px = r.residual_px;
  if (o.local_refine) {
    const LocalRefinement& local = a.local;
    r.local = local.warps;
    r.residual_px = local.rms;
    r.notes.push_back("local refinement: RMS " + std::to_string(local.rms_before) + " px under the global maps, " +
                      std::to_string(local.rms) + " px with the per-frame fields" + field_grid(local) + "; " +
                      std::to_string(local.costs.size() - 1) + " Gauss-Newton rounds taken, " +
                      std::to_string(local.rejected_steps) + " steps rejected for not lowering the cost, " +
                      std::to_string(local.cg_unconverged) + " conjugate-gradient solves stopped short of their tolerance");
    if (!a.depth.note.empty()) r.notes.push_back(a.depth.note);
    r.depth_note = a.depth.note;
    r.depth_used = a.depth.used;
    r.depth_insertion = a.depth.insertion;
    r.depth_shaft = a.depth.shaft;
  }
  if (r.residual_px <= bound) return true;
  r.failure = "residual_too_high: " + std::to_string(r.residual_px) + " px RMS (bound " + std::to_string(bound) + " px)";
  return false;
}

// Features, then 1 and 2: the chain and the loop closures, into `g`. The features die here: from the
// adjustment on only the pairs' observations are needed, and the canvas stage's peak memory
// starts from what is left. False, with the failure named, when the chain fails.
static bool match_frames(const MosaicInput& input, const MosaicOptions& o, double px_scale, MosaicResult& r, PairGraph& g) {
  auto t = Clock::now();
  const DetectedFeatures features = detect_frame_features(input, o);
  r.times["features"] = since(t);
  t = Clock::now();
  if (!link_chain(input, features, o, px_scale, r, g)) {
    r.times["matching"] = since(t);
    return false;
  }
  r.times["matching_chain"] = since(t);
  rebase_on_central_frame(r, features.size);
  close_loops(features, o, px_scale, r, g);
  r.times["matching"] = since(t);
  return true;
}

MosaicResult register_global(const MosaicInput& input, const MosaicOptions& o) {
  MosaicResult r;
  const int n = int(input.frames.size());
  const cv::Size size = input.frames[0].image.size();
  const double px_scale = std::max(1.0, size.width / 640.0);
  const double bound = o.max_residual_px * px_scale;
  r.dropped.assign(n, "");
  r.to_ref.assign(n, cv::Matx33d::eye());
  r.reference = 0;

  PairGraph g;
  // The epipolar matches (PairObservations::ep) serve the depth stage alone, which needs the
  // camera and the fields: without them the pairs' fundamental matrices are not fitted.
  MosaicOptions match_options = o;
  match_options.depth = depth_can_run(input, o);
  if (!match_frames(input, match_options, px_scale, r, g)) return r;

  // bake keeps freed memory resident for reuse (main.cpp), and the feature detectors' scratch
  // would sit under the canvas stage's peak: 30 frames at 1080p peaked at 1035 MB with it, about
  // 900 MB with it returned. Returning it costs the canvas stage its first touch of those pages again
  // (endo.mp4's 8 frames at 720p: composite 0.39 -> 0.57 s), so only where the frames are large
  // enough (their pixels and masks over 128 MB) for the peak to matter.
  size_t frame_bytes = 0;
  for (const MosaicFrame& f : input.frames) frame_bytes += f.image.total() * f.image.elemSize() + f.mask.total();
  if (frame_bytes > (size_t(128) << 20)) malloc_trim(0);
  auto t = Clock::now();
  const cv::Matx33d K = camera_of(input, g, r);
  MotionModel model = o.model;
  if (model == MotionModel::kAuto) model = input.camera_known ? MotionModel::kRotation : MotionModel::kHomography;
  Adjustment a;
  if (!adjust_and_drop(g.obs, K, input, model, size, px_scale, bound, o, r, a)) {
    r.times["adjustment"] = since(t);
    return r;
  }
  if (!take_adjustment(a, g.obs, bound, o, r)) return r;
  r.times["adjustment"] = since(t);

  // 5. Gains.
  t = Clock::now();
  const std::vector<cv::Vec3d> gains = compensate_gains(input, g.obs, a.active);
  r.gains.assign(n, 1.0);
  for (int i = 0; i < n; ++i) r.gains[i] = (gains[i][0] + gains[i][1] + gains[i][2]) / 3;
  r.times["gain"] = since(t);

  // 6. Canvas and blending.
  t = Clock::now();
  r.local.resize(n);
  r.channel_gains = gains;
  BlendedMosaic b = blend_frames(input, {r.to_ref, r.local, a.active, gains, {}}, o);
  if (!b.failure.empty()) {
    r.failure = b.failure;
    return r;
  }
  r.canvas_from_ref = b.canvas_from_ref;
  r.raw = b.raw;
  r.coverage = b.coverage;
  if (o.remove_instruments && o.blend == BlendMode::kFeather) {
    r.instrument_pixels = b.instrument_pixels;
    r.instrument_regions = b.instrument_regions;
  }
  r.times["composite"] = since(t);
  r.ok = true;
  return r;
}

}  // namespace envmap
