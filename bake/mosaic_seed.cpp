#include "mosaic_seed.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "pose.h"

namespace envmap {

using Clock = std::chrono::steady_clock;
static double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

static double quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  const size_t k = std::min(v.size() - 1, size_t(q * v.size()));
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[k];
}
static double median(const std::vector<double>& v) { return quantile(v, 0.5); }

// The focal length: given, or from the consecutive homographies; and K.
static cv::Matx33d seed_camera(const MosaicInput& input, const std::vector<Features>& features, const MosaicOptions& o,
                               double px_scale, MosaicResult& r) {
  if (input.camera_known) {
    r.focal_px = input.camera.fx;
  } else {
    std::vector<cv::Matx33d> hs;
    for (size_t i = 1; i < features.size(); ++i) {
      PointPairs p = match_frames(features[i - 1], features[i], o.features);
      if (p.a.size() < 8) continue;
      cv::Mat H = cv::findHomography(p.b, p.a, cv::RANSAC, 3.0 * px_scale);
      if (!H.empty()) hs.push_back(cv::Matx33d(H));
    }
    std::string how;
    r.focal_px = estimate_focal(hs, input.frames[0].image.size(), how);
    r.focal_estimated = true;
    r.notes.push_back(how);
  }
  return camera_matrix(input, r.focal_px);
}

// The flow (b - a) of the F inliers.
static std::vector<cv::Point2d> inlier_flow(const PointPairs& p, const RelativePose& pose) {
  std::vector<cv::Point2d> d;
  for (size_t k = 0; k < p.a.size(); ++k)
    if (pose.inlier_mask[k]) d.emplace_back(p.b[k].x - p.a[k].x, p.b[k].y - p.a[k].y);
  return d;
}

// The image step of frame `name` from frame `prev_name`: E's translation scaled to the flow `d`,
// or where that does not describe the motion the median flow (a named fallback, noted in `notes`,
// not a silent one). "" when placed, else why the frame is dropped (pr.residual_px then set).
static std::string translation_step(const std::vector<cv::Point2d>& d, const RelativePose& pose, double bound,
                                    const std::string& name, const std::string& prev_name, PairReport& pr, cv::Point2d& step,
                                    nlohmann::json& notes) {
  const cv::Point2d txy(pose.t[0], pose.t[1]);
  const double tn2 = txy.dot(txy);
  std::vector<double> s_k, res;
  double s = 0;
  if (tn2 > 0.09) {  // |t_xy| > 0.3: the motion is not mostly along the optical axis
    for (const auto& dk : d) s_k.push_back(dk.dot(txy) / tn2);
    s = median(s_k);
    for (const auto& dk : d) res.push_back(cv::norm(dk - s * txy));
  }
  // The 90th percentile: a roll between the frames shows at the periphery, not at the median.
  const double med_res = res.empty() ? 1e9 : quantile(res, 0.9);
  if (s > 0 && med_res <= bound) {
    step = s * txy;
    pr.note = "E translation (" + std::to_string(pose.t[0]).substr(0, 6) + ", " + std::to_string(pose.t[1]).substr(0, 6) +
              ", " + std::to_string(pose.t[2]).substr(0, 6) + ") scaled by " + std::to_string(s).substr(0, 6) + " px";
    return "";
  }
  std::vector<double> dx, dy;
  for (const auto& dk : d) { dx.push_back(dk.x); dy.push_back(dk.y); }
  step = {median(dx), median(dy)};
  res.clear();
  for (const auto& dk : d) res.push_back(cv::norm(dk - step));
  const double flow_res = quantile(res, 0.9);
  char buf[300];
  std::snprintf(buf, sizeof buf,
                "frame %s: E's translation does not explain the image motion (%s); placed by the median flow of the F inliers",
                name.c_str(),
                s <= 0 ? "its image direction opposes the flow" : (tn2 <= 0.09 ? "it points along the optical axis" : "residual too high"));
  pr.note = "fallback: median flow";
  notes.push_back(buf);
  if (flow_res <= bound) return "";
  std::snprintf(buf, sizeof buf, "translation_misfit: 90th-percentile residual %.2f px of a pure translation against %s (bound %.2f px)",
                flow_res, prev_name.c_str(), bound);
  pr.residual_px = flow_res;
  return buf;
}

