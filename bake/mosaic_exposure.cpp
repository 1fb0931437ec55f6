// Mosaic stage 6, exposure: per-frame gain compensation (mosaic_exposure.h).
#include "mosaic_exposure.h"

#include <algorithm>

#include "color.h"

namespace envmap {

// Brown & Lowe's gain compensation, per channel, in linear light.
std::vector<cv::Vec3d> compensate_gains(const MosaicInput& input, const std::vector<PairObservations>& obs,
                                        const std::vector<bool>& active) {
  const int n = int(input.frames.size());
  // The 5x5 mean around a point (the part inside the frame): only the matched points need it.
  auto mean5 = [&](int f, const cv::Point2f& p, int c) {
    const cv::Mat3b& img = input.frames[f].image;
    const int x0 = std::clamp(int(p.x), 0, img.cols - 1), y0 = std::clamp(int(p.y), 0, img.rows - 1);
    int sum = 0, cnt = 0;
    for (int y = std::max(y0 - 2, 0); y <= std::min(y0 + 2, img.rows - 1); ++y)
      for (int x = std::max(x0 - 2, 0); x <= std::min(x0 + 2, img.cols - 1); ++x) {
        sum += img(y, x)[c];
        ++cnt;
      }
    return int(float(sum) / cnt + 0.5f);
  };
  std::vector<float> lut(256);
  for (int v = 0; v < 256; ++v) lut[v] = srgb_to_linear(v / 255.0f);
  const double sigma_n = 0.02, sigma_g = 0.1;
  std::vector<cv::Vec3d> gains(n, cv::Vec3d(1, 1, 1));
  for (int c = 0; c < 3; ++c) {
    cv::Mat A = cv::Mat::zeros(n, n, CV_64F), b = cv::Mat::zeros(n, 1, CV_64F);
    for (int i = 0; i < n; ++i) {
      A.at<double>(i, i) = 1e-6;
      if (active[i]) {
        A.at<double>(i, i) += 1 / (sigma_g * sigma_g);
        b.at<double>(i) += 1 / (sigma_g * sigma_g);
      } else {
        A.at<double>(i, i) = 1;
        b.at<double>(i) = 1;
      }
    }
    for (const auto& o : obs) {
      if (!active[o.i] || !active[o.j] || o.p.empty()) continue;
      double Ii = 0, Ij = 0;
      for (size_t k = 0; k < o.p.size(); ++k) {
        Ii += lut[mean5(o.i, o.p[k], c)];
        Ij += lut[mean5(o.j, o.q[k], c)];
      }
      const double N = double(o.p.size());
      Ii /= N;
      Ij /= N;
      // N (g_i Ii - g_j Ij)^2 / sigma_n^2, differentiated.
      const double s = N / (sigma_n * sigma_n);
      A.at<double>(o.i, o.i) += s * Ii * Ii;
      A.at<double>(o.j, o.j) += s * Ij * Ij;
      A.at<double>(o.i, o.j) -= s * Ii * Ij;
      A.at<double>(o.j, o.i) -= s * Ii * Ij;
    }
    cv::Mat g;
    if (!cv::solve(A, b, g, cv::DECOMP_CHOLESKY)) continue;
    for (int i = 0; i < n; ++i) gains[i][c] = std::clamp(g.at<double>(i), 0.25, 4.0);
  }
  return gains;
}

}  // namespace envmap
