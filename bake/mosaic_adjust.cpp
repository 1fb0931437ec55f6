// Mosaic stage 4b, the global method's bundle adjustment (mosaic_adjust.h).
#include "mosaic_adjust.h"

#include <algorithm>
#include <cmath>

#include <opencv2/calib3d.hpp>

namespace envmap {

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

namespace {
// The adjustment's unknowns and its cost: every active frame but the reference, `np` parameters
// each (slot: its place among the unknowns, -1 for the reference and inactive frames).
struct AdjustProblem {
  const std::vector<bool>& active;
  const std::vector<PairObservations>& obs;
  MotionModel model;
  cv::Matx33d K, Kinv, H_ref;
  double huber_px;
  int np = 0, m = 0;
  std::vector<int> slot;

  cv::Matx33d frame_h(const std::vector<double>& P, int i) const {
    return slot[i] < 0 ? H_ref : params_to_h(&P[size_t(slot[i]) * np], model, K, Kinv);
  }
  double cost(const std::vector<double>& P, double& rms) const;
  void normal_equations(const std::vector<double>& P, cv::Mat& JtJ, cv::Mat& Jtr) const;
};
}  // namespace

// Residuals live in the frames' own pixels, both ways (q against frame i's p mapped into frame
// j, and p against q mapped into frame i). Measured in the reference frame instead, the cost
// rewards shrinking far frames: on a 25-frame pan that bent the chain by 40 px at its end while
// the residual stayed at 0.13 px.
double AdjustProblem::cost(const std::vector<double>& P, double& rms) const {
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
}

// J^T W J and J^T W r of the Huber-weighted residuals at P (Gauss-Newton's normal equations).
void AdjustProblem::normal_equations(const std::vector<double>& params, cv::Mat& JtJ, cv::Mat& Jtr) const {
  const int n = int(slot.size());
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
  JtJ = cv::Mat::zeros(m * np, m * np, CV_64F);
  Jtr = cv::Mat::zeros(m * np, 1, CV_64F);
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
}

// One Levenberg-Marquardt iteration: up to 8 dampings of the normal equations, the first that
// lowers the cost taken (params, current and rms updated; lambda lowered after it, raised after
// each failure). False if none did; `converged` when its gain was negligible.
static bool lm_step(const AdjustProblem& pb, const cv::Mat& JtJ, const cv::Mat& Jtr, std::vector<double>& params,
                    double& current, double& rms, double& lambda, bool& converged) {
  const int stride = pb.m * pb.np;
  for (int tries = 0; tries < 8; ++tries) {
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
    const double c = pb.cost(trial, trial_rms);
    if (std::isfinite(c) && c < current) {
      const double gain = (current - c) / std::max(current, 1e-30);
      params = trial;
      current = c;
      rms = trial_rms;
      lambda = std::max(lambda * 0.3, 1e-9);
      converged = gain < 1e-9;
      return true;
    }
    lambda *= 10;
  }
  return false;
}

double bundle_adjust(std::vector<cv::Matx33d>& to_ref, const std::vector<bool>& active, int reference,
                     const std::vector<PairObservations>& obs, MotionModel model, const cv::Matx33d& K,
                     double huber_px, int iterations) {
  const int n = int(to_ref.size());
  AdjustProblem pb{active, obs, model, K, K.inv(), to_ref[reference], huber_px, param_count(model), 0, std::vector<int>(n, -1)};
  for (int i = 0; i < n; ++i)
    if (active[i] && i != reference) pb.slot[i] = pb.m++;
  const int np = pb.np;
  std::vector<double> params(size_t(std::max(pb.m, 1)) * np);
  for (int i = 0; i < n; ++i)
    if (pb.slot[i] >= 0) h_to_params(to_ref[i], model, K, pb.Kinv, &params[size_t(pb.slot[i]) * np]);
  double rms = 0;
  if (pb.m == 0) {
    pb.cost(params, rms);
    return rms;
  }
  double lambda = 1e-3;
  double current = pb.cost(params, rms);
  for (int it = 0; it < iterations; ++it) {
    cv::Mat JtJ, Jtr;
    pb.normal_equations(params, JtJ, Jtr);
    bool converged = false;
    if (!lm_step(pb, JtJ, Jtr, params, current, rms, lambda, converged) || converged) break;
  }
  for (int i = 0; i < n; ++i)
    if (pb.slot[i] >= 0) to_ref[i] = params_to_h(&params[size_t(pb.slot[i]) * np], model, K, pb.Kinv);
  pb.cost(params, rms);
  return rms;
}

// RMS of a pair's matches in the two frames' own pixels (both directions), as the adjustment
// measures them.
double pair_rms(const PairObservations& o, const std::vector<cv::Matx33d>& to_ref) {
  const cv::Matx33d Mji = to_ref[o.j].inv() * to_ref[o.i], Mij = to_ref[o.i].inv() * to_ref[o.j];
  double sq = 0;
  for (size_t k = 0; k < o.p.size(); ++k) {
    const cv::Point2d a = project(Mji, o.p[k]) - cv::Point2d(o.q[k]), b = project(Mij, o.q[k]) - cv::Point2d(o.p[k]);
    sq += a.dot(a) + b.dot(b);
  }
  return o.p.empty() ? 0 : std::sqrt(sq / (2.0 * o.p.size()));
}

}  // namespace envmap
