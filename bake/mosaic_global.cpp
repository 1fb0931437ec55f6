#include "mosaic_global.h"

#include <sys/mman.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>
#include <tuple>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>
#include <opencv2/stitching/detail/blenders.hpp>

#include "color.h"
#include "mosaic_local.h"

namespace envmap {

using Clock = std::chrono::steady_clock;
static double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// ---- the per-frame parameterisation ----

static int param_count(MotionModel m) {
  return m == MotionModel::kRotation ? 3 : m == MotionModel::kRotationZoom ? 4 : m == MotionModel::kAffine ? 6 : 8;
}

// Rotation + zoom is the motion a laparoscope makes: it pivots about the trocar and slides in and
// out along its axis, which (for tissue well beyond the tip) magnifies the view about the principal
// point: H = K R diag(1, 1, e^z) K^-1, four parameters. Unlike a homography it cannot tip a frame
// towards the horizon line where parallax pulls its unconstrained corners.
static cv::Matx33d params_to_h(const double* p, MotionModel m, const cv::Matx33d& K, const cv::Matx33d& Kinv) {
  if (m == MotionModel::kRotation || m == MotionModel::kRotationZoom) {
    cv::Matx33d R;
    cv::Rodrigues(cv::Vec3d(p[0], p[1], p[2]), R);
    if (m == MotionModel::kRotation) return K * R * Kinv;
    return K * R * cv::Matx33d(1, 0, 0, 0, 1, 0, 0, 0, std::exp(p[3])) * Kinv;
  }
  if (m == MotionModel::kAffine) return cv::Matx33d(p[0], p[1], p[2], p[3], p[4], p[5], 0, 0, 1);
  return cv::Matx33d(p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], 1);
}

static void h_to_params(const cv::Matx33d& H, MotionModel m, const cv::Matx33d& K, const cv::Matx33d& Kinv, double* p) {
  if (m == MotionModel::kRotation || m == MotionModel::kRotationZoom) {
    // The rotation nearest to K^-1 H K (for the zoom: to its first two columns, scaled to unit
    // length, and their cross product; the zoom is what the third column then leaves).
    cv::Matx33d M = Kinv * H * K, U, Vt;
    if (m == MotionModel::kRotationZoom) {
      const cv::Vec3d c0(M(0, 0), M(1, 0), M(2, 0)), c1(M(0, 1), M(1, 1), M(2, 1));
      const double scale = 0.5 * (cv::norm(c0) + cv::norm(c1));
      M *= 1.0 / scale;
      const cv::Vec3d a(M(0, 0), M(1, 0), M(2, 0)), b(M(0, 1), M(1, 1), M(2, 1)), c = a.cross(b);
      cv::Matx33d Q(a[0], b[0], c[0], a[1], b[1], c[1], a[2], b[2], c[2]);
      cv::Matx31d w;
      cv::SVD::compute(Q, w, U, Vt);
      cv::Matx33d R = U * Vt;
      if (cv::determinant(R) < 0) R = -R;
      const double z = M(0, 2) * R(0, 2) + M(1, 2) * R(1, 2) + M(2, 2) * R(2, 2);
      cv::Vec3d r;
      cv::Rodrigues(R, r);
      for (int k = 0; k < 3; ++k) p[k] = r[k];
      p[3] = std::log(std::clamp(z, 0.1, 10.0));
      return;
    }
    cv::Matx31d w;
    cv::SVD::compute(M, w, U, Vt);
    cv::Matx33d R = U * Vt;
    if (cv::determinant(R) < 0) R = -R;
    cv::Vec3d r;
    cv::Rodrigues(R, r);
    for (int k = 0; k < 3; ++k) p[k] = r[k];
    return;
  }
  const cv::Matx33d N = H * (1.0 / H(2, 2));
  for (int k = 0; k < param_count(m); ++k) p[k] = N.val[k];
}

// d(project(H x)) / d(param k), given dH/dparam_k.
static inline cv::Point2d project_derivative(const cv::Matx33d& H, const cv::Matx33d& dH, const cv::Point2f& x) {
  const double X = H(0, 0) * x.x + H(0, 1) * x.y + H(0, 2), Y = H(1, 0) * x.x + H(1, 1) * x.y + H(1, 2),
               Z = H(2, 0) * x.x + H(2, 1) * x.y + H(2, 2);
  const double dX = dH(0, 0) * x.x + dH(0, 1) * x.y + dH(0, 2), dY = dH(1, 0) * x.x + dH(1, 1) * x.y + dH(1, 2),
               dZ = dH(2, 0) * x.x + dH(2, 1) * x.y + dH(2, 2);
  return {(dX - X / Z * dZ) / Z, (dY - Y / Z * dZ) / Z};
}

