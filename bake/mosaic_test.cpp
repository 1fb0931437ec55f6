// The mosaic methods against `bake synth` ground truth, on the real lapchole frames, and the
// command line's bad-input behaviour.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/core/utility.hpp>

#include "cubemap.h"
#include "error.h"
#include "image.h"
#include "json_reader.h"
#include "mosaic.h"
#include "mosaic_seams.h"
#include "bench.h"
#include "synth.h"

namespace fs = std::filesystem;

namespace envmap {
namespace {

// The truth (frame -> frame 0) re-expressed against the result's own reference frame, which the
// global method picks in the middle of the layout.
std::vector<cv::Matx33d> rebased(const std::vector<cv::Matx33d>& truth_to0, int reference) {
  std::vector<cv::Matx33d> t = truth_to0;
  const cv::Matx33d to_ref = truth_to0[reference].inv();
  for (auto& h : t) h = to_ref * h;
  return t;
}

std::vector<cv::Matx33d> truth_homographies(const SequenceTruth& t) {
  std::vector<cv::Matx33d> h;
  for (const auto& f : t.frames) h.push_back(cv::Matx33d(f.homography_to_ref.data()));
  return h;
}

struct MosaicRun {
  MosaicResult result;
  double error = -1;
};

MosaicRun run_on(const std::vector<Image>& frames, const Intrinsics& camera, const std::vector<cv::Matx33d>& truth_to0,
                 MosaicMethod method, MotionModel model, bool with_camera) {
  MosaicInput in = input_from_images(frames, with_camera ? &camera : nullptr);
  if (with_camera) undistort_input(in);
  MosaicOptions o;
  o.method = method;
  o.model = model;
  MosaicRun r;
  r.result = build_mosaic(in, o);
  if (r.result.ok) {
    // Truth maps to frame 0; the estimate to its reference frame.
    std::vector<cv::Matx33d> truth = truth_to0;
    const cv::Matx33d to0 = truth[r.result.reference];
    for (auto& h : truth) h = to0.inv() * h;
    r.error = corner_error(r.result.to_ref, truth, in.frames[0].image.size(), r.result.dropped);
  }
  return r;
}

MosaicRun run_on(const Sequence& s, MosaicMethod method, MotionModel model, bool with_camera) {
  return run_on(s.frames, s.truth.camera, truth_homographies(s.truth), method, model, with_camera);
}

const PanSequence& planar8() {
  static const PanSequence s = make_pan_sequence(8, 640, 480);
  return s;
}

// Smaller frames where only the comparison matters (model choice, determinism): fast.
const PanSequence& planar8_small() {
  static const PanSequence s = make_pan_sequence(8, 320, 240);
  return s;
}

MosaicRun run_on(const PanSequence& s, MosaicMethod method, MotionModel model, bool with_camera) {
  return run_on(s.frames, s.camera, s.to_ref, method, model, with_camera);
}

const Sequence& pan8() {
  static const Sequence s = [] {
    SequenceOptions o;
    o.frames = 8;
    o.motion = "pan";
    return make_sequence(o);
  }();
  return s;
}

TEST(MosaicPlanarPan, GlobalRegistersEightFramesWithinHalfAPixel) {
  const PanSequence s = make_pan_sequence(8, 640, 480);
  MosaicInput in = input_from_images(s.frames, &s.camera);
  const cv::Size size(640, 480);
  for (MosaicMethod m : {MosaicMethod::kGlobal, MosaicMethod::kSeed}) {
    MosaicOptions o;
    o.method = m;
    const MosaicResult r = build_mosaic(in, o);
    std::vector<double> per;
    for (size_t i = 0; i < s.to_ref.size(); ++i) {
      std::vector<std::string> only(s.to_ref.size(), "x");
      only[i] = r.dropped.empty() ? "" : r.dropped[i];
      per.push_back(corner_error(r.to_ref, rebased(s.to_ref, r.reference), size, only));
    }
    const double e = r.ok ? corner_error(r.to_ref, rebased(s.to_ref, r.reference), size, r.dropped) : -1;
    std::cout << "[ figures ] planar pan, " << (m == MosaicMethod::kGlobal ? "global" : "seed") << " (" << r.model
              << "): " << (r.ok ? "ok" : r.failure) << ", corner error " << e << " px; per frame:";
    for (double v : per) std::cout << " " << v;
    std::cout << "\n";
    if (m == MosaicMethod::kGlobal) {
      ASSERT_TRUE(r.ok) << r.failure;
      EXPECT_EQ(r.used_count(), 8);
      EXPECT_LE(e, 0.5);
    } else if (r.ok) {
      EXPECT_LE(e, 5.0) << "seed: a wrong success";
    }
  }
}

TEST(MosaicPlanarPan, RefinementMakesOrbSubPixelWhereAHomographyHolds) {
  // ORB's keypoints sit on whole pixels of its pyramid levels; Lucas-Kanade on the frames warped
  // by each pair's homography moves them onto the patch they match.
  const PanSequence& s = planar8();
  MosaicInput in = input_from_images(s.frames, &s.camera);
  const cv::Size size = in.frames[0].image.size();
  double e[2] = {-1, -1};
  int used[2] = {0, 0};
  for (int refine = 0; refine < 2; ++refine) {
    MosaicOptions o;
    o.method = MosaicMethod::kGlobal;
    o.features.type = FeatureType::kOrb;
    o.refine_matches = refine == 1;
    o.work_megapixels = 0.15;  // a work size below the frames' (448x320), unequal per axis
    const MosaicResult r = build_mosaic(in, o);
    ASSERT_TRUE(r.ok) << r.failure;
    // Unrefined, ORB's residual sits at the bound here and some frames are dropped by name.
    if (refine == 1) {
      EXPECT_EQ(r.used_count(), 8);
    }
    used[refine] = r.used_count();
    e[refine] = corner_error(r.to_ref, rebased(s.to_ref, r.reference), size, r.dropped);
  }
  std::cout << "[ figures ] planar pan, global orb at 0.15 MP: corner error " << e[0] << " px (" << used[0]
            << " frames), with the refinement " << e[1] << " px (" << used[1] << " frames)\n";
  EXPECT_LE(e[1], 0.5);
  EXPECT_LT(e[1], e[0]);
}

TEST(MosaicPlanarPan, LongPanIsNotBentByTheAdjustment) {
  // 25 frames: residuals measured in the reference frame let the adjustment shrink the far frames
  // (34 px mean corner error here, 40 px at the end of a 1280x720 pan, with a 0.13 px residual and
  // status ok). In the frames' own pixels the chain stays straight.
  const PanSequence s = make_pan_sequence(25, 480, 270);
  const MosaicRun r = run_on(s, MosaicMethod::kGlobal, MotionModel::kAuto, true);
  std::cout << "[ figures ] 25-frame planar pan, global (" << r.result.model << "): "
            << (r.result.ok ? "ok" : r.result.failure) << ", mean corner error " << r.error << " px, "
            << r.result.used_count() << " of 25 frames, residual " << r.result.residual_px << " px\n";
  ASSERT_TRUE(r.result.ok) << r.result.failure;
  EXPECT_EQ(r.result.used_count(), 25);
  EXPECT_LE(r.error, 5.0) << "a wrong success (the study's criterion)";
}

TEST(MosaicSynthetic, OnTheBakeSynthPanASuccessIsAccurate) {
  // bake synth's own pan (its cavity wall, distortion, highlights, rim): where the global method
  // succeeds it must meet the registration bound; where it cannot, the failure is named.
  const MosaicRun g = run_on(pan8(), MosaicMethod::kGlobal, MotionModel::kAuto, true);
  std::cout << "[ figures ] bake synth pan, global (" << g.result.model << "): " << (g.result.ok ? "ok" : g.result.failure)
            << ", mean corner error " << g.error << " px, residual " << g.result.residual_px << " px\n";
  ::testing::Test::RecordProperty("synth_global_corner_error_px", std::to_string(g.error));
  if (g.result.ok) {
    EXPECT_LE(g.error, 0.5);
  } else {
    EXPECT_FALSE(g.result.failure.empty());
  }
}

TEST(MosaicSynthetic, SeedErrorIsMeasuredAndASuccessIsNeverWrong) {
  const MosaicRun s = run_on(pan8(), MosaicMethod::kSeed, MotionModel::kAuto, true);
  std::cout << "[ figures ] seed: " << (s.result.ok ? "ok" : s.result.failure) << ", mean corner error " << s.error
            << " px, " << s.result.used_count() << " of 8 frames\n";
  ::testing::Test::RecordProperty("seed_corner_error_px", std::to_string(s.error));
  // The study's criterion (issue 7): a success whose error exceeds 5 px is a wrong success.
  if (s.result.ok) {
    EXPECT_LE(s.error, 5.0);
  } else {
    EXPECT_FALSE(s.result.failure.empty());
  }
}

TEST(MosaicPlanarPan, ModelsCompared) {
  // The numbers behind the default: each model on the same pan, with and without the camera.
  for (auto [model, name] : {std::pair{MotionModel::kRotation, "rotation"}, {MotionModel::kHomography, "homography"},
                             {MotionModel::kAffine, "affine"}}) {
    const MosaicRun r = run_on(planar8_small(), MosaicMethod::kGlobal, model, true);
    std::cout << "[ figures ] global " << name << " with camera: " << (r.result.ok ? "ok" : r.result.failure)
              << ", corner error " << r.error << " px, residual " << r.result.residual_px << " px " << r.result.depth_note << "\n";
    if (r.result.ok) {
      EXPECT_LE(r.error, 5.0) << name << ": a wrong success";
    }
  }
  const MosaicRun h = run_on(planar8_small(), MosaicMethod::kGlobal, MotionModel::kAuto, false);
  std::cout << "[ figures ] global without camera (" << h.result.model << "): corner error " << h.error << " px\n";
  ASSERT_TRUE(h.result.ok) << h.result.failure;
  EXPECT_TRUE(h.result.focal_estimated);
  EXPECT_LE(h.error, 0.5);
}

TEST(MosaicPlanarPan, DeterministicWhateverTheThreadCount) {
  const int saved = cv::getNumThreads();
  cv::setNumThreads(1);
  const MosaicRun a = run_on(planar8_small(), MosaicMethod::kGlobal, MotionModel::kAuto, true);
  cv::setNumThreads(std::max(2, saved));
  const MosaicRun b = run_on(planar8_small(), MosaicMethod::kGlobal, MotionModel::kAuto, true);
  cv::setNumThreads(saved);
  ASSERT_TRUE(a.result.ok && b.result.ok);
  for (size_t i = 0; i < a.result.to_ref.size(); ++i)
    for (int k = 0; k < 9; ++k) EXPECT_EQ(a.result.to_ref[i].val[k], b.result.to_ref[i].val[k]);
  EXPECT_EQ(cv::norm(a.result.inpainted, b.result.inpainted, cv::NORM_INF), 0);
}

TEST(MosaicSynthetic, UnrelatedFramesFailWithANamedReason) {
  std::vector<Image> frames;
  for (int k = 0; k < 3; ++k) {
    cv::Mat3f noise(240, 320);
    cv::RNG rng(100 + k);
    rng.fill(noise, cv::RNG::UNIFORM, 0.0, 1.0);
    cv::GaussianBlur(noise, noise, cv::Size(0, 0), 2);
    Image img(320, 240, 3);
    for (int y = 0; y < 240; ++y)
      for (int x = 0; x < 320; ++x) img.set_rgb(x, y, {noise(y, x)[0], noise(y, x)[1], noise(y, x)[2]});
    frames.push_back(img);
  }
  for (MosaicMethod m : {MosaicMethod::kSeed, MosaicMethod::kGlobal}) {
    MosaicInput in = input_from_images(frames, nullptr);
    MosaicOptions o;
    o.method = m;
    const MosaicResult r = build_mosaic(in, o);
    EXPECT_FALSE(r.ok);
    EXPECT_EQ(r.failure.rfind("too_few_frames", 0), 0u) << r.failure;
    EXPECT_TRUE(r.inpainted.empty());
  }
}

TEST(Mosaic, ImplausibleTransformsAreNamed) {
  const MosaicOptions o;
  const cv::Size size(640, 480);
  EXPECT_EQ(implausible_transform(translation(100, -50), size, o), "");
  EXPECT_EQ(implausible_transform(cv::Matx33d(3, 0, 0, 0, 3, 0, 0, 0, 1), size, o).rfind("scale_blowup", 0), 0u);
  EXPECT_EQ(implausible_transform(cv::Matx33d(1, 1.2, 0, 0, 1, 0, 0, 0, 1), size, o).rfind("shear_blowup", 0), 0u);
  EXPECT_EQ(implausible_transform(cv::Matx33d(-1, 0, 640, 0, 1, 0, 0, 0, 1), size, o).rfind("folds_back", 0), 0u);
  EXPECT_EQ(implausible_transform(cv::Matx33d(1, 0, 0, 0, 1, 0, -0.002, 0, 1), size, o).rfind("folds_back", 0), 0u);
}

// ---- the command line ----

const fs::path kBake = fs::path(ENVMAP_BIN_DIR) / "bake";

struct Cli {
  int code = 0;
  std::string err;
};

Cli bake(const std::string& args, const fs::path& tmp) {
  const fs::path err = tmp / "stderr.txt";
  const std::string cmd = "'" + kBake.string() + "' " + args + " >/dev/null 2>'" + err.string() + "'";
  Cli c;
  c.code = std::system(cmd.c_str());
  std::ifstream in(err);
  std::stringstream ss;
  ss << in.rdbuf();
  c.err = ss.str();
  return c;
}

fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("envmap_mosaic_test_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

void write_png(const fs::path& p, int w, int h, int seed) {
  cv::Mat3b m(h, w);
  cv::RNG rng(seed);
  rng.fill(m, cv::RNG::UNIFORM, 0, 255);
  cv::imwrite(p.string(), m);
}

void expect_one_line_failure(const Cli& c, const std::string& names, const fs::path& out) {
  EXPECT_NE(c.code, 0);
  EXPECT_EQ(std::count(c.err.begin(), c.err.end(), '\n'), 1) << c.err;
  EXPECT_NE(c.err.find(names), std::string::npos) << c.err;
  EXPECT_TRUE(!fs::exists(out) || fs::is_empty(out)) << "partial output in " << out;
}

TEST(MosaicCli, BadInputsExitWithOneLineAndNoOutput) {
  const fs::path d = fresh_dir("bad");
  write_png(d / "a.png", 160, 120, 1);
  write_png(d / "b.png", 160, 120, 2);
  write_png(d / "big.png", 200, 120, 3);
  { std::ofstream(d / "text.png") << "not an image"; }
  {
    std::ifstream in(d / "a.png", std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), {});
    std::ofstream(d / "truncated.png", std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  }
  { std::ofstream(d / "clip.mp4") << "not a video"; }
  { std::ofstream(d / "cam.json") << R"({"image_size": [160, 120], "fy": 100, "cx": 80, "cy": 60})"; }
  fs::create_directories(d / "empty");
  const fs::path out = d / "out";
  const std::string o = " --out '" + out.string() + "' ";
  expect_one_line_failure(bake("mosaic" + o + "'" + (d / "a.png").string() + "' '" + (d / "text.png").string() + "'", d), "text.png", out);
  expect_one_line_failure(bake("mosaic" + o + "'" + (d / "a.png").string() + "' '" + (d / "truncated.png").string() + "'", d), "truncated.png", out);
  expect_one_line_failure(bake("mosaic" + o + "'" + (d / "clip.mp4").string() + "'", d), "clip.mp4", out);
  expect_one_line_failure(bake("mosaic" + o + "'" + (d / "a.png").string() + "'", d), "at least 2 frames", out);
  expect_one_line_failure(bake("mosaic" + o + "'" + (d / "a.png").string() + "' '" + (d / "big.png").string() + "'", d), "big.png", out);
  expect_one_line_failure(bake("mosaic --camera '" + (d / "cam.json").string() + "'" + o + "'" + (d / "a.png").string() + "' '" + (d / "b.png").string() + "'", d), "fx", out);
  expect_one_line_failure(bake("mosaic" + o + "'" + (d / "empty").string() + "'", d), "empty", out);
  expect_one_line_failure(bake("mosaic --features surf" + o + "'" + (d / "a.png").string() + "' '" + (d / "b.png").string() + "'", d), "SURF", out);
  expect_one_line_failure(bake("cubemap '" + (d / "text.png").string() + "'" + o, d), "text.png", out);
  fs::remove_all(d);
}

TEST(MosaicCli, SummaryAndStageImagesOfASyntheticRun) {
  const fs::path d = fresh_dir("cli");
  const std::string seq = (d / "seq").string();
  fs::create_directories(seq);
  for (int i = 0; i < 8; ++i) write_image(seq + "/frame_00" + std::to_string(i) + ".png", planar8().frames[i]);
  write_text_file(seq + "/camera.json", planar8().camera.to_json().dump(2));
  std::string frames;
  for (int i = 0; i < 8; i += 2) frames += " '" + seq + "/frame_00" + std::to_string(i) + ".png'";
  const Cli c = bake("mosaic --method global --camera '" + seq + "/camera.json' --out '" + (d / "m").string() + "'" + frames, d);
  ASSERT_EQ(c.code, 0) << c.err;
  for (const char* f : {"mosaic_raw.png", "mosaic_cropped.png", "mosaic_inpainted.png", "mosaic_coverage.png", "mosaic_seams.png", "summary.json"})
    EXPECT_TRUE(fs::exists(d / "m" / f)) << f;
  const nlohmann::json j = read_json_file(d / "m" / "summary.json");
  EXPECT_EQ(j["seams"]["frames"].size(), 4u);
  EXPECT_EQ(j["status"], "ok");
  EXPECT_EQ(j["frames_used"].size(), 4u);
  EXPECT_GE(j["pairs"].size(), 3u);
  EXPECT_GT(j["pairs"][0]["inliers"].get<int>(), 20);
  EXPECT_TRUE(j["times_s"].contains("features"));
  EXPECT_TRUE(j["reference"].contains("mosaic_to_reference"));
  // The sphere cube map reads what the mosaic wrote.
  const Cli cube = bake("cubemap '" + (d / "m" / "mosaic_inpainted.png").string() + "' --camera '" + seq + "/camera.json' --face 32 --fill mirror --out '" + (d / "cube").string() + "'", d);
  ASSERT_EQ(cube.code, 0) << cube.err;
  for (const char* f : {"px.exr", "nx.exr", "py.exr", "ny.exr", "pz.exr", "nz.exr", "equirect.exr", "cross.png"}) EXPECT_TRUE(fs::exists(d / "cube" / f)) << f;
  // And completes the unseen sphere from the covered pixels; a fill it does not know is refused.
  const Cli done = bake("cubemap '" + (d / "m" / "mosaic_inpainted.png").string() + "' --camera '" + seq +
                        "/camera.json' --face 32 --fill complete --out '" + (d / "done").string() + "'", d);
  ASSERT_EQ(done.code, 0) << done.err;
  // Behind the camera (pz) nothing was seen: the completed face is not the mirror fill's.
  EXPECT_NE(load_cubemap(d / "done").faces[kPZ].pixels, load_cubemap(d / "cube").faces[kPZ].pixels);
  // Completion is the default fill.
  const Cli plain = bake("cubemap '" + (d / "m" / "mosaic_inpainted.png").string() + "' --camera '" + seq +
                         "/camera.json' --face 32 --out '" + (d / "plain").string() + "'", d);
  ASSERT_EQ(plain.code, 0) << plain.err;
  EXPECT_EQ(load_cubemap(d / "plain").faces[kPZ].pixels, load_cubemap(d / "done").faces[kPZ].pixels);
  EXPECT_TRUE(fs::exists(d / "plain" / "orientation.json"));
  const Cli bad = bake("cubemap '" + (d / "m" / "mosaic_inpainted.png").string() + "' --fill flat --out '" + (d / "bad").string() + "'", d);
  EXPECT_NE(bad.code, 0);
  EXPECT_NE(bad.err.find("--fill"), std::string::npos) << bad.err;
  const Cli crop = bake("cubemap '" + (d / "m" / "mosaic_inpainted.png").string() + "' --mapping seed-crop --fill complete --out '" +
                        (d / "bad").string() + "'", d);
  EXPECT_NE(crop.code, 0);
  // A coverage file that is not the mosaic's size: refused, naming it.
  write_image(d / "m" / "mosaic_coverage.png", Image(8, 8, 1, 1.0f));
  const Cli wrong = bake("cubemap '" + (d / "m" / "mosaic_inpainted.png").string() + "' --camera '" + seq +
                         "/camera.json' --face 32 --fill complete --out '" + (d / "bad").string() + "'", d);
  EXPECT_NE(wrong.code, 0);
  EXPECT_NE(wrong.err.find("mosaic_coverage.png: is 8x8"), std::string::npos) << wrong.err;
  fs::remove_all(d);
}

// mosaic_seams.png's picture: each kept frame outlined in its own colour where its footprint is.
TEST(MosaicSeams, EachKeptFrameIsOutlinedAlongItsFootprint) {
  const PanSequence& s = planar8_small();
  MosaicInput in = input_from_images(s.frames, &s.camera);
  undistort_input(in);
  MosaicOptions o;
  o.method = MosaicMethod::kGlobal;
  const MosaicResult r = build_mosaic(in, o);
  ASSERT_TRUE(r.ok) << r.failure;
  const SeamsPicture p = seams_picture(in, r, 300);
  EXPECT_EQ(std::max(p.image.cols, p.image.rows), 300);
  EXPECT_NEAR(double(p.image.cols) / p.image.rows, double(r.raw.cols) / r.raw.rows, 0.02);
  ASSERT_EQ(int(p.frames.size()), r.used_count());
  const double scale = 300.0 / std::max(r.raw.cols, r.raw.rows);
  const cv::Size size = in.frames[0].image.size();
  for (const auto& f : p.frames) {
    const int i = f["index"].get<int>();
    const cv::Vec3b bgr(uchar(f["colour_rgb"][2].get<int>()), uchar(f["colour_rgb"][1].get<int>()), uchar(f["colour_rgb"][0].get<int>()));
    // Midpoints of the frame's left and right edges (3 px inside, where its eroded mask ends), in
    // the picture. (Along a pan the frames' top and bottom edges run together: a later outline
    // covers an earlier one there.)
    int found = 0;
    for (const cv::Point2d& e : {cv::Point2d(3, size.height / 2.0), cv::Point2d(size.width - 4, size.height / 2.0)}) {
      const cv::Vec3d c = r.canvas_from_ref * r.to_ref[i] * cv::Vec3d(e.x, e.y, 1);
      const cv::Point at(int(std::lround(c[0] / c[2] * scale)), int(std::lround(c[1] / c[2] * scale)));
      bool hit = false;
      for (int dy = -2; dy <= 2 && !hit; ++dy)
        for (int dx = -2; dx <= 2 && !hit; ++dx) {
          const cv::Point q = at + cv::Point(dx, dy);
          hit = q.inside(cv::Rect(0, 0, p.image.cols, p.image.rows)) && p.image(q) == bgr;
        }
      found += hit;
    }
    EXPECT_EQ(found, 2) << "frame " << i << ": its outline is not where its footprint is";
  }
}

// ---- real footage ----

const fs::path kShared = fs::path(ENVMAP_SHARED_DIR) / "data";

void expect_plausible(const MosaicResult& r, cv::Size frame, int frames, int min_used) {
  ASSERT_TRUE(r.ok) << r.failure;
  EXPECT_GE(r.used_count(), min_used);
  for (const auto& d : r.dropped) EXPECT_TRUE(d.empty() || d.find(':') != std::string::npos) << "unnamed drop: " << d;
  EXPECT_GE(r.inpainted.cols, frame.width * 9 / 10);
  EXPECT_GE(r.inpainted.rows, frame.height * 9 / 10);
  EXPECT_LE(double(r.inpainted.cols) * r.inpainted.rows, 2.0 * frames * frame.area());
  // No hole is left black: every pixel the frames did not cover was inpainted.
  cv::Mat1b black;
  cv::inRange(r.inpainted, cv::Scalar::all(0), cv::Scalar::all(0), black);
  const cv::Mat1b holes = r.coverage(r.crop) == 0;
  EXPECT_GT(cv::countNonZero(holes), 0) << "nothing to inpaint: the check below would be empty";
  EXPECT_EQ(cv::countNonZero(black & holes), 0);
}

TEST(MosaicReal, LapcholeFramesGiveAPlausibleMosaic) {
  const fs::path dir = kShared / "endo" / "lapchole" / "frames";
  if (!fs::is_directory(dir)) GTEST_SKIP() << "no " << dir << " (shared data absent)";
  // The global method on every third still (wide steps); the seed's translation-only placement on
  // the first seven in a row: at wide steps the stills' roll and zoom put their corners more than
  // its bound from any translation, and it says so by name.
  for (MosaicMethod m : {MosaicMethod::kSeed, MosaicMethod::kGlobal}) {
    std::vector<std::string> files;
    for (int k = 0; k < 7; ++k) {
      char name[32];
      std::snprintf(name, sizeof name, "frame_%02d.png", m == MosaicMethod::kSeed ? k : 3 * k);
      files.push_back((dir / name).string());
    }
    const MosaicInput in = load_mosaic_input(files, nullptr, 10);
    MosaicOptions o;
    o.method = m;
    const MosaicResult r = build_mosaic(in, o);
    std::cout << "[ figures ] lapchole " << (m == MosaicMethod::kSeed ? "seed" : "global") << ": " << r.used_count()
              << " of " << files.size() << " frames, residual " << r.residual_px << " px\n";
    // Global: every frame (issue 15's goal on real footage: a dropped frame is a failure too).
    expect_plausible(r, in.frames[0].image.size(), int(files.size()), m == MosaicMethod::kSeed ? 2 : int(files.size()));
    EXPECT_TRUE(r.focal_estimated);
  }
}

// endo.mp4 through `bake frames --count N`, then the global method: a skipped test without the data.
void check_video_mosaic(int count, int min_kept) {
  const fs::path video = kShared / "endo" / "lapchole" / "endo.mp4";
  if (!fs::exists(video)) GTEST_SKIP() << "no " << video << " (shared data absent)";
  const fs::path d = fresh_dir("video" + std::to_string(count));
  const Cli f = bake("frames '" + video.string() + "' --count " + std::to_string(count) + " --out '" + (d / "frames").string() + "'", d);
  ASSERT_EQ(f.code, 0) << f.err;
  const MosaicInput in = load_mosaic_input({(d / "frames").string()}, nullptr, 10);
  MosaicOptions o;
  o.method = MosaicMethod::kGlobal;
  const MosaicResult r = build_mosaic(in, o);
  std::cout << "[ figures ] endo.mp4, " << count << " frames, global: " << r.used_count() << " kept, residual " << r.residual_px
            << " px\n";
  expect_plausible(r, in.frames[0].image.size(), int(in.frames.size()), min_kept);
  fs::remove_all(d);
}

// Issue 15's goal: at least 7 of 8 (the global method without tracks and fields kept 4).
TEST(MosaicReal, VideoThroughBakeFramesGivesAPlausibleMosaic) { check_video_mosaic(8, 7); }

// A denser sample of the same video keeps every frame: on the 13 x 10 field grid alone one of 16
// (source frame 138) stayed at 2.02 px RMS against the 2 px bound and was dropped; the finer grid
// refine_to_bounds then tries places it. (That grid was chosen on this footage: a regression check
// of the case that motivated it, not independent evidence.)
TEST(MosaicReal, SixteenFramesOfTheVideoAreAllKept) { check_video_mosaic(16, 16); }

}  // namespace
}  // namespace envmap

namespace envmap {
namespace {

// A grey bar (an instrument) in one frame of five whose neighbours see the tissue behind it: the
// robust fusion leaves the tissue, the plain mean a ghost of the bar (both without the instrument
// removal), and the removal takes it out of the plain mean too.
TEST(MosaicFusion, AnInstrumentInOneFrameFadesOutWhereOthersSeeTheTissue) {
  const PanSequence clean = make_pan_sequence(5, 320, 240, 0.15);
  PanSequence bar = clean;
  const cv::Rect rect(140, 100, 50, 30);
  for (int y = rect.y; y < rect.br().y; ++y)
    for (int x = rect.x; x < rect.br().x; ++x) bar.frames[2].set_rgb(x, y, glm::vec3(0.45f));
  auto mosaic = [](const PanSequence& s, bool robust, bool remove = false) {
    MosaicInput in = input_from_images(s.frames, &s.camera);
    MosaicOptions o;
    o.method = MosaicMethod::kGlobal;
    o.robust_fusion = robust;
    o.remove_instruments = remove;
    return build_mosaic(in, o);
  };
  const MosaicResult ref = mosaic(clean, true);
  ASSERT_TRUE(ref.ok) << ref.failure;
  // Mean absolute difference (8-bit levels) from the clean mosaic over the bar's footprint.
  auto ghost = [&](const MosaicResult& r) {
    double sum = 0;
    int n = 0;
    for (int y = rect.y + 2; y < rect.br().y - 2; y += 2)
      for (int x = rect.x + 2; x < rect.br().x - 2; x += 2) {
        const cv::Vec3d p = r.to_ref[2] * cv::Vec3d(x, y, 1);
        const cv::Vec3d a = r.canvas_from_ref * p, b = ref.canvas_from_ref * (ref.to_ref[2] * cv::Vec3d(x, y, 1));
        const cv::Vec3b va = r.raw(int(std::lround(a[1] / a[2])), int(std::lround(a[0] / a[2])));
        const cv::Vec3b vb = ref.raw(int(std::lround(b[1] / b[2])), int(std::lround(b[0] / b[2])));
        for (int c = 0; c < 3; ++c) sum += std::abs(int(va[c]) - int(vb[c]));
        n += 3;
      }
    return sum / n;
  };
  const MosaicResult robust = mosaic(bar, true), mean = mosaic(bar, false), removed = mosaic(bar, false, true);
  ASSERT_TRUE(robust.ok && mean.ok && removed.ok);
  const double g_robust = ghost(robust), g_mean = ghost(mean), g_removed = ghost(removed);
  std::cout << "[ figures ] bar footprint, mean |difference| from the clean mosaic: robust " << g_robust << ", mean "
            << g_mean << ", mean after the instrument removal " << g_removed << " levels\n";
  EXPECT_GT(g_mean, 15.0);  // the mean really shows a ghost
  EXPECT_LT(g_robust, 0.25 * g_mean);
  EXPECT_LT(g_removed, 0.25 * g_mean);
  EXPECT_GT(removed.instrument_regions, 0);
}

}  // namespace
}  // namespace envmap
