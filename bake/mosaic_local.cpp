#include "mosaic_local.h"

#include <algorithm>
#include <cmath>
#include <map>

#include <Eigen/IterativeLinearSolvers>
#include <Eigen/SparseCore>

namespace envmap {

namespace {

// Bilinear footprint of a point on the node grid: four node indices and weights.
struct Footprint {
  int node[4];
  double w[4];
};

Footprint footprint(const LocalWarp& g, double x, double y) {
  const double fx = std::clamp(x / std::max(g.frame.width - 1, 1) * (g.nx - 1), 0.0, double(g.nx - 1));
  const double fy = std::clamp(y / std::max(g.frame.height - 1, 1) * (g.ny - 1), 0.0, double(g.ny - 1));
  if (!std::isfinite(fx) || !std::isfinite(fy)) return {{0, 0, 0, 0}, {1, 0, 0, 0}};  // no int of NaN
  const int a = std::min(int(fx), g.nx - 2), b = std::min(int(fy), g.ny - 2);
  const double u = fx - a, v = fy - b;
  return {{b * g.nx + a, b * g.nx + a + 1, (b + 1) * g.nx + a, (b + 1) * g.nx + a + 1},
          {(1 - u) * (1 - v), u * (1 - v), (1 - u) * v, u * v}};
}

cv::Point2d project(const cv::Matx33d& H, const cv::Point2d& x) {
  const cv::Vec3d p = H * cv::Vec3d(x.x, x.y, 1);
  return {p[0] / p[2], p[1] / p[2]};
}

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

double huber_weight(double r, double k) { return r <= k ? 1.0 : k / r; }

using Triplets = std::vector<Eigen::Triplet<double>>;

// The bending penalty of one frame's field along both grid axes, plus damping: its normal-equation
// entries (weight * L^T L, at the frame's unknowns starting at `base`) and gradient L^T L d.
void add_regulariser(const LocalWarp& w, int base, double bending, double damping, Triplets& t, Eigen::VectorXd& g) {
  auto stencil = [&](int a, int b, int c) {
    const int idx[3] = {a, b, c};
    const double coef[3] = {1, -2, 1};
    for (int ch = 0; ch < 2; ++ch) {
      double r = 0;
      for (int k = 0; k < 3; ++k) r += coef[k] * w.d[idx[k]][ch];
      for (int k = 0; k < 3; ++k) {
        g[base + 2 * idx[k] + ch] += bending * coef[k] * r;
        for (int l = 0; l < 3; ++l) t.emplace_back(base + 2 * idx[k] + ch, base + 2 * idx[l] + ch, bending * coef[k] * coef[l]);
      }
    }
  };
  for (int y = 0; y < w.ny; ++y)
    for (int x = 1; x + 1 < w.nx; ++x) stencil(y * w.nx + x - 1, y * w.nx + x, y * w.nx + x + 1);
  for (int y = 1; y + 1 < w.ny; ++y)
    for (int x = 0; x < w.nx; ++x) stencil((y - 1) * w.nx + x, y * w.nx + x, (y + 1) * w.nx + x);
  for (int k = 0; k < w.nx * w.ny; ++k)
    for (int ch = 0; ch < 2; ++ch) {
      t.emplace_back(base + 2 * k + ch, base + 2 * k + ch, damping);
      g[base + 2 * k + ch] += damping * w.d[k][ch];
    }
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

std::string implausible_warp(const LocalWarp& w, double max_fraction) {
  if (w.empty()) return "";
  const double m = w.max_displacement();
  char buf[160];
  if (m > max_fraction * w.frame.width) {
    std::snprintf(buf, sizeof buf, "implausible_warp: the local field moves pixels by %.1f px (bound %.1f px)", m,
                  max_fraction * w.frame.width);
    return buf;
  }
  const double sx = double(w.frame.width - 1) / (w.nx - 1), sy = double(w.frame.height - 1) / (w.ny - 1);
  double slope = 0;
  for (int y = 0; y < w.ny; ++y)
    for (int x = 0; x < w.nx; ++x) {
      if (x + 1 < w.nx) slope = std::max(slope, cv::norm(w.d[y * w.nx + x + 1] - w.d[y * w.nx + x]) / sx);
      if (y + 1 < w.ny) slope = std::max(slope, cv::norm(w.d[(y + 1) * w.nx + x] - w.d[y * w.nx + x]) / sy);
    }
  if (slope >= 0.5) {
    std::snprintf(buf, sizeof buf, "implausible_warp: the local field's slope %.2f would fold the frame (bound 0.5)", slope);
    return buf;
  }
  return "";
}

LocalRefinement refine_locally(const std::vector<cv::Matx33d>& to_ref, const std::vector<bool>& active, int reference,
                               const std::vector<PairObservations>& obs, cv::Size size, const LocalRefineOptions& o) {
  const int n = int(to_ref.size()), N = o.nodes_x * o.nodes_y;
  LocalRefinement r;
  r.warps.assign(n, LocalWarp{});
  std::vector<int> base(n, -1);
  int unknowns = 0;
  for (int i = 0; i < n; ++i) {
    if (!active[i] || i == reference) continue;
    r.warps[i] = LocalWarp{size, o.nodes_x, o.nodes_y, std::vector<cv::Vec2d>(N)};
    base[i] = unknowns;
    unknowns += 2 * N;
  }
  const Misfit before = measure(to_ref, r.warps, active, obs, o.outlier_px);
  r.frame_rms_before = before.frame_rms;
  r.rms_before = before.rms;
  if (unknowns == 0) {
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
  for (int it = 0; it < o.iterations; ++it) {
    Triplets t;
    Eigen::VectorXd g = Eigen::VectorXd::Zero(unknowns);
    for (const auto& ob : obs) {
      if (!active[ob.i] || !active[ob.j]) continue;
      const LocalWarp &wi = r.warps[ob.i], &wj = r.warps[ob.j];
      // The pair's normal-equation entries, summed densely over its matches first: the two
      // frames' unknowns side by side (frame i's 2N, then j's 2N; a reference frame has none).
      const int side[2] = {base[ob.i], base[ob.j]};
      cv::Mat1d A = cv::Mat1d::zeros(4 * N, 4 * N);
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
          for (int c = 0; c < m; ++c) A(col[a], col[c]) += wgt * (jac[0][a] * jac[0][c] + jac[1][a] * jac[1][c]);
        }
      }
      for (int a = 0; a < 4 * N; ++a) {
        const int sa = a / (2 * N);
        if (side[sa] < 0) continue;
        const int ga = side[sa] + a % (2 * N);
        g[ga] += b[a];
        for (int c = 0; c < 4 * N; ++c) {
          const int sc = c / (2 * N);
          if (side[sc] >= 0 && A(a, c) != 0) t.emplace_back(ga, side[sc] + c % (2 * N), A(a, c));
        }
      }
    }
    for (int i = 0; i < n; ++i)
      if (base[i] >= 0) add_regulariser(r.warps[i], base[i], o.bending * std::max(count[i], 1.0) / N, o.damping * std::max(count[i], 1.0) / N, t, g);
    Eigen::SparseMatrix<double> A(unknowns, unknowns);
    A.setFromTriplets(t.begin(), t.end());
    // Conjugate gradients: where every frame overlaps every other (a scope that hovers), the
    // factorisation fills in to a dense matrix of all unknowns (13 s for 20 frames), while each
    // row holds only the nodes its matches touch.
    Eigen::ConjugateGradient<Eigen::SparseMatrix<double>, Eigen::Lower | Eigen::Upper> solver;
    solver.setTolerance(1e-8);
    solver.setMaxIterations(2000);
    solver.compute(A);
    const Eigen::VectorXd delta = solver.solve(-g);
    if (!delta.allFinite()) break;
    for (int i = 0; i < n; ++i)
      if (base[i] >= 0)
        for (int k = 0; k < N; ++k) r.warps[i].d[k] += cv::Vec2d(delta[base[i] + 2 * k], delta[base[i] + 2 * k + 1]);
  }
  const Misfit after = measure(to_ref, r.warps, active, obs, o.outlier_px);
  r.frame_rms = after.frame_rms;
  r.frame_outliers = after.frame_outliers;
  r.rms = after.rms;
  return r;
}

void local_warp_maps(const cv::Matx33d& canvas_from_frame, const LocalWarp& w, cv::Rect roi, cv::Mat1f& map_x,
                     cv::Mat1f& map_y) {
  // The inverse is solved exactly on a lattice every kStep canvas pixels and interpolated
  // bilinearly between: the map is smooth (a homography after a field of 13 x 10 nodes over the
  // frame), and the per-pixel fixed point cost most of a 1280 x 720 mosaic's compositing.
  constexpr int kStep = 4;
  const cv::Matx33d inv = canvas_from_frame.inv();
  const int gw = (roi.width + kStep - 1) / kStep + 1, gh = (roi.height + kStep - 1) / kStep + 1;
  cv::Mat2d lattice(gh, gw);
  cv::parallel_for_(cv::Range(0, gh), [&](const cv::Range& rows) {
    for (int gy = rows.start; gy < rows.end; ++gy)
      for (int gx = 0; gx < gw; ++gx) {
        const cv::Vec3d h = inv * cv::Vec3d(roi.x + gx * kStep, roi.y + gy * kStep, 1);
        if (!(h[2] > 0)) {  // beyond the frame's horizon line: nothing of it lands here
          lattice(gy, gx) = cv::Vec2d(NAN, NAN);
          continue;
        }
        const cv::Point2d u(h[0] / h[2], h[1] / h[2]);
        cv::Point2d p = u;
        for (int k = 0; k < 6; ++k) {
          const cv::Vec2d d = w.at(p.x, p.y);
          p = {u.x - d[0], u.y - d[1]};
        }
        lattice(gy, gx) = cv::Vec2d(p.x, p.y);
      }
  });
  map_x.create(roi.size());
  map_y.create(roi.size());
  cv::parallel_for_(cv::Range(0, roi.height), [&](const cv::Range& rows) {
    for (int y = rows.start; y < rows.end; ++y) {
      const int gy = y / kStep;
      const double fy = double(y - gy * kStep) / kStep;
      for (int x = 0; x < roi.width; ++x) {
        const int gx = x / kStep;
        const double fx = double(x - gx * kStep) / kStep;
        const cv::Vec2d p = (lattice(gy, gx) * (1 - fx) + lattice(gy, gx + 1) * fx) * (1 - fy) +
                            (lattice(gy + 1, gx) * (1 - fx) + lattice(gy + 1, gx + 1) * fx) * fy;
        const bool inside = std::isfinite(p[0]) && std::isfinite(p[1]) && p[0] >= -0.5 && p[1] >= -0.5 &&
                            p[0] <= w.frame.width - 0.5 && p[1] <= w.frame.height - 0.5;
        map_x(y, x) = inside ? float(p[0]) : -1.0f;
        map_y(y, x) = inside ? float(p[1]) : -1.0f;
      }
    }
  });
}

}  // namespace envmap
