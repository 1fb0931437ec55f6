#include "features.h"

#include <algorithm>

#include "error.h"

namespace envmap {

FeatureType parse_feature_type(const std::string& name, const std::string& option) {
  if (name == "sift") return FeatureType::kSift;
  if (name == "akaze") return FeatureType::kAkaze;
  if (name == "orb") return FeatureType::kOrb;
  if (name == "surf") throw Error(option, "SURF is not available in Debian's OpenCV (non-free module): use sift, akaze or orb");
  throw Error(option, "expected sift, akaze or orb, got '" + name + "'");
}

MatchRule parse_match_rule(const std::string& name, const std::string& option) {
  if (name == "band") return MatchRule::kBand;
  if (name == "ratio") return MatchRule::kRatio;
  throw Error(option, "expected band or ratio, got '" + name + "'");
}

const char* feature_type_name(FeatureType type) {
  switch (type) {
    case FeatureType::kSift: return "sift";
    case FeatureType::kAkaze: return "akaze";
    case FeatureType::kOrb: return "orb";
  }
  return "?";
}

static bool binary_descriptors(FeatureType type) { return type != FeatureType::kSift; }

Features strongest_features(const Features& f, size_t k) {
  if (f.keypoints.size() <= k) return f;
  std::vector<int> order(f.keypoints.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = int(i);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return f.keypoints[a].response > f.keypoints[b].response; });
  order.resize(k);
  std::sort(order.begin(), order.end());
  Features kept;
  kept.descriptors = cv::Mat(int(order.size()), f.descriptors.cols, f.descriptors.type());
  for (size_t i = 0; i < order.size(); ++i) {
    kept.keypoints.push_back(f.keypoints[order[i]]);
    f.descriptors.row(order[i]).copyTo(kept.descriptors.row(int(i)));
  }
  return kept;
}

Features detect_features(const cv::Mat& gray, const cv::Mat& mask, const FeatureOptions& options) {
  cv::Ptr<cv::Feature2D> detector;
  switch (options.type) {
    case FeatureType::kSift: detector = cv::SIFT::create(options.max_features); break;
    case FeatureType::kAkaze: detector = cv::AKAZE::create(); break;
    case FeatureType::kOrb: detector = cv::ORB::create(options.max_features); break;
  }
  Features f;
  detector->detectAndCompute(gray, mask, f.keypoints, f.descriptors);
  // AKAZE has no feature cap: keep the strongest, so that matching time stays bounded.
  if (int(f.keypoints.size()) > options.max_features) f = strongest_features(f, size_t(options.max_features));
  return f;
}

std::vector<cv::DMatch> match_features(const Features& a, const Features& b, const FeatureOptions& options) {
  std::vector<cv::DMatch> out;
  if (a.descriptors.empty() || b.descriptors.empty()) return out;
  const int norm = binary_descriptors(options.type) ? cv::NORM_HAMMING : cv::NORM_L2;
  cv::BFMatcher matcher(norm, false);
  if (options.match == MatchRule::kRatio) {
    std::vector<std::vector<cv::DMatch>> knn;
    matcher.knnMatch(a.descriptors, b.descriptors, knn, 2);
    for (const auto& m : knn)
      if (m.size() == 2 && m[0].distance < options.ratio * m[1].distance) out.push_back(m[0]);
    return out;
  }
  // The thesis's rule: brute-force best matches, kept within a band above the smallest distance.
  // Mutual consistency (b's best for it is a's point) removes most many-to-one matches.
  std::vector<cv::DMatch> ab, ba;
  matcher.match(a.descriptors, b.descriptors, ab);
  matcher.match(b.descriptors, a.descriptors, ba);
  if (ab.empty()) return out;
  float min_dist = ab[0].distance;
  for (const auto& m : ab) min_dist = std::min(min_dist, m.distance);
  const double floor = binary_descriptors(options.type) ? options.band_floor_binary : options.band_floor_sift;
  const double band = std::max(options.band_factor * min_dist, floor);
  for (const auto& m : ab)
    if (m.distance <= band && ba[m.trainIdx].trainIdx == m.queryIdx) out.push_back(m);
  return out;
}

}  // namespace envmap
