// Synthetic chessboard photos through the default laparoscope (same K and distortion as the
// sequence), ray-cast per pixel through the distortion model, anti-aliased, mildly vignetted
// and noisy. No field stop: calibration needs the corners near the image edge, where the
// distortion shows.
#include <algorithm>
#include <cmath>
#include <filesystem>

#include <opencv2/calib3d.hpp>

#include "color.h"
#include "error.h"
#include "json_reader.h"
#include "synth.h"
#include "synth_noise.h"

namespace fs = std::filesystem;

namespace envmap {
namespace {

constexpr double kPi = 3.14159265358979323846;

struct BoardView {
  cv::Matx33d R;  // board -> camera
  cv::Vec3d t;
};

// Surface class at a board point: 0 black square, 1 white (squares and margin), 2 background.
int board_class(const ChessboardOptions& o, double bx, double by) {
  const double s = o.square_m;
  double ix = std::floor(bx / s), iy = std::floor(by / s);
  if (ix >= -1 && ix <= o.cols - 1 && iy >= -1 && iy <= o.rows - 1) return (int(ix) + int(iy)) & 1 ? 1 : 0;
  if (bx > -2 * s && bx < (o.cols + 1) * s && by > -2 * s && by < (o.rows + 1) * s) return 1;  // margin
  return 2;
}

int sample_class(const ChessboardOptions& o, const Intrinsics& k, const BoardView& v, double px, double py) {
  cv::Vec3d ray = pixel_to_ray(k, px, py);
  cv::Vec3d n(v.R(0, 2), v.R(1, 2), v.R(2, 2));
  double denom = n.dot(ray);
  if (std::abs(denom) < 1e-9) return 2;
  double t = n.dot(v.t) / denom;
  if (t <= 0) return 2;
  cv::Vec3d b = v.R.t() * (t * ray - v.t);
  return board_class(o, b[0], b[1]);
}

// Varied poses with every corner (and a margin) inside the image, from the seed.
std::vector<BoardView> board_poses(const ChessboardOptions& o, const Intrinsics& k) {
  std::vector<BoardView> views;
  const double s = o.square_m;
  const cv::Vec3d centre(0.5 * (o.cols - 1) * s, 0.5 * (o.rows - 1) * s, 0.0);
  const double margin = 0.04 * k.width;
  for (uint32_t attempt = 0; int(views.size()) < o.views && attempt < 100000; ++attempt) {
    auto u = [&](int c) { return 2.0 * synth::to_unit(synth::hash4(int(attempt), c, 5, o.seed)) - 1.0; };
    double pitch = 35.0 * u(0), yaw = 35.0 * u(1), roll = 25.0 * u(2);
    double dist = 0.135 + 0.035 * u(3);
    cv::Matx33d Rx(1, 0, 0, 0, std::cos(pitch * kPi / 180), -std::sin(pitch * kPi / 180), 0, std::sin(pitch * kPi / 180), std::cos(pitch * kPi / 180));
    cv::Matx33d Ry(std::cos(yaw * kPi / 180), 0, std::sin(yaw * kPi / 180), 0, 1, 0, -std::sin(yaw * kPi / 180), 0, std::cos(yaw * kPi / 180));
    cv::Matx33d Rz(std::cos(roll * kPi / 180), -std::sin(roll * kPi / 180), 0, std::sin(roll * kPi / 180), std::cos(roll * kPi / 180), 0, 0, 0, 1);
    BoardView v;
    v.R = Rz * Ry * Rx;
    // Board centre placed anywhere in the middle 60 % of the view.
    cv::Vec3d p(0.3 * u(4) * dist * k.width / k.fx, 0.3 * u(5) * dist * k.height / k.fy, dist);
    v.t = p - v.R * centre;
    // Keep it only if the whole board, margin included, lies inside the image.
    bool ok = true;
    for (double bx : {-2 * s, (o.cols + 1) * s})
      for (double by : {-2 * s, (o.rows + 1) * s}) {
        cv::Vec3d pc = v.R * cv::Vec3d(bx, by, 0) + v.t;
        if (pc[2] <= 0.02) { ok = false; continue; }
        cv::Vec2d q = project_point(k, pc);
        if (q[0] < margin || q[1] < margin || q[0] > k.width - 1 - margin || q[1] > k.height - 1 - margin) ok = false;
      }
    if (ok) views.push_back(v);
  }
  if (int(views.size()) < o.views) throw Error("--views", "could not place that many boards in view");
  return views;
}

}  // namespace

std::vector<cv::Point3f> board_corners(const ChessboardOptions& o) {
  std::vector<cv::Point3f> pts;
  for (int j = 0; j < o.rows; ++j)
    for (int i = 0; i < o.cols; ++i) pts.emplace_back(float(i * o.square_m), float(j * o.square_m), 0.0f);
  return pts;
}

ChessboardSet make_chessboards(const ChessboardOptions& o) {
  if (o.views < 1 || o.views > 100) throw Error("--views", "expected 1 to 100");
  ChessboardSet set;
  const Intrinsics k = default_laparoscope(o.width, o.height);
  set.camera = k;
  const std::vector<BoardView> views = board_poses(o, k);
  const float black = 0.04f, white = 0.72f;
  const float shade[3] = {black, white, 0.0f};
  const int W = o.width, H = o.height, ss = std::max(1, o.supersample);
  for (int v = 0; v < o.views; ++v) {
    const BoardView& bv = views[v];
    // Classes at the pixel corners: where all four agree the pixel is uniform, otherwise it is
    // supersampled ss x ss (the squares are far larger than a pixel).
    std::vector<int> corner(size_t(W + 1) * (H + 1));
    parallel_rows(H + 1, o.threads, [&](int y) {
      for (int x = 0; x <= W; ++x) corner[size_t(y) * (W + 1) + x] = sample_class(o, k, bv, x - 0.5, y - 0.5);
    });
    Image img(W, H, 3);
    const double rmax2 = 0.25 * (double(W) * W + double(H) * H);
    parallel_rows(H, o.threads, [&](int y) {
      for (int x = 0; x < W; ++x) {
        auto background = [&](double px, double py) {  // a dim, slightly graded table
          return 0.10f + 0.04f * float(px / W) + 0.02f * synth::value_noise(glm::vec3(float(px) * 0.01f, float(py) * 0.01f, 0.5f), o.seed);
        };
        auto value = [&](int c, double px, double py) { return c == 2 ? background(px, py) : shade[c]; };
        int c00 = corner[size_t(y) * (W + 1) + x], c10 = corner[size_t(y) * (W + 1) + x + 1];
        int c01 = corner[size_t(y + 1) * (W + 1) + x], c11 = corner[size_t(y + 1) * (W + 1) + x + 1];
        float L;
        if (c00 == c10 && c00 == c01 && c00 == c11) {
          L = value(c00, x, y);
        } else {
          float sum = 0.0f;
          for (int sy = 0; sy < ss; ++sy)
            for (int sx = 0; sx < ss; ++sx) {
              double px = x + (sx + 0.5) / ss - 0.5, py = y + (sy + 0.5) / ss - 0.5;
              sum += value(sample_class(o, k, bv, px, py), px, py);
            }
          L = sum / float(ss * ss);
        }
        double r2 = (x - k.cx) * (x - k.cx) + (y - k.cy) * (y - k.cy);
        L *= float(1.0 - 0.3 * r2 / rmax2);  // mild vignetting
        float srgb = linear_to_srgb(L);
        uint32_t h1 = synth::hash4(x, y, v, o.seed ^ 0xC0FFEEU), h2 = synth::hash_u32(h1 ^ 0x1B873593U);
        srgb = std::clamp(srgb + float(o.noise) * synth::gaussian(h1, h2), 0.0f, 1.0f);
        glm::vec3 lin(srgb_to_linear(srgb));
        img.set_rgb(x, y, lin);
      }
    });
    set.photos.push_back(std::move(img));
    cv::Vec3d rvec;
    cv::Rodrigues(cv::Mat(bv.R), rvec);
    set.rvecs.push_back(rvec);
    set.tvecs.push_back(bv.t);
  }
  return set;
}

void write_chessboards(const std::string& dir_name, const ChessboardSet& s, const ChessboardOptions& o) {
  fs::path dir(dir_name);
  nlohmann::json views = nlohmann::json::array();
  for (size_t i = 0; i < s.photos.size(); ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "board_%02zu.png", i);
    write_image(dir / name, s.photos[i]);
    views.push_back({{"file", name}, {"rvec", {s.rvecs[i][0], s.rvecs[i][1], s.rvecs[i][2]}},
                     {"tvec", {s.tvecs[i][0], s.tvecs[i][1], s.tvecs[i][2]}}});
  }
  write_json_file(dir / "camera.json", s.camera.to_json());
  write_json_file(dir / "views.json", {{"board", {{"cols", o.cols}, {"rows", o.rows}, {"square_mm", o.square_m * 1000.0}}},
                                       {"convention", "x_cam = R(rvec) x_board + tvec; inner corner (i, j) at (i, j, 0) * square"},
                                       {"seed", o.seed}, {"views", views}});
}

}  // namespace envmap
