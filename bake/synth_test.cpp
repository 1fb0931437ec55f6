// Tests of `bake synth`: the committed default scene, determinism, the ground truth's geometry.
#include <iostream>
#include <map>
#include <tuple>

#include <gtest/gtest.h>

#include "color.h"
#include "cubemap.h"
#include "error.h"
#include "json_reader.h"
#include "mesh.h"
#include "scene.h"
#include "synth.h"

namespace fs = std::filesystem;
using namespace envmap;

namespace {

// Every edge shared by exactly two triangles, counting vertices by position (seams duplicate them).
bool closed_by_position(const Mesh& m, std::string* why) {
  std::map<std::tuple<float, float, float>, int> ids;
  std::vector<int> id(m.positions.size());
  for (size_t i = 0; i < m.positions.size(); ++i) {
    auto key = std::make_tuple(m.positions[i].x, m.positions[i].y, m.positions[i].z);
    id[i] = ids.emplace(key, int(ids.size())).first->second;
  }
  std::map<std::pair<int, int>, int> edges;
  for (const auto& t : m.triangles)
    for (int k = 0; k < 3; ++k) {
      int a = id[t[k]], b = id[t[(k + 1) % 3]];
      if (a == b) { *why = "degenerate triangle"; return false; }
      edges[{std::min(a, b), std::max(a, b)}]++;
    }
  for (const auto& [e, n] : edges)
    if (n != 2) { *why = "an edge used by " + std::to_string(n) + " triangles"; return false; }
  return true;
}

}  // namespace

TEST(SynthLiver, CommittedSceneLoadsAndMeshIsClosed) {
  fs::path scene_file = fs::path(ENVMAP_SOURCE_DIR) / "scenes/liver/scene.json";
  Scene s = load_scene(scene_file);
  EXPECT_FALSE(s.material.base_texture.empty());
  Mesh m = load_obj(s.mesh.obj);
  EXPECT_GE(m.triangle_count(), 5000u);
  EXPECT_LE(m.triangle_count(), 20000u);
  EXPECT_EQ(m.uvs.size(), m.positions.size());
  std::string why;
  EXPECT_TRUE(closed_by_position(m, &why)) << why;
}

TEST(SynthLiver, MeshShapeAndDeterminism) {
  Mesh a = make_liver_mesh(3, 12), b = make_liver_mesh(3, 12), c = make_liver_mesh(4, 12);
  ASSERT_EQ(a.positions.size(), b.positions.size());
  EXPECT_TRUE(a.positions == b.positions && a.normals == b.normals && a.uvs == b.uvs);
  EXPECT_FALSE(a.positions == c.positions);
  std::string why;
  EXPECT_TRUE(closed_by_position(a, &why)) << why;
  // About 0.2 m across, centred, wider than thick; outward normals.
  glm::vec3 lo(1e9f), hi(-1e9f);
  for (const auto& p : a.positions) { lo = glm::min(lo, p); hi = glm::max(hi, p); }
  EXPECT_NEAR(hi.x - lo.x, 0.2f, 0.04f);
  EXPECT_LT(hi.y - lo.y, 0.6f * (hi.x - lo.x));
  EXPECT_NEAR(glm::length(lo + hi), 0.0f, 1e-5f);
  int outward = 0;
  for (size_t i = 0; i < a.positions.size(); ++i) outward += glm::dot(a.normals[i], a.positions[i]) > 0;
  EXPECT_GT(outward, int(0.9 * a.positions.size()));
}

TEST(SynthLiver, AlbedoDeterministicAndDarkRed) {
  Image a = make_liver_albedo(5, 24), b = make_liver_albedo(5, 24), c = make_liver_albedo(6, 24);
  EXPECT_EQ(a.pixels, b.pixels);
  EXPECT_NE(a.pixels, c.pixels);
  glm::vec3 mean(0.0f);
  for (int y = 0; y < a.height; ++y)
    for (int x = 0; x < a.width; ++x) mean += a.rgb(x, y);
  mean /= float(a.width * a.height);
  EXPECT_GT(mean.r, 2.0f * mean.g);
  EXPECT_GT(mean.r, 2.0f * mean.b);
  EXPECT_LT(mean.r, 0.5f);
}

// ---- the sequence --------------------------------------------------------------------------------

#include <opencv2/calib3d.hpp>

