// Mosaic stage 3b, pairwise matches of the global method: matches, tracks, RANSAC, refinement (mosaic_pairs.h).
#include "mosaic_pairs.h"

#include <cmath>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "mosaic_match.h"

namespace envmap {

// A first j -> i homography from the strongest features only: brute force over 500 x 500 costs a
// sixteenth of 2000 x 2000, and the guided matching that follows finds the rest. False if that
// is too few to trust (then the pair is matched by brute force in full).
static bool coarse_homography(const Features& fi, const Features& fj, const MosaicOptions& o, double px_scale,
                              cv::Matx33d& j_to_i) {
  const size_t k = 500;
  if (fi.keypoints.size() < 2 * k || fj.keypoints.size() < 2 * k) return false;
  const PointPairs p = match_frames(strongest_features(fi, k), strongest_features(fj, k), o.features);
  if (int(p.a.size()) < 2 * o.min_inliers) return false;
  cv::Mat mask;
  const cv::Mat H = cv::findHomography(p.b, p.a, cv::RANSAC, 3.0 * px_scale, mask, 2000, 0.999);
  if (H.empty() || cv::countNonZero(mask) < 2 * o.min_inliers) return false;
  j_to_i = cv::Matx33d(H);
  return true;
}

// Full -> work pixels of the detected features: x_w = (x + 0.5) s - 0.5 per axis.
static cv::Matx33d full_to_work(const DetectedFeatures& d) {
  return {d.sx, 0, 0.5 * d.sx - 0.5, 0, d.sy, 0.5 * d.sy - 0.5, 0, 0, 1};
}

static cv::Point2f apply(const cv::Matx33d& M, const cv::Point2f& x) { return cv::Point2f(project(M, x)); }

// Whether the mask is set at x's nearest pixel (false outside the mask).
static bool inside(const cv::Mat1b& m, const cv::Point2f& x) {
  const int u = int(std::lround(x.x)), v = int(std::lround(x.y));
  return u >= 0 && v >= 0 && u < m.cols && v < m.rows && m(v, u) != 0;
}

// Keypoints sit where their detector found them: on whole pixels of a pyramid level for ORB, and
// each frame's own detection of a corner carries its own error. Lucas-Kanade moves each match's
// point in frame j onto where frame i's patch around its point really lands, to a fraction of a
// pixel. Frame j is first warped into frame i by the pair's homography, so that the patches agree
// in scale and rotation (endo.mp4's neighbours differ by up to a third in scale, where a plain
// translation patch fails); a match the tracking cannot confirm both ways is dropped.
static void refine_matches(PairObservations& obs, const cv::Matx33d& j_to_i, const DetectedFeatures& d) {
  if (obs.p.empty()) return;
  const cv::Matx33d A = full_to_work(d);
  const cv::Matx33d A_inv = A.inv(), full_j_to_work_i = A * j_to_i;
  const cv::Matx33d H = full_j_to_work_i * A_inv, Hinv = H.inv();
  const cv::Mat1b& gi = d.work_gray[obs.i];
  cv::Mat1b warped;
  cv::warpPerspective(d.work_gray[obs.j], warped, H, gi.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
  std::vector<cv::Point2f> p, at, back;
  for (size_t k = 0; k < obs.p.size(); ++k) {
    p.push_back(apply(A, obs.p[k]));
    at.push_back(apply(full_j_to_work_i, obs.q[k]));  // j's keypoint, in the warped image
  }
  std::vector<cv::Point2f> tracked = p;
  back = p;
  std::vector<uchar> ok, ok_back;
  std::vector<float> err;
  const cv::TermCriteria stop(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 20, 0.01);
  // An 11 px window, no pyramid: after the warp the points are within a pixel or two.
  const int r = DetectedFeatures::kRefineRadius;
  const cv::Size window(2 * r + 1, 2 * r + 1);
  cv::calcOpticalFlowPyrLK(gi, warped, p, tracked, ok, err, window, 0, stop, cv::OPTFLOW_USE_INITIAL_FLOW);
  cv::calcOpticalFlowPyrLK(warped, gi, tracked, back, ok_back, err, window, 0, stop, cv::OPTFLOW_USE_INITIAL_FLOW);
  PairObservations kept;
  kept.i = obs.i;
  kept.j = obs.j;
  for (size_t k = 0; k < p.size(); ++k) {
    // Back within 0.5 px (work pixels) of where it started, and within 2 px of j's keypoint.
    if (!ok[k] || !ok_back[k] || cv::norm(back[k] - p[k]) > 0.5 || cv::norm(tracked[k] - at[k]) > 2.0) continue;
    const cv::Point2f qw = apply(Hinv, tracked[k]);
    if (!inside(d.refine_mask[obs.i], p[k]) || !inside(d.refine_mask[obs.j], qw)) continue;
    kept.p.push_back(obs.p[k]);
    kept.q.push_back(apply(A_inv, qw));
  }
  obs = kept;
}

// Corners of frame i tracked into frame j by pyramidal Lucas-Kanade, started where `j_to_i`'s
// inverse puts them (or where they are, without one), kept when the track returns within 0.5 work
// px both ways and both ends lie inside the masks. Positions in full-resolution pixels.
static PointPairs track_corners(int i, int j, const DetectedFeatures& d, const cv::Matx33d* j_to_i) {
  PointPairs out;
  const std::vector<cv::Point2f>& from = d.corners[i];
  if (from.empty()) return out;
  const cv::Matx33d A = full_to_work(d), A_inv = A.inv();
  std::vector<cv::Point2f> to = from, back;
  if (j_to_i) {
    const cv::Matx33d i_to_j_work = A * j_to_i->inv() * A_inv;
    for (auto& x : to) x = apply(i_to_j_work, x);
  }
  std::vector<uchar> ok, ok_back;
  std::vector<float> err;
  // 21 px windows, 20 iterations, 500 corners: 30 iterations and 1000 corners cost 0.3 s a pair
  // at 0.35 MP; 15 px windows left an endo.mp4 frame just over the bound.
  const cv::TermCriteria stop(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 20, 0.03);
  const cv::Size window(DetectedFeatures::kTrackWindow, DetectedFeatures::kTrackWindow);
  const int levels = DetectedFeatures::kTrackLevels;
  const std::vector<cv::Mat>&pi = d.track_pyramid[i], &pj = d.track_pyramid[j];
  cv::calcOpticalFlowPyrLK(pi, pj, from, to, ok, err, window, levels, stop, cv::OPTFLOW_USE_INITIAL_FLOW);
  // The way back starts where the track ended, not at its answer: started at `from`, a corner in
  // flat or glossy tissue stays where it starts both ways and confirms whatever the prior said.
  cv::calcOpticalFlowPyrLK(pj, pi, to, back, ok_back, err, window, levels, stop);
  for (size_t k = 0; k < from.size(); ++k) {
    if (!ok[k] || !ok_back[k] || cv::norm(back[k] - from[k]) > 0.5 || !inside(d.refine_mask[j], to[k])) continue;
    out.a.push_back(apply(A_inv, from[k]));
    out.b.push_back(apply(A_inv, to[k]));
  }
  return out;
}

// The matches a fundamental matrix fits within 1 px (at 640 px) that the homography left out
// (`in_h`: its RANSAC mask), at most 2000 evenly spaced.
static void epipolar_matches(const PointPairs& p, const cv::Mat& in_h, double px_scale, PairObservations& obs) {
  if (p.a.size() < 16) return;
  cv::Mat mask;
  const cv::Mat F = cv::findFundamentalMat(p.a, p.b, cv::FM_RANSAC, 1.0 * px_scale, 0.999, mask);
  if (F.empty()) return;
  std::vector<size_t> in;
  for (size_t k = 0; k < p.a.size(); ++k)
    if (mask.at<uchar>(int(k)) && !in_h.at<uchar>(int(k))) in.push_back(k);
  const size_t cap = 2000, take = std::min(cap, in.size());
  for (size_t k = 0; k < take; ++k) {
    const size_t idx = in[k * in.size() / take];
    obs.ep.push_back(p.a[idx]);
    obs.eq.push_back(p.b[idx]);
  }
}

PairFit fit_pair(int i, int j, const DetectedFeatures& d, const MosaicOptions& o, double px_scale,
                 const std::optional<cv::Matx33d>& predicted, double radius_px) {
  const std::vector<Features>& f = d.frames;
  PairFit fit;
  fit.obs.i = i;
  fit.obs.j = j;
  std::optional<cv::Matx33d> prior = predicted;
  if (!prior) {
    cv::Matx33d coarse;
    if (coarse_homography(f[i], f[j], o, px_scale, coarse)) prior = coarse;
    radius_px = 20.0 * px_scale;
  }
  PointPairs p = prior ? match_frames_guided(f[i], f[j], *prior, radius_px, o.features)
                       : match_frames(f[i], f[j], o.features);
  if (o.track_corners) {
    // Started from the features' own homography when they give one: the tracks then need to
    // correct only what the homography misses, not the whole motion.
    std::optional<cv::Matx33d> start = prior;
    if (!start && p.a.size() >= 8) {
      const cv::Mat H0 = cv::findHomography(p.b, p.a, cv::RANSAC, 3.0 * px_scale, cv::noArray(), 2000, 0.995);
      if (!H0.empty() && implausible_transform(cv::Matx33d(H0), d.size, o).empty()) start = cv::Matx33d(H0);
    }
    const PointPairs t = track_corners(i, j, d, start ? &*start : nullptr);
    p.a.insert(p.a.end(), t.a.begin(), t.a.end());
    p.b.insert(p.b.end(), t.b.begin(), t.b.end());
  }
  fit.matches = int(p.a.size());
  if (p.a.size() < 8) return fit;
  cv::Mat mask;
  cv::Mat H = cv::findHomography(p.b, p.a, cv::RANSAC, 2.0 * px_scale, mask, 4000, 0.999);
  if (H.empty()) return fit;
  fit.H = cv::Matx33d(H);
  for (size_t k = 0; k < p.a.size(); ++k)
    if (mask.at<uchar>(int(k))) {
      fit.obs.p.push_back(p.a[k]);
      fit.obs.q.push_back(p.b[k]);
    }
  fit.inliers = int(fit.obs.p.size());
  if (o.depth) epipolar_matches(p, mask, px_scale, fit.obs);
  // Enough observations for the adjustment; an even subsample keeps its cost bounded.
  // Refined points are exact to a fraction of a pixel: 500 hold the adjustment as well as 1000
  // (0.029 / 0.26 px against 0.031 / 0.29 on the bench's 8 / 25-frame pans) at half its cost.
  const size_t cap = o.refine_matches ? 500 : 1000;
  if (fit.obs.p.size() > cap) {
    PairObservations s;
    s.i = i;
    s.j = j;
    s.ep = std::move(fit.obs.ep);
    s.eq = std::move(fit.obs.eq);
    for (size_t k = 0; k < cap; ++k) {
      const size_t idx = k * fit.obs.p.size() / cap;
      s.p.push_back(fit.obs.p[idx]);
      s.q.push_back(fit.obs.q[idx]);
    }
    fit.obs = s;
  }
  fit.tried = int(fit.obs.p.size());
  if (o.refine_matches) refine_matches(fit.obs, fit.H, d);
  fit.confirmed = o.refine_matches ? int(fit.obs.p.size()) : fit.inliers;
  return fit;
}

}  // namespace envmap
