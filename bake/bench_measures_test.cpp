// The bench's measures (bench_measures.h) on cases with known answers, and `bake bench --real`
// and `--cavity` end to end on tiny inputs.
#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "bake_test_util.h"
#include "bench.h"
#include "bench_measures.h"
#include "mosaic.h"
#include "synth.h"
#include "synth_cavity.h"

namespace fs = std::filesystem;

namespace envmap {
namespace {

// Smooth random texture (correlation length a few px), values in [0, 255].
cv::Mat1f texture(int w, int h, uint32_t seed) {
  cv::RNG rng(seed);
  cv::Mat1f t(h, w);
  rng.fill(t, cv::RNG::UNIFORM, 0.0, 255.0);
  cv::GaussianBlur(t, t, cv::Size(0, 0), 1.5);
  return t;
}

WarpedFrame warped(int frame, cv::Point corner, const cv::Mat1f& grey) {
  return {frame, corner, grey, cv::Mat1b(grey.size(), 255)};
}

TEST(BenchMeasures, NccIsOneForIdenticalAndGainedOverlapsAndDropsWhenShifted) {
  const cv::Mat1f big = texture(200, 120, 3);
  const cv::Mat1f a = big(cv::Rect(0, 0, 160, 120)).clone();
  // Frame b is the same content placed where it belongs (offset 40 px): identical overlap.
  const cv::Mat1f b = big(cv::Rect(40, 0, 160, 120)).clone();
  auto pairs = overlap_consistency({warped(0, {0, 0}, a), warped(1, {40, 0}, b)}, 100);
  ASSERT_EQ(pairs.size(), 1u);
  EXPECT_NEAR(pairs[0].ncc, 1.0, 1e-9);
  EXPECT_EQ(pairs[0].pixels, 120 * 120);
  // A gain and an offset (exposure) do not change it.
  const cv::Mat1f bg = b * 0.6 + 20;
  pairs = overlap_consistency({warped(0, {0, 0}, a), warped(1, {40, 0}, bg)}, 100);
  ASSERT_EQ(pairs.size(), 1u);
  EXPECT_NEAR(pairs[0].ncc, 1.0, 1e-6);
  // Misplaced by 1 and by 6 px: correlation falls with the shift.
  pairs = overlap_consistency({warped(0, {0, 0}, a), warped(1, {41, 0}, b)}, 100);
  ASSERT_EQ(pairs.size(), 1u);
  const double one = pairs[0].ncc;
  pairs = overlap_consistency({warped(0, {0, 0}, a), warped(1, {46, 0}, b)}, 100);
  ASSERT_EQ(pairs.size(), 1u);
  EXPECT_LT(one, 0.95);
  EXPECT_LT(pairs[0].ncc, 0.3);
  EXPECT_LT(pairs[0].ncc, one);
  // No overlap, or an overlap below the minimum: no pair.
  EXPECT_TRUE(overlap_consistency({warped(0, {0, 0}, a), warped(1, {400, 0}, b)}, 100).empty());
  EXPECT_TRUE(overlap_consistency({warped(0, {0, 0}, a), warped(1, {150, 110}, b)}, 101).empty());
}

TEST(BenchMeasures, NccCountsOnlyMaskedPixels) {
  const cv::Mat1f a = texture(100, 100, 5);
  cv::Mat1f b = a.clone();
  b(cv::Rect(0, 0, 50, 100)).setTo(0);  // garbage where b's mask is off
  WarpedFrame wb = warped(1, {0, 0}, b);
  wb.mask(cv::Rect(0, 0, 50, 100)).setTo(0);
  const auto pairs = overlap_consistency({warped(0, {0, 0}, a), wb}, 100);
  ASSERT_EQ(pairs.size(), 1u);
  EXPECT_EQ(pairs[0].pixels, 50 * 100);
  EXPECT_NEAR(pairs[0].ncc, 1.0, 1e-9);
}

TEST(BenchMeasures, PlaneSolidAngleOfAFrameIsItsPyramid) {
  // A 640x480 frame with f = 500 and the principal point at its centre (pixel centres at integers,
  // so the pixels span [-0.5, w - 0.5]): the pyramid's solid angle is 4 asin(sin a sin b).
  const double f = 500, w = 640, h = 480;
  const cv::Matx33d Kinv = cv::Matx33d(f, 0, (w - 1) / 2, 0, f, (h - 1) / 2, 0, 0, 1).inv();
  const double a = std::atan(w / 2 / f), b = std::atan(h / 2 / f);
  const double exact = 4 * std::asin(std::sin(a) * std::sin(b));
  const double full = plane_solid_angle(cv::Mat1b(int(h), int(w), 255), Kinv);
  EXPECT_NEAR(full, exact, 1e-4 * exact);
  // The left half: half of it, by symmetry; the central quarter of the area: more than a quarter.
  cv::Mat1b part(int(h), int(w), uchar(0));
  part(cv::Rect(0, 0, int(w) / 2, int(h))).setTo(255);
  EXPECT_NEAR(plane_solid_angle(part, Kinv), full / 2, 1e-9 * exact);
  part.setTo(0);
  part(cv::Rect(int(w) / 4, int(h) / 4, int(w) / 2, int(h) / 2)).setTo(255);
  EXPECT_GT(plane_solid_angle(part, Kinv), 0.3 * exact);
  // A canvas in the same pixels shifted by 100 px (ref_from_canvas a translation): the same figure.
  cv::Mat1b wide(int(h), int(w) + 100, uchar(0));
  wide(cv::Rect(100, 0, int(w), int(h))).setTo(255);
  EXPECT_NEAR(plane_solid_angle(wide, Kinv * translation(-100, 0)), exact, 1e-4 * exact);
}

TEST(BenchMeasures, SphericalSolidAngleOfABandIsExact) {
  // Longitudes [0, 1) rad, polar angles [pi/2 - 0.25, pi/2 + 0.25) at 400 px/rad: 2 sin(0.25) sr.
  const double s = 400;
  const cv::Mat1b band(200, 400, 255);
  const cv::Point corner(0, int(std::lround((CV_PI / 2 - 0.25) * s)));
  EXPECT_NEAR(spherical_solid_angle(band, corner, s), 2 * std::sin(0.25), 5e-3);
}

TEST(BenchMeasures, AngleStatsArePercentiles) {
  std::vector<float> d;
  for (int i = 0; i <= 100; ++i) d.push_back(float(i));
  const AngleStats s = angle_stats(d);
  EXPECT_EQ(s.samples, 101);
  EXPECT_DOUBLE_EQ(s.median_deg, 50);
  EXPECT_DOUBLE_EQ(s.p95_deg, 95);
  EXPECT_DOUBLE_EQ(s.max_deg, 100);
}

// A rotating camera (the old `bake synth --motion rotate`): every homography is exact, so the
// global method's directions match the truth to a small fraction of a pixel's angle; a frame's map
// moved by 4 px shows as about atan(4 / f) on its pixels.
TEST(BenchMeasures, DirectionErrorIsSmallForAnExactRotationAndSeesAShift) {
  SequenceOptions so;
  so.frames = 5;
  so.motion = "rotate";
  so.width = 320;
  so.height = 240;
  const Sequence s = make_sequence(so);
  MosaicInput in = input_from_images(s.frames, &s.truth.camera);
  undistort_input(in);
  MosaicOptions o;
  o.method = MosaicMethod::kGlobal;
  MosaicResult r = build_mosaic(in, o);
  ASSERT_TRUE(r.ok) << r.failure;
  ASSERT_EQ(r.used_count(), 5);
  const Intrinsics& c = s.truth.camera;
  const cv::Matx33d K(c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1);
  const double pixel_deg = std::atan(1.0 / c.fx) * 180 / CV_PI;
  const AngleStats e = direction_error(in, r, K, pose_truth(s.truth, r.reference, nullptr, nullptr), 2);
  EXPECT_GT(e.samples, 5 * 320 * 240 / 4 / 2);
  EXPECT_LT(e.median_deg, 0.3 * pixel_deg);
  EXPECT_LT(e.p95_deg, 1.0 * pixel_deg);
  // The same frames with one frame's map shifted by 4 px in x.
  const int moved = r.reference == 0 ? 1 : 0;
  r.to_ref[moved] = translation(4, 0) * r.to_ref[moved];
  r.local[moved] = LocalWarp();
  std::vector<AngleStats> per;
  const AngleStats shifted = direction_error(in, r, K, pose_truth(s.truth, r.reference, nullptr, nullptr), 2, true, &per);
  EXPECT_GT(shifted.p95_deg, 3.0 * pixel_deg);
  EXPECT_GT(shifted.max_deg, 3.5 * pixel_deg);
  // Per frame: the moved one alone is off, by about 4 px.
  ASSERT_EQ(per.size(), 5u);
  for (int i = 0; i < 5; ++i) {
    if (i == moved) EXPECT_NEAR(per[i].median_deg, 4 * pixel_deg, 1.0 * pixel_deg);
    else EXPECT_LT(per[i].median_deg, 0.3 * pixel_deg) << i;
  }
}

TEST(BenchMeasures, OursOnRealStills) {
  const fs::path dir = fs::path(ENVMAP_SHARED_DIR) / "data/endo/lapchole/frames";
  if (!fs::exists(dir)) GTEST_SKIP() << "shared data absent: " << dir;
  MosaicInput in = load_mosaic_input({dir.string()}, nullptr, 8);
  MosaicOptions o;
  o.method = MosaicMethod::kGlobal;
  const MosaicResult r = build_mosaic(in, o);
  ASSERT_TRUE(r.ok) << r.failure;
  const auto maps = frame_maps(r, in.frames[0].image.size());
  const auto pairs = overlap_consistency(warp_frames(in, maps), 1000);
  EXPECT_FALSE(pairs.empty());
  EXPECT_GT(median_ncc(pairs), 0.5);
}

}  // namespace
}  // namespace envmap

