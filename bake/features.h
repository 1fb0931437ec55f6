#pragma once
// Feature detection inside a validity mask and brute-force matching, shared by both mosaic methods.
// SIFT is the default; AKAZE and ORB are selectable. SURF is not in Debian's OpenCV (non-free).
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>

namespace envmap {

enum class FeatureType { kSift, kAkaze, kOrb };
enum class MatchRule { kBand, kRatio };

struct FeatureOptions {
  FeatureType type = FeatureType::kSift;
  MatchRule match = MatchRule::kBand;
  int max_features = 2000;    // strongest kept per frame
  double band_factor = 3.0;   // band rule: keep distance <= max(band_factor * min, floor)
  double band_floor_sift = 150.0, band_floor_binary = 40.0;  // the floor in descriptor units
  double ratio = 0.75;        // ratio rule: best < ratio * second best (Lowe)
};

// Parses "sift" | "akaze" | "orb" and "band" | "ratio"; throws Error naming `option`.
FeatureType parse_feature_type(const std::string& name, const std::string& option);
MatchRule parse_match_rule(const std::string& name, const std::string& option);
const char* feature_type_name(FeatureType type);

struct Features {
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;
};

// `gray` is 8-bit; `mask` is 8-bit (non-zero = usable) or empty.
Features detect_features(const cv::Mat& gray, const cv::Mat& mask, const FeatureOptions& options);

// The `k` keypoints of highest detector response (all if fewer), in their original order.
Features strongest_features(const Features& f, size_t k);

// Matches a -> b (queryIdx in a, trainIdx in b), mutual best only for the band rule.
std::vector<cv::DMatch> match_features(const Features& a, const Features& b, const FeatureOptions& options);

}  // namespace envmap
