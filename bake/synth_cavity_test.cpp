// Tests of `bake synth --cavity`: determinism, the truth's geometry (poses, depth, directions), that
// the parallax is real, the instruments' mask and the truth cube, moving highlights, bad options.
#include <iostream>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include "bake_test_util.h"
#include "cubemap.h"
#include "json_reader.h"
#include "synth.h"
#include "synth_cavity.h"

namespace fs = std::filesystem;
using namespace envmap;

namespace {

CavityOptions small(int frames = 3, int instruments = 0) {
  CavityOptions o;
  o.frames = frames;
  o.instruments = instruments;
  o.noise = 0;
  o.width = 160;
  o.height = 120;
  o.cube_size = 16;
  o.grid = 24;
  o.atlas_tile = 8;
  o.threads = 2;
  return o;
}

const CavitySequence& shared_sequence() {
  static const CavitySequence s = make_cavity_sequence(small(3, 0));
  return s;
}

cv::Matx33d rotation(const FramePose& f) { return cv::Matx33d(f.R.data()); }
cv::Vec3d translation(const FramePose& f) { return cv::Vec3d(f.t.data()); }

// Pixel of frame f that sees world point X, by OpenCV's own camera model (not the generator's).
bool project(const Intrinsics& k, const FramePose& f, const cv::Vec3d& X, cv::Point2d& px, double& z) {
  cv::Vec3d pc = rotation(f) * X + translation(f);
  z = pc[2];
  if (z <= 0) return false;
  cv::Mat K = (cv::Mat_<double>(3, 3) << k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1);
  std::vector<cv::Point2d> out;
  cv::projectPoints(std::vector<cv::Point3d>{cv::Point3d(pc[0], pc[1], pc[2])}, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K,
                    std::vector<double>(k.distortion.begin(), k.distortion.end()), out);
  px = out[0];
  return px.x >= 0 && px.y >= 0 && px.x <= k.width - 1 && px.y <= k.height - 1;
}

cv::Vec3d back_project(const Intrinsics& k, const FramePose& f, int x, int y, double depth) {
  cv::Vec3d r = pixel_to_ray(k, x, y);
  return rotation(f).t() * (r * (depth / r[2]) - translation(f));
}

}  // namespace

TEST(SynthCavity, DeterministicForSeedAndThreads) {
  CavityOptions o = small(2, 1);
  o.noise = 0.01;
  o.threads = 1;
  CavitySequence a = make_cavity_sequence(o);
  o.threads = 3;
  CavitySequence b = make_cavity_sequence(o);
  o.seed = 2;
  CavitySequence c = make_cavity_sequence(o);
  for (size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(a.frames[i].rgb.pixels, b.frames[i].rgb.pixels);
    EXPECT_EQ(a.frames[i].depth.pixels, b.frames[i].depth.pixels);
    EXPECT_EQ(a.frames[i].direction.pixels, b.frames[i].direction.pixels);
    EXPECT_EQ(a.frames[i].instruments.pixels, b.frames[i].instruments.pixels);
    EXPECT_EQ(a.frames[i].highlights.pixels, b.frames[i].highlights.pixels);
    EXPECT_NE(a.frames[i].rgb.pixels, c.frames[i].rgb.pixels);
  }
  for (int f = 0; f < 6; ++f) EXPECT_EQ(a.env_lit.faces[f].pixels, b.env_lit.faces[f].pixels);
  EXPECT_EQ(a.atlas.pixels, b.atlas.pixels);
  EXPECT_EQ(a.frames[0].rgb.rgb(0, 0), glm::vec3(0.0f));  // the field stop
  EXPECT_GT(a.frames[0].rgb.rgb(80, 60).r, 0.02f);
}

