#include <gtest/gtest.h>

#include <cmath>
#include <iostream>

#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include "complete.h"
#include "error.h"

namespace envmap {
namespace {

// Value noise: a hashed lattice, smoothly interpolated.
float lattice(int x, int y, int salt) {
  unsigned h = unsigned(x) * 374761393u + unsigned(y) * 668265263u + unsigned(salt) * 2246822519u;
  h = (h ^ (h >> 13)) * 1274126177u;
  return float((h ^ (h >> 16)) & 0xffff) / 65535.0f;
}
float noise(float x, float y, int salt) {
  const int x0 = int(std::floor(x)), y0 = int(std::floor(y));
  float fx = x - x0, fy = y - y0;
  fx = fx * fx * (3 - 2 * fx), fy = fy * fy * (3 - 2 * fy);
  const float a = lattice(x0, y0, salt) * (1 - fx) + lattice(x0 + 1, y0, salt) * fx;
  const float b = lattice(x0, y0 + 1, salt) * (1 - fx) + lattice(x0 + 1, y0 + 1, salt) * fx;
  return a * (1 - fy) + b * fy;
}

// A tissue-like mosaic: red with darker blotches (about 12 px) and fine grain (about 4 px), inside
// an elliptical field the frames covered; outside it a flat grey, as an inpainting would leave.
struct Scene {
  Image mosaic;
  cv::Mat1b valid;
  MosaicCamera cam{{60, 0, 80, 0, 60, 60, 0, 0, 1}, cv::Matx33d::eye(), ""};
  static constexpr int kFace = 128;
  CubeMap mirror;  // today's fill: sphere_cubemap
  CubeMask seen;
};

const Scene& scene() {
  static const Scene s = [] {
    Scene s;
    const int w = 160, h = 120;
    s.mosaic = Image(w, h, 3);
    s.valid = cv::Mat1b(h, w, uchar(0));
    cv::ellipse(s.valid, cv::Point(w / 2, h / 2), cv::Size(70, 52), 0, 0, 360, 255, -1);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        if (!s.valid(y, x)) {
          s.mosaic.set_rgb(x, y, {0.3f, 0.3f, 0.3f});
          continue;
        }
        const float blotch = noise(x / 12.0f, y / 12.0f, 1), grain = noise(x / 4.0f, y / 4.0f, 2);
        const float v = 0.25f + 0.5f * blotch + 0.25f * grain;
        s.mosaic.set_rgb(x, y, {0.8f * v, 0.25f * v * v, 0.2f * v});
      }
    s.mirror = sphere_cubemap(s.mosaic, s.cam, Scene::kFace);
    s.seen = sphere_seen(s.valid, s.cam, Scene::kFace);
    return s;
  }();
  return s;
}

const CubeMap& completed() {
  static const CubeMap c = complete_cubemap(scene().mirror, scene().seen);
  return c;
}

TEST(Complete, SphereSeenIsTheMosaicsCoveredPixelsOnly) {
  const Scene& s = scene();
  const int n = Scene::kFace;
  auto seen_at = [&](const glm::vec3& d) {
    int f;
    float u, v;
    cube_face_uv(d, f, u, v);
    return s.seen[f](std::clamp(int((v + 1) * 0.5f * n), 0, n - 1), std::clamp(int((u + 1) * 0.5f * n), 0, n - 1)) != 0;
  };
  EXPECT_TRUE(seen_at({0, 0, -1}));       // the mosaic's centre
  EXPECT_FALSE(seen_at({0, 0, 1}));       // behind the camera
  EXPECT_FALSE(seen_at({1, 0, -0.05f}));  // 87 degrees off the axis: beyond the mosaic
  // Inside the mosaic's rectangle but outside the covered ellipse: mosaic corner (150, 110).
  const glm::vec3 corner(float((150 - 80) / 60.0), float(-(110 - 60) / 60.0), -1);
  EXPECT_TRUE(s.valid(110, 150) == 0);
  EXPECT_FALSE(seen_at(corner));
  const double share = seen_fraction(s.seen);
  EXPECT_GT(share, 0.05);
  EXPECT_LT(share, 0.25);
}

TEST(Complete, SeenTexelsAreUnchangedAndTheRestIsNew) {
  const Scene& s = scene();
  const CubeMap& c = completed();
  int changed = 0, unseen = 0;
  for (int f = 0; f < 6; ++f)
    for (int y = 0; y < Scene::kFace; ++y)
      for (int x = 0; x < Scene::kFace; ++x) {
        const glm::vec3 a = s.mirror.texel(f, x, y), b = c.texel(f, x, y);
        ASSERT_TRUE(std::isfinite(b.r) && std::isfinite(b.g) && std::isfinite(b.b));
        if (s.seen[f](y, x)) {
          ASSERT_EQ(a, b) << "seen texel " << f << " " << x << " " << y << " changed";
        } else {
          ++unseen;
          changed += a != b;
        }
      }
  EXPECT_GT(changed, unseen * 9 / 10);
}

// Measured (128 px faces): the worst of the 12 edges 1.58 (mean 1.03) completed, 1.26-1.64 over
// seeds 1-5 with 4 or 8 rounds a level; 0.96 for the mirror fill; 9.1-13.6 (mean 6.3) when each
// face is synthesized alone. An edge is more often a join between two copies than a line inside a
// face is, hence above 1.
TEST(Complete, NoSeamsAtFaceEdges) {
  const SeamReport r = seam_report(completed());
  EXPECT_LE(r.worst, 2.0) << "mean " << r.mean;
  // The same synthesis with each face alone: the measure sees its seams.
  CompleteOptions alone;
  alone.across_edges = false;
  const SeamReport bad = seam_report(complete_cubemap(scene().mirror, scene().seen, alone));
  std::cout << "seam ratio, worst edge (mean): completed " << r.worst << " (" << r.mean << "), faces alone " << bad.worst
            << " (" << bad.mean << "), mirror fill " << seam_report(scene().mirror).worst << "\n";
  EXPECT_GT(bad.worst, 2.0) << "mean " << bad.mean;
}

// Today's mirror fill fades to one colour: measured, 63 % of the sphere flat, the largest flat
// region 55 %; completed 0.9 % and 0.06 % (0.9-1.5 % and 0.04-0.10 % over seeds 1-5).
TEST(Complete, NoFlatRegionLargerThanFivePercentOfTheSphere) {
  const FlatReport mirror = flat_report(scene().mirror, scene().seen);
  const FlatReport done = flat_report(completed(), scene().seen);
  std::cout << "flat share of the sphere (largest region): mirror fill " << mirror.fraction << " (" << mirror.largest
            << "), completed " << done.fraction << " (" << done.largest << ")\n";
  EXPECT_GT(mirror.largest, 0.05) << "the mirror fill passes: the measure cannot tell a flat fill";
  EXPECT_LE(done.largest, 0.05) << "all flat " << done.fraction;
  EXPECT_LE(done.fraction, 0.05);
}

TEST(Complete, DeterministicWhateverTheThreadCount) {
  const int threads = cv::getNumThreads();
  // Two threads first: with TBB a limit of one worker, once set, caps later requests.
  cv::setNumThreads(2);
  const CubeMap two = complete_cubemap(scene().mirror, scene().seen);
  cv::setNumThreads(1);
  const CubeMap one = complete_cubemap(scene().mirror, scene().seen);
  cv::setNumThreads(threads);
  for (int f = 0; f < 6; ++f) {
    EXPECT_EQ(one.faces[f].pixels, two.faces[f].pixels) << kFaceNames[f];
    EXPECT_EQ(one.faces[f].pixels, completed().faces[f].pixels) << kFaceNames[f];
  }
}

TEST(Complete, NothingSeenIsAnError) {
  CubeMask none;
  for (auto& m : none) m = cv::Mat1b(Scene::kFace, Scene::kFace, uchar(0));
  EXPECT_THROW(complete_cubemap(scene().mirror, none), Error);
  CubeMask wrong = scene().seen;
  wrong[3] = cv::Mat1b(8, 8, uchar(255));
  EXPECT_THROW(complete_cubemap(scene().mirror, wrong), Error);
}

}  // namespace
}  // namespace envmap