namespace {

SequenceOptions small_sequence(const std::string& motion, int frames = 3) {
  SequenceOptions o;
  o.motion = motion;
  o.frames = frames;
  o.width = 160;
  o.height = 120;
  o.panorama_width = 64;
  return o;
}

cv::Matx33d matx(const std::array<double, 9>& a) { return cv::Matx33d(a.data()); }

cv::Mat camera_matrix(const Intrinsics& k) { return (cv::Mat_<double>(3, 3) << k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1); }
cv::Mat dist_coeffs(const Intrinsics& k) { return cv::Mat(std::vector<double>(k.distortion.begin(), k.distortion.end()), true); }

cv::Point2d undistort(const Intrinsics& k, const cv::Point2d& p) {
  std::vector<cv::Point2d> in{p}, out;
  cv::Mat K = camera_matrix(k);
  cv::undistortPoints(in, out, K, dist_coeffs(k), cv::noArray(), K,
                      cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 200, 1e-14));
  return out[0];
}

}  // namespace

TEST(SynthSequence, DeterministicForSeedAndThreads) {
  SequenceOptions o = small_sequence("pan", 2);
  o.threads = 1;
  Sequence a = make_sequence(o);
  o.threads = 3;
  Sequence b = make_sequence(o);
  o.seed = 2;
  Sequence c = make_sequence(o);
  ASSERT_EQ(a.frames.size(), 2u);
  EXPECT_EQ(a.frames[1].pixels, b.frames[1].pixels);
  EXPECT_EQ(a.panorama.pixels, b.panorama.pixels);
  EXPECT_NE(a.frames[1].pixels, c.frames[1].pixels);
  EXPECT_NE(a.panorama.pixels, c.panorama.pixels);
  // The field stop: black corners, lit centre.
  EXPECT_EQ(a.frames[0].rgb(0, 0), glm::vec3(0.0f));
  EXPECT_GT(a.frames[0].rgb(80, 60).r, 0.02f);
}

TEST(SynthSequence, PosesRoundTrip) {
  Sequence s = make_sequence(small_sequence("shake", 3));
  fs::path dir = fs::temp_directory_path() / "envmap_synth_poses_test";
  fs::create_directories(dir);
  write_poses(dir / "poses.json", s.truth, s.options);
  SequenceTruth t = read_poses(dir / "poses.json");
  ASSERT_EQ(t.frames.size(), 3u);
  for (size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(t.frames[i].file, s.truth.frames[i].file);
    EXPECT_EQ(t.frames[i].R, s.truth.frames[i].R);
    EXPECT_EQ(t.frames[i].t, s.truth.frames[i].t);
    EXPECT_EQ(t.frames[i].homography_to_ref, s.truth.frames[i].homography_to_ref);
  }
  EXPECT_EQ(t.camera.fx, s.truth.camera.fx);
  EXPECT_EQ(t.camera.distortion, s.truth.camera.distortion);
  EXPECT_EQ(t.panorama, dir / "panorama.exr");
  // A reflection is not a rotation.
  nlohmann::json j = read_json_file(dir / "poses.json");
  j["frames"][1]["R"] = {1, 0, 0, 0, 1, 0, 0, 0, -1};
  write_json_file(dir / "bad.json", j);
  EXPECT_THROW(read_poses(dir / "bad.json"), Error);
  fs::remove_all(dir);
}

// Cast a ray through a pixel of frame i (the renderer's own ray cast), project the surface point
// into frame 0 with OpenCV's camera model, and check that homography_to_ref maps the undistorted
// pixel of frame i onto the undistorted pixel of frame 0.
TEST(SynthSequence, HomographyToRefIsExact) {
  for (const char* motion : {"pan", "rotate", "shake", "slide", "forward"}) {
    SequenceOptions o = small_sequence(motion, 3);
    Sequence s = make_sequence(o);
    const Intrinsics& k = s.truth.camera;
    cv::Matx33d R0 = matx(s.truth.frames[0].R);
    cv::Vec3d t0(s.truth.frames[0].t.data());
    int checked = 0;
    double worst = 0;
    for (size_t i = 1; i < s.truth.frames.size(); ++i) {
      cv::Matx33d Ri = matx(s.truth.frames[i].R), H = matx(s.truth.frames[i].homography_to_ref);
      cv::Vec3d ti(s.truth.frames[i].t.data()), C = -(Ri.t() * ti);
      for (int y = 10; y < o.height; y += 15)
        for (int x = 10; x < o.width; x += 15) {
          cv::Vec3d hit;
          if (!cavity_hit(o, C, Ri.t() * pixel_to_ray(k, x, y), hit)) continue;
          cv::Vec3d pc = R0 * hit + t0;
          if (pc[2] <= 0) continue;
          std::vector<cv::Point3d> obj{cv::Point3d(hit[0], hit[1], hit[2])};
          std::vector<cv::Point2d> img;
          cv::Mat rvec;
          cv::Rodrigues(cv::Mat(R0), rvec);
          cv::projectPoints(obj, rvec, cv::Mat(t0), camera_matrix(k), dist_coeffs(k), img);
          if (img[0].x < 0 || img[0].y < 0 || img[0].x > o.width - 1 || img[0].y > o.height - 1) continue;
          cv::Point2d ui = undistort(k, {double(x), double(y)}), u0 = undistort(k, img[0]);
          cv::Vec3d m = H * cv::Vec3d(ui.x, ui.y, 1.0);
          double err = std::hypot(m[0] / m[2] - u0.x, m[1] / m[2] - u0.y);
          worst = std::max(worst, err);
          ++checked;
        }
    }
    EXPECT_GT(checked, 10) << motion;
    EXPECT_LT(worst, 0.01) << motion;
    std::cout << motion << ": " << checked << " points, worst " << worst << " px\n";
  }
}

