#pragma once
// The types the mosaic's stages share: the options, the result both registration methods fill
// (seed, mosaic_seed.h; global, mosaic_global.h), and the frame geometry and plausibility checks
// (mosaic_geometry.cpp). The stages themselves and their own types: see mosaic.h.
#include <array>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "features.h"
#include "mosaic_load.h"

namespace envmap {

enum class MosaicMethod { kSeed, kGlobal };
enum class MotionModel { kAuto, kRotation, kRotationZoom, kHomography, kAffine };
enum class BlendMode { kFeather, kMultiband };

struct MosaicOptions {
  MosaicMethod method = MosaicMethod::kSeed;
  FeatureOptions features;
  MotionModel model = MotionModel::kAuto;
  BlendMode blend = BlendMode::kFeather;
  int min_inliers = 20;         // fewer between two frames: no registration between them
  // Residual bound, px at 640 px width and above (scaled up with the width): the global method's
  // RMS after adjustment; the seed's 90th percentile of its translation misfit is held to twice it.
  // Tight on purpose: an affine fit to a perspective pan passes 3 px with 9 px corner errors.
  double max_residual_px = 1.0;
  double max_scale_change = 2.0;  // a frame may shrink or grow at most this much against the reference
  double max_anisotropy = 1.6;  // ratio of the singular values of a frame's local map (shear)
  double max_canvas_factor = 3.0; // canvas area <= factor * frames * frame area
  double alpha = 0.5;           // seed: alpha of each quad over what is already drawn
  double inpaint_radius = 5.0;  // Telea radius (px)
  double work_megapixels = 0.35;  // features are detected at this resolution at most
  bool refine_matches = false;  // global: Lucas-Kanade refinement of every pair's inliers
  // global: a smooth per-frame field takes up the parallax no global model fits (mosaic_local.h).
  // Frames are then placed when their global fit is within max_placement_px and their refined fit
  // within max_residual_px, both px at 640 px width.
  bool local_refine = true;
  // global, with local_refine and a known camera: the fields start from, and are held to, the
  // parallax of the scope's motion in 3D (mosaic_parallax.h), so that what the reference never saw
  // lies where its depth puts it.
  bool depth = true;
  // global: every pair's feature matches are joined by pyramidal Lucas-Kanade tracks of corners
  // from one frame into the other. Real tissue is smooth and glossy: on endo.mp4 SIFT matched
  // 26-79 points a pair, of which RANSAC kept 10-36, and most frames were dropped for it.
  bool track_corners = true;
  // global, feathered: frames re-weighted by their agreement with the fused colour, so that what
  // moves on its own between frames (instruments, highlights) fades out where others see the tissue.
  bool robust_fusion = true;
  // global, feathered: moving instruments (grey regions other frames contradict with tissue
  // colour) are left out before the fusion (mosaic_instruments.h).
  bool remove_instruments = true;
  double max_placement_px = 6.0;
  double max_warp_fraction = 0.05;  // the field moves no pixel by more than this part of the width
  // With the field, a frame's matches beyond 3 max_residual_px are things that move on their own
  // (instruments, highlights, tissue pushed aside): at most this fraction, and the RMS is over the rest.
  double max_outlier_fraction = 0.3;
};

// Parses `--refine`'s "lk" | "none" (true for lk); throws Error naming `option`.
bool parse_refine(const std::string& name, const std::string& option);

// The global method's local refinement of one frame (bake/mosaic_local.h): a displacement field
// on a grid of nodes over the frame's pixels, applied before its global map to the reference.
struct LocalWarp {
  cv::Size frame;            // the frame's size, px
  int nx = 0, ny = 0;        // nodes per axis; 0 = no field (the global map alone)
  std::vector<cv::Vec2d> d;  // displacement (frame px) at each node, row-major
  bool empty() const { return nx == 0; }
  // Bilinear between nodes; the nodes span the frame's corners, and points outside are clamped.
  cv::Vec2d at(double x, double y) const;
  double max_displacement() const;
};

struct PairReport {
  int i = 0, j = 0;
  int matches = 0, inliers = 0;
  double residual_px = -1;  // RMS of the pair's inliers under the final model
  std::string note;
  int observations = -1;    // global: inlier points left after the subsample and any refinement
};

struct MosaicResult {
  bool ok = false;
  std::string failure;                  // named reason when !ok, e.g. "too_few_frames: ..."
  std::vector<cv::Matx33d> to_ref;      // per input frame: its pixels -> reference frame pixels
  int reference = 0;                    // index of the reference frame
  std::vector<std::string> dropped;     // per input frame: "" if used, else why not
  std::vector<PairReport> pairs;
  double residual_px = -1;              // RMS over all inlier matches
  std::string model;                    // "translation" (seed), "rotation", "homography", "affine"
  nlohmann::json notes = nlohmann::json::array();  // fallbacks taken, estimated focal length, ...
  nlohmann::json times = nlohmann::json::object(); // seconds per stage
  double focal_px = 0;                  // the focal length used (given or estimated)
  bool focal_estimated = false;
  cv::Mat3b raw, cropped, inpainted;
  cv::Mat1b coverage;                   // of raw
  cv::Rect crop;                        // of raw, giving cropped/inpainted
  cv::Matx33d canvas_from_ref = cv::Matx33d::eye();  // reference pixels -> raw canvas pixels
  std::vector<double> gains;            // global: per-frame exposure gain
  std::vector<cv::Vec3d> channel_gains; // global: per frame and channel, as the blend applied them
  long long instrument_pixels = -1;     // global, feathered: frame pixels the instrument removal left out (-1: off)
  int instrument_regions = 0;
  std::vector<LocalWarp> local;         // global: per-frame field (empty: the global map alone)
  double residual_global_px = -1;       // global: RMS under the global maps, before the fields
  // global with depth (mosaic_parallax.h): whether the fields follow it, and how it went ("": not tried).
  bool depth_used = false;
  std::string depth_note;
  std::vector<double> depth_insertion;  // per input frame (0: dropped), the reference's = 1
  cv::Vec3d depth_shaft;                // in camera axes