// The misfit translation_step measures is at the matches, which crowd where the frames overlap; a
// roll or a zoom shows most at the frame's corners. The inliers' own homography says where the
// corners really go: a translation that puts them further off than the bound is no placement.
// "" when within, else why (pr.residual_px then set).
static std::string corner_misfit(const PointPairs& p, const RelativePose& pose, const cv::Point2d& step, cv::Size size,
                                 double bound, const std::string& prev_name, PairReport& pr) {
  std::vector<cv::Point2f> ia, ib;
  for (size_t k = 0; k < p.a.size(); ++k)
    if (pose.inlier_mask[k]) { ia.push_back(p.a[k]); ib.push_back(p.b[k]); }
  const cv::Mat Hm = ia.size() >= 8 ? cv::findHomography(ia, ib, cv::RANSAC, bound) : cv::Mat();
  if (Hm.empty()) return "";
  const cv::Matx33d H(Hm);
  double worst = 0;
  for (const cv::Vec3d& c : frame_corners(size)) {
    const cv::Vec3d q = H * c;
    if (!(q[2] > 0)) { worst = 1e9; break; }
    worst = std::max(worst, std::hypot(q[0] / q[2] - (c[0] + step.x), q[1] / q[2] - (c[1] + step.y)));
  }
  if (worst <= bound) return "";
  char buf[300];
  std::snprintf(buf, sizeof buf,
                "translation_misfit: the F inliers' homography puts a corner %.1f px from the translation's placement against %s (bound %.2f px)",
                std::min(worst, 1e6), prev_name.c_str(), bound);
  pr.residual_px = worst;
  return buf;
}

