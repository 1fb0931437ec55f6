// The seed's own E decomposition and cheirality choice, against the truth and cv::recoverPose.
#include <random>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include "pose.h"

namespace envmap {
namespace {

cv::Matx33d skew(const cv::Vec3d& t) { return {0, -t[2], t[1], t[2], 0, -t[0], -t[1], t[0], 0}; }

double angle_deg(const cv::Matx33d& A, const cv::Matx33d& B) {
  const cv::Matx33d D = A.t() * B;
  return std::acos(std::clamp((cv::trace(D) - 1) / 2, -1.0, 1.0)) * 180 / CV_PI;
}

struct Scene {
  cv::Matx33d K{500, 0, 320, 0, 500, 240, 0, 0, 1};
  cv::Matx33d R;
  cv::Vec3d t;
  std::vector<cv::Point2f> p1, p2;
};

Scene make_scene(unsigned seed, double noise_px) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  std::normal_distribution<double> g(0, noise_px);
  Scene s;
  cv::Rodrigues(cv::Vec3d(0.1 * u(rng), 0.1 * u(rng), 0.05 * u(rng)), s.R);
  s.t = cv::normalize(cv::Vec3d(u(rng), 0.5 * u(rng), 0.3 * u(rng)));
  while (s.p1.size() < 200) {
    const cv::Vec3d X(2 * u(rng), 1.5 * u(rng), 4 + 2 * u(rng));
    const cv::Vec3d a = s.K * X, b = s.K * (s.R * X + s.t);
    if (b[2] <= 0) continue;
    s.p1.emplace_back(float(a[0] / a[2] + g(rng)), float(a[1] / a[2] + g(rng)));
    s.p2.emplace_back(float(b[0] / b[2] + g(rng)), float(b[1] / b[2] + g(rng)));
  }
  return s;
}

TEST(Pose, OneOfTheFourCandidatesIsTheTruth) {
  for (unsigned seed = 1; seed <= 10; ++seed) {
    const Scene s = make_scene(seed, 0);
    const auto c = decompose_essential(skew(s.t) * s.R);
    int found = 0;
    for (const auto& p : c) {
      EXPECT_NEAR(cv::determinant(p.R), 1.0, 1e-9);
      if (angle_deg(p.R, s.R) < 1e-6 && cv::norm(p.t - s.t) < 1e-6) ++found;
    }
    EXPECT_EQ(found, 1) << "seed " << seed;
  }
}

TEST(Pose, CheiralityPicksTheTruthAndAgreesWithRecoverPose) {
  for (unsigned seed = 1; seed <= 10; ++seed) {
    const Scene s = make_scene(seed, 0.3);
    const RelativePose pose = estimate_relative_pose(s.p1, s.p2, s.K, 1.0);
    ASSERT_TRUE(pose.ok) << "seed " << seed;
    // The chosen candidate is the one nearest the truth (F from noisy RANSAC is itself off by
    // some tenths of a degree, the wrong candidates by far more).
    const auto c = decompose_essential(pose.E);
    int nearest = 0;
    for (int k = 1; k < 4; ++k)
      if (angle_deg(c[k].R, s.R) - 10 * c[k].t.dot(s.t) < angle_deg(c[nearest].R, s.R) - 10 * c[nearest].t.dot(s.t)) nearest = k;
    EXPECT_EQ(pose.chosen, nearest) << "seed " << seed;
    EXPECT_LT(angle_deg(pose.R, s.R), 2.0) << "seed " << seed;
    EXPECT_GT(pose.t.dot(s.t), std::cos(5 * CV_PI / 180)) << "seed " << seed;
    // OpenCV's own decomposition of the same E, with the same inliers.
    cv::Mat R, t, mask(pose.inlier_mask, true);
    mask = mask.reshape(1, int(pose.inlier_mask.size()));
    cv::recoverPose(cv::Mat(pose.E), s.p1, s.p2, cv::Mat(s.K), R, t, mask);
    EXPECT_LT(cv::norm(pose.R - cv::Matx33d(R)), 1e-6) << "seed " << seed;
    EXPECT_LT(cv::norm(pose.t - cv::Vec3d(t)), 1e-6) << "seed " << seed;
    EXPECT_GT(pose.in_front, pose.inliers * 9 / 10);
  }
}

TEST(Pose, TooFewPointsIsNotAPose) {
  Scene s = make_scene(3, 0);
  s.p1.resize(6);
  s.p2.resize(6);
  EXPECT_FALSE(estimate_relative_pose(s.p1, s.p2, s.K).ok);
}

}  // namespace
}  // namespace envmap
