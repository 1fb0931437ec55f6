#pragma once
// Mosaic stage 4c, the global method with a known camera: the scope's motion in 3D. A 2D layout
// (a rotation or homography per frame, plus mosaic_local.h's smooth fields) makes the frames agree
// with each other, but where a frame sees what the reference never saw, agreeing with its
// neighbours does not say where that tissue lies as seen from the reference camera: any smooth
// bend of the far frames that keeps their overlaps fits the matches as well. On `bake synth
// --cavity` (8 frames) that left the far frames 0.7-1.4 deg off (median) while their matches
// agreed to 0.6 px. Depth settles it, and the matches hold it: the scope pivots about the trocar, so
// each frame's centre is the trocar plus its insertion along the shaft, and with the rotations this
// gives every pair a baseline to triangulate over.
//
//   world = the reference camera's axes; R_i: world -> camera i;
//   centre c_i = T + d_i R_i^T s,  T = -d_ref s  (the reference's centre is the origin),
//   s: the shaft's direction in camera axes (0, 0, 1 for a 0-degree scope; solved, so an angled
//   scope fits too); d_ref = 1 fixes the unknown scale (directions do not depend on it).
//
// Every match is two points (one hosted by each frame: the pixel's ray and an inverse depth rho);
// Levenberg-Marquardt over the rotations, insertions, shaft and points (the points eliminated by
// their Schur complement), Huber-weighted reprojection. Each frame's inverse depth is then a smooth
// field over its pixels (bilinear on a node grid, a bending penalty), and x in frame i lands on the
// reference at K (R_i^T K^-1 x + rho(x) c_i). That is written as a LocalWarp against the frame's
// own 2D map H_i (the input `to_ref`: x + D_i(x) = H_i^-1 K (R_i^T K^-1 x + rho(x) c_i)), the
// representation the rest of the pipeline draws, and mosaic_local's refinement starts from it.
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "mosaic_pairs.h"
#include "mosaic_types.h"

namespace envmap {

// How steep a depth field may be between nodes (mosaic_local.h's implausible_warp).
constexpr double kDepthFoldSlope = 0.9;

struct ScopeMotionOptions {
  int iterations = 100;      // Levenberg-Marquardt iterations at most, each stage (27-48 in all on the cavity)
  double huber_px = 1.0;
  int nodes_x = 25, nodes_y = 19;  // the inverse-depth field and the warp it gives
  double bending = 0.1;      // per node, relative to the frame's mean points per node
};

struct ScopeMotion {
  bool ok = false;
  std::string why;                  // when not ok
  std::vector<cv::Matx33d> R;       // world -> camera, per input frame (identity where inactive)
  std::vector<cv::Vec3d> centre;    // camera centres (the reference's trocar distance = 1)
  std::vector<double> insertion;    // d_i
  cv::Vec3d shaft{0, 0, 1};
  double rms_px = 0;                // reprojection RMS of the points after the solve (frame px)
  int points = 0;                   // within 3 huber_px of their reprojection
  double outlier_fraction = 0;      // the points beyond
  int iterations = 0;
  // What the pipeline draws: per frame, the input 2D map H_i and the field D_i against it.
  std::vector<cv::Matx33d> to_ref;
  std::vector<LocalWarp> warps;
};

// `dense` (optional): more correspondences for the depth fields alone (dense_matches): the poses
// are solved from `obs`, and each dense point is triangulated with them and kept where it fits.
ScopeMotion solve_scope_motion(const std::vector<cv::Matx33d>& to_ref, const std::vector<bool>& active, int reference,
                               const std::vector<PairObservations>& obs, const cv::Matx33d& K, cv::Size size,
                               const ScopeMotionOptions& o, const std::vector<PairObservations>* dense = nullptr);

// Dense correspondences where features find none: a near organ, smooth and far off the pair's
// homography, got no match on the cavity, and its depth was guessed from the wall around it.
// For each active frame and the partner it shares the most matches with: the partner warped onto
// it by the 2D layout (`to_ref`), DIS optical flow both ways, kept every `step` px where the two
// flows agree within half a pixel and both masks are valid. Frames are grey, undistorted, as obs.
std::vector<PairObservations> dense_matches(const std::vector<cv::Mat1b>& grey, const std::vector<cv::Mat1b>& masks,
                                            const std::vector<cv::Matx33d>& to_ref, const std::vector<bool>& active,
                                            const std::vector<PairObservations>& obs, int step = 8);

}  // namespace envmap