double bundle_adjust(std::vector<cv::Matx33d>& to_ref, const std::vector<bool>& active, int reference,
                     const std::vector<PairObservations>& obs, MotionModel model, const cv::Matx33d& K,
                     double huber_px, int iterations) {
  const int n = int(to_ref.size());
  const int np = param_count(model);
  const cv::Matx33d Kinv = K.inv();
  // Unknowns: every active frame but the reference.
  std::vector<int> slot(n, -1);
  int m = 0;
  for (int i = 0; i < n; ++i)
    if (active[i] && i != reference) slot[i] = m++;
  std::vector<double> params(size_t(std::max(m, 1)) * np);
  for (int i = 0; i < n; ++i)
    if (slot[i] >= 0) h_to_params(to_ref[i], model, K, Kinv, &params[size_t(slot[i]) * np]);
  const cv::Matx33d H_ref = to_ref[reference];

  auto frame_h = [&](const std::vector<double>& P, int i) {
    return slot[i] < 0 ? H_ref : params_to_h(&P[size_t(slot[i]) * np], model, K, Kinv);
  };
  // Residuals live in the frames' own pixels, both ways (q against frame i's p mapped into frame
  // j, and p against q mapped into frame i). Measured in the reference frame instead, the cost
  // rewards shrinking far frames: on a 25-frame pan that bent the chain by 40 px at its end while
  // the residual stayed at 0.13 px.
  auto cost = [&](const std::vector<double>& P, double& rms) {
    double c = 0, sq = 0;
    long cnt = 0;
    for (const auto& o : obs) {
      if (!active[o.i] || !active[o.j]) continue;
      const cv::Matx33d Hi = frame_h(P, o.i), Hj = frame_h(P, o.j);
      const cv::Matx33d Mji = Hj.inv() * Hi, Mij = Hi.inv() * Hj;
      for (size_t k = 0; k < o.p.size(); ++k)
        for (const cv::Point2d e : {project(Mji, o.p[k]) - cv::Point2d(o.q[k]), project(Mij, o.q[k]) - cv::Point2d(o.p[k])}) {
          const double r2 = e.dot(e), r = std::sqrt(r2);
          c += r <= huber_px ? r2 : 2 * huber_px * r - huber_px * huber_px;
          sq += r2;
          ++cnt;
        }
    }
    rms = cnt ? std::sqrt(sq / cnt) : 0;
    return c;
  };
  double rms = 0;
  if (m == 0) {
    cost(params, rms);
    return rms;
  }
  double lambda = 1e-3;
  double current = cost(params, rms);
  for (int it = 0; it < iterations; ++it) {
    // dH/dparam for every frame, by central differences of the parameterisation (exact for the
    // linear homography parameters, and cheap: one per parameter, not per observation).
    std::vector<cv::Matx33d> H(n), dH(size_t(n) * np);
    for (int i = 0; i < n; ++i) {
      if (!active[i]) continue;
      H[i] = frame_h(params, i);
      if (slot[i] < 0) continue;
      for (int k = 0; k < np; ++k) {
        std::vector<double> a(params.begin() + size_t(slot[i]) * np, params.begin() + size_t(slot[i] + 1) * np), b = a;
        const double eps = 1e-6;
        a[k] += eps;
        b[k] -= eps;
        dH[size_t(i) * np + k] = (params_to_h(a.data(), model, K, Kinv) - params_to_h(b.data(), model, K, Kinv)) * (0.5 / eps);
      }
    }
    cv::Mat JtJ = cv::Mat::zeros(m * np, m * np, CV_64F), Jtr = cv::Mat::zeros(m * np, 1, CV_64F);
    double* A = JtJ.ptr<double>();
    double* g = Jtr.ptr<double>();
    const int stride = m * np;
    std::vector<double> jx(2 * np), jy(2 * np);
    std::vector<cv::Matx33d> dM(2 * size_t(np));
    for (const auto& o : obs) {
      if (!active[o.i] || !active[o.j]) continue;
      const int cols[2] = {slot[o.i], slot[o.j]};
      // Both directions: (from, to) = (i, j) with p -> q, then (j, i) with q -> p. M maps frame
      // `from` into frame `to`; dM/dparam of from = To^-1 dFrom, of to = -To^-1 dTo M.
      for (int dir = 0; dir < 2; ++dir) {
        const int from = dir == 0 ? o.i : o.j, to = dir == 0 ? o.j : o.i;
        const int side_from = dir == 0 ? 0 : 1, side_to = 1 - side_from;
        const cv::Matx33d To_inv = H[to].inv(), M = To_inv * H[from];
        for (int a = 0; a < np; ++a) {
          if (cols[side_from] >= 0) dM[size_t(side_from) * np + a] = To_inv * dH[size_t(from) * np + a];
          if (cols[side_to] >= 0) dM[size_t(side_to) * np + a] = -(To_inv * dH[size_t(to) * np + a] * M);
        }
        const std::vector<cv::Point2f>& xs = dir == 0 ? o.p : o.q;
        const std::vector<cv::Point2f>& ys = dir == 0 ? o.q : o.p;
        for (size_t k = 0; k < xs.size(); ++k) {
          const cv::Point2d e = project(M, xs[k]) - cv::Point2d(ys[k]);
          const double r = std::sqrt(e.dot(e));
          const double w = r <= huber_px ? 1.0 : huber_px / r;  // IRLS weight of the Huber loss
          for (int side = 0; side < 2; ++side) {
            if (cols[side] < 0) continue;
            for (int a = 0; a < np; ++a) {
              const cv::Point2d d = project_derivative(M, dM[size_t(side) * np + a], xs[k]);
              jx[side * np + a] = d.x;
              jy[side * np + a] = d.y;
            }
          }
          for (int s1 = 0; s1 < 2; ++s1) {
            if (cols[s1] < 0) continue;
            for (int a = 0; a < np; ++a) {
              const int ra = cols[s1] * np + a;
              g[ra] += w * (jx[s1 * np + a] * e.x + jy[s1 * np + a] * e.y);
              for (int s2 = 0; s2 < 2; ++s2) {
                if (cols[s2] < 0) continue;
                for (int b = 0; b < np; ++b)
                  A[size_t(ra) * stride + cols[s2] * np + b] += w * (jx[s1 * np + a] * jx[s2 * np + b] + jy[s1 * np + a] * jy[s2 * np + b]);
              }
            }
          }
        }
      }
    }
    bool improved = false;
    for (int tries = 0; tries < 8 && !improved; ++tries) {
      cv::Mat Ad = JtJ.clone();
      for (int d = 0; d < stride; ++d) Ad.at<double>(d, d) += lambda * (JtJ.at<double>(d, d) + 1e-9);
      cv::Mat delta;
      if (!cv::solve(Ad, -Jtr, delta, cv::DECOMP_CHOLESKY)) {
        lambda *= 10;
        continue;
      }
      std::vector<double> trial = params;
      for (int d = 0; d < stride; ++d) trial[d] += delta.at<double>(d);
      double trial_rms = 0;
      const double c = cost(trial, trial_rms);
      if (std::isfinite(c) && c < current) {
        const double gain = (current - c) / std::max(current, 1e-30);
        params = trial;
        current = c;
        rms = trial_rms;
        lambda = std::max(lambda * 0.3, 1e-9);
        improved = true;
        if (gain < 1e-9) it = iterations;  // converged
      } else {
        lambda *= 10;
      }
    }
    if (!improved) break;
  }
  for (int i = 0; i < n; ++i)
    if (slot[i] >= 0) to_ref[i] = params_to_h(&params[size_t(slot[i]) * np], model, K, Kinv);
  cost(params, rms);
  return rms;
}