TEST(SynthSequence, TranslationBeyondTheFlatWallIsRefused) {
  SequenceOptions o = small_sequence("slide", 40);
  o.overlap = 0.1;
  EXPECT_THROW(make_sequence(o), Error);
}

// Seen from the cavity centre, a frame and the panorama show the same radiance (the frame divided
// by the scope's cos^2 beam). Compared as means over patches of the view, since the panorama's
// texels are box-filtered and the frame's pixels point-sampled.
TEST(SynthSequence, PanoramaMatchesFrameFromTheCentre) {
  SequenceOptions o = small_sequence("rotate", 1);
  o.noise = 0;
  o.highlights = 0;
  o.panorama_width = 512;
  Sequence s = make_sequence(o);
  const Intrinsics& k = s.truth.camera;
  cv::Matx33d R = matx(s.truth.frames[0].R);
  double worst = 0;
  for (int py : {40, 60, 80})
    for (int px : {55, 80, 105}) {
      glm::vec3 frame(0.0f), pano(0.0f);
      for (int y = py - 8; y <= py + 8; ++y)
        for (int x = px - 8; x <= px + 8; ++x) {
          cv::Vec3d rc = pixel_to_ray(k, x, y), d = R.t() * rc;
          glm::vec2 uv = equirect_uv(glm::vec3(float(d[0]), float(d[1]), float(d[2])));
          pano += s.panorama.bilinear_rgb(uv.x * s.panorama.width, uv.y * s.panorama.height);
          frame += s.frames[0].rgb(x, y) / float(rc[2] * rc[2]);
        }
      for (int c = 0; c < 3; ++c) worst = std::max(worst, double(std::abs(frame[c] - pano[c]) / pano[c]));
    }
  EXPECT_LT(worst, 0.05);
  std::cout << "worst patch difference " << worst << "\n";
}

// ---- chessboards ---------------------------------------------------------------------------------

#include <opencv2/imgproc.hpp>

TEST(SynthChessboard, DeterministicAndSeedDependent) {
  ChessboardOptions o;
  o.views = 2;
  o.width = 320;
  o.height = 240;
  o.supersample = 2;
  o.threads = 1;
  ChessboardSet a = make_chessboards(o);
  o.threads = 3;
  ChessboardSet b = make_chessboards(o);
  o.seed = 9;
  ChessboardSet c = make_chessboards(o);
  EXPECT_EQ(a.photos[1].pixels, b.photos[1].pixels);
  EXPECT_NE(a.photos[1].pixels, c.photos[1].pixels);
}

// The true camera projects the board corners where OpenCV's detector finds them.
TEST(SynthChessboard, CornersWhereTheTrueCameraProjectsThem) {
  ChessboardOptions o;
  o.views = 6;
  ChessboardSet s = make_chessboards(o);
  const cv::Size pattern(o.cols, o.rows);
  std::vector<cv::Point3f> obj = board_corners(o);
  int good = 0;
  for (size_t v = 0; v < s.photos.size(); ++v) {
    const Image& im = s.photos[v];
    cv::Mat grey(im.height, im.width, CV_8U);
    for (int y = 0; y < im.height; ++y)
      for (int x = 0; x < im.width; ++x) grey.at<uint8_t>(y, x) = uint8_t(std::lround(255.0f * linear_to_srgb(im.at(x, y, 1))));
    std::vector<cv::Point2f> found;
    if (!cv::findChessboardCorners(grey, pattern, found, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE)) continue;
    cv::cornerSubPix(grey, found, cv::Size(5, 5), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 50, 1e-3));
    std::vector<cv::Point2f> truth;
    cv::projectPoints(obj, s.rvecs[v], s.tvecs[v], camera_matrix(s.camera), dist_coeffs(s.camera), truth);
    // The detector may start from either end of the (symmetric) board.
    double fwd = 0, rev = 0;
    for (size_t i = 0; i < truth.size(); ++i) {
      fwd = std::max(fwd, double(cv::norm(found[i] - truth[i])));
      rev = std::max(rev, double(cv::norm(found[truth.size() - 1 - i] - truth[i])));
    }
    double worst = std::min(fwd, rev);
    std::cout << "view " << v << ": worst corner " << worst << " px\n";
    good += worst < 0.3;
  }
  EXPECT_GE(good, 5);
}