  int used_count() const;
  nlohmann::json summary(const MosaicInput& input, const MosaicOptions& options) const;
};

// Bounds (in canvas pixels, clipped to the canvas) of a frame of `size` under canvas_from_frame.
cv::Rect warped_bounds(const cv::Matx33d& canvas_from_frame, cv::Size size, cv::Size canvas);
// The pixels of [x0, x1) x [y0, y1) inside the canvas (empty if none); safe for any doubles.
cv::Rect clipped_rect(double x0, double y0, double x1, double y1, cv::Size canvas);
cv::Matx33d translation(double dx, double dy);
// Pixel x mapped by the homography H (dehomogenised).
inline cv::Point2d project(const cv::Matx33d& H, const cv::Point2d& x) {
  const double X = H(0, 0) * x.x + H(0, 1) * x.y + H(0, 2), Y = H(1, 0) * x.x + H(1, 1) * x.y + H(1, 2),
               Z = H(2, 0) * x.x + H(2, 1) * x.y + H(2, 2);
  return {X / Z, Y / Z};
}
// The four corners of a frame, homogeneous, clockwise from the top left.
std::array<cv::Vec3d, 4> frame_corners(cv::Size size);

// K of the frames: the camera's, or (unknown camera) `focal_px` with the principal point at the centre.
cv::Matx33d camera_matrix(const MosaicInput& input, double focal_px);

// Checks a frame -> reference map for folding, scale and shear blow-up. "" if plausible.
std::string implausible_transform(const cv::Matx33d& H, cv::Size size, const MosaicOptions& options);

// Mean distance (px) between the frames' corners mapped into the reference with `est` and with
// `truth` (both frame -> frame-0 pixels; frames with an empty reason in `dropped` only).
double corner_error(const std::vector<cv::Matx33d>& est, const std::vector<cv::Matx33d>& truth, cv::Size size,
                    const std::vector<std::string>& dropped);

// The focal length when no camera is given: from the inter-frame homographies where they
// determine it, else a 70-degree field of view. `how` says which.
double estimate_focal(const std::vector<cv::Matx33d>& pair_homographies, cv::Size size, std::string& how);

}  // namespace envmap