// ---- the method ----

// RMS of a pair's matches in the two frames' own pixels (both directions), as the adjustment
// measures them.
static double pair_rms(const PairObservations& o, const std::vector<cv::Matx33d>& to_ref) {
  const cv::Matx33d Mji = to_ref[o.j].inv() * to_ref[o.i], Mij = to_ref[o.i].inv() * to_ref[o.j];
  double sq = 0;
  for (size_t k = 0; k < o.p.size(); ++k) {
    const cv::Point2d a = project(Mji, o.p[k]) - cv::Point2d(o.q[k]), b = project(Mij, o.q[k]) - cv::Point2d(o.p[k]);
    sq += a.dot(a) + b.dot(b);
  }
  return o.p.empty() ? 0 : std::sqrt(sq / (2.0 * o.p.size()));
}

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

struct PairFit {
  int matches = 0, inliers = 0;
  // Inliers the refinement confirmed (all inliers without it). A homography fits a handful of
  // points whatever they are, so a pair needs min_inliers of these too: on heavy noise a few
  // tracked points gave 9 px wrong successes with a small residual.
  int confirmed = 0;
  int tried = 0;  // the inliers the refinement was given (the subsample)
  bool usable(const MosaicOptions& o) const { return inliers >= o.min_inliers && confirmed >= o.min_inliers; }
  cv::Matx33d H;  // frame j -> frame i
  PairObservations obs;
};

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
  const cv::Size window(21, 21);
  cv::calcOpticalFlowPyrLK(d.work_gray[i], d.work_gray[j], from, to, ok, err, window, 4, stop, cv::OPTFLOW_USE_INITIAL_FLOW);
  // The way back starts where the track ended, not at its answer: started at `from`, a corner in
  // flat or glossy tissue stays where it starts both ways and confirms whatever the prior said.
  cv::calcOpticalFlowPyrLK(d.work_gray[j], d.work_gray[i], to, back, ok_back, err, window, 4, stop);
  for (size_t k = 0; k < from.size(); ++k) {
    if (!ok[k] || !ok_back[k] || cv::norm(back[k] - from[k]) > 0.5 || !inside(d.refine_mask[j], to[k])) continue;
    out.a.push_back(apply(A_inv, from[k]));
    out.b.push_back(apply(A_inv, to[k]));
  }
  return out;
}

