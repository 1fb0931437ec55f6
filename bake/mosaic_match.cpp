// Mosaic stage 3a, descriptor matching of two frames, plain or guided (mosaic_match.h).
#include "mosaic_match.h"

#include <algorithm>
#include <cmath>

#include <opencv2/core/hal/hal.hpp>

namespace envmap {

PointPairs match_frames(const Features& fi, const Features& fj, const FeatureOptions& options) {
  PointPairs p;
  for (const auto& m : match_features(fi, fj, options)) {
    p.a.push_back(fi.keypoints[m.queryIdx].pt);
    p.b.push_back(fj.keypoints[m.trainIdx].pt);
  }
  return p;
}

// The distance cv::norm gives for two descriptor rows (Hamming exactly; L2 up to the last bit of
// its summation order), without its per-call setup, which cost 15x the comparison itself for ORB's
// 32 bytes: guided matching spent most of a pan's registration there.
static double descriptor_distance(const cv::Mat& da, int a, const cv::Mat& db, int b, int norm) {
  if (norm == cv::NORM_HAMMING) return cv::hal::normHamming(da.ptr<uchar>(a), db.ptr<uchar>(b), da.cols);
  const float* x = da.ptr<float>(a);
  const float* y = db.ptr<float>(b);
  double s = 0;
  for (int k = 0; k < da.cols; ++k) s += double(x[k] - y[k]) * double(x[k] - y[k]);
  return std::sqrt(s);
}

// For each keypoint of `from`, the index of its match among `to`'s keypoints within `radius_px`
// of where `from_to` carries it (Lowe's ratio among those candidates), or -1.
static std::vector<int> guided_best(const Features& from, const Features& to, const cv::Matx33d& from_to, double radius_px,
                                    const FeatureOptions& options) {
  std::vector<int> best_of(from.keypoints.size(), -1);
  if (from.keypoints.empty() || to.keypoints.empty()) return best_of;
  // descriptor_distance reads rows as bytes (binary detectors) or floats (SIFT).
  CV_Assert(from.descriptors.type() == to.descriptors.type() && from.descriptors.cols == to.descriptors.cols &&
            from.descriptors.type() == (options.type == FeatureType::kSift ? CV_32F : CV_8U));
  // `to`'s keypoints in a grid of radius-sized cells: each `from` keypoint is compared with the
  // few within the radius instead of all of them.
  const double cell = std::max(radius_px, 1.0);
  float max_x = 0, max_y = 0;
  for (const auto& k : to.keypoints) { max_x = std::max(max_x, k.pt.x); max_y = std::max(max_y, k.pt.y); }
  const int gw = int(max_x / cell) + 1, gh = int(max_y / cell) + 1;
  std::vector<std::vector<int>> grid(size_t(gw) * gh);
  for (int a = 0; a < int(to.keypoints.size()); ++a) {
    const cv::Point2f& q = to.keypoints[a].pt;
    grid[size_t(std::clamp(int(q.y / cell), 0, gh - 1)) * gw + std::clamp(int(q.x / cell), 0, gw - 1)].push_back(a);
  }
  const int norm = options.type == FeatureType::kSift ? cv::NORM_L2 : cv::NORM_HAMMING;
  const double floor = norm == cv::NORM_L2 ? options.band_floor_sift : options.band_floor_binary;
  for (int b = 0; b < int(from.keypoints.size()); ++b) {
    const cv::Point2f& x = from.keypoints[b].pt;
    const cv::Vec3d h = from_to * cv::Vec3d(x.x, x.y, 1);
    if (!(h[2] > 0)) continue;
    const double px = h[0] / h[2], py = h[1] / h[2];
    if (!std::isfinite(px) || !std::isfinite(py) || px < -cell || py < -cell || px > max_x + cell || py > max_y + cell) continue;
    const int cx = int(std::floor(px / cell)), cy = int(std::floor(py / cell));
    double best = 1e300, second = 1e300;
    int best_a = -1;
    for (int gy = std::max(cy - 1, 0); gy <= std::min(cy + 1, gh - 1); ++gy)
      for (int gx = std::max(cx - 1, 0); gx <= std::min(cx + 1, gw - 1); ++gx)
        for (int a : grid[size_t(gy) * gw + gx]) {
          const cv::Point2f& q = to.keypoints[a].pt;
          if ((q.x - px) * (q.x - px) + (q.y - py) * (q.y - py) > radius_px * radius_px) continue;
          const double d = descriptor_distance(to.descriptors, a, from.descriptors, b, norm);
          if (d < best) { second = best; best = d; best_a = a; }
          else if (d < second) second = d;
        }
    // A lone candidate is no evidence: near the prediction, wrong ones pull the adjustment
    // towards the prediction's own drift. The band rule's floor keeps only close descriptors, as
    // the unguided matching does: the distant ones are the poorly located keypoints (with them,
    // a 25-frame pan's mean corner error was 1.5 px instead of 0.1).
    if (best_a >= 0 && second < 1e300 && best < options.ratio * second && best <= floor) best_of[b] = best_a;
  }
  return best_of;
}

PointPairs match_frames_guided(const Features& fi, const Features& fj, const cv::Matx33d& j_to_i, double radius_px,
                              const FeatureOptions& options) {
  // Mutual: b's best in i is a, and a's best in j is b.
  const std::vector<int> j_best = guided_best(fj, fi, j_to_i, radius_px, options);
  const std::vector<int> i_best = guided_best(fi, fj, j_to_i.inv(), radius_px, options);
  PointPairs p;
  for (int b = 0; b < int(j_best.size()); ++b)
    if (j_best[b] >= 0 && i_best[j_best[b]] == b) {
      p.a.push_back(fi.keypoints[j_best[b]].pt);
      p.b.push_back(fj.keypoints[b].pt);
    }
  return p;
}

}  // namespace envmap
