#pragma once
// Local refinement of the global method's layout. A laparoscope pivots about the trocar a few
// centimetres behind its tip, close to the tissue: every frame of real footage has parallax, and no
// rotation or homography per frame maps it onto the reference exactly (on endo.mp4 the best global
// fit leaves 1.5-3 px). Dropping those frames is a failure too, so each frame gets a smooth
// displacement field on a coarse grid of nodes over its own pixels, applied before its global map:
//     frame -> reference:  x -> H_i(x + D_i(x)),   D_i bilinear between nodes.
// All fields are solved together by Gauss-Newton over every pair's matches (the same observations
// the bundle adjustment used), with a bending penalty (depth varies smoothly over tissue, so the
// misfit parallax leaves is smooth too) and Huber weights (highlights and instruments move on their
// own). The reference frame's field stays zero: it fixes the gauge.
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "mosaic_global.h"

namespace envmap {

// LocalWarp (a frame's displacement field) is declared in mosaic_types.h, beside the result that holds it.


struct LocalRefineOptions {
  // On endo.mp4's 8 frames, 9 x 7 nodes left three frames at 2.1-2.2 px (bound 2 at 1280 px
  // wide); 13 x 10 placed all 8 at 1.6 px.
  int nodes_x = 13, nodes_y = 10;
  // The grid refine_to_bounds tries before a frame is dropped for its RMS alone. endo.mp4 through
  // `bake frames --count N`: the 13 x 10 grid left one frame at 2.02-2.04 px (bound 2) at N = 14, 16
  // and 20; with this second try every frame is kept at every N from 6 to 30. As the only grid,
  // 17 x 13 costs `bake mosaic` on the 20 lapchole stills 0.27 s more adjustment (0.38 -> 0.65 s),
  // so it is not the first try.
  int fine_nodes_x = 17, fine_nodes_y = 13;
  // Bending weight per node, relative to the frame's mean observations per node. On a smooth 4 px
  // parallax field (the unit test) 2.0 leaves 0.35 px, 0.5 leaves 0.17, 0.1 leaves 0.065 and 0.01
  // 0.03: 0.1 follows parallax while a node still needs several matches to bend on its own.
  double bending = 0.1;
  double damping = 1e-3;     // pulls nodes no match constrains towards zero
  double huber_px = 1.0;
  double outlier_px = 1e9;   // matches misfit by more than this are counted apart, not in the RMS
  int iterations = 4;        // Gauss-Newton rounds, each re-weighting the Huber loss
  int cg_max_iterations = 2000;  // conjugate-gradient iterations per round (tolerance 1e-8)
};

struct LocalRefinement {
  std::vector<LocalWarp> warps;    // per input frame (empty for inactive frames and the reference)
  // Per frame, the RMS (frame px) of its matches within outlier_px after refinement (-1 if none),
  // and the fraction of its matches beyond; the RMS under the global maps alone.
  std::vector<double> frame_rms, frame_outliers;
  std::vector<double> frame_rms_before;
  double rms = 0, rms_before = 0;  // over all active observations within outlier_px
  // The rounds: the cost (Huber loss of every match plus the fields' penalties) before the first
  // and after each round taken, each lower than the one before (a round's step is halved until it
  // lowers the cost, and the rounds stop when none does); the steps so rejected; and the rounds
  // whose conjugate gradients stopped at cg_max_iterations short of their tolerance.
  std::vector<double> costs;
  int rejected_steps = 0, cg_unconverged = 0;
};

// The Huber loss (r^2 / 2 within k, k r - k^2 / 2 beyond) whose re-weighted least squares the
// refinement and depth (mosaic_parallax.h) solve, and the weight that re-weights it.
inline double huber_loss(double r, double k) { return r <= k ? 0.5 * r * r : k * r - 0.5 * k * k; }
inline double huber_weight(double r, double k) { return r <= k ? 1.0 : k / r; }

// Bilinear footprint of a point on a field's node grid: four node indices and weights (points
// outside the frame clamp to its border).
struct Footprint {
  int node[4];
  double w[4];
};
Footprint footprint(const LocalWarp& g, double x, double y);

// `prior` (per frame, on the same node grid as `o`'s; empty fields for none): the fields start
// there and their penalties hold them to it instead of to zero, so that where no match reaches,
// a frame follows the prior (mosaic_parallax.h's depth) rather than bending freely.
LocalRefinement refine_locally(const std::vector<cv::Matx33d>& to_ref, const std::vector<bool>& active, int reference,
                               const std::vector<PairObservations>& obs, cv::Size size, const LocalRefineOptions& o,
                               const std::vector<LocalWarp>* prior = nullptr);

// The frame -> reference map of a frame with its field (the global map alone for an empty field).
cv::Point2d map_to_reference(const cv::Matx33d& to_ref, const LocalWarp& w, const cv::Point2d& x);

// The box of a frame's border mapped by `to` (its map to the reference, or to a canvas) after its
// field, from points along the border: a field can bulge an edge between the corners (16 steps an
// edge and the field's border nodes; the corners alone without a field).
cv::Rect2d mapped_border_box(const cv::Matx33d& to, const LocalWarp& w, cv::Size size);
// The canvas pixels a frame can reach (that box a pixel wider each way, clipped to the canvas): what
// the compositing warps and the bench measures. For an empty field, mosaic_types.h's warped_bounds.
cv::Rect local_canvas_bounds(const cv::Matx33d& canvas_from_frame, const LocalWarp& w, cv::Size size, cv::Size canvas);

// Remap tables for cv::remap: for every pixel of `roi` in the canvas, the frame pixel that lands
// there under canvas_from_frame(x + D(x)), or -1 where the field's inverse leaves the frame. The
// inverse x + D(x) = H^-1(c) is solved by Newton steps (halved where they do not lower the misfit):
// unique while the field does not fold, which the plausibility check (implausible_warp) guarantees;
// a pixel whose inverse does not converge within 0.05 px is also -1.
void local_warp_maps(const cv::Matx33d& canvas_from_frame, const LocalWarp& w, cv::Rect roi, cv::Mat1f& map_x,
                     cv::Mat1f& map_y);
// The same maps in remap's fixed-point form (CV_16SC2 whole pixels, CV_16UC1 interpolation-table
// index), as cv::convertMaps would make them from those: one pass, 6 bytes a pixel against the
// 8 of the float maps and the 6 of their conversion together.
void local_warp_tables(const cv::Matx33d& canvas_from_frame, const LocalWarp& w, cv::Rect roi, cv::Mat& xy,
                       cv::Mat& frac);

// "" if a field is plausible, else why not: a value that is not finite, displacement above
// `max_fraction` of the frame width, a slope at or above fold_slope between nodes, or a fold (the
// Jacobian determinant of x + D(x) below 0.1 in some cell). A free field is held
// to 0.5; depth's parallax (mosaic_parallax.h) is steep at a near organ's edge, and is held to 0.9.
constexpr double kFoldingSlope = 0.5;  // a free field's slope bound
std::string implausible_warp(const LocalWarp& w, double max_fraction, double fold_slope = kFoldingSlope);

// What a refined frame must meet to be placed: a plausible field, at most max_outlier_fraction
// of its matches beyond outlier_px, and an RMS within max_rms_px over the rest.
struct FieldBounds {
  double max_warp_fraction = 0.05, max_outlier_fraction = 0.3, outlier_px = 3, max_rms_px = 1;
};
struct FieldVerdict {
  int frame = -1;   // the frame to drop; -1 when every frame meets the bounds
  std::string why;  // its named reason
  bool rms_only = false;  // every field plausible and every outlier fraction within its bound: only an RMS is over
};
// The worst frame after refinement: the one whose field exceeds its bounds most, else the one with
// the largest fraction of outliers over the bound, else the one with the largest RMS over it.
FieldVerdict worst_field(const LocalRefinement& local, const std::vector<bool>& active, int reference, const FieldBounds& b);

// refine_locally on o's grid, then, where the only bound missed is a frame's RMS, once more on
// o's finer grid (fine_nodes_x x fine_nodes_y), kept only if every frame then meets every bound.
// A field that is implausible or a frame whose matches disagree is not given more freedom to hide
// it. `verdict`: worst_field's for the refinement returned.
LocalRefinement refine_to_bounds(const std::vector<cv::Matx33d>& to_ref, const std::vector<bool>& active, int reference,
                                 const std::vector<PairObservations>& obs, cv::Size size, const LocalRefineOptions& o,
                                 const FieldBounds& b, FieldVerdict& verdict);

}  // namespace envmap