// `predicted` (j -> i), when given, guides the matching within `radius_px` (see
// match_frames_guided); without it a coarse match of the strongest features makes the prediction,
// and without that the pair is matched by brute force.
static PairFit fit_pair(int i, int j, const DetectedFeatures& d, const MosaicOptions& o, double px_scale,
                        const std::optional<cv::Matx33d>& predicted = std::nullopt, double radius_px = 0) {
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
  // Enough observations for the adjustment; an even subsample keeps its cost bounded.
  // Refined points are exact to a fraction of a pixel: 500 hold the adjustment as well as 1000
  // (0.029 / 0.26 px against 0.031 / 0.29 on the bench's 8 / 25-frame pans) at half its cost.
  const size_t cap = o.refine_matches ? 500 : 1000;
  if (fit.obs.p.size() > cap) {
    PairObservations s;
    s.i = i;
    s.j = j;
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

static std::string model_name(MotionModel m) {
  return m == MotionModel::kRotation ? "rotation" : m == MotionModel::kRotationZoom ? "rotation+zoom" : m == MotionModel::kAffine ? "affine" : "homography";
}

// Brown & Lowe's gain compensation, per channel, in linear light, from the colours at the inlier
// matches (the same scene points seen by both frames, inside both masks).
static std::vector<cv::Vec3d> compensate_gains(const MosaicInput& input, const std::vector<PairObservations>& obs,
                                               const std::vector<bool>& active) {
  const int n = int(input.frames.size());
  // The 5x5 mean around a point (the part inside the frame): only the matched points need it.
  auto mean5 = [&](int f, const cv::Point2f& p, int c) {
    const cv::Mat3b& img = input.frames[f].image;
    const int x0 = std::clamp(int(p.x), 0, img.cols - 1), y0 = std::clamp(int(p.y), 0, img.rows - 1);
    int sum = 0, cnt = 0;
    for (int y = std::max(y0 - 2, 0); y <= std::min(y0 + 2, img.rows - 1); ++y)
      for (int x = std::max(x0 - 2, 0); x <= std::min(x0 + 2, img.cols - 1); ++x) {
        sum += img(y, x)[c];
        ++cnt;
      }
    return int(float(sum) / cnt + 0.5f);
  };
  std::vector<float> lut(256);
  for (int v = 0; v < 256; ++v) lut[v] = srgb_to_linear(v / 255.0f);
  const double sigma_n = 0.02, sigma_g = 0.1;
  std::vector<cv::Vec3d> gains(n, cv::Vec3d(1, 1, 1));
  for (int c = 0; c < 3; ++c) {
    cv::Mat A = cv::Mat::zeros(n, n, CV_64F), b = cv::Mat::zeros(n, 1, CV_64F);
    for (int i = 0; i < n; ++i) {
      A.at<double>(i, i) = 1e-6;
      if (active[i]) {
        A.at<double>(i, i) += 1 / (sigma_g * sigma_g);
        b.at<double>(i) += 1 / (sigma_g * sigma_g);
      } else {
        A.at<double>(i, i) = 1;
        b.at<double>(i) = 1;
      }
    }
    for (const auto& o : obs) {
      if (!active[o.i] || !active[o.j] || o.p.empty()) continue;
      double Ii = 0, Ij = 0;
      for (size_t k = 0; k < o.p.size(); ++k) {
        Ii += lut[mean5(o.i, o.p[k], c)];
        Ij += lut[mean5(o.j, o.q[k], c)];
      }
      const double N = double(o.p.size());
      Ii /= N;
      Ij /= N;
      // N (g_i Ii - g_j Ij)^2 / sigma_n^2, differentiated.
      const double s = N / (sigma_n * sigma_n);
      A.at<double>(o.i, o.i) += s * Ii * Ii;
      A.at<double>(o.j, o.j) += s * Ij * Ij;
      A.at<double>(o.i, o.j) -= s * Ii * Ij;
      A.at<double>(o.j, o.i) -= s * Ii * Ij;
    }
    cv::Mat g;
    if (!cv::solve(A, b, g, cv::DECOMP_CHOLESKY)) continue;
    for (int i = 0; i < n; ++i) gains[i][c] = std::clamp(g.at<double>(i), 0.25, 4.0);
  }
  return gains;
}

// A zeroed canvas-sized image whose pages are advised as transparent huge pages. This VM takes
// about 11 us per 4 KiB page on first touch: for the 35 MB accumulators of an 8-frame 1280x720 pan
// that was 0.1 s, a seventh of the whole bake. The advice may be refused; nothing depends on it.
template <typename T> static cv::Mat_<T> zeroed_canvas(cv::Size size) {
  cv::Mat_<T> m(size);
  constexpr uintptr_t kHuge = uintptr_t(1) << 21;
  const uintptr_t a = (uintptr_t(m.datastart) + kHuge - 1) & ~(kHuge - 1), b = uintptr_t(m.dataend) & ~(kHuge - 1);
  if (b > a) madvise(reinterpret_cast<void*>(a), b - a, MADV_HUGEPAGE);
  m.setTo(cv::Scalar::all(0));
  return m;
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

// After the adjustment, the per-frame fields (into `local`) and the worst frame they leave above
// the bounds, with why; (-1, "") when every frame fits.
static std::pair<int, std::string> worst_after_local(const std::vector<cv::Matx33d>& est, const std::vector<bool>& active,
                                                     int reference, const std::vector<PairObservations>& obs, cv::Size size,
                                                     const MosaicOptions& o, double bound, LocalRefinement& local) {
  LocalRefineOptions lo;
  lo.huber_px = bound;
  lo.outlier_px = 3 * bound;
  local = refine_locally(est, active, reference, obs, size, lo);
  const FieldVerdict v = worst_field(local, active, reference, {o.max_warp_fraction, o.max_outlier_fraction, lo.outlier_px, bound});
  return {v.frame, v.why};
}

// One frame warped into its canvas rectangle: colours and feather weights. In an anonymous
// namespace: bench_measures.h has an envmap::WarpedFrame of its own, and two definitions of one
// name broke std::vector's shared instantiations (an ODR violation that scrambled the rectangles).
namespace {
struct CanvasFrame {
  cv::Rect roi;
  cv::Mat3b img;
  cv::Mat1f w;
};
}  // namespace

// Adds a warped frame's feather-weighted colours to the canvas sums. With `mean` (earlier sums
// and their weights), each pixel's weight is multiplied by the Cauchy weight of its distance from
// that fused value (sigma 10 levels of 255, the largest channel difference), and instrument-like
// pixels count a fifth.
static void accumulate(const CanvasFrame& f, cv::Mat3f& sum, cv::Mat1f& wsum, const cv::Mat3f* mean, float inside,
                       const cv::Mat1f* mean_w = nullptr) {
  constexpr float kSigma = 10.0f;
  cv::Mat3f s = sum(f.roi);
  cv::Mat1f ws = wsum(f.roi);
  cv::parallel_for_(cv::Range(0, f.roi.height), [&](const cv::Range& rows) {
    for (int y = rows.start; y < rows.end; ++y)
      for (int x = 0; x < f.roi.width; ++x) {
        float w = f.w(y, x);
        if (w <= inside) continue;
        const cv::Vec3b px = f.img(y, x);
        const cv::Vec3f v(px[0], px[1], px[2]);
        // Instrument-like (grey metal: bright, unsaturated) counts a fifth: where a frame sees
        // tissue there, it wins even between two frames; where none does, the metal stays.
        const int hi = std::max({px[0], px[1], px[2]}), lo = std::min({px[0], px[1], px[2]});
        if (mean && hi > 60 && hi - lo < hi / 4) w *= 0.2f;
        if (mean) {
          const cv::Vec3f m = (*mean)(y + f.roi.y, x + f.roi.x) / (*mean_w)(y + f.roi.y, x + f.roi.x);
          const float d = std::max({std::abs(v[0] - m[0]), std::abs(v[1] - m[1]), std::abs(v[2] - m[2])}) / kSigma;
          w *= 1.0f / (1.0f + d * d);
        }
        s(y, x) += v * w;
        ws(y, x) += w;
      }
  });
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

  auto t = Clock::now();
  const DetectedFeatures features = detect_frame_features(input, o);
  r.times["features"] = since(t);

  // 1. The chain: each frame against the nearest earlier registered frame that fits.
  t = Clock::now();
  std::vector<PairObservations> obs;
  std::vector<std::vector<bool>> tried(n, std::vector<bool>(n, false));
  std::vector<cv::Matx33d> chain_h;
  // Neighbours (i-1, i) are what the chain almost always takes: all fitted at once, in parallel.
  std::vector<PairFit> neighbour(n);
  cv::parallel_for_(cv::Range(1, std::max(n, 1)), [&](const cv::Range& range) {
    for (int i = range.start; i < range.end; ++i) neighbour[i] = fit_pair(i - 1, i, features, o, px_scale);
  });
  int first = -1;
  for (int i = 0; i < n; ++i) {
    if (first < 0) {
      first = i;
      r.reference = i;
      continue;
    }
    std::string why;
    bool linked = false;
    for (int back = 1; back <= 3 && i - back >= first && !linked; ++back) {
      const int j = i - back;
      if (!r.dropped[j].empty()) continue;
      tried[j][i] = true;
      PairFit fit = back == 1 ? std::move(neighbour[i]) : fit_pair(j, i, features, o, px_scale);
      PairReport pr{j, i, fit.matches, fit.inliers, -1, "chain", int(fit.obs.p.size())};
      std::string bad;
      if (fit.inliers < o.min_inliers) bad = "too_few_inliers: " + std::to_string(fit.inliers) + " homography inliers with " + input.frames[j].name;
      else if (fit.confirmed < o.min_inliers)
        bad = "too_few_confirmed: the refinement confirmed " + std::to_string(fit.confirmed) + " of the " + std::to_string(fit.tried) +
              " homography inliers it tried with " + input.frames[j].name;
      else bad = implausible_transform(fit.H, size, o);
      if (bad.empty()) {
        r.to_ref[i] = r.to_ref[j] * fit.H;
        chain_h.push_back(fit.H);
        obs.push_back(fit.obs);
        linked = true;
      } else {
        pr.note = "rejected: " + bad;
        if (why.empty()) why = bad;
      }
      r.pairs.push_back(pr);
    }
    if (!linked) r.dropped[i] = why.empty() ? "no_registration: no earlier frame to match" : why;
  }
  if (r.used_count() < 2) {
    r.failure = "too_few_frames: fewer than 2 frames could be registered (" +
                (n > 1 && !r.dropped[1].empty() ? r.dropped[1] : std::string("see frames_rejected")) + ")";
    r.times["matching"] = since(t);
    return r;
  }
  r.times["matching_chain"] = since(t);
  rebase_on_central_frame(r, size);

  // 2. Loop closures: every other pair the chain says overlaps. They hold the chain's drift. The
  // chain predicts where each feature lands, so their matching is guided (and runs in parallel).
  // Pairs at power-of-two spacings only (2, 4, 8, ...): they hold the drift at every scale with
  // n log n pairs, where a scope that hovers over one spot makes every pair overlap (190 pairs for
  // the 20 lapchole stills: 5.5 s of matching).
  std::vector<std::pair<int, int>> loops;
  for (int i = 0; i < n; ++i)
    for (int j = i + 2; j < n; j = i + 2 * (j - i)) {
      if (!r.dropped[i].empty() || !r.dropped[j].empty() || tried[i][j]) continue;
      if (predicted_overlap(r.to_ref[i].inv() * r.to_ref[j], size) >= 0.3) loops.emplace_back(i, j);
    }
  std::vector<PairFit> loop_fits(loops.size());
  cv::parallel_for_(cv::Range(0, int(loops.size())), [&](const cv::Range& range) {
    for (int k = range.start; k < range.end; ++k) {
      const auto [i, j] = loops[k];
      // The chain's prediction drifts with the number of links between the two frames: the
      // radius grows with it. A pair it cannot find is matched on its own, so that a pair can
      // still contradict the chain (the check below).
      const cv::Matx33d j_to_i = r.to_ref[i].inv() * r.to_ref[j];
      loop_fits[k] = fit_pair(i, j, features, o, px_scale, j_to_i, 20.0 * px_scale * std::sqrt(double(j - i)));
      if (!loop_fits[k].usable(o)) loop_fits[k] = fit_pair(i, j, features, o, px_scale);
    }
  });
  for (size_t k = 0; k < loops.size(); ++k) {
      const auto [i, j] = loops[k];
      const cv::Matx33d j_to_i = r.to_ref[i].inv() * r.to_ref[j];
      PairFit& fit = loop_fits[k];
      PairReport pr{i, j, fit.matches, fit.inliers, -1, "overlap", int(fit.obs.p.size())};
      if (!fit.usable(o)) {
        pr.note = fit.inliers < o.min_inliers ? "unused: too few inliers" : "unused: too few inliers confirmed by the refinement";
      } else {
        // The pair's own homography must agree with the chain, else the match is a false one.
        double dev = 0;
        for (const cv::Vec3d& c : frame_corners(size)) {
          const cv::Vec3d a = fit.H * c, b = j_to_i * c;
          dev = std::max(dev, std::hypot(a[0] / a[2] - b[0] / b[2], a[1] / a[2] - b[1] / b[2]));
        }
        if (dev > 0.15 * size.width) pr.note = "unused: disagrees with the chain by " + std::to_string(int(dev)) + " px";
        else obs.push_back(fit.obs);
      }
      r.pairs.push_back(pr);
    }
  r.times["matching"] = since(t);

  // 3. The focal length and the model.
  t = Clock::now();
  if (input.camera_known) {
    r.focal_px = input.camera.fx;
  } else {
    std::string how;
    r.focal_px = estimate_focal(chain_h, size, how);
    r.focal_estimated = true;
    r.notes.push_back(how);
  }
  const cv::Matx33d K = camera_matrix(input, r.focal_px);
  MotionModel model = o.model;
  if (model == MotionModel::kAuto) model = input.camera_known ? MotionModel::kRotation : MotionModel::kHomography;

  // 4. Bundle adjustment; frames that stay implausible or misfit are dropped and it runs again.
  std::vector<bool> active(n);
  for (int i = 0; i < n; ++i) active[i] = r.dropped[i].empty();
  const double huber = 2.0 * px_scale;
  std::vector<cv::Matx33d> est;
  // With local refinement the global maps only place the frames (parallax leaves them a few px
  // off); the fields must then bring every frame within the tight bound.
  const double placement = o.local_refine ? std::max(o.max_placement_px * px_scale, bound) : bound;
  LocalRefinement local;
  for (int round = 0; round < n; ++round) {
    est = r.to_ref;
    r.residual_px = bundle_adjust(est, active, r.reference, obs, model, K, huber, 50);
    if (o.model == MotionModel::kAuto && model == MotionModel::kRotation && r.residual_px > bound) {
      // The numbers decide: a pivoting scope fits a rotation; a translating one may need the
      // homography. Only when the rotation misses the bound, and only for a clearly better fit:
      // with its eight degrees of freedom a homography always fits at least as well, and along a
      // long pan that extra freedom is where drift lives.
      // With the local fields, the scope's own motion (rotation + zoom) comes first: it places
      // frames without the homography's freedom to tip them, and the fields take the parallax.
      for (MotionModel next : {MotionModel::kRotationZoom, MotionModel::kHomography}) {
        if (next == MotionModel::kRotationZoom && !o.local_refine) continue;
        if (next == MotionModel::kHomography && model == MotionModel::kRotationZoom && r.residual_px <= placement) break;
        std::vector<cv::Matx33d> alt = r.to_ref;  // from the chain: the rotation fit is a poor start
        const double alt_rms = bundle_adjust(alt, active, r.reference, obs, next, K, huber, 50);
        if (alt_rms < 0.5 * r.residual_px) {
          r.notes.push_back(model_name(model) + " model residual " + std::to_string(r.residual_px) + " px; " + model_name(next) +
                            " model " + std::to_string(alt_rms) + " px: using the " + model_name(next) + " model");
          model = next;
          est = alt;
          r.residual_px = alt_rms;
        }
      }
    }
    // The worst frame by plausibility, then by its own residual.
    int worst = -1;
    std::string worst_why;
    double worst_rms = placement;
    for (int i = 0; i < n && worst < 0; ++i) {
      if (!active[i] || i == r.reference) continue;
      const std::string bad = implausible_transform(est[i], size, o);
      if (!bad.empty()) { worst = i; worst_why = bad; }
    }
    if (worst < 0) {
      std::vector<double> sq(n, 0), cnt(n, 0);
      for (const auto& ob : obs) {
        if (!active[ob.i] || !active[ob.j]) continue;
        const double e = pair_rms(ob, est);
        for (int f : {ob.i, ob.j}) { sq[f] += e * e * ob.p.size(); cnt[f] += ob.p.size(); }
      }
      for (int i = 0; i < n; ++i) {
        if (!active[i] || i == r.reference || cnt[i] == 0) continue;
        const double e = std::sqrt(sq[i] / cnt[i]);
        if (e > worst_rms) { worst_rms = e; worst = i; }
      }
      if (worst >= 0) {
        char buf[160];
        std::snprintf(buf, sizeof buf, "residual_too_high: %.2f px RMS after adjustment (bound %.2f px)", worst_rms, placement);
        worst_why = buf;
      }
    }
    if (worst < 0 && o.local_refine) std::tie(worst, worst_why) = worst_after_local(est, active, r.reference, obs, size, o, bound, local);
    if (worst < 0) break;
    r.dropped[worst] = worst_why;
    active[worst] = false;
    // Frames registered only through the dropped one lose their link: they go too.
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
    if (r.used_count() < 2) {
      r.failure = "too_few_frames: " + std::to_string(r.used_count()) + " frame left after dropping implausible ones (last: " + worst_why + ")";
      r.times["adjustment"] = since(t);
      return r;
    }
  }
  r.to_ref = est;
  r.model = model_name(model);
  for (auto& pr : r.pairs)
    for (const auto& ob : obs)
      if (ob.i == pr.i && ob.j == pr.j && active[ob.i] && active[ob.j]) pr.residual_px = pair_rms(ob, est);
  r.residual_global_px = r.residual_px;
  if (o.local_refine) {
    r.local = local.warps;
    r.residual_px = local.rms;
    r.notes.push_back("local refinement: RMS " + std::to_string(local.rms_before) + " px under the global maps, " +
                      std::to_string(local.rms) + " px with the per-frame fields; " +
                      std::to_string(local.costs.size() - 1) + " Gauss-Newton rounds taken, " +
                      std::to_string(local.rejected_steps) + " steps rejected for not lowering the cost, " +
                      std::to_string(local.cg_unconverged) + " conjugate-gradient solves stopped short of their tolerance");
  }
  if (r.residual_px > bound) {
    r.failure = "residual_too_high: " + std::to_string(r.residual_px) + " px RMS (bound " + std::to_string(bound) + " px)";
    return r;
  }
  r.times["adjustment"] = since(t);

  // 5. Gains.
  t = Clock::now();
  const std::vector<cv::Vec3d> gains = compensate_gains(input, obs, active);
  r.gains.assign(n, 1.0);
  for (int i = 0; i < n; ++i) r.gains[i] = (gains[i][0] + gains[i][1] + gains[i][2]) / 3;
  r.times["gain"] = since(t);

  // 6. Canvas and blending.
  t = Clock::now();
  double x0 = 1e18, y0 = 1e18, x1 = -1e18, y1 = -1e18;
  r.local.resize(n);
  for (int i = 0; i < n; ++i) {
    if (!active[i]) continue;
    const cv::Rect2d b = mapped_border_box(r.to_ref[i], r.local[i], size);
    x0 = std::min(x0, b.x); x1 = std::max(x1, b.x + b.width);
    y0 = std::min(y0, b.y); y1 = std::max(y1, b.y + b.height);
  }
  if ((x1 - x0) * (y1 - y0) > o.max_canvas_factor * r.used_count() * double(size.area()) || x1 - x0 > 16384 || y1 - y0 > 16384) {
    r.failure = "canvas_blowup: the registered frames span " + std::to_string(int(x1 - x0)) + "x" + std::to_string(int(y1 - y0)) + " px";
    return r;
  }
  r.canvas_from_ref = translation(-std::floor(x0), -std::floor(y0));
  const cv::Size canvas(int(std::ceil(x1 - std::floor(x0))) + 1, int(std::ceil(y1 - std::floor(y0))) + 1);
  std::vector<float> lut(256);
  for (int v = 0; v < 256; ++v) lut[v] = srgb_to_linear(v / 255.0f);
  cv::Mat3f sum = zeroed_canvas<cv::Vec3f>(canvas);
  cv::Mat1f wsum = zeroed_canvas<float>(canvas);
  cv::Ptr<cv::detail::MultiBandBlender> mb;
  if (o.blend == BlendMode::kMultiband) {
    mb = cv::makePtr<cv::detail::MultiBandBlender>(false, 5);
    mb->prepare(cv::Rect(0, 0, canvas.width, canvas.height));
  }
  std::vector<CanvasFrame> warped;  // kept for the robust fusion's re-weighting
  constexpr float kInside = 2.0f;   // feather weight (px from the mask's edge) below which a pixel is left out
  cv::Mat1b dist_mask;  // the mask `dist` was made from
  cv::Mat1f dist;
  for (int i = 0; i < n; ++i) {
    if (!active[i]) continue;
    const cv::Matx33d H = r.canvas_from_ref * r.to_ref[i];
    const cv::Rect roi = local_canvas_bounds(H, r.local[i], size, canvas);
    if (roi.empty()) continue;
    const cv::Matx33d Hroi = translation(-roi.x, -roi.y) * H;
    // Gain-corrected frame (in linear light, back to sRGB 8-bit): a table per channel.
    cv::Mat gain_lut(1, 256, CV_8UC3);
    for (int v = 0; v < 256; ++v)
      for (int c = 0; c < 3; ++c)
        gain_lut.at<cv::Vec3b>(0, v)[c] = cv::saturate_cast<uchar>(linear_to_srgb(lut[v] * float(gains[i][c])) * 255.0f + 0.5f);
    cv::Mat3b corrected;
    cv::LUT(input.frames[i].image, gain_lut, corrected);
    // Feather weight: distance to the mask's edge (the frame border counts as an edge). Only
    // pixels whose bilinear footprint lies inside the mask count: nearer the edge the warp mixes
    // in the black rim (a dark line along the mosaic's border, through the inpainting too).
    // Frames with equal masks (all valid, on footage without a rim or glare) share the distance map,
    // the costliest step per frame.
    const cv::Mat1b& mask = input.frames[i].mask;
    if (dist_mask.empty() || mask.size() != dist_mask.size() || cv::norm(mask, dist_mask, cv::NORM_INF) != 0) {
      dist_mask = mask;
      cv::Mat1b m = mask.clone();
      m.row(0).setTo(0); m.row(m.rows - 1).setTo(0); m.col(0).setTo(0); m.col(m.cols - 1).setTo(0);
      cv::distanceTransform(m, dist, cv::DIST_L2, 3);
    }
    cv::Mat3b wimg;
    cv::Mat1f wdist;
    if (r.local[i].empty()) {
      cv::warpPerspective(corrected, wimg, Hroi, roi.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
      cv::warpPerspective(dist, wdist, Hroi, roi.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
    } else {
      cv::Mat1f map_x, map_y;
      local_warp_maps(H, r.local[i], roi, map_x, map_y);
      cv::remap(corrected, wimg, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_REFLECT);
      cv::remap(dist, wdist, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
    }
    if (mb) {
      cv::Mat1b wm = wdist > kInside;
      cv::Mat3s s16;
      wimg.convertTo(s16, CV_16S);
      mb->feed(s16, wm, roi.tl());
      continue;
    }
    CanvasFrame wf{roi, wimg, wdist};
    accumulate(wf, sum, wsum, nullptr, kInside);
    if (o.robust_fusion) warped.push_back(std::move(wf));
  }
  // Robust fusion: each frame's pixel re-weighted by its agreement with the fused value, a few
  // times over (iteratively re-weighted least squares, Cauchy weights). What moves on its own
  // between frames (an instrument, a sliding highlight) differs from the others where three or
  // more frames see a pixel, and fades out of the fused mosaic; a pixel one frame alone sees is
  // its own value, whatever its weight.
  for (int it = 0; it < 3 && !warped.empty(); ++it) {
    cv::Mat3f mean = sum.clone();
    cv::Mat1f mean_w = wsum.clone();
    sum.setTo(cv::Scalar::all(0));
    wsum.setTo(0);
    for (const CanvasFrame& wf : warped) accumulate(wf, sum, wsum, &mean, kInside, &mean_w);
  }
  r.raw = zeroed_canvas<cv::Vec3b>(canvas);
  r.coverage = zeroed_canvas<uchar>(canvas);
  if (mb) {
    cv::Mat dst, dst_mask;
    mb->blend(dst, dst_mask);
    dst.convertTo(r.raw, CV_8U);
    r.coverage = dst_mask > 0;
    r.raw.setTo(cv::Scalar::all(0), ~r.coverage);
  } else {
    for (int y = 0; y < canvas.height; ++y)
      for (int x = 0; x < canvas.width; ++x)
        if (wsum(y, x) > 0) {
          const cv::Vec3f v = sum(y, x) / wsum(y, x);
          r.raw(y, x) = cv::Vec3b(cv::saturate_cast<uchar>(v[0]), cv::saturate_cast<uchar>(v[1]), cv::saturate_cast<uchar>(v[2]));
          r.coverage(y, x) = 255;
        }
  }
  r.times["composite"] = since(t);
  r.ok = true;
  return r;
}

}  // namespace envmap
