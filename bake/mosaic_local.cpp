#include "mosaic_local.h"

#include <algorithm>
#include <cmath>
#include <map>

#include <Eigen/IterativeLinearSolvers>
#include <Eigen/SparseCore>
#include <opencv2/imgproc.hpp>

namespace envmap {

// Bilinear footprint of a point on the node grid: four node indices and weights.
Footprint footprint(const LocalWarp& g, double x, double y) {
  const double fx = std::clamp(x / std::max(g.frame.width - 1, 1) * (g.nx - 1), 0.0, double(g.nx - 1));
  const double fy = std::clamp(y / std::max(g.frame.height - 1, 1) * (g.ny - 1), 0.0, double(g.ny - 1));
  if (!std::isfinite(fx) || !std::isfinite(fy)) return {{0, 0, 0, 0}, {1, 0, 0, 0}};  // no int of NaN
  const int a = std::min(int(fx), g.nx - 2), b = std::min(int(fy), g.ny - 2);
  const double u = fx - a, v = fy - b;
  return {{b * g.nx + a, b * g.nx + a + 1, (b + 1) * g.nx + a, (b + 1) * g.nx + a + 1},
          {(1 - u) * (1 - v), u * (1 - v), (1 - u) * v, u * v}};
}

namespace {

// d project(H x) / dx.
cv::Matx22d project_jacobian(const cv::Matx33d& H, const cv::Point2d& x) {
  const cv::Vec3d p = H * cv::Vec3d(x.x, x.y, 1);
  const double u = p[0] / p[2], v = p[1] / p[2], z = p[2];
  return {(H(0, 0) - u * H(2, 0)) / z, (H(0, 1) - u * H(2, 1)) / z, (H(1, 0) - v * H(2, 0)) / z, (H(1, 1) - v * H(2, 1)) / z};
}

// One residual of a match: its misfit in the reference, in units of frame pixels (divided by the
// local scale of the two maps, as the bundle adjustment measures in the frames' own pixels), and
// the derivatives with respect to the field values at the two frames' points.
struct Linearised {
  cv::Vec2d e;
  cv::Matx22d Ji, Jj;  // d e / d D_i(p),  d e / d D_j(q)
};

Linearised linearise(const cv::Matx33d& Hi, const LocalWarp& wi, const cv::Point2f& p, const cv::Matx33d& Hj,
                     const LocalWarp& wj, const cv::Point2f& q) {
  const cv::Vec2d di = wi.empty() ? cv::Vec2d() : wi.at(p.x, p.y), dj = wj.empty() ? cv::Vec2d() : wj.at(q.x, q.y);
  const cv::Point2d xi(p.x + di[0], p.y + di[1]), xj(q.x + dj[0], q.y + dj[1]);
  const cv::Matx22d Ji = project_jacobian(Hi, xi), Jj = project_jacobian(Hj, xj);
  const double s = 0.5 * (std::sqrt(std::abs(cv::determinant(Ji))) + std::sqrt(std::abs(cv::determinant(Jj))));
  const cv::Point2d e = project(Hi, xi) - project(Hj, xj);
  return {cv::Vec2d(e.x, e.y) / s, Ji * (1.0 / s), Jj * (-1.0 / s)};
}


using Triplets = std::vector<Eigen::Triplet<double>>;

// Calls f(a, b, c) for every three neighbouring nodes of a field along either grid axis: the
// stencil (1, -2, 1) of the bending penalty.
template <typename F> void for_each_stencil(const LocalWarp& w, F f) {
  for (int y = 0; y < w.ny; ++y)
    for (int x = 1; x + 1 < w.nx; ++x) f(y * w.nx + x - 1, y * w.nx + x, y * w.nx + x + 1);
  for (int y = 1; y + 1 < w.ny; ++y)
    for (int x = 0; x < w.nx; ++x) f((y - 1) * w.nx + x, y * w.nx + x, (y + 1) * w.nx + x);
}

constexpr double kStencil[3] = {1, -2, 1};

// The bending penalty of one frame's field along both grid axes, plus damping: its normal-equation
// entries (weight * L^T L, at the frame's unknowns starting at `base`) and gradient L^T L d.
// With a prior field, the penalties are on the difference from it.
cv::Vec2d off_prior(const LocalWarp& w, const LocalWarp* prior, int k) { return prior ? w.d[k] - prior->d[k] : w.d[k]; }

void add_regulariser(const LocalWarp& w, const LocalWarp* prior, int base, double bending, double damping, Triplets& t,
                     Eigen::VectorXd& g) {
  for_each_stencil(w, [&](int a, int b, int c) {
    const int idx[3] = {a, b, c};
    for (int ch = 0; ch < 2; ++ch) {
      double r = 0;
      for (int k = 0; k < 3; ++k) r += kStencil[k] * off_prior(w, prior, idx[k])[ch];
      for (int k = 0; k < 3; ++k) {
        g[base + 2 * idx[k] + ch] += bending * kStencil[k] * r;
        for (int l = 0; l < 3; ++l) t.emplace_back(base + 2 * idx[k] + ch, base + 2 * idx[l] + ch, bending * kStencil[k] * kStencil[l]);
      }
    }
  });
  for (int k = 0; k < w.nx * w.ny; ++k)
    for (int ch = 0; ch < 2; ++ch) {
      t.emplace_back(base + 2 * k + ch, base + 2 * k + ch, damping);
      g[base + 2 * k + ch] += damping * off_prior(w, prior, k)[ch];
    }
}

// The penalty add_regulariser linearises: bending / 2 |L d|^2 + damping / 2 |d|^2 (d: off the prior).
double regulariser_cost(const LocalWarp& w, const LocalWarp* prior, double bending, double damping) {
  double c = 0;
  for_each_stencil(w, [&](int a, int b, int cc) {
    const cv::Vec2d r = kStencil[0] * off_prior(w, prior, a) + kStencil[1] * off_prior(w, prior, b) + kStencil[2] * off_prior(w, prior, cc);
    c += 0.5 * bending * r.dot(r);
  });
  for (int k = 0; k < w.nx * w.ny; ++k) c += 0.5 * damping * off_prior(w, prior, k).dot(off_prior(w, prior, k));
  return c;
}


// Per frame (and over all): the RMS of its matches' misfit under the current fields, over the
// matches within `outlier_px`, and the fraction beyond it (what moves on its own: instruments,
// sliding highlights, tissue pushed by a grasper).
struct Misfit {
  std::vector<double> frame_rms, frame_outliers;
  double rms = 0;
};

Misfit measure(const std::vector<cv::Matx33d>& H, const std::vector<LocalWarp>& warps, const std::vector<bool>& active,
               const std::vector<PairObservations>& obs, double outlier_px) {
  std::vector<double> sq(H.size(), 0), cnt(H.size(), 0), out(H.size(), 0);
  double all = 0, n = 0;
  for (const auto& o : obs) {
    if (!active[o.i] || !active[o.j]) continue;
    for (size_t k = 0; k < o.p.size(); ++k) {
      const cv::Vec2d e = linearise(H[o.i], warps[o.i], o.p[k], H[o.j], warps[o.j], o.q[k]).e;
      const double r2 = e.dot(e);
      const bool outlier = r2 > outlier_px * outlier_px;
      for (int f : {o.i, o.j}) {
        if (outlier) out[f] += 1;
        else { sq[f] += r2; cnt[f] += 1; }
      }
      if (!outlier) { all += r2; n += 1; }
    }
  }
  Misfit m;
  m.frame_rms.assign(H.size(), -1);
  m.frame_outliers.assign(H.size(), 0);
  for (size_t f = 0; f < H.size(); ++f) {
    if (cnt[f] > 0) m.frame_rms[f] = std::sqrt(sq[f] / cnt[f]);
    if (cnt[f] + out[f] > 0) m.frame_outliers[f] = out[f] / (cnt[f] + out[f]);
  }
  m.rms = n > 0 ? std::sqrt(all / n) : 0;
  return m;
}

// The unknowns of all fields: where each frame's start (-1: no field) and its penalty weights.
struct Unknowns {
  std::vector<int> base;
  const std::vector<LocalWarp>* prior = nullptr;  // per frame, or none
  const LocalWarp* prior_of(size_t i) const { return prior && !(*prior)[i].empty() ? &(*prior)[i] : nullptr; }
  int count = 0;
  std::vector<double> bending, damping;
};

// What every Gauss-Newton round must lower: the Huber loss of the matches plus the fields' penalties.
double total_cost(const std::vector<cv::Matx33d>& to_ref, const std::vector<LocalWarp>& warps, const std::vector<bool>& active,
                  const std::vector<PairObservations>& obs, const Unknowns& u, double huber_px) {
  double c = 0;
  for (const auto& ob : obs) {
    if (!active[ob.i] || !active[ob.j]) continue;
    for (size_t k = 0; k < ob.p.size(); ++k) {
      const cv::Vec2d e = linearise(to_ref[ob.i], warps[ob.i], ob.p[k], to_ref[ob.j], warps[ob.j], ob.q[k]).e;
      c += huber_loss(std::sqrt(e.dot(e)), huber_px);
    }
  }
  for (size_t i = 0; i < warps.size(); ++i)
    if (u.base[i] >= 0) c += regulariser_cost(warps[i], u.prior_of(i), u.bending[i], u.damping[i]);
  return c;
}

// Steps of at most this part of a pixel at every node are no steps: the rounds have converged.
constexpr double kConvergedPx = 1e-6;
constexpr int kMaxHalvings = 10;

// One Gauss-Newton round at `warps` (Huber weights of their misfit): the step of every node in
// `delta`. False when there is no step to try: not finite, or below kConvergedPx.
bool gauss_newton_step(const std::vector<cv::Matx33d>& to_ref, const std::vector<LocalWarp>& warps,
                       const std::vector<bool>& active, const std::vector<PairObservations>& obs, const Unknowns& u,
                       const LocalRefineOptions& o, Eigen::VectorXd& delta, int& cg_unconverged) {
  const int n = int(to_ref.size()), N = o.nodes_x * o.nodes_y;
  Triplets t;
  Eigen::VectorXd g = Eigen::VectorXd::Zero(u.count);
  // The pair's normal-equation entries, summed densely over its matches first: the two frames'
  // unknowns side by side (frame i's 2N, then j's 2N; a reference frame has none). The matrix is
  // kept across pairs and only its touched entries are read and cleared: zeroing and scanning all
  // (4N)^2 of them per pair was most of the refinement's time at 25 x 19 nodes.
  cv::Mat1d pairA = cv::Mat1d::zeros(4 * N, 4 * N);
  std::vector<int> touched;
  for (const auto& ob : obs) {
    if (!active[ob.i] || !active[ob.j]) continue;
    const LocalWarp &wi = warps[ob.i], &wj = warps[ob.j];
    const int side[2] = {u.base[ob.i], u.base[ob.j]};
    std::vector<double> b(4 * N, 0.0);
    for (size_t k = 0; k < ob.p.size(); ++k) {
      const Linearised L = linearise(to_ref[ob.i], wi, ob.p[k], to_ref[ob.j], wj, ob.q[k]);
      const double wgt = huber_weight(std::sqrt(L.e.dot(L.e)), o.huber_px);
      const Footprint fp[2] = {footprint(wi.empty() ? wj : wi, ob.p[k].x, ob.p[k].y),
                               footprint(wj.empty() ? wi : wj, ob.q[k].x, ob.q[k].y)};
      const cv::Matx22d* J[2] = {&L.Ji, &L.Jj};
      // Columns: (side, node corner, channel) -> local index side*2N + 2*node + ch.
      int col[16];
      double jac[2][16];
      int m = 0;
      for (int s = 0; s < 2; ++s) {
        if (side[s] < 0) continue;
        for (int c = 0; c < 4; ++c)
          for (int ch = 0; ch < 2; ++ch) {
            col[m] = s * 2 * N + 2 * fp[s].node[c] + ch;
            jac[0][m] = (*J[s])(0, ch) * fp[s].w[c];
            jac[1][m] = (*J[s])(1, ch) * fp[s].w[c];
            ++m;
          }
      }
      for (int a = 0; a < m; ++a) {
        b[col[a]] += wgt * (jac[0][a] * L.e[0] + jac[1][a] * L.e[1]);
        for (int c = 0; c < m; ++c) {
          const double v = wgt * (jac[0][a] * jac[0][c] + jac[1][a] * jac[1][c]);
          if (v == 0) continue;
          double& e = pairA(col[a], col[c]);
          if (e == 0) touched.push_back(col[a] * 4 * N + col[c]);
          e += v;
        }
      }
    }
    for (int a = 0; a < 4 * N; ++a) {
      const int sa = a / (2 * N);
      if (side[sa] >= 0) g[side[sa] + a % (2 * N)] += b[a];
    }
    // An entry summed back to exactly 0 is listed twice; it is emitted once, when first read.
    for (int idx : touched) {
      const int a = idx / (4 * N), c = idx % (4 * N);
      const int sa = a / (2 * N), sc = c / (2 * N);
      double& e = pairA(a, c);
      if (e != 0 && side[sa] >= 0 && side[sc] >= 0) t.emplace_back(side[sa] + a % (2 * N), side[sc] + c % (2 * N), e);
      e = 0;
    }
    touched.clear();
  }
  for (int i = 0; i < n; ++i)
    if (u.base[i] >= 0) add_regulariser(warps[i], u.prior_of(i), u.base[i], u.bending[i], u.damping[i], t, g);
  Eigen::SparseMatrix<double> A(u.count, u.count);
  A.setFromTriplets(t.begin(), t.end());
  // Conjugate gradients: where every frame overlaps every other (a scope that hovers), the
  // factorisation fills in to a dense matrix of all unknowns (13 s for 20 frames), while each
  // row holds only the nodes its matches touch.
  Eigen::ConjugateGradient<Eigen::SparseMatrix<double>, Eigen::Lower | Eigen::Upper> solver;
  solver.setTolerance(1e-8);
  solver.setMaxIterations(o.cg_max_iterations);
  solver.compute(A);
  delta = solver.solve(-g);
  // At its iteration cap CG's iterate still lowers the linearised cost (it minimises it over the
  // directions searched so far): it is tried like any step, under the same descent test, and counted.
  if (solver.info() != Eigen::Success) ++cg_unconverged;
  return delta.allFinite() && delta.lpNorm<Eigen::Infinity>() > kConvergedPx;
}

}  // namespace

cv::Vec2d LocalWarp::at(double x, double y) const {
  const Footprint f = footprint(*this, x, y);
  cv::Vec2d v;
  for (int k = 0; k < 4; ++k) v += d[f.node[k]] * f.w[k];
  return v;
}

double LocalWarp::max_displacement() const {
  double m = 0;
  for (const auto& v : d) m = std::max(m, cv::norm(v));
  return m;
}

cv::Point2d map_to_reference(const cv::Matx33d& to_ref, const LocalWarp& w, const cv::Point2d& x) {
  const cv::Vec2d d = w.empty() ? cv::Vec2d() : w.at(x.x, x.y);
  return project(to_ref, {x.x + d[0], x.y + d[1]});
}

cv::Rect2d mapped_border_box(const cv::Matx33d& to, const LocalWarp& w, cv::Size size) {
  double x0 = 1e18, y0 = 1e18, x1 = -1e18, y1 = -1e18;
  const int steps = w.empty() ? 1 : 16;
  for (int k = 0; k <= steps; ++k) {
    const double f = double(k) / steps, W = size.width, H = size.height;
    for (const cv::Point2d& c : {cv::Point2d(f * W, 0), cv::Point2d(f * W, H), cv::Point2d(0, f * H), cv::Point2d(W, f * H)}) {
      const cv::Point2d p = map_to_reference(to, w, c);
      x0 = std::min(x0, p.x); x1 = std::max(x1, p.x);
      y0 = std::min(y0, p.y); y1 = std::max(y1, p.y);
    }
  }
  // The border's nodes too: the field kinks there, between the 16 steps (25 x 19 depth fields).
  for (int k = 0; k < (w.empty() ? 0 : w.nx * w.ny); ++k) {
    const int gx = k % w.nx, gy = k / w.nx;
    if (gx != 0 && gy != 0 && gx != w.nx - 1 && gy != w.ny - 1) continue;
    const cv::Point2d c(gx * (size.width - 1.0) / (w.nx - 1), gy * (size.height - 1.0) / (w.ny - 1));
    const cv::Point2d p = map_to_reference(to, w, c);
    x0 = std::min(x0, p.x); x1 = std::max(x1, p.x);
    y0 = std::min(y0, p.y); y1 = std::max(y1, p.y);
  }
  return {x0, y0, x1 - x0, y1 - y0};
}

cv::Rect local_canvas_bounds(const cv::Matx33d& canvas_from_frame, const LocalWarp& w, cv::Size size, cv::Size canvas) {
  const cv::Rect2d b = mapped_border_box(canvas_from_frame, w, size);
  return clipped_rect(b.x - 1, b.y - 1, b.x + b.width + 2, b.y + b.height + 2, canvas);
}

// The largest slope of the field between neighbouring nodes (px of displacement per px).
static double max_slope(const LocalWarp& w) {
  const double sx = double(w.frame.width - 1) / (w.nx - 1), sy = double(w.frame.height - 1) / (w.ny - 1);
  double slope = 0;
  for (int y = 0; y < w.ny; ++y)
    for (int x = 0; x < w.nx; ++x) {
      if (x + 1 < w.nx) slope = std::max(slope, cv::norm(w.d[y * w.nx + x + 1] - w.d[y * w.nx + x]) / sx);
      if (y + 1 < w.ny) slope = std::max(slope, cv::norm(w.d[(y + 1) * w.nx + x] - w.d[y * w.nx + x]) / sy);
    }
  return slope;
}

// The smallest Jacobian determinant of x -> x + D(x): bilinear within a cell, its determinant is
// affine in each cell coordinate, so the cells' corners bound it. Below zero the frame folds over
// itself; the slope alone does not say so (two columns of slope 0.85 can fold).
static double min_determinant(const LocalWarp& w) {
  const double sx = double(w.frame.width - 1) / (w.nx - 1), sy = double(w.frame.height - 1) / (w.ny - 1);
  double lowest = 1;
  for (int y = 0; y + 1 < w.ny; ++y)
    for (int x = 0; x + 1 < w.nx; ++x) {
      const cv::Vec2d d00 = w.d[y * w.nx + x], d10 = w.d[y * w.nx + x + 1], d01 = w.d[(y + 1) * w.nx + x],
                      d11 = w.d[(y + 1) * w.nx + x + 1];
      for (const auto& [a, b] : {std::pair{d10 - d00, d01 - d00}, {d10 - d00, d11 - d10}, {d11 - d01, d01 - d00}, {d11 - d01, d11 - d10}})
        lowest = std::min(lowest, (1 + a[0] / sx) * (1 + b[1] / sy) - (a[1] / sx) * (b[0] / sy));
    }
  return lowest;
}

constexpr double kMinDeterminant = 0.1;  // the Newton inverse's own bound (invert_field)

std::string implausible_warp(const LocalWarp& w, double max_fraction, double fold_slope) {
  if (w.empty()) return "";
  // std::max and std::min pass over a NaN: look for one first.
  for (const cv::Vec2d& d : w.d)
    if (!std::isfinite(d[0]) || !std::isfinite(d[1])) return "implausible_warp: the local field is not finite";
  const double m = w.max_displacement();
  char buf[160];
  if (!(m <= max_fraction * w.frame.width)) {
    std::snprintf(buf, sizeof buf, "implausible_warp: the local field moves pixels by %.1f px (bound %.1f px)", m,
                  max_fraction * w.frame.width);
    return buf;
  }
  const double slope = max_slope(w);
  if (!(slope < fold_slope)) {
    std::snprintf(buf, sizeof buf, "implausible_warp: the local field's slope %.2f would fold the frame (bound %.1f)", slope,
                  fold_slope);
    return buf;
  }
  const double det = min_determinant(w);
  if (!(det >= kMinDeterminant)) {
    std::snprintf(buf, sizeof buf, "implausible_warp: the local field would fold the frame (Jacobian determinant %.2f, bound %.1f)", det,
                  kMinDeterminant);
    return buf;
  }
  return "";
}

FieldVerdict worst_field(const LocalRefinement& local, const std::vector<bool>& active, int reference, const FieldBounds& b) {
  // Each test in turn ranks the frames that fail it: the first test any frame fails decides.
  int worst = -1;
  double excess = 0;
  for (int i = 0; i < int(active.size()); ++i) {
    if (!active[i] || i == reference || implausible_warp(local.warps[i], b.max_warp_fraction).empty()) continue;
    const LocalWarp& w = local.warps[i];
    const double e = std::max(w.max_displacement() / (b.max_warp_fraction * w.frame.width), max_slope(w) / kFoldingSlope);
    if (worst < 0 || e > excess) { worst = i; excess = e; }
  }
  if (worst >= 0) return {worst, implausible_warp(local.warps[worst], b.max_warp_fraction)};
  char buf[200];
  double most = b.max_outlier_fraction;
  for (int i = 0; i < int(active.size()); ++i)
    if (active[i] && i != reference && local.frame_outliers[i] > most) { worst = i; most = local.frame_outliers[i]; }
  if (worst >= 0) {
    std::snprintf(buf, sizeof buf, "inconsistent: %.0f%% of its matches disagree by more than %.1f px after local refinement (bound %.0f%%)",
                  100 * most, b.outlier_px, 100 * b.max_outlier_fraction);
    return {worst, buf};
  }
  double worst_rms = b.max_rms_px;
  for (int i = 0; i < int(active.size()); ++i)
    if (active[i] && i != reference && local.frame_rms[i] > worst_rms) { worst = i; worst_rms = local.frame_rms[i]; }
  if (worst < 0) return {};
  std::snprintf(buf, sizeof buf, "residual_too_high: %.2f px RMS after local refinement (bound %.2f px; %.2f px under the global map)",
                worst_rms, b.max_rms_px, local.frame_rms_before[worst]);
  return {worst, buf, true};
}

LocalRefinement refine_to_bounds(const std::vector<cv::Matx33d>& to_ref, const std::vector<bool>& active, int reference,
                                 const std::vector<PairObservations>& obs, cv::Size size, const LocalRefineOptions& o,
                                 const FieldBounds& b, FieldVerdict& verdict) {
  LocalRefinement coarse = refine_locally(to_ref, active, reference, obs, size, o);
  verdict = worst_field(coarse, active, reference, b);
  const bool finer_grid = o.fine_nodes_x >= o.nodes_x && o.fine_nodes_y >= o.nodes_y &&
                          o.fine_nodes_x * o.fine_nodes_y > o.nodes_x * o.nodes_y;
  if (!verdict.rms_only || !finer_grid) return coarse;
  LocalRefineOptions fine = o;
  fine.nodes_x = o.fine_nodes_x;
  fine.nodes_y = o.fine_nodes_y;
  LocalRefinement finer = refine_locally(to_ref, active, reference, obs, size, fine);
  const FieldVerdict v = worst_field(finer, active, reference, b);
  if (v.frame >= 0) return coarse;
  verdict = v;
  return finer;
}

LocalRefinement refine_locally(const std::vector<cv::Matx33d>& to_ref, const std::vector<bool>& active, int reference,
                               const std::vector<PairObservations>& obs, cv::Size size, const LocalRefineOptions& o,
                               const std::vector<LocalWarp>* prior) {
  const int n = int(to_ref.size()), N = o.nodes_x * o.nodes_y;
  LocalRefinement r;
  r.warps.assign(n, LocalWarp{});
  Unknowns u;
  u.base.assign(n, -1);
  u.prior = prior;
  if (prior) {
    CV_Assert(int(prior->size()) == n);
    for (const LocalWarp& w : *prior) CV_Assert(w.empty() || (w.nx == o.nodes_x && w.ny == o.nodes_y));
  }
  for (int i = 0; i < n; ++i) {
    if (!active[i] || i == reference) continue;
    r.warps[i] = LocalWarp{size, o.nodes_x, o.nodes_y, std::vector<cv::Vec2d>(N)};
    u.base[i] = u.count;
    u.count += 2 * N;
  }
  const Misfit before = measure(to_ref, r.warps, active, obs, o.outlier_px);
  r.frame_rms_before = before.frame_rms;
  r.rms_before = before.rms;
  for (int i = 0; i < n; ++i)
    if (u.base[i] >= 0 && u.prior_of(i)) r.warps[i] = (*prior)[i];
  if (u.count == 0) {
    r.frame_rms = before.frame_rms;
    r.frame_outliers = before.frame_outliers;
    r.rms = before.rms;
    return r;
  }
  // Observations per frame set each frame's bending weight: the penalty keeps the same strength
  // against the data whether a frame has 50 matches or 2000.
  std::vector<double> count(n, 0);
  for (const auto& ob : obs)
    if (active[ob.i] && active[ob.j])
      for (int f : {ob.i, ob.j}) count[f] += double(ob.p.size());
  for (int i = 0; i < n; ++i) {
    u.bending.push_back(o.bending * std::max(count[i], 1.0) / N);
    u.damping.push_back(o.damping * std::max(count[i], 1.0) / N);
  }
  auto cost = [&](const std::vector<LocalWarp>& warps) { return total_cost(to_ref, warps, active, obs, u, o.huber_px); };
  double current = cost(r.warps);
  r.costs.push_back(current);
  for (int it = 0; it < o.iterations; ++it) {
    Eigen::VectorXd delta;
    if (!gauss_newton_step(to_ref, r.warps, active, obs, u, o, delta, r.cg_unconverged)) break;
    // The step is halved until it lowers the cost: the linearisation overshoots where a map
    // steepens (towards its horizon line). When no fraction of it does, the fields stay as they are.
    bool lowered = false;
    for (int h = 0; h <= kMaxHalvings && !lowered; ++h) {
      std::vector<LocalWarp> trial = r.warps;
      const double step = std::ldexp(1.0, -h);
      for (int i = 0; i < n; ++i)
        if (u.base[i] >= 0)
          for (int k = 0; k < N; ++k) trial[i].d[k] += step * cv::Vec2d(delta[u.base[i] + 2 * k], delta[u.base[i] + 2 * k + 1]);
      const double c = cost(trial);
      if (c < current) {
        r.warps = std::move(trial);
        current = c;
        r.costs.push_back(c);
        lowered = true;
      } else {
        ++r.rejected_steps;
      }
    }
    if (!lowered) break;
  }
  const Misfit after = measure(to_ref, r.warps, active, obs, o.outlier_px);
  r.frame_rms = after.frame_rms;
  r.frame_outliers = after.frame_outliers;
  r.rms = after.rms;
  return r;
}

// The x with x + D(x) = u: Newton steps on the field's own Jacobian (a depth field's parallax
// is steep at a near organ's edge, where the plain fixed point x = u - D(x) converges slowly),
// a fixed-point step where the Jacobian is near singular.
static cv::Vec2d invert_field(const LocalWarp& w, const cv::Point2d& u) {
  auto residual = [&](const cv::Point2d& p) {
    const cv::Vec2d d = w.at(p.x, p.y);
    return cv::Vec2d(p.x + d[0] - u.x, p.y + d[1] - u.y);
  };
  cv::Point2d p = u;
  cv::Vec2d r = residual(p);
  for (int k = 0; k < 12 && r.dot(r) >= 1e-8; ++k) {
    constexpr double h = 0.5;
    const cv::Vec2d dx = (w.at(p.x + h, p.y) - w.at(p.x - h, p.y)) / (2 * h), dy = (w.at(p.x, p.y + h) - w.at(p.x, p.y - h)) / (2 * h);
    const cv::Matx22d J(1 + dx[0], dy[0], dx[1], 1 + dy[1]);
    const double det = cv::determinant(J);
    cv::Vec2d step = det > 0.1 ? cv::Vec2d(J.inv() * r) : r;
    // Halved while it does not lower the residual: across a bilinear cell's kink a full step can
    // cycle between two cells. When no halving lowers it, the search stops where it is.
    bool lowered = false;
    for (int half = 0; half < 5 && !lowered; ++half, step *= 0.5) {
      const cv::Point2d q(p.x - step[0], p.y - step[1]);
      const cv::Vec2d rq = residual(q);
      if (rq.dot(rq) < r.dot(r)) {
        p = q;
        r = rq;
        lowered = true;
      }
    }
    if (!lowered) break;
  }
  // Not converged: no pixel rather than one from the wrong place.
  if (!(std::hypot(r[0], r[1]) <= 0.05)) return {NAN, NAN};
  return {p.x, p.y};
}

// The inverse solved exactly on a lattice every kStep canvas pixels of `roi`, for
// for_each_mapped to interpolate: the map is smooth (a homography after a field of some 13 x 10 to
// 25 x 19 nodes over the frame), and the per-pixel fixed point cost most of a 1280 x 720 mosaic's compositing.
constexpr int kLatticeStep = 4;
static cv::Mat2d inverse_lattice(const cv::Matx33d& canvas_from_frame, const LocalWarp& w, cv::Rect roi) {
  const cv::Matx33d inv = canvas_from_frame.inv();
  const int gw = (roi.width + kLatticeStep - 1) / kLatticeStep + 1, gh = (roi.height + kLatticeStep - 1) / kLatticeStep + 1;
  cv::Mat2d lattice(gh, gw);
  cv::parallel_for_(cv::Range(0, gh), [&](const cv::Range& rows) {
    for (int gy = rows.start; gy < rows.end; ++gy)
      for (int gx = 0; gx < gw; ++gx) {
        const cv::Vec3d h = inv * cv::Vec3d(roi.x + gx * kLatticeStep, roi.y + gy * kLatticeStep, 1);
        if (!(h[2] > 0)) {  // beyond the frame's horizon line: nothing of it lands here
          lattice(gy, gx) = cv::Vec2d(NAN, NAN);
          continue;
        }
        const cv::Point2d u(h[0] / h[2], h[1] / h[2]);
        lattice(gy, gx) = invert_field(w, u);
      }
  });
  return lattice;
}

// put(y, x, fx, fy) for every pixel of the roi: its frame position, bilinear between the
// lattice's nodes, or (-1, -1) outside the frame.
template <typename Put> static void for_each_mapped(const cv::Mat2d& lattice, const LocalWarp& w, cv::Rect roi, Put put) {
  cv::parallel_for_(cv::Range(0, roi.height), [&](const cv::Range& rows) {
    for (int y = rows.start; y < rows.end; ++y) {
      const int gy = y / kLatticeStep;
      const double fy = double(y - gy * kLatticeStep) / kLatticeStep;
      for (int x = 0; x < roi.width; ++x) {
        const int gx = x / kLatticeStep;
        const double fx = double(x - gx * kLatticeStep) / kLatticeStep;
        const cv::Vec2d p = (lattice(gy, gx) * (1 - fx) + lattice(gy, gx + 1) * fx) * (1 - fy) +
                            (lattice(gy + 1, gx) * (1 - fx) + lattice(gy + 1, gx + 1) * fx) * fy;
        const bool inside = std::isfinite(p[0]) && std::isfinite(p[1]) && p[0] >= -0.5 && p[1] >= -0.5 &&
                            p[0] <= w.frame.width - 0.5 && p[1] <= w.frame.height - 0.5;
        put(y, x, inside ? float(p[0]) : -1.0f, inside ? float(p[1]) : -1.0f);
      }
    }
  });
}

void local_warp_maps(const cv::Matx33d& canvas_from_frame, const LocalWarp& w, cv::Rect roi, cv::Mat1f& map_x,
                     cv::Mat1f& map_y) {
  const cv::Mat2d lattice = inverse_lattice(canvas_from_frame, w, roi);
  map_x.create(roi.size());
  map_y.create(roi.size());
  for_each_mapped(lattice, w, roi, [&](int y, int x, float fx, float fy) {
    map_x(y, x) = fx;
    map_y(y, x) = fy;
  });
}

void local_warp_tables(const cv::Matx33d& canvas_from_frame, const LocalWarp& w, cv::Rect roi, cv::Mat& xy,
                       cv::Mat& frac) {
  const cv::Mat2d lattice = inverse_lattice(canvas_from_frame, w, roi);
  xy.create(roi.size(), CV_16SC2);
  frac.create(roi.size(), CV_16UC1);
  // As cv::convertMaps turns float maps into CV_16SC2 + CV_16UC1: the same rounding, so that a
  // remap through these tables equals one through local_warp_maps' maps.
  constexpr int kTab = cv::INTER_TAB_SIZE, kMask = kTab - 1;
  for_each_mapped(lattice, w, roi, [&](int y, int x, float fx, float fy) {
    const int ix = cvRound(fx * kTab), iy = cvRound(fy * kTab);
    xy.at<cv::Vec2s>(y, x) = cv::Vec2s(cv::saturate_cast<short>(ix >> cv::INTER_BITS), cv::saturate_cast<short>(iy >> cv::INTER_BITS));
    frac.at<ushort>(y, x) = ushort((iy & kMask) * kTab + (ix & kMask));
  });
}

}  // namespace envmap