// Frame i's depth, back-projected with its pose and projected into frame j with j's pose, lands
// where j's depth sees the same point (except where something occludes it in j); and frame i's
// direction map points from the trocar to the back-projected point.
TEST(SynthCavity, PosesDepthAndDirectionsAgree) {
  const CavitySequence& s = shared_sequence();
  const Intrinsics& k = s.truth.camera;
  nlohmann::json tj = s.info.at("trocar");
  const cv::Vec3d trocar(tj[0].get<double>(), tj[1].get<double>(), tj[2].get<double>());
  for (auto [i, j] : {std::pair{0, 1}, std::pair{0, 2}, std::pair{2, 1}}) {
    const FramePose &fi = s.truth.frames[size_t(i)], &fj = s.truth.frames[size_t(j)];
    int inside = 0, agree = 0;
    double worst_dir = 0;
    for (int y = 2; y < k.height; y += 4)
      for (int x = 2; x < k.width; x += 4) {
        double d = s.frames[size_t(i)].depth.at(x, y);
        if (d <= 0) continue;
        cv::Vec3d X = back_project(k, fi, x, y, d);
        glm::vec3 dir = s.frames[size_t(i)].direction.rgb(x, y);
        cv::Vec3d want = cv::normalize(X - trocar);
        cv::Vec3d got(dir.x, dir.y, dir.z);  // the angle by atan2: acos is too coarse near 1 for floats
        worst_dir = std::max(worst_dir, std::atan2(cv::norm(want.cross(got)), want.dot(got)));
        cv::Point2d p;
        double z;
        if (!project(k, fj, X, p, z) || s.frames[size_t(j)].depth.at(int(std::lround(p.x)), int(std::lround(p.y))) <= 0) continue;
        ++inside;
        // Nearest of the four pixels around p, as the depth is sampled at pixel centres.
        double best = 1e9;
        for (int dy = 0; dy <= 1; ++dy)
          for (int dx = 0; dx <= 1; ++dx) {
            int xx = std::min(k.width - 1, int(p.x) + dx), yy = std::min(k.height - 1, int(p.y) + dy);
            best = std::min(best, std::abs(s.frames[size_t(j)].depth.at(xx, yy) - z) / z);
          }
        agree += best < 0.005;
      }
    double frac = double(agree) / std::max(1, inside);
    std::cout << "frames " << i << " -> " << j << ": " << inside << " points in view, " << 100 * frac
              << "% at j's depth (0.5%), worst direction error " << worst_dir << " rad\n";
    EXPECT_GT(inside, 200);
    EXPECT_GT(frac, 0.85);
    EXPECT_LT(worst_dir, 1e-4);
  }
}

// No rotation about the camera centre explains consecutive frames: the best rotation-only
// homography leaves several px on the depth-derived correspondences (at 160 px wide; 4x that at
// 640). The fit is the best: no worse than the true relative rotation.
TEST(SynthCavity, ParallaxIsReal) {
  const CavitySequence& s = shared_sequence();
  const Intrinsics& k = s.truth.camera;
  cv::Matx33d K(k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1);
  for (int i = 0; i + 1 < 3; ++i) {
    Correspondences c = cavity_correspondences(s, i, i + 1, 2);
    PairStats st = cavity_parallax(c, k);
    // The true rotation's homography on the same points.
    cv::Matx33d H = K * rotation(s.truth.frames[size_t(i) + 1]) * rotation(s.truth.frames[size_t(i)]).t() * K.inv();
    std::vector<double> err;
    for (size_t n = 0; n < c.from.size(); ++n) {
      cv::Vec3d m = H * cv::Vec3d(c.from[n].x, c.from[n].y, 1);
      err.push_back(std::hypot(m[0] / m[2] - c.to[n].x, m[1] / m[2] - c.to[n].y));
    }
    std::nth_element(err.begin(), err.begin() + long(err.size() / 2), err.end());
    std::cout << "frames " << i << " -> " << i + 1 << ": " << st.points << " points, overlap " << st.overlap
              << "; rotation-only misfit median " << st.rotation_median << " px, p95 " << st.rotation_p95
              << " (true rotation: median " << err[err.size() / 2] << "); homography median " << st.homography_median
              << ", p95 " << st.homography_p95 << "\n";
    EXPECT_GT(st.points, 500);
    EXPECT_GT(st.rotation_median, 1.0);
    EXPECT_GT(st.rotation_p95, 2.0);
    EXPECT_LE(st.rotation_median, err[err.size() / 2] + 1e-6);
    EXPECT_GT(st.homography_p95, 0.5);  // not even a general homography is exact
  }
}

