#include "pose.h"

#include <cmath>

#include <opencv2/calib3d.hpp>

namespace envmap {

std::array<PoseCandidate, 4> decompose_essential(const cv::Matx33d& E) {
  cv::Matx33d U, Vt;
  cv::Matx31d w;
  cv::SVD::compute(E, w, U, Vt, cv::SVD::FULL_UV);
  // E is defined up to sign, so flipping U or V keeps it valid and makes the rotations proper.
  if (cv::determinant(U) < 0) U = -U;
  if (cv::determinant(Vt) < 0) Vt = -Vt;
  const cv::Matx33d W(0, -1, 0, 1, 0, 0, 0, 0, 1);
  const cv::Matx33d Ra = U * W * Vt, Rb = U * W.t() * Vt;
  const cv::Vec3d u3(U(0, 2), U(1, 2), U(2, 2));
  return {PoseCandidate{Ra, u3}, PoseCandidate{Ra, -u3}, PoseCandidate{Rb, u3}, PoseCandidate{Rb, -u3}};
}

// Linear (DLT) triangulation of one correspondence with P1 = [I|0], P2 = [R|t].
static cv::Vec3d triangulate(const PoseCandidate& p, const cv::Point2d& a, const cv::Point2d& b) {
  cv::Matx44d A;
  const cv::Matx34d P1(1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0);
  const cv::Matx34d P2(p.R(0, 0), p.R(0, 1), p.R(0, 2), p.t[0], p.R(1, 0), p.R(1, 1), p.R(1, 2), p.t[1],
                       p.R(2, 0), p.R(2, 1), p.R(2, 2), p.t[2]);
  for (int c = 0; c < 4; ++c) {
    A(0, c) = a.x * P1(2, c) - P1(0, c);
    A(1, c) = a.y * P1(2, c) - P1(1, c);
    A(2, c) = b.x * P2(2, c) - P2(0, c);
    A(3, c) = b.y * P2(2, c) - P2(1, c);
  }
  cv::Matx44d U, Vt;
  cv::Matx41d w;
  cv::SVD::compute(A, w, U, Vt, cv::SVD::FULL_UV);
  const double W = Vt(3, 3);
  if (std::abs(W) < 1e-12) return {0, 0, -1};  // at infinity: counts for no candidate
  return {Vt(3, 0) / W, Vt(3, 1) / W, Vt(3, 2) / W};
}

int count_in_front(const PoseCandidate& pose, const std::vector<cv::Point2d>& x1, const std::vector<cv::Point2d>& x2,
                   double max_depth) {
  int n = 0;
  for (size_t i = 0; i < x1.size(); ++i) {
    const cv::Vec3d X = triangulate(pose, x1[i], x2[i]);
    const cv::Vec3d X2 = pose.R * X + pose.t;
    if (X[2] > 0 && X2[2] > 0 && X[2] < max_depth && X2[2] < max_depth) ++n;
  }
  return n;
}

RelativePose estimate_relative_pose(const std::vector<cv::Point2f>& p1, const std::vector<cv::Point2f>& p2,
                                    const cv::Matx33d& K, double ransac_px) {
  RelativePose out;
  if (p1.size() < 8) return out;
  cv::Mat mask;
  cv::Mat F = cv::findFundamentalMat(p1, p2, cv::FM_RANSAC, ransac_px, 0.999, mask);
  if (F.rows != 3 || F.cols != 3) return out;  // several solutions (7-point) or none
  out.F = cv::Matx33d(F);
  out.E = K.t() * out.F * K;
  out.inlier_mask.assign(mask.begin<unsigned char>(), mask.end<unsigned char>());
  const cv::Matx33d Kinv = K.inv();
  std::vector<cv::Point2d> x1, x2;
  for (size_t i = 0; i < p1.size(); ++i) {
    if (!out.inlier_mask[i]) continue;
    const cv::Vec3d a = Kinv * cv::Vec3d(p1[i].x, p1[i].y, 1), b = Kinv * cv::Vec3d(p2[i].x, p2[i].y, 1);
    x1.emplace_back(a[0] / a[2], a[1] / a[2]);
    x2.emplace_back(b[0] / b[2], b[1] / b[2]);
  }
  out.inliers = int(x1.size());
  const auto candidates = decompose_essential(out.E);
  for (int c = 0; c < 4; ++c) {
    const int n = count_in_front(candidates[c], x1, x2);
    if (n > out.in_front) {
      out.in_front = n;
      out.chosen = c;
    }
  }
  if (out.chosen < 0) return out;
  out.R = candidates[out.chosen].R;
  out.t = candidates[out.chosen].t;
  out.ok = true;
  return out;
}

}  // namespace envmap