namespace envmap {
namespace {

nlohmann::json last_json_line(const std::string& out) {
  const size_t end = out.find_last_not_of('\n');
  const size_t start = out.rfind('\n', end);
  return nlohmann::json::parse(out.substr(start == std::string::npos ? 0 : start + 1, end + 1));
}

// A folder of 4 planar-pan frames (exact homographies): every method should keep them all and
// their overlaps agree closely.
TEST(BenchReal, RunsOnATinyFolderAndPrintsOneJsonLine) {
  const fs::path dir = bake_test::fresh_dir("bench_real");
  const PanSequence s = make_pan_sequence(4, 320, 240, 0.25);
  for (size_t i = 0; i < s.frames.size(); ++i)
    cv::imwrite((dir / ("frame_" + std::to_string(i) + ".png")).string(), linear_to_bgr8(s.frames[i]));
  const fs::path out = dir / "out";
  const auto r = bake_test::run_bake("bench --real '" + dir.string() + "' --methods global,scans,hugin --out '" + out.string() + "'", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(bake_test::line_count(r.out), 1);
  const nlohmann::json j = last_json_line(r.out);
  EXPECT_EQ(j, nlohmann::json::parse(bake_test::slurp(out / "summary.json")));
  ASSERT_EQ(j["frames"].size(), 4u);
  const auto& g = j["methods"]["global"];
  ASSERT_EQ(g["status"], "ok") << g.dump();
  EXPECT_EQ(g["frames_kept"], 4);
  EXPECT_GT(g["seconds"].get<double>(), 0);
  // Consecutive frames overlap by 75 %, frames two apart by 50 %, 0 and 3 by 25 %: 6 pairs.
  EXPECT_EQ(g["overlap"]["pairs"].size(), 6u);
  EXPECT_GT(g["overlap"]["median_ncc"].get<double>(), 0.9);
  // The mosaic covers more than one frame's pyramid (f = 0.8 w) and less than three.
  const double a = std::atan(0.5 / 0.8), b = std::atan(0.375 / 0.8), frame = 4 * std::asin(std::sin(a) * std::sin(b));
  EXPECT_GT(g["solid_angle_sr"].get<double>(), 1.2 * frame);
  EXPECT_LT(g["solid_angle_sr"].get<double>(), 3 * frame);
  const auto& sc = j["methods"]["stitcher_scans"];
  EXPECT_TRUE(sc.contains("status"));
  if (sc["status"] == "ok") {
    EXPECT_TRUE(sc["warps_check"]["agree"].get<bool>()) << sc["warps_check"].dump();
    EXPECT_TRUE(sc["solid_angle_sr"].is_null());
    EXPECT_TRUE(j["shared_pairs"]["stitcher_scans"].contains("median_ncc_global"));
  }
  // Hugin where installed (else "skipped: ..."): on exact homographies it keeps every frame too.
  const auto& hu = j["methods"]["hugin"];
  ASSERT_TRUE(hu.contains("status"));
  if (hu["status"].get<std::string>().rfind("skipped", 0) != 0) {
    ASSERT_EQ(hu["status"], "ok") << hu.dump();
    EXPECT_EQ(hu["frames_kept"], 4);
    EXPECT_GT(hu["overlap"]["median_ncc"].get<double>(), 0.8);
    EXPECT_GT(j["shared_pairs"]["hugin"]["pairs"].get<int>(), 0);
  }
  fs::remove_all(dir);
}

TEST(BenchReal, MissingInputIsOneLineNamingIt) {
  const fs::path dir = bake_test::fresh_dir("bench_real_bad");
  const std::string missing = (dir / "no_such.mp4").string();
  const auto r = bake_test::run_bake("bench --real '" + missing + "'", dir);
  EXPECT_NE(r.code, 0);
  EXPECT_EQ(bake_test::line_count(r.err), 1) << r.err;
  EXPECT_NE(r.err.find(missing), std::string::npos) << r.err;
  EXPECT_TRUE(r.out.empty());
  fs::remove_all(dir);
}

// Several counts sample the video once each: one JSON line, a run per count with that many frames.
TEST(BenchReal, ASweepOverCountsRunsEachCount) {
  const fs::path video = fs::path(ENVMAP_SHARED_DIR) / "data/endo/lapchole/endo.mp4";
  if (!fs::exists(video)) GTEST_SKIP() << "shared data absent: " << video;
  const fs::path dir = bake_test::fresh_dir("bench_counts");
  const auto r = bake_test::run_bake("bench --real '" + video.string() + "' --count 3,4 --methods global", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(bake_test::line_count(r.out), 1);
  const nlohmann::json j = last_json_line(r.out);
  EXPECT_EQ(j["bench"], "mosaic_real_counts");
  ASSERT_EQ(j["runs"].size(), 2u);
  for (size_t k = 0; k < 2; ++k) {
    const auto& run = j["runs"][k];
    EXPECT_EQ(run["count"], int(k) + 3);
    EXPECT_EQ(run["frames"], int(k) + 3);
    const auto& g = run["methods"]["global"];
    EXPECT_TRUE(g.contains("status") && g.contains("seconds")) << g.dump();
  }
  EXPECT_TRUE(j["counts_dropping_frames"].contains("global"));
  fs::remove_all(dir);
}

// The sweep's summary on made-up runs: a method that keeps fewer, one that fails without saying
// how many it kept, one that fails though it kept them all, a skipped one, and one missing from a run.
TEST(BenchReal, TheSweepListsTheCountsThatDropOrFail) {
  auto run = [](int frames, nlohmann::json methods) {
    return nlohmann::json{{"frames", nlohmann::json(std::vector<std::string>(size_t(frames), "f.png"))}, {"methods", methods}};
  };
  const nlohmann::json ok4 = {{"status", "ok"}, {"frames_kept", 4}, {"seconds", 1.0}, {"overlap", {{"median_ncc", 0.9}}}};
  const std::vector<std::pair<int, nlohmann::json>> runs = {
      {4, run(4, {{"global", ok4}, {"scans", {{"status", "ok"}, {"frames_kept", 2}}}, {"hugin", {{"status", "skipped: hugin not installed"}}},
                  {"panorama", {{"status", "failed: no cameras after stitching"}}}})},
      {6, run(6, {{"global", {{"status", "ok"}, {"frames_kept", 6}}}, {"scans", {{"status", "ok"}, {"frames_kept", 6}}},
                  {"hugin", {{"status", "skipped: hugin not installed"}}}, {"panorama", {{"status", "enblend failed"}, {"frames_kept", 6}}}})},
      {8, run(8, {{"global", {{"status", "child failed (signal 9)"}}}})}};
  const nlohmann::json j = summarize_count_sweep(runs);
  const auto& d = j["counts_dropping_frames"];
  EXPECT_EQ(d["global"].get<std::vector<int>>(), std::vector<int>({8}));
  EXPECT_EQ(d["scans"].get<std::vector<int>>(), std::vector<int>({4}));
  EXPECT_EQ(d["panorama"].get<std::vector<int>>(), std::vector<int>({4, 6}));
  EXPECT_FALSE(d.contains("hugin")) << d.dump();
  ASSERT_EQ(j["runs"].size(), 3u);
  EXPECT_EQ(j["runs"][0]["methods"]["global"]["median_ncc"], 0.9);
  EXPECT_EQ(j["runs"][0]["methods"]["global"]["frames_kept"], 4);
  EXPECT_EQ(j["runs"][2]["frames"], 8);
}

// A folder's frames are all used whatever --count says, so a sweep over counts is refused by name
// (on a folder the bench would otherwise run).
TEST(BenchReal, ASweepOverAFolderIsRefused) {
  const fs::path dir = bake_test::fresh_dir("bench_counts_folder");
  const PanSequence s = make_pan_sequence(4, 320, 240, 0.25);
  for (size_t i = 0; i < s.frames.size(); ++i)
    cv::imwrite((dir / ("frame_" + std::to_string(i) + ".png")).string(), linear_to_bgr8(s.frames[i]));
  const auto r = bake_test::run_bake("bench --real '" + dir.string() + "' --count 3,4 --methods global", dir);
  EXPECT_NE(r.code, 0);
  EXPECT_EQ(bake_test::line_count(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("--count"), std::string::npos) << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
  fs::remove_all(dir);
}

TEST(BenchReal, EndoVideoSampledLikeBakeFrames) {
  const fs::path video = fs::path(ENVMAP_SHARED_DIR) / "data/endo/lapchole/endo.mp4";
  if (!fs::exists(video)) GTEST_SKIP() << "shared data absent: " << video;
  const fs::path dir = bake_test::fresh_dir("bench_endo");
  const auto r = bake_test::run_bake("bench --real '" + video.string() + "' --count 4 --methods global", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = last_json_line(r.out);
  EXPECT_EQ(j["frames"].size(), 4u);
  EXPECT_TRUE(j.contains("frames_extracted"));
  const auto& g = j["methods"]["global"];
  EXPECT_TRUE(g.contains("status"));
  if (g["status"] == "ok") {
    EXPECT_GE(g["frames_kept"].get<int>(), 2);
    EXPECT_GT(g["overlap"]["median_ncc"].get<double>(), 0.3);
  }
  fs::remove_all(dir);
}

// A tiny cavity: the command runs and reports the truth measures, in range.
TEST(BenchCavity, TinySequencePrintsTheTruthMeasures) {
  const fs::path dir = bake_test::fresh_dir("bench_cavity");
  const auto r = bake_test::run_bake("bench --cavity --frames 3 --size 240x180 --instruments 1", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = last_json_line(r.out);
  ASSERT_EQ(j["runs"].size(), 1u);
  const auto& run = j["runs"][0];
  EXPECT_EQ(run["frames"], 3);
  ASSERT_TRUE(run.contains("status")) << run.dump();
  if (run["status"] == "ok") {
    const auto& e = run["direction_error"];
    EXPECT_GT(e["samples"].get<long long>(), 1000);
    EXPECT_GE(e["median_deg"].get<double>(), 0);
    EXPECT_LE(e["median_deg"].get<double>(), e["p95_deg"].get<double>());
    for (const char* k : {"instrument_pixels_left", "instrument_reach", "highlight_reach"}) {
      EXPECT_GE(run[k].get<double>(), 0);
      EXPECT_LE(run[k].get<double>(), 1);
    }
    // The oracle measure: the goal figure is the default's, and a stricter threshold finds at
    // least as much; what nothing sees past is part of what is left.
    const auto& left = run["instruments_left"];
    EXPECT_EQ(run["instrument_pixels_left"], left["default"]["left"]);
    for (const char* v : {"default", "removal_off"}) {
      const auto& m = left[v];
      EXPECT_LE(m["left_at_32"].get<double>(), m["left"].get<double>()) << v;
      EXPECT_LE(m["left"].get<double>(), m["left_at_4"].get<double>()) << v;
      EXPECT_LE(m["left_unseen"].get<double>(), m["left"].get<double>()) << v;
      EXPECT_GE(m["holes"].get<double>(), 0) << v;
    }
    // Without the removal nothing is left uncovered that the oracle covers: its frames are a superset.
    EXPECT_EQ(left["removal_off"]["holes"].get<double>(), 0.0);
  }
  fs::remove_all(dir);
}

// Depth (bake mosaic --depth, mosaic_parallax.h) against the fields alone on the same cavity: the
// frames the reference never saw much of land nearer where the reference camera would see them,
// and no frame is lost for it.
TEST(BenchCavity, DepthPlacesTheFarFramesNearerTheTruth) {
  const fs::path dir = bake_test::fresh_dir("bench_cavity_depth");
  nlohmann::json run[2];
  for (int on = 0; on < 2; ++on) {
    const auto r = bake_test::run_bake(std::string("bench --cavity --frames 8 --size 320x240 --depth ") + (on ? "on" : "off"), dir);
    ASSERT_EQ(r.code, 0) << r.err;
    run[on] = last_json_line(r.out)["runs"][0];
    ASSERT_EQ(run[on]["status"], "ok") << run[on].dump();
  }
  const nlohmann::json &off = run[0], &on = run[1];
  EXPECT_TRUE(on["depth_used"].get<bool>()) << on["notes"].dump();
  EXPECT_FALSE(off["depth_used"].get<bool>());
  EXPECT_EQ(on["frames_kept"], off["frames_kept"]);
  const double m_on = on["direction_error"]["median_deg"], m_off = off["direction_error"]["median_deg"];
  std::printf("[ figures ] cavity 8 frames 320x240, direction error median: depth %.3f deg, fields alone %.3f deg\n", m_on, m_off);
  EXPECT_LT(m_on, 0.6 * m_off);
  // The first frame is the farthest from the middle reference: where the fields alone are worst.
  const double f_on = on["direction_error_median_per_frame_deg"][0], f_off = off["direction_error_median_per_frame_deg"][0];
  EXPECT_LT(f_on, 0.5 * f_off);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace envmap

namespace envmap {
namespace {

TEST(BenchMeasures, CoverageInFramesCountsTheUnion) {
  const cv::Mat1f t = texture(100, 80, 7);
  EXPECT_DOUBLE_EQ(coverage_in_frames({warped(0, {0, 0}, t), warped(1, {0, 0}, t)}), 1.0);
  EXPECT_DOUBLE_EQ(coverage_in_frames({warped(0, {0, 0}, t), warped(1, {500, 0}, t)}), 2.0);
  EXPECT_DOUBLE_EQ(coverage_in_frames({warped(0, {0, 0}, t), warped(1, {50, 0}, t)}), 1.5);
  EXPECT_EQ(coverage_in_frames({}), 0.0);
}

}  // namespace
}  // namespace envmap

namespace envmap {
namespace {

// The point truth against the cavity generator's own depth-derived correspondences (frame 1's
// grid pixels, reprojected into frame 0 with depth and poses): the same directions.
TEST(BenchMeasures, PoseTruthAgreesWithTheCavityCorrespondences) {
  CavityOptions o;
  o.frames = 2;
  o.width = 160;
  o.height = 120;
  o.cube_size = 8;
  const CavitySequence s = make_cavity_sequence(o);
  std::vector<Image> depth;
  for (const auto& f : s.frames) depth.push_back(f.depth);
  const Correspondences c = cavity_correspondences(s, 1, 0, 4);
  ASSERT_GT(c.from.size(), 100u);
  const Intrinsics& k = s.truth.camera;
  const cv::Matx33d Kinv = cv::Matx33d(k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1).inv();
  const TrueDirection point = pose_truth(s.truth, 0, &depth, nullptr), rotation = pose_truth(s.truth, 0, nullptr, nullptr);
  double worst = 0, rotation_sum = 0;
  for (size_t n = 0; n < c.from.size(); ++n) {
    const cv::Vec3d t = point(1, c.from[n]);
    ASSERT_NE(t, cv::Vec3d());
    const cv::Vec3d seen = cv::normalize(Kinv * cv::Vec3d(c.to[n].x, c.to[n].y, 1));
    worst = std::max(worst, std::acos(std::min(1.0, t.dot(seen))) * 180 / CV_PI);
    rotation_sum += std::acos(std::min(1.0, rotation(1, c.from[n]).dot(seen))) * 180 / CV_PI;
  }
  EXPECT_LT(worst, 0.01);
  // The parallax-free direction differs: the scope translates between the frames.
  EXPECT_GT(rotation_sum / c.from.size(), 1.0);
}

}  // namespace
}  // namespace envmap