// With instruments, the rendered pixels change exactly where the mask says (nothing else sees
// them: the light is at the camera, so they cast no visible shadow); the truth cube is the same.
TEST(SynthCavity, InstrumentMaskAndTruthCube) {
  CavitySequence with = make_cavity_sequence(small(3, 2)), without = make_cavity_sequence(small(3, 0));
  size_t masked = 0, field = 0, changed_outside = 0, masked_unchanged = 0;
  for (size_t i = 0; i < 3; ++i) {
    const CavityFrame &a = with.frames[i], &b = without.frames[i];
    for (int y = 0; y < a.rgb.height; ++y)
      for (int x = 0; x < a.rgb.width; ++x) {
        if (a.depth.at(x, y) <= 0) continue;
        ++field;
        bool in = a.instruments.at(x, y) > 0, changed = a.rgb.rgb(x, y) != b.rgb.rgb(x, y);
        EXPECT_EQ(b.instruments.at(x, y), 0.0f);
        masked += in;
        changed_outside += !in && changed;
        masked_unchanged += in && !changed;
      }
  }
  std::cout << "instrument pixels " << 100.0 * masked / field << "% of the field\n";
  EXPECT_GT(masked, field / 100);
  EXPECT_EQ(changed_outside, 0u);
  EXPECT_LT(masked_unchanged, masked / 100 + 1);
  for (int f = 0; f < 6; ++f) {
    EXPECT_EQ(with.env_lit.faces[f].pixels, without.env_lit.faces[f].pixels);
    EXPECT_EQ(with.env_unlit.faces[f].pixels, without.env_unlit.faces[f].pixels);
  }
}

// Highlights are a view effect: the tissue under frame 0's highlights is mostly not highlighted in
// frame 1 (a texture would keep them there).
TEST(SynthCavity, HighlightsMoveBetweenFrames) {
  const CavitySequence& s = shared_sequence();
  const Intrinsics& k = s.truth.camera;
  int lit0 = 0, landed = 0, still = 0;
  for (int y = 0; y < k.height; ++y)
    for (int x = 0; x < k.width; ++x) {
      if (s.frames[0].highlights.at(x, y) == 0) continue;
      ++lit0;
      cv::Point2d p;
      double z;
      cv::Vec3d X = back_project(k, s.truth.frames[0], x, y, s.frames[0].depth.at(x, y));
      if (!project(k, s.truth.frames[1], X, p, z)) continue;
      int xx = int(std::lround(p.x)), yy = int(std::lround(p.y));
      if (std::abs(s.frames[1].depth.at(xx, yy) - z) > 0.005 * z) continue;  // occluded in frame 1
      ++landed;
      still += s.frames[1].highlights.at(xx, yy) > 0;
    }
  std::cout << lit0 << " highlight pixels in frame 0, " << landed << " seen in frame 1, " << still << " still highlighted\n";
  EXPECT_GT(lit0, 20);
  EXPECT_GT(landed, lit0 / 3);
  EXPECT_LT(still, landed / 2);
}

TEST(SynthCavity, WritesReadableOutputs) {
  CavityOptions o = small(2, 1);
  CavitySequence s = make_cavity_sequence(o);
  fs::path dir = bake_test::fresh_dir("cavity_write");
  write_cavity_sequence(dir.string(), s);
  SequenceTruth t = read_poses(dir / "poses.json");
  ASSERT_EQ(t.frames.size(), 2u);
  EXPECT_EQ(t.frames[1].R, s.truth.frames[1].R);
  EXPECT_TRUE(fs::exists(t.panorama));
  CubeMap lit = load_cubemap(dir / "truth_lit"), unlit = load_cubemap(dir / "truth_unlit");
  EXPECT_EQ(lit.size, o.cube_size);
  EXPECT_EQ(unlit.size, o.cube_size);
  Image depth = read_image(dir / "depth_001.exr");
  EXPECT_EQ(depth.channels, 1);
  EXPECT_EQ(depth.pixels, s.frames[1].depth.pixels);
  Image mask = read_image(dir / "instruments_001.png");
  EXPECT_EQ(mask.width, o.width);
  Mesh m = load_obj(dir / "cavity.obj");
  EXPECT_EQ(m.triangle_count(), s.cavity.triangle_count());
  EXPECT_EQ(m.uvs.size(), m.positions.size());
  nlohmann::json j = read_json_file(dir / "poses.json");
  EXPECT_EQ(j.at("consecutive").size(), 1u);
  EXPECT_EQ(j.at("environment").at("lit").at("folder"), "truth_lit");
  fs::remove_all(dir);
}

TEST(SynthCavity, BadOptionsAreOneLineErrors) {
  fs::path scratch = bake_test::fresh_dir("cavity_bad");
  for (const char* args : {"--frames 0", "--frames 41", "--smoke 2", "--instruments 9", "--noise -1", "--liver",
                           "--motion pan", "--width 10"}) {
    fs::path out = scratch / "out";
    auto r = bake_test::run_bake(std::string("synth --cavity ") + args + " --out '" + out.string() + "'", scratch);
    EXPECT_NE(r.code, 0) << args;
    EXPECT_EQ(bake_test::line_count(r.err), 1) << args << ": " << r.err;
    EXPECT_FALSE(fs::exists(out)) << args;
  }
  fs::remove_all(scratch);
}
