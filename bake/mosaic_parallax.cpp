// Mosaic stage 4c, the scope's motion in 3D (mosaic_parallax.h).
#include "mosaic_parallax.h"

#include <algorithm>
#include <array>
#include <cmath>

#include <Eigen/Dense>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "mosaic_local.h"

namespace envmap {

namespace {

constexpr double kEps = 1e-6;  // central-difference step of the pose parameters

// The state the solve moves: a rotation and an insertion per frame, the shaft.
struct State {
  std::vector<cv::Matx33d> R;
  std::vector<double> d;
  cv::Vec3d s{0, 0, 1};
};

struct Pose {
  cv::Matx33d R;
  cv::Vec3d c;
};

Pose pose_of(const cv::Matx33d& R, double d, const cv::Vec3d& s) { return {R, -s + d * (R.t() * s)}; }

// A match hosted by frame h: the ray of its pixel there (z = 1) and an inverse depth along it,
// seen at q in frame t.
struct Point {
  int h = 0, t = 0;
  cv::Vec3d ray;
  cv::Point2d q;
  bool field = true;  // the frame's depth field is fitted to it
};

// The homogeneous point R_t (R_h^T ray + rho (c_h - c_t)), which rho = 0 puts at infinity.
cv::Vec3d in_target(const Pose& h, const Pose& t, const Point& p, double rho) {
  return t.R * (h.R.t() * p.ray + rho * (h.c - t.c));
}

// Reprojection misfit in frame t's pixels; false when the point is not in front of it.
bool misfit(const cv::Matx33d& K, const Pose& h, const Pose& t, const Point& p, double rho, cv::Vec2d& e) {
  const cv::Vec3d x = K * in_target(h, t, p, rho);
  if (!(x[2] > 1e-9)) return false;
  e = {x[0] / x[2] - p.q.x, x[1] / x[2] - p.q.y};
  return true;
}

// The inverse depth that best fits q for the current poses: the projection's two equations are
// linear in rho once multiplied out by the depth.
double triangulate(const cv::Matx33d& K, const Pose& h, const Pose& t, const Point& p) {
  const cv::Vec3d a = K * in_target(h, t, p, 0), b = K * in_target(h, t, p, 1) - a;
  const double ux = a[0] - p.q.x * a[2], vx = b[0] - p.q.x * b[2];
  const double uy = a[1] - p.q.y * a[2], vy = b[1] - p.q.y * b[2];
  const double den = vx * vx + vy * vy;
  return den > 1e-12 * (ux * ux + uy * uy + 1e-12) ? -(ux * vx + uy * vy) / den : 0.0;
}

// d misfit / d rho (central difference); false where either side is behind frame t.
bool rho_jacobian(const cv::Matx33d& K, const Pose& h, const Pose& t, const Point& p, double rho, cv::Vec2d& jr) {
  cv::Vec2d ep, em;
  if (!misfit(K, h, t, p, rho + 1e-6, ep) || !misfit(K, h, t, p, rho - 1e-6, em)) return false;
  jr = (ep - em) * (0.5 / 1e-6);
  return true;
}

// Two directions across the shaft: its two degrees of freedom.
std::array<cv::Vec3d, 2> tangents(const cv::Vec3d& s) {
  const cv::Vec3d a = std::abs(s[0]) < 0.9 ? cv::Vec3d(1, 0, 0) : cv::Vec3d(0, 1, 0);
  const cv::Vec3d e1 = cv::normalize(a - s * s.dot(a));
  return {e1, s.cross(e1)};
}

// Parameter layout: four per solved frame (rotation vector, insertion), then two for the shaft.
struct Layout {
  std::vector<int> base;  // -1: fixed (the reference) or inactive
  int shaft = -1;         // -1: the shaft held
  int count = 0;
};

// The state moved by `step` (Layout order): rotations by their rotation vectors, the shaft along
// its tangents.
State moved(const State& s, const Layout& L, const Eigen::VectorXd& step) {
  State out = s;
  for (size_t f = 0; f < s.R.size(); ++f) {
    if (L.base[f] < 0) continue;
    cv::Matx33d dR;
    cv::Rodrigues(cv::Vec3d(step[L.base[f]], step[L.base[f] + 1], step[L.base[f] + 2]), dR);
    out.R[f] = dR * s.R[f];
    out.d[f] = s.d[f] * std::exp(step[L.base[f] + 3]);  // log insertion: the tip stays beyond the trocar
  }
  if (L.shaft >= 0) {
    const auto e = tangents(s.s);
    out.s = cv::normalize(s.s + step[L.shaft] * e[0] + step[L.shaft + 1] * e[1]);
  }
  return out;
}

// Every pose, and every pose with one parameter moved by +-kEps: what the Jacobians difference.
struct Variants {
  std::vector<Pose> base;
  // [frame][param 0..5][sign]: params 0-3 the frame's own, 4-5 the shaft's.
  std::vector<std::array<std::array<Pose, 2>, 6>> moved;
};

Variants variants(const State& s) {
  Variants v;
  const size_t n = s.R.size();
  v.base.resize(n);
  v.moved.resize(n);
  const auto e = tangents(s.s);
  for (size_t f = 0; f < n; ++f) {
    v.base[f] = pose_of(s.R[f], s.d[f], s.s);
    for (int k = 0; k < 2; ++k) {
      const double h = k ? -kEps : kEps;
      for (int m = 0; m < 3; ++m) {
        cv::Vec3d w(0, 0, 0);
        w[m] = h;
        cv::Matx33d dR;
        cv::Rodrigues(w, dR);
        v.moved[f][m][k] = pose_of(dR * s.R[f], s.d[f], s.s);
      }
      v.moved[f][3][k] = pose_of(s.R[f], s.d[f] * std::exp(h), s.s);
      for (int m = 0; m < 2; ++m) v.moved[f][4 + m][k] = pose_of(s.R[f], s.d[f], cv::normalize(s.s + h * e[m]));
    }
  }
  return v;
}

double total_cost(const cv::Matx33d& K, const State& s, const std::vector<Point>& pts, const std::vector<double>& rho,
                  double huber);

// The Gauss-Newton system with the points eliminated: S dx = -g over the pose parameters, and per
// point what the back-substitution needs.
struct Reduced {
  Eigen::MatrixXd S;
  Eigen::VectorXd g;
  std::vector<double> hrr, gr;                       // per point: its own information and gradient
  std::vector<std::array<std::pair<int, double>, 10>> hxr;  // per point: its coupling to the poses
  std::vector<int> nx;
};

// One point's residual Jacobian columns: (parameter index, d e / d param) for the poses it touches.
int pose_columns(const Layout& L, const Variants& v, const cv::Matx33d& K, const Point& p, double rho,
                 std::array<std::pair<int, cv::Vec2d>, 10>& cols) {
  int n = 0;
  auto diff = [&](const Pose& hp, const Pose& tp, const Pose& hm, const Pose& tm) {
    cv::Vec2d ep, em;
    if (!misfit(K, hp, tp, p, rho, ep) || !misfit(K, hm, tm, p, rho, em)) return cv::Vec2d(0, 0);
    return cv::Vec2d((ep - em) * (0.5 / kEps));
  };
  const Pose &H = v.base[p.h], &T = v.base[p.t];
  for (int m = 0; m < 4; ++m) {
    if (L.base[p.h] >= 0) cols[n++] = {L.base[p.h] + m, diff(v.moved[p.h][m][0], T, v.moved[p.h][m][1], T)};
    if (L.base[p.t] >= 0) cols[n++] = {L.base[p.t] + m, diff(H, v.moved[p.t][m][0], H, v.moved[p.t][m][1])};
  }
  for (int m = 0; m < 2 && L.shaft >= 0; ++m)
    cols[n++] = {L.shaft + m, diff(v.moved[p.h][4 + m][0], v.moved[p.t][4 + m][0], v.moved[p.h][4 + m][1], v.moved[p.t][4 + m][1])};
  return n;
}

// Points are summed in a fixed number of chunks, in parallel, and the chunks' sums added in
// order: the same result whatever the thread count, and a bounded number of partial sums.
constexpr int kChunks = 32;

template <typename F> void for_each_chunk(size_t count, F f) {
  cv::parallel_for_(cv::Range(0, kChunks), [&](const cv::Range& r) {
    for (int c = r.start; c < r.end; ++c) f(c, count * c / kChunks, count * (c + 1) / kChunks);
  });
}

Reduced reduce(const cv::Matx33d& K, const State& s, const Layout& L, const std::vector<Point>& pts,
               const std::vector<double>& rho, double huber) {
  const Variants v = variants(s);
  Reduced r;
  r.hrr.assign(pts.size(), 0);
  r.gr.assign(pts.size(), 0);
  r.hxr.resize(pts.size());
  r.nx.assign(pts.size(), 0);
  const size_t chunks = kChunks;
  std::vector<Eigen::MatrixXd> S(chunks, Eigen::MatrixXd::Zero(L.count, L.count));
  std::vector<Eigen::VectorXd> g(chunks, Eigen::VectorXd::Zero(L.count));
  for_each_chunk(pts.size(), [&](int c, size_t begin, size_t end) {
    for (size_t k = begin; k < end; ++k) {
      const Point& p = pts[k];
      cv::Vec2d e, jr;
      if (!misfit(K, v.base[p.h], v.base[p.t], p, rho[k], e)) continue;
      const double w = huber_weight(cv::norm(e), huber);
      if (!rho_jacobian(K, v.base[p.h], v.base[p.t], p, rho[k], jr)) continue;
      std::array<std::pair<int, cv::Vec2d>, 10> cols;
      const int n = pose_columns(L, v, K, p, rho[k], cols);
      r.hrr[k] = w * jr.dot(jr);
      r.gr[k] = w * jr.dot(e);
      r.nx[k] = n;
      for (int a = 0; a < n; ++a) {
        g[c][cols[a].first] += w * cols[a].second.dot(e);
        r.hxr[k][a] = {cols[a].first, w * cols[a].second.dot(jr)};
        for (int b = 0; b < n; ++b) S[c](cols[a].first, cols[b].first) += w * cols[a].second.dot(cols[b].second);
      }
    }
  });
  r.S = Eigen::MatrixXd::Zero(L.count, L.count);
  r.g = Eigen::VectorXd::Zero(L.count);
  for (size_t c = 0; c < chunks; ++c) {
    r.S += S[c];
    r.g += g[c];
  }
  return r;
}

// A point behind a camera costs as a 100 px misfit does. The matches are RANSAC inliers within
// 1-2 px, so a step gains nothing by moving them behind; a far larger penalty (1e4 px) made the
// cost jump as points crossed, and the solve crawled (no convergence in 300 iterations on a
// 25-frame cavity that converges in 25 with this one).
constexpr double kBehind = 100;

double total_cost(const cv::Matx33d& K, const State& s, const std::vector<Point>& pts, const std::vector<double>& rho,
                  double huber) {
  std::vector<Pose> pose;
  for (size_t f = 0; f < s.R.size(); ++f) pose.push_back(pose_of(s.R[f], s.d[f], s.s));
  std::vector<double> part(kChunks, 0.0);
  for_each_chunk(pts.size(), [&](int c, size_t begin, size_t end) {
    for (size_t k = begin; k < end; ++k) {
      const Point& p = pts[k];
      cv::Vec2d e;
      part[c] += misfit(K, pose[p.h], pose[p.t], p, rho[k], e) ? huber_loss(cv::norm(e), huber) : kBehind * huber;
    }
  });
  double sum = 0;
  for (double x : part) sum += x;
  return sum;
}

// The LM step at damping lambda: pose step, and each point's step by back-substitution.
void solve_step(const Reduced& r, double lambda, Eigen::VectorXd& dx, std::vector<double>& drho) {
  Eigen::MatrixXd S = r.S;
  Eigen::VectorXd g = r.g;
  std::vector<double> hrr(r.hrr.size());
  for (size_t k = 0; k < r.hrr.size(); ++k) {
    hrr[k] = r.hrr[k] * (1 + lambda) + 1e-12;
    for (int a = 0; a < r.nx[k]; ++a) {
      const auto [ia, va] = r.hxr[k][a];
      g[ia] -= va * r.gr[k] / hrr[k];
      for (int b = 0; b < r.nx[k]; ++b) S(ia, r.hxr[k][b].first) -= va * r.hxr[k][b].second / hrr[k];
    }
  }
  // A parameter nothing observes (the insertions under pure rotation) is still damped.
  const double floor = 1e-6 * std::max(r.S.diagonal().mean(), 1e-12);
  for (int i = 0; i < S.rows(); ++i) S(i, i) += lambda * std::max(r.S(i, i), floor) + 1e-9;
  dx = S.ldlt().solve(-g);
  drho.assign(r.hrr.size(), 0);
  for (size_t k = 0; k < r.hrr.size(); ++k) {
    double c = r.gr[k];
    for (int a = 0; a < r.nx[k]; ++a) c += r.hxr[k][a].second * dx[r.hxr[k][a].first];
    drho[k] = -c / hrr[k];
  }
}

// The starting rotations: the nearest rotation to K^-1 H K (its first two columns, for a zoom).
cv::Matx33d rotation_from_map(const cv::Matx33d& H, const cv::Matx33d& K) {
  const cv::Matx33d M = K.inv() * H * K;
  cv::Vec3d c0(M(0, 0), M(1, 0), M(2, 0)), c1(M(0, 1), M(1, 1), M(2, 1));
  const double scale = 0.5 * (cv::norm(c0) + cv::norm(c1));
  c0 *= 1.0 / scale;
  c1 *= 1.0 / scale;
  if (cv::determinant(M) < 0) { c0 = -c0; c1 = -c1; }  // a homography's overall sign is arbitrary
  const cv::Vec3d c2 = c0.cross(c1);
  const cv::Matx33d A(c0[0], c1[0], c2[0], c0[1], c1[1], c2[1], c0[2], c1[2], c2[2]);
  cv::Matx31d w;
  cv::Matx33d u, vt;
  cv::SVD::compute(A, w, u, vt);
  return (u * vt).t();  // (camera -> reference)^T
}

// Starting insertions from each pair's essential matrix: the direction between the two centres,
// u_ij (world axes), must be that of c_j - c_i = d_j a_j - d_i a_i (a = R^T s, the shaft), which
// is linear in the insertions; d_ref = 1. Without a pair to go by, 1.
std::vector<double> insertions_from_pairs(const std::vector<PairObservations>& obs, const std::vector<bool>& active, int reference,
                                          const State& s, const cv::Matx33d& K, double px_scale) {
  const int n = int(s.R.size());
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd b = Eigen::VectorXd::Zero(n);
  for (const auto& ob : obs) {
    std::vector<cv::Point2f> P = ob.p, Q = ob.q;
    P.insert(P.end(), ob.ep.begin(), ob.ep.end());
    Q.insert(Q.end(), ob.eq.begin(), ob.eq.end());
    if (!active[ob.i] || !active[ob.j] || P.size() < 8) continue;
    cv::Mat inl;
    const cv::Mat E = cv::findEssentialMat(P, Q, K, cv::RANSAC, 0.999, px_scale, inl);
    if (E.rows != 3 || E.cols != 3) continue;
    cv::Mat Rm, tm;
    const int good = cv::recoverPose(E, P, Q, K, Rm, tm, inl);
    if (good < 8) continue;
    const cv::Matx33d Rij(Rm);
    const cv::Vec3d t(tm);
    const cv::Vec3d u = cv::normalize(-(s.R[ob.i].t() * (Rij.t() * t)));
    const cv::Vec3d ai = s.R[ob.i].t() * s.s, aj = s.R[ob.j].t() * s.s;
    // u x (d_j a_j - d_i a_i) = 0: three rows, weighted by the inliers.
    const cv::Vec3d ci = -u.cross(ai), cj = u.cross(aj);
    for (int r = 0; r < 3; ++r) {
      const double w = good, row[2] = {ci[r], cj[r]};
      const int idx[2] = {ob.i, ob.j};
      for (int x = 0; x < 2; ++x)
        for (int y = 0; y < 2; ++y) A(idx[x], idx[y]) += w * row[x] * row[y];
    }
  }
  // d_ref = 1: move its column to the right-hand side, and hold unconstrained frames at 1.
  Eigen::MatrixXd M = A;
  for (int f = 0; f < n; ++f) {
    b[f] -= A(f, reference);
    M(f, reference) = M(reference, f) = 0;
  }
  M(reference, reference) = 1;
  b[reference] = 1;
  const double tr = std::max(M.diagonal().maxCoeff(), 1.0);
  for (int f = 0; f < n; ++f) {
    M(f, f) += 1e-6 * tr;
    b[f] += 1e-6 * tr;
  }
  const Eigen::VectorXd d = M.ldlt().solve(b);
  std::vector<double> out(n, 1.0);
  for (int f = 0; f < n; ++f)
    if (active[f] && std::isfinite(d[f]) && d[f] > 0.05) out[f] = d[f];
  return out;
}

// Both ways of every match: the homography's inliers, then the epipolar set (mosaic_pairs.h: the
// near points the homography leaves out). The poses are solved from both; the fields are fitted to
// both, or to the homography's inliers alone where the others would fold a frame.
std::vector<Point> make_points(const std::vector<PairObservations>& obs, const std::vector<bool>& active, const cv::Matx33d& K) {
  const cv::Matx33d Kinv = K.inv();
  std::vector<Point> pts;
  auto add = [&](const PairObservations& ob, const std::vector<cv::Point2f>& P, const std::vector<cv::Point2f>& Q, bool field) {
    for (size_t k = 0; k < P.size(); ++k) {
      const cv::Point2d p = P[k], q = Q[k];
      pts.push_back({ob.i, ob.j, Kinv * cv::Vec3d(p.x, p.y, 1), q, field});
      pts.push_back({ob.j, ob.i, Kinv * cv::Vec3d(q.x, q.y, 1), p, field});
    }
  };
  for (const auto& ob : obs)
    if (active[ob.i] && active[ob.j]) add(ob, ob.p, ob.q, true);
  for (const auto& ob : obs)
    if (active[ob.i] && active[ob.j]) add(ob, ob.ep, ob.eq, false);
  return pts;
}

// Levenberg-Marquardt over the poses and the points; returns the iterations taken, or -1 when
// they ran out still lowering the cost (a valley the matches do not pin down).
int adjust(const cv::Matx33d& K, State& s, const Layout& L, const std::vector<Point>& pts, std::vector<double>& rho,
           const ScopeMotionOptions& o) {
  double lambda = 1e-3, cost = total_cost(K, s, pts, rho, o.huber_px);
  int it = 0;
  for (; it < o.iterations; ++it) {
    const Reduced r = reduce(K, s, L, pts, rho, o.huber_px);
    bool lowered = false;
    while (!lowered && lambda < 1e8) {
      Eigen::VectorXd dx;
      std::vector<double> drho;
      solve_step(r, lambda, dx, drho);
      if (!dx.allFinite()) { lambda *= 10; continue; }
      const State trial = moved(s, L, dx);
      std::vector<double> trho = rho;
      for (size_t k = 0; k < rho.size(); ++k) trho[k] += drho[k];
      const double c = total_cost(K, trial, pts, trho, o.huber_px);
      if (c < cost) {
        lowered = true;
        const bool converged = cost - c < 1e-9 * cost;
        s = trial;
        rho = std::move(trho);
        cost = c;
        lambda = std::max(lambda / 3, 1e-9);
        if (converged) return it + 1;
      } else {
        lambda *= 4;
      }
    }
    if (!lowered) return it + 1;
  }
  return -1;
}

// A frame's inverse depth over its pixels: bilinear between nodes, fitted to its points weighted by
// how well each is triangulated (its Gauss-Newton information), with a bending penalty.
std::vector<double> fit_depth_field(const LocalWarp& grid, const std::vector<cv::Point2d>& at, const std::vector<double>& rho,
                                    const std::vector<double>& weight, double bending) {
  const int N = grid.nx * grid.ny;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(N, N);
  Eigen::VectorXd b = Eigen::VectorXd::Zero(N);
  double total = 0, mean = 0;
  for (size_t k = 0; k < at.size(); ++k) {
    const Footprint f = footprint(grid, at[k].x, at[k].y);
    for (int a = 0; a < 4; ++a) {
      b[f.node[a]] += weight[k] * f.w[a] * rho[k];
      for (int c = 0; c < 4; ++c) A(f.node[a], f.node[c]) += weight[k] * f.w[a] * f.w[c];
    }
    total += weight[k];
    mean += weight[k] * rho[k];
  }
  if (total <= 0) return std::vector<double>(N, 0.0);
  mean /= total;
  const double lb = bending * total / N, ld = 1e-4 * total / N;
  auto stencil = [&](int i0, int i1, int i2) {
    const int id[3] = {i0, i1, i2};
    const double c[3] = {1, -2, 1};
    for (int a = 0; a < 3; ++a)
      for (int e = 0; e < 3; ++e) A(id[a], id[e]) += lb * c[a] * c[e];
  };
  for (int y = 0; y < grid.ny; ++y)
    for (int x = 0; x < grid.nx; ++x) {
      const int i = y * grid.nx + x;
      if (x + 2 < grid.nx) stencil(i, i + 1, i + 2);
      if (y + 2 < grid.ny) stencil(i, i + grid.nx, i + 2 * grid.nx);
      A(i, i) += ld;  // towards the mean where no point reaches
      b[i] += ld * mean;
    }
  const Eigen::VectorXd v = A.ldlt().solve(b);
  return std::vector<double>(v.data(), v.data() + N);
}

double field_at(const LocalWarp& grid, const std::vector<double>& field, const cv::Point2d& x) {
  const Footprint f = footprint(grid, x.x, x.y);
  double v = 0;
  for (int a = 0; a < 4; ++a) v += f.w[a] * field[f.node[a]];
  return v;
}

// Inverse depths below this (in units of the reference's trocar distance) put a point behind its
// host camera; about zero is a point at infinity (no baseline), kept.
constexpr double kMinRho = -0.01;
constexpr size_t kMinFramePoints = 30;

// A frame's points: where each lies in it, its inverse depth, its information (d px / d rho,
// squared) and whether it is one of the homography's inliers.
struct FramePoints {
  std::vector<cv::Point2d> at;
  std::vector<double> rho, info;
  std::vector<bool> homography;
  void add(const cv::Point2d& x, double r, double i, bool h) {
    at.push_back(x);
    rho.push_back(r);
    info.push_back(i);
    homography.push_back(h);
  }
};

// The field, re-weighted (Huber, in pixels of the mapping each point's misfit moves) so that
// what the smooth field cannot follow (a near organ's edge over the wall behind it) does not bend
// it over the rest.
std::vector<double> depth_field(const LocalWarp& grid, const FramePoints& p, bool homography_only, double bending, double huber_px) {
  std::vector<double> info = p.info;
  for (size_t k = 0; k < info.size(); ++k)
    if (homography_only && !p.homography[k]) info[k] = 0;
  std::vector<double> w = info, field = fit_depth_field(grid, p.at, p.rho, w, bending);
  for (int round = 0; round < 3; ++round) {
    for (size_t k = 0; k < p.at.size(); ++k)
      w[k] = info[k] * huber_weight(std::abs(p.rho[k] - field_at(grid, field, p.at[k])) * std::sqrt(info[k]), huber_px);
    field = fit_depth_field(grid, p.at, p.rho, w, bending);
  }
  return field;
}

// The field D on `grid`'s nodes that a frame's inverse depth gives against its own 2D map
// (rotation + zoom, say): x + D(x) = H^-1 K (R^T K^-1 x + rho(x) c). It then holds only what that map
// leaves, as mosaic_local's fields do.
LocalWarp parallax_warp(const LocalWarp& grid, const std::vector<double>& field, const Pose& P, const cv::Matx33d& H,
                        const cv::Matx33d& K) {
  LocalWarp w = grid;
  const cv::Matx33d back = H.inv() * K, ray_w = P.R.t() * K.inv();
  for (int y = 0; y < w.ny; ++y)
    for (int x = 0; x < w.nx; ++x) {
      const double u = x * (w.frame.width - 1.0) / (w.nx - 1), v = y * (w.frame.height - 1.0) / (w.ny - 1);
      const cv::Vec3d q = back * (ray_w * cv::Vec3d(u, v, 1) + field[y * w.nx + x] * P.c);
      // Behind frame i's 2D map's view of the reference plane: an implausible field, refused as such.
      w.d[y * w.nx + x] = q[2] > 1e-9 ? cv::Vec2d(q[0] / q[2] - u, q[1] / q[2] - v) : cv::Vec2d(1e9, 1e9);
    }
  return w;
}

// The dense correspondences, both ways, triangulated with the solved poses: kept where they
// reproject within huber_px and lie in front of the host camera. A highlight sliding along the
// epipolar line still fits some depth: the fields' Huber re-weighting is what limits it.
void add_dense_points(const std::vector<PairObservations>& dense, const std::vector<bool>& active, const State& s,
                      const cv::Matx33d& K, const ScopeMotionOptions& o, std::vector<FramePoints>& fp) {
  const cv::Matx33d Kinv = K.inv();
  for (const auto& ob : dense) {
    if (!active[ob.i] || !active[ob.j]) continue;
    for (int way = 0; way < 2; ++way) {
      const int h = way ? ob.j : ob.i, t = way ? ob.i : ob.j;
      const Pose H = pose_of(s.R[h], s.d[h], s.s), T = pose_of(s.R[t], s.d[t], s.s);
      for (size_t k = 0; k < ob.p.size(); ++k) {
        const cv::Point2d a = way ? ob.q[k] : ob.p[k], b = way ? ob.p[k] : ob.q[k];
        Point p{h, t, Kinv * cv::Vec3d(a.x, a.y, 1), b, false};
        const double rho = triangulate(K, H, T, p);
        cv::Vec2d e, jr;
        // Negated comparisons and isfinite: a NaN point would poison the frame's whole field.
        if (!(rho >= kMinRho) || !misfit(K, H, T, p, rho, e) || !(cv::norm(e) <= o.huber_px)) continue;
        if (!rho_jacobian(K, H, T, p, rho, jr) || !std::isfinite(jr.dot(jr))) continue;
        fp[h].add(a, rho, jr.dot(jr), false);
      }
    }
  }
}

// Each point's frame, position there, inverse depth and information, over the points that
// reproject within 3 huber_px in front of their host camera; their count, RMS and the share
// missed into `m`.
std::vector<FramePoints> frame_points(const cv::Matx33d& K, const State& s, const std::vector<Point>& pts,
                                      const std::vector<double>& rho, const ScopeMotionOptions& o, ScopeMotion& m) {
  std::vector<FramePoints> fp(s.R.size());
  double sq = 0;
  int used = 0;
  for (size_t k = 0; k < pts.size(); ++k) {
    const Point& p = pts[k];
    const Pose h = pose_of(s.R[p.h], s.d[p.h], s.s), t = pose_of(s.R[p.t], s.d[p.t], s.s);
    cv::Vec2d e, jr;
    // Behind the host camera (an outlier along its epipolar line fits there too) counts as a miss.
    if (rho[k] < kMinRho || !misfit(K, h, t, p, rho[k], e) || !(cv::norm(e) <= 3 * o.huber_px)) continue;
    sq += e.dot(e);
    ++used;
    if (!rho_jacobian(K, h, t, p, rho[k], jr)) continue;
    const cv::Vec3d px = K * p.ray;
    fp[p.h].add({px[0] / px[2], px[1] / px[2]}, rho[k], jr.dot(jr), p.field);
  }
  m.points = used;
  m.outlier_fraction = pts.empty() ? 0.0 : 1.0 - double(used) / pts.size();
  m.rms_px = used ? std::sqrt(sq / used) : 0;
  return fp;
}

// A frame's depth field as a warp against its 2D map H. Every point first: the near organs' too,
// stiffer (x4, x16) where their edge would fold the frame (what hides behind an organ from one
// view); then the homography's inliers alone (the wall behind); and if that folds too, or the
// frame has too few points, none (the fields alone).
LocalWarp frame_warp(const FramePoints& fp, const Pose& P, const cv::Matx33d& H, const cv::Matx33d& K, cv::Size size,
                     const ScopeMotionOptions& o) {
  if (fp.at.size() < kMinFramePoints) return {};
  const LocalWarp grid{size, o.nodes_x, o.nodes_y, std::vector<cv::Vec2d>(o.nodes_x * o.nodes_y)};
  for (double bend : {o.bending, 4 * o.bending, 16 * o.bending}) {
    const LocalWarp w = parallax_warp(grid, depth_field(grid, fp, false, bend, o.huber_px), P, H, K);
    if (implausible_warp(w, 1.0, kDepthFoldSlope).empty()) return w;
  }
  const LocalWarp w = parallax_warp(grid, depth_field(grid, fp, true, o.bending, o.huber_px), P, H, K);
  return implausible_warp(w, 1.0, kDepthFoldSlope).empty() ? w : LocalWarp{};
}

}  // namespace

ScopeMotion solve_scope_motion(const std::vector<cv::Matx33d>& to_ref, const std::vector<bool>& active, int reference,
                               const std::vector<PairObservations>& obs, const cv::Matx33d& K, cv::Size size,
                               const ScopeMotionOptions& o, const std::vector<PairObservations>* dense) {
  const int n = int(to_ref.size());
  ScopeMotion m;
  State s;
  Layout L;
  L.base.assign(n, -1);
  for (int f = 0; f < n; ++f) {
    s.R.push_back(active[f] ? rotation_from_map(to_ref[f], K) : cv::Matx33d::eye());
    s.d.push_back(1.0);
    if (active[f] && f != reference) { L.base[f] = L.count; L.count += 4; }
  }
  s.R[reference] = cv::Matx33d::eye();
  s.d = insertions_from_pairs(obs, active, reference, s, K, std::max(1.0, size.width / 640.0));
  const std::vector<Point> pts = make_points(obs, active, K);
  if (pts.size() < 20) { m.why = "too few matches to triangulate"; return m; }
  std::vector<double> rho(pts.size());
  for (size_t k = 0; k < pts.size(); ++k) {
    const Point& p = pts[k];
    rho[k] = triangulate(K, pose_of(s.R[p.h], s.d[p.h], s.s), pose_of(s.R[p.t], s.d[p.t], s.s), p);
  }
  // The shaft is held until the rest has settled: free from the start, it wandered into
  // valleys a wrong insertion opens.
  const int held = adjust(K, s, L, pts, rho, o);
  L.shaft = L.count;
  L.count += 2;
  const int free = held < 0 ? -1 : adjust(K, s, L, pts, rho, o);
  if (free < 0) {
    m.why = "no convergence in " + std::to_string(o.iterations) + " iterations";
    return m;
  }
  m.iterations = held + free;

  // Per frame: its points' inverse depths and weights, then the field, then the warp.
  std::vector<FramePoints> fp = frame_points(K, s, pts, rho, o, m);
  if (dense) add_dense_points(*dense, active, s, K, o, fp);
  m.R = s.R;
  m.insertion = s.d;
  m.shaft = s.s;
  m.to_ref = to_ref;
  m.warps.assign(n, LocalWarp{});
  m.centre.assign(n, cv::Vec3d());
  for (int f = 0; f < n; ++f) {
    if (!active[f]) continue;
    const Pose P = pose_of(s.R[f], s.d[f], s.s);
    m.centre[f] = P.c;
    if (f != reference) m.warps[f] = frame_warp(fp[f], P, to_ref[f], K, size, o);
  }
  m.ok = true;
  return m;
}

// Each active frame's partner: the frame it shares the most matches with (pairs listed once).
static std::vector<std::pair<int, int>> flow_pairs(const std::vector<bool>& active, const std::vector<PairObservations>& obs) {
  std::vector<std::pair<int, int>> pairs;
  for (size_t f = 0; f < active.size(); ++f) {
    if (!active[f]) continue;
    const PairObservations* best = nullptr;
    for (const auto& ob : obs)
      if ((ob.i == int(f) || ob.j == int(f)) && active[ob.i] && active[ob.j] &&
          (!best || ob.p.size() + ob.ep.size() > best->p.size() + best->ep.size()))
        best = &ob;
    if (!best) continue;
    const std::pair<int, int> p{std::min(best->i, best->j), std::max(best->i, best->j)};
    if (std::find(pairs.begin(), pairs.end(), p) == pairs.end()) pairs.push_back(p);
  }
  return pairs;
}

std::vector<PairObservations> dense_matches(const std::vector<cv::Mat1b>& grey, const std::vector<cv::Mat1b>& masks,
                                            const std::vector<cv::Matx33d>& to_ref, const std::vector<bool>& active,
                                            const std::vector<PairObservations>& obs, int step) {
  const std::vector<std::pair<int, int>> pairs = flow_pairs(active, obs);
  std::vector<PairObservations> out(pairs.size());
  cv::parallel_for_(cv::Range(0, int(pairs.size())), [&](const cv::Range& range) {
    for (int k = range.start; k < range.end; ++k) {
      const auto [i, j] = pairs[k];
      // Frame j onto frame i's pixels by the 2D layout: x_j = H_j^-1 H_i x_i.
      const cv::Matx33d j_from_i = to_ref[j].inv() * to_ref[i];
      cv::Mat1b wj, wm;
      cv::warpPerspective(grey[j], wj, j_from_i, grey[i].size(), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_CONSTANT, 0);
      cv::warpPerspective(masks[j], wm, j_from_i, grey[i].size(), cv::INTER_NEAREST | cv::WARP_INVERSE_MAP, cv::BORDER_CONSTANT, 0);
      cv::Ptr<cv::DISOpticalFlow> dis = cv::DISOpticalFlow::create(cv::DISOpticalFlow::PRESET_MEDIUM);
      cv::Mat2f fwd, bwd;
      dis->calc(grey[i], wj, fwd);
      dis->calc(wj, grey[i], bwd);
      PairObservations& o = out[k];
      o.i = i;
      o.j = j;
      for (int y = step / 2; y < grey[i].rows; y += step)
        for (int x = step / 2; x < grey[i].cols; x += step) {
          if (!masks[i](y, x)) continue;
          const cv::Vec2f f = fwd(y, x);
          if (!std::isfinite(f[0]) || !std::isfinite(f[1])) continue;
          const cv::Point2f to(x + f[0], y + f[1]);
          const int tx = int(std::lround(to.x)), ty = int(std::lround(to.y));
          if (tx < 0 || ty < 0 || tx >= wj.cols || ty >= wj.rows || !wm(ty, tx)) continue;
          const cv::Vec2f b = bwd(ty, tx);
          if (!(std::hypot(f[0] + b[0], f[1] + b[1]) <= 0.5)) continue;
          const cv::Vec3d q = j_from_i * cv::Vec3d(to.x, to.y, 1);
          if (!(q[2] > 0)) continue;
          o.p.emplace_back(float(x), float(y));
          o.q.emplace_back(float(q[0] / q[2]), float(q[1] / q[2]));
        }
    }
  });
  return out;
}

}  // namespace envmap
