#pragma once
// The seed method's relative pose, written out as the thesis describes it: F by RANSAC,
// E = K^T F K, E = U W V^T by SVD, R = U W V^T or U W^T V^T, t = +-u3; and, where the thesis took the
// first of the four, the one that puts the triangulated points in front of both cameras.
#include <array>
#include <vector>

#include <opencv2/core.hpp>

namespace envmap {

struct PoseCandidate {
  cv::Matx33d R;
  cv::Vec3d t;  // unit length; camera 2 = [R | t] with camera 1 = [I | 0]
};

// The four (R, t) of an essential matrix, in the order (UWV^T, +u3), (UWV^T, -u3), (UW^TV^T, +u3),
// (UW^TV^T, -u3). U and V are sign-fixed so that both rotations have determinant +1.
std::array<PoseCandidate, 4> decompose_essential(const cv::Matx33d& E);

// Number of correspondences (normalised image coordinates) that triangulate in front of both
// cameras and closer than `max_depth` (in baseline units: far points say nothing about the sign).
int count_in_front(const PoseCandidate& pose, const std::vector<cv::Point2d>& x1, const std::vector<cv::Point2d>& x2,
                   double max_depth = 200.0);

struct RelativePose {
  bool ok = false;
  cv::Matx33d F, E, R;
  cv::Vec3d t;
  int inliers = 0;        // of F's RANSAC
  int in_front = 0;       // inliers passing the cheirality test for the chosen pose
  int chosen = -1;        // index into decompose_essential's order
  std::vector<unsigned char> inlier_mask;  // per input correspondence
};

// p1, p2: matched pixels (distortion already removed). K: the camera.
RelativePose estimate_relative_pose(const std::vector<cv::Point2f>& p1, const std::vector<cv::Point2f>& p2,
                                    const cv::Matx33d& K, double ransac_px = 1.0);

}  // namespace envmap