// The canvas, the bounding box of the placed quads, and the quads drawn on it in order, each
// alpha-blended over what is there ("over" with a constant alpha; an empty canvas pixel takes the
// quad as is). False, with the failure named, when the placement spans too much.
static bool draw_quads(const MosaicInput& input, const std::vector<cv::Point2d>& offset, const MosaicOptions& o, MosaicResult& r) {
  const int n = int(input.frames.size());
  const cv::Size size = input.frames[0].image.size();
  double x0 = 0, y0 = 0, x1 = size.width, y1 = size.height;
  for (int i = 0; i < n; ++i)
    if (r.dropped[i].empty()) {
      x0 = std::min(x0, offset[i].x); y0 = std::min(y0, offset[i].y);
      x1 = std::max(x1, offset[i].x + size.width); y1 = std::max(y1, offset[i].y + size.height);
    }
  const double area = (x1 - x0) * (y1 - y0);
  if (area > o.max_canvas_factor * r.used_count() * double(size.area()) || x1 - x0 > 16384 || y1 - y0 > 16384) {
    r.failure = "canvas_blowup: the placement spans " + std::to_string(int(x1 - x0)) + "x" + std::to_string(int(y1 - y0)) + " px";
    return false;
  }
  r.canvas_from_ref = translation(-std::floor(x0), -std::floor(y0));
  const cv::Size canvas(int(std::ceil(x1 - std::floor(x0))), int(std::ceil(y1 - std::floor(y0))));
  r.raw = cv::Mat3b(canvas, cv::Vec3b(0, 0, 0));
  r.coverage = cv::Mat1b(canvas, 0);
  for (int i = 0; i < n; ++i) {
    if (!r.dropped[i].empty()) continue;
    const cv::Matx33d H = r.canvas_from_ref * r.to_ref[i];
    const cv::Rect roi = warped_bounds(H, size, canvas);
    const cv::Matx23d A(1, 0, H(0, 2) - roi.x, 0, 1, H(1, 2) - roi.y);
    cv::Mat3b img;
    cv::Mat1b m;
    cv::warpAffine(input.frames[i].image, img, A, roi.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT);
    cv::warpAffine(input.frames[i].mask, m, A, roi.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
    cv::Mat3b dst = r.raw(roi);
    cv::Mat1b cov = r.coverage(roi);
    for (int y = 0; y < roi.height; ++y)
      for (int x = 0; x < roi.width; ++x) {
        if (m(y, x) < 255) continue;  // partial pixels at the quad's edge would blend in black
        if (!cov(y, x)) {
          dst(y, x) = img(y, x);
          cov(y, x) = 255;
        } else {
          for (int c = 0; c < 3; ++c)
            dst(y, x)[c] = cv::saturate_cast<uchar>((1 - o.alpha) * dst(y, x)[c] + o.alpha * img(y, x)[c]);
        }
      }
  }
  return true;
}

namespace {
// Frame i placed against frame prev: the pair's report, and the image step with the flow it
// was fitted to, or why the frame is dropped.
struct SeedPair {
  PairReport pr;
  cv::Point2d step;
  std::vector<cv::Point2d> flow;
  std::string dropped;  // "" when placed
};
}  // namespace

static SeedPair place_pair(const MosaicInput& input, const std::vector<Features>& features, int prev, int i,
                           const cv::Matx33d& K, double px_scale, double bound, const MosaicOptions& o, nlohmann::json& notes,
                           double& t_match, double& t_pose) {
  SeedPair sp;
  auto tm = Clock::now();
  const PointPairs p = match_frames(features[prev], features[i], o.features);
  t_match += since(tm);
  sp.pr.i = prev;
  sp.pr.j = i;
  sp.pr.matches = int(p.a.size());
  auto tp = Clock::now();
  const RelativePose pose = estimate_relative_pose(p.a, p.b, K, 1.0 * px_scale);
  t_pose += since(tp);
  sp.pr.inliers = pose.inliers;
  const std::string& prev_name = input.frames[prev].name;
  if (!pose.ok || pose.inliers < o.min_inliers) {
    sp.dropped = "too_few_inliers: " + std::to_string(pose.inliers) + " F inliers with " + prev_name + " (need " +
                 std::to_string(o.min_inliers) + ")";
    sp.pr.note = "no pose";
    return sp;
  }
  const cv::Size size = input.frames[0].image.size();
  sp.flow = inlier_flow(p, pose);
  sp.dropped = translation_step(sp.flow, pose, bound, input.frames[i].name, prev_name, sp.pr, sp.step, notes);
  if (sp.dropped.empty()) sp.dropped = corner_misfit(p, pose, sp.step, size, bound, prev_name, sp.pr);
  if (sp.dropped.empty() && (std::abs(sp.step.x) >= size.width || std::abs(sp.step.y) >= size.height))
    sp.dropped = "no_overlap: placement moves the frame by more than its size";
  return sp;
}

MosaicResult register_seed(const MosaicInput& input, const MosaicOptions& o) {
  MosaicResult r;
  r.model = "translation";
  const int n = int(input.frames.size());
  const cv::Size size = input.frames[0].image.size();
  const double px_scale = std::max(1.0, size.width / 640.0);  // bounds are given at 640 px width
  const double bound = 2 * o.max_residual_px * px_scale;
  r.dropped.assign(n, "");
  r.to_ref.assign(n, cv::Matx33d::eye());

  auto t = Clock::now();
  const std::vector<Features> features = detect_frame_features(input, o).frames;
  r.times["features"] = since(t);

  // Consecutive-pair matches (against the last placed frame).
  const cv::Matx33d K = seed_camera(input, features, o, px_scale, r);
  r.times["matching"] = 0;

  std::vector<cv::Point2d> offset(n, {0, 0});  // frame pixel + offset = reference pixel
  double sq_sum = 0;
  long sq_n = 0;
  int prev = 0;
  double t_match = 0, t_pose = 0;
  for (int i = 1; i < n; ++i) {
    SeedPair sp = place_pair(input, features, prev, i, K, px_scale, bound, o, r.notes, t_match, t_pose);
    if (!sp.dropped.empty()) {
      r.dropped[i] = sp.dropped;
      r.pairs.push_back(sp.pr);
      continue;
    }
    double pair_sq = 0;
    for (const auto& dk : sp.flow) pair_sq += (dk - sp.step).dot(dk - sp.step);
    sp.pr.residual_px = std::sqrt(pair_sq / std::max<size_t>(1, sp.flow.size()));
    sq_sum += pair_sq;
    sq_n += long(sp.flow.size());
    // A pixel b of frame i sees what pixel b - step of frame prev sees.
    offset[i] = offset[prev] - sp.step;
    r.to_ref[i] = translation(offset[i].x, offset[i].y);
    r.pairs.push_back(sp.pr);
    prev = i;
  }
  r.times["matching"] = t_match;
  r.times["pose"] = t_pose;
  r.residual_px = sq_n ? std::sqrt(sq_sum / sq_n) : -1;
  if (r.used_count() < 2) {
    r.failure = "too_few_frames: fewer than 2 frames could be registered";
    return r;
  }
  t = Clock::now();
  if (!draw_quads(input, offset, o, r)) return r;
  r.times["composite"] = since(t);
  r.ok = true;
  return r;
}

}  // namespace envmap
