#pragma once
// The measures `bake bench --real` and `--cavity` report, computed the same way for every method
// from that method's own warps: overlap consistency (normalised cross-correlation of each pair of
// warped frames in their overlap), the solid angle a mosaic covers, and, with ground truth, the
// angular error of each mosaic pixel's direction and the share of the mosaic a masked thing
// (instrument, highlight) reaches.
#include <functional>
#include <vector>

#include <opencv2/core.hpp>

#include "image.h"
#include "mosaic.h"
#include "poses.h"

namespace envmap {

// One frame as a method warped it onto its own canvas.
struct WarpedFrame {
  int frame = -1;      // index in the input
  cv::Point corner;    // top left of grey / mask in the method's canvas
  cv::Mat1f grey;      // the frame's grey values (sRGB-coded, [0, 255])
  cv::Mat1b mask;      // 255 where a valid pixel of the frame landed
};

struct PairConsistency {
  int i = 0, j = 0;          // input indices, i < j
  long long pixels = 0;      // overlap
  double ncc = 0;
};

// NCC of a and b over `mask` (means and deviations over the masked pixels only). Invariant to a
// gain and an offset per frame: exposure gains (ours, the Stitcher's) do not change it, so it is
// the NCC "after gain" whatever gain a method applied. NaN with under 2 pixels or a flat side.
double masked_ncc(const cv::Mat1f& a, const cv::Mat1f& b, const cv::Mat1b& mask, long long* pixels = nullptr);

// Every pair of frames overlapping by at least `min_pixels` canvas pixels, ordered by (i, j).
std::vector<PairConsistency> overlap_consistency(const std::vector<WarpedFrame>& frames, long long min_pixels);
// Median of the pairs' NCC (NaN for none).
double median_ncc(const std::vector<PairConsistency>& pairs);

// The union of the frames' warped masks over their mean area: how many frames' worth of view the
// mosaic covers, on any method's canvas and without a focal length (1 for frames all in one
// place, n for n frames that do not overlap; a canvas that stretches frames counts them as seen).
double coverage_in_frames(const std::vector<WarpedFrame>& frames);

// Solid angle (sr) of the nonzero pixels of a planar canvas. ray_from_canvas takes canvas pixel
// (x, y, 1) to a ray in camera axes (K^-1 ref_from_canvas for a mosaic in the reference frame's
// pixels). Each pixel counts |det M| / |M c|^3, the solid angle of its unit square at its centre.
double plane_solid_angle(const cv::Mat1b& coverage, const cv::Matx33d& ray_from_canvas);
// The same for OpenCV's SphericalWarper canvas of `scale` (px per radian) whose pixel (0, 0) is
// warper coordinate `corner`: u = x / scale is the longitude, v = y / scale the polar angle.
double spherical_solid_angle(const cv::Mat1b& coverage, cv::Point corner, double scale);

struct AngleStats {
  long long samples = 0;
  double median_deg = -1, p95_deg = -1, max_deg = -1;
};
AngleStats angle_stats(std::vector<float> degrees);

// Per kept frame of a global-method result: the canvas rectangle it lands in (clipped to the
// canvas) and, for each pixel there, the frame pixel it comes from (-1 outside the frame), as the
// method's compositing warps it (mosaic_local.h's maps).
struct FrameMaps {
  int frame = -1;
  cv::Rect roi;
  cv::Mat1f map_x, map_y;
};
std::vector<FrameMaps> frame_maps(const MosaicResult& r, cv::Size frame_size);

// The frames warped by `maps`, masks eroded by 2 px as the compositing's feather does (a pixel
// nearer the mask's edge mixes in the rim and does not count as the frame's).
std::vector<WarpedFrame> warp_frames(const MosaicInput& in, const std::vector<FrameMaps>& maps);
// The mask of the frames' valid pixels eroded as warp_frames does.
cv::Mat1b inner_mask(const cv::Mat1b& mask);

// The true direction (unit, reference-camera axes) of what frame `frame` sees at undistorted
// pixel x, or (0, 0, 0) where there is no truth (outside the field, an instrument).
using TrueDirection = std::function<cv::Vec3d(int frame, const cv::Point2d& x)>;

// Every `step`-th valid pixel of every kept frame: the angle between the direction the mosaic gives
// it (its reference pixel through K^-1) and the truth. Each frame pixel is a mosaic pixel's
// source, so these are the mosaic pixels' errors, a pixel seen by two frames counted twice. The
// reference frame's own pixels are exact by construction (under the point truth) and can be left
// out, so that they do not pull the median down. `per_frame` (optional) gets each input frame's own
// figures (no samples for dropped frames).
AngleStats direction_error(const MosaicInput& in, const MosaicResult& r, const cv::Matx33d& K, const TrueDirection& truth,
                           int step, bool with_reference = true, std::vector<AngleStats>* per_frame = nullptr);

// Truth from poses (poses.h, x_cam = R x_world + t) relative to `reference`:
//  - with `depth` (per frame, the seen point's z in the camera, on the distorted pixels of
//    truth.camera): the seen point's direction from the reference camera's centre, what aligning
//    the frames' content yields; `skip` (optional, per frame, distorted pixels) marks pixels
//    without truth (instruments);
//  - without: the frame's ray rotated into the reference camera (R_ref R_i^T), the direction the
//    environment map wants, exact for a rotating camera.
TrueDirection pose_truth(const SequenceTruth& truth, int reference, const std::vector<Image>* depth,
                         const std::vector<Image>* skip);

// Share of the mosaic's covered pixels (r.coverage) onto which some kept frame's valid pixel
// lands from a pixel `flags` marks (per frame, nonzero, undistorted pixels of the frame): the part
// of the mosaic an instrument or highlight can reach. An upper bound when the fusion rejects
// outliers per pixel; exact for the blending the global method does today.
double flagged_fraction(const MosaicInput& in, const MosaicResult& r, const std::vector<FrameMaps>& maps,
                        const std::vector<cv::Mat1b>& flags);
// The canvas pixels flagged_fraction counts (255), on r.raw's canvas.
cv::Mat1b flagged_map(const MosaicInput& in, const MosaicResult& r, const std::vector<FrameMaps>& maps,
                      const std::vector<cv::Mat1b>& flags);

// Where a fused mosaic shows something other than an oracle fusion of the same frames on the same
// canvas (e.g. with the true instrument masks left out): 255 where `coverage` is set and the
// oracle is uncovered or differs by more than `threshold` levels of 255 in some channel.
cv::Mat1b differing_pixels(const cv::Mat3b& raw, const cv::Mat1b& coverage, const cv::Mat3b& oracle,
                           const cv::Mat1b& oracle_coverage, int threshold);

}  // namespace envmap
