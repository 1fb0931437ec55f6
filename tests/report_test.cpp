// `rt-reference report` over a small fake demo folder: every image link resolves, sections whose
// inputs are missing say so, and headless Chromium loads every image (skipped without Chromium).
#include <fstream>
#include <regex>
#include <sstream>

#include <gtest/gtest.h>

#include "e2e_util.h"
#include "image.h"
#include "json_reader.h"

namespace {

using namespace e2e;
using envmap::Image;

const char* kChromium = "/usr/bin/chromium";

std::string slurp(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

Image gradient(int w, int h, int channels) {
  Image img(w, h, channels);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < channels; ++c) img.at(x, y, c) = float(x + c * y) / float(w + h * channels);
  return img;
}

// A demo folder with some stages present (frames, one mosaic, cube, reference, two modes) and the
// rest (calibration, mosaic_seed, chart, the other modes) absent.
fs::path fake_demo(const fs::path& root) {
  fs::path demo = root / "demo";
  fs::create_directories(demo / "frames");
  fs::create_directories(demo / "mosaic");
  fs::create_directories(demo / "cube");
  envmap::write_image(demo / "frames" / "frame_000.png", gradient(40, 30, 3));
  envmap::write_image(demo / "frames" / "mask_000.png", gradient(40, 30, 1));
  envmap::write_json_file(demo / "frames" / "frames.json",
                          {{"frames", {{{"file", "frame_000.png"}, {"mask", "mask_000.png"}, {"source_index", 0}, {"sharpness", 1.0}}}},
                           {"rejected", nlohmann::json::array()}});
  for (const char* s : {"mosaic_raw", "mosaic_cropped", "mosaic_inpainted"})
    envmap::write_image(demo / "mosaic" / (std::string(s) + ".png"), gradient(64, 32, 3));
  envmap::write_json_file(demo / "mosaic" / "summary.json", {{"seconds", 1.5}, {"frames", 1}});
  envmap::write_image(demo / "cube" / "cross.png", gradient(48, 36, 3));
  envmap::write_image(demo / "cube" / "equirect.exr", gradient(64, 32, 3));
  Image ref(32, 32, 4);
  ref.channel_names = {"R", "G", "B", "depth.Z"};
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x) {
      for (int c = 0; c < 3; ++c) ref.at(x, y, c) = 0.3f + 0.01f * float(x);
      ref.at(x, y, 3) = (x - 16) * (x - 16) + (y - 16) * (y - 16) < 100 ? 0.2f : 0.0f;
    }
  envmap::write_image(demo / "reference.exr", ref);
  envmap::write_json_file(demo / "reference.json", {{"spp", 16}, {"seconds", 0.5}});
  Image local = gradient(32, 32, 3), seed = local;
  for (float& v : seed.pixels) v *= 0.5f;
  envmap::write_image(demo / "realtime_local.exr", local);
  envmap::write_image(demo / "realtime_seed.exr", seed);
  return demo;
}

std::vector<std::string> image_sources(const std::string& html) {
  std::vector<std::string> out;
  std::regex src("<img [^>]*src=\"([^\"]+)\"");
  for (auto it = std::sregex_iterator(html.begin(), html.end(), src); it != std::sregex_iterator(); ++it)
    out.push_back((*it)[1]);
  return out;
}

TEST(Report, LinksResolveAndMissingSectionsSaySo) {
  E2E_REQUIRE("rt-reference", "report");
  fs::path d = scratch(), demo = fake_demo(d);
  e2e::Result r = run(bin("rt-reference") + " report " + quote(demo.string()) + " --out " + quote((demo / "report.html").string()));
  ASSERT_EQ(r.code, 0) << r.output;
  std::string html = slurp(demo / "report.html");
  auto srcs = image_sources(html);
  // frame + mask, 3 mosaic stages, cross, equirect, reference, 2 modes x (image + map).
  EXPECT_GE(srcs.size(), 12u);
  for (const auto& s : srcs) {
    EXPECT_EQ(s.find(".."), std::string::npos) << "link leaves the demo folder: " << s;
    EXPECT_FALSE(fs::path(s).is_absolute()) << s;
    EXPECT_TRUE(fs::exists(demo / s)) << "broken link " << s;
  }
  EXPECT_NE(html.find("Not available: bake calibrate result"), std::string::npos);
  EXPECT_NE(html.find("Not available: the chart"), std::string::npos);
  EXPECT_NE(html.find("realtime_ibl.exr missing"), std::string::npos);
  // The inputs are untouched: the report's own PNGs go to report_files/.
  EXPECT_TRUE(fs::exists(demo / "report_files" / "reference.png"));
  EXPECT_TRUE(fs::exists(demo / "report_files" / "flip_seed.png"));
}

// The real footage's section: absent inputs say why; present ones show every frame with its fate
// and reason, the seams picture, and each method's overlap NCC beside ours.
TEST(Report, RealFootageShowsFramesSeamsAndTheBench) {
  E2E_REQUIRE("rt-reference", "report");
  fs::path d = scratch(), demo = fake_demo(d);
  const std::string cmd = bin("rt-reference") + " report " + quote(demo.string()) + " --out " + quote((demo / "report.html").string());
  ASSERT_EQ(run(cmd).code, 0);
  std::string html = slurp(demo / "report.html");
  EXPECT_NE(html.find("Real footage: frames kept and dropped"), std::string::npos);
  EXPECT_NE(html.find("Not available: mosaic_video/summary.json"), std::string::npos);
  EXPECT_NE(html.find("Not available: the overlap-consistency bench (bench_real/video/summary.json"), std::string::npos);

  fs::create_directories(demo / "mosaic_video");
  envmap::write_image(demo / "mosaic_video" / "mosaic_seams.png", gradient(64, 48, 3));
  envmap::write_json_file(demo / "mosaic_video" / "summary.json",
                          {{"status", "ok"}, {"model", "homography"}, {"residual_px", 1.49}, {"times_s", {{"total", 3.1}}},
                           {"frames_used", {{{"file", "frame_000.png"}}, {{"file", "frame_002.png"}}}},
                           {"frames_rejected", {{{"source_index", 41}, {"reason", "blurred: sharpness 3.1"}},
                                                {{"file", "frame_001.png"}, {"reason", "too_few_inliers: 12 homography inliers"}}}},
                           {"seams", {{"picture", "mosaic_seams.png"},
                                      {"frames", {{{"index", 0}, {"file", "frame_000.png"}, {"colour_rgb", {255, 0, 0}}}}}}}});
  fs::create_directories(demo / "bench_real" / "video");
  const nlohmann::json pair = {{"i", 0}, {"j", 2}, {"pixels", 900}, {"ncc", 0.9}};
  envmap::write_json_file(demo / "bench_real" / "video" / "summary.json",
                          {{"frames", {"frame_000.png", "frame_001.png", "frame_002.png"}},
                           {"methods", {{"global", {{"status", "ok"}, {"frames_kept", 2}, {"seconds", 1.2},
                                                    {"overlap", {{"median_ncc", 0.9123}, {"pairs", {pair}}}}}},
                                        {"stitcher_scans", {{"status", "ok"}, {"frames_kept", 1}, {"seconds", 0.8},
                                                            {"overlap", {{"median_ncc", nullptr}, {"pairs", nlohmann::json::array()}}},
                                                            {"dropped", {{"1 frame_001.png", "not in the stitched component"}}}}},
                                        {"hugin", {{"status", "skipped: pto_gen not installed"}}}}},
                           {"shared_pairs", {{"stitcher_scans", {{"pairs", 0}, {"median_ncc_global", nullptr}, {"median_ncc_stitcher_scans", nullptr}}}}}});
  ASSERT_EQ(run(cmd).code, 0);
  html = slurp(demo / "report.html");
  EXPECT_EQ(html.find("Not available: mosaic_video/summary.json"), std::string::npos);
  EXPECT_NE(html.find("2 of 3 frames kept"), std::string::npos);
  EXPECT_NE(html.find("too_few_inliers: 12 homography inliers"), std::string::npos);
  // What bake frames rejected before choosing is listed apart, outside the count.
  EXPECT_NE(html.find("1 video frames rejected by bake frames"), std::string::npos);
  EXPECT_NE(html.find("source frame 41: blurred: sharpness 3.1"), std::string::npos);
  EXPECT_NE(html.find("rgb(255,0,0)"), std::string::npos) << "the seams picture's colour legend";
  EXPECT_NE(html.find("src=\"mosaic_video/mosaic_seams.png\""), std::string::npos);
  EXPECT_NE(html.find("0.912"), std::string::npos) << "our median NCC";
  EXPECT_NE(html.find("1 / 3"), std::string::npos) << "SCANS' frames kept";
  EXPECT_NE(html.find("1 frame_001.png: not in the stitched component"), std::string::npos);
  EXPECT_NE(html.find("skipped: pto_gen not installed"), std::string::npos);
  EXPECT_NE(html.find("PANORAMA</td><td colspan=\"9\" class=\"missing\">not run"), std::string::npos);
  // The stills' bench is still absent, and says so.
  EXPECT_NE(html.find("Not available: the overlap-consistency bench (bench_real/stills/summary.json"), std::string::npos);
  for (const auto& src : image_sources(html)) EXPECT_TRUE(fs::exists(demo / src)) << "broken link " << src;
}

// The fidelity section: absent, it says so; present, it shows the chart, each step's before and
// after, the oracle's ceiling, the goal's verdict and a row per environment and mode; a broken csv is named, not fatal.
TEST(Report, FidelityShowsTheStepsTheGoalAndEveryRow) {
  E2E_REQUIRE("rt-reference", "report");
  fs::path d = scratch(), demo = fake_demo(d);
  const std::string cmd = bin("rt-reference") + " report " + quote(demo.string()) + " --out " + quote((demo / "report.html").string());
  ASSERT_EQ(run(cmd).code, 0);
  EXPECT_NE(slurp(demo / "report.html").find("Not available: fidelity/fidelity.csv"), std::string::npos);

  const fs::path f = demo / "fidelity";
  fs::create_directories(f);
  std::ofstream(f / "fidelity.csv") << "environment,renderer,mode,flip_mean,rmse,seconds\n"
                                       "sphere,reference,path-traced,0.3144,0.025,2.3\n"
                                       "sphere,realtime,ibl,0.3094,0.024,0.027\n"
                                       "sphere,realtime,seed,0.7339,0.08,0.025\n"
                                       "distance,reference,path-traced,0.3054,0.024,4.1\n"
                                       "distance,realtime,ibl,0.3064,0.024,0.041\n"
                                       "oracle,reference,path-traced,0.0419,0.002,2.3\n"
                                       "oracle,realtime,ibl,0.0603,0.003,0.05\n";
  envmap::write_json_file(f / "fidelity.json", {{"best_realtime", {{"environment", "sphere"}, {"mode", "ibl"}, {"flip_mean", 0.3094},
                                                                    {"frame_time_over_seed", 1.08}}},
                                                {"goal", {{"met", false}}}});
  envmap::write_image(f / "truth.exr", gradient(16, 16, 3));
  envmap::write_image(f / "sphere.reference.exr", gradient(16, 16, 3));
  std::ofstream(f / "fidelity.svg") << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"10\" height=\"10\"></svg>\n";
  ASSERT_EQ(run(cmd).code, 0);
  std::string html = slurp(demo / "report.html");
  EXPECT_EQ(html.find("Not available: fidelity/fidelity.csv"), std::string::npos);
  EXPECT_NE(html.find("src=\"fidelity/fidelity.svg\""), std::string::npos);
  EXPECT_NE(html.find("<b>distance</b> from sphere"), std::string::npos);
  EXPECT_NE(html.find("0.3144 &rarr; 0.3054 / 0.3094 &rarr; 0.3064"), std::string::npos);
  EXPECT_NE(html.find("<b>oracle</b>, not from footage"), std::string::npos);
  EXPECT_NE(html.find("reads 0.0419 / 0.0603"), std::string::npos);
  EXPECT_NE(html.find("<b>missed</b> &mdash; best: sphere / ibl, FLIP 0.3094, frame time 1.08"), std::string::npos);
  EXPECT_NE(html.find("<td>distance</td><td>realtime</td><td>ibl</td><td>0.3064</td>"), std::string::npos);
  // distance.reference.exr is missing: named, the rest of the page stands.
  EXPECT_NE(html.find("distance.reference.exr"), std::string::npos);
  for (const auto& src : image_sources(html)) EXPECT_TRUE(fs::exists(demo / src)) << "broken link " << src;

  std::ofstream(f / "fidelity.csv") << "environment,renderer,mode,flip_mean,rmse,seconds\nsphere,reference,path-traced,x,1,2\n";
  ASSERT_EQ(run(cmd).code, 0);
  EXPECT_NE(slurp(demo / "report.html").find("a field that is not a number"), std::string::npos);
}

TEST(Report, MissingDemoFolderIsOneClearError) {
  E2E_REQUIRE("rt-reference", "report");
  fs::path d = scratch();
  e2e::Result r = run(bin("rt-reference") + " report " + quote((d / "nope").string()) + " --out " + quote((d / "r.html").string()));
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("nope"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(d / "r.html"));
}

// Loads the page in headless Chromium and returns the DOM after the load event.
std::string chromium_dom(const fs::path& html, const fs::path& profile) {
  const std::string common = std::string(kChromium) +
                             " --headless --no-sandbox --disable-gpu --disable-background-networking --disable-component-update"
                             " --disable-sync --no-first-run --virtual-time-budget=10000 --user-data-dir=" +
                             quote(profile.string());
  return run(common + " --dump-dom " + quote("file://" + html.string()), 120).output;
}

TEST(Report, ChromiumLoadsEveryImage) {
  E2E_REQUIRE("rt-reference", "report");
  if (!fs::exists(kChromium)) GTEST_SKIP() << kChromium << " is absent (Debian package chromium; .ci/run installs it)";
  fs::path d = scratch(), demo = fake_demo(d);
  ASSERT_EQ(run(bin("rt-reference") + " report " + quote(demo.string()) + " --out " + quote((demo / "report.html").string())).code, 0);
  std::string dom = chromium_dom(demo / "report.html", d / "profile");
  ASSERT_NE(dom.find("data-broken-images"), std::string::npos) << "the page's load script did not run:\n" << dom.substr(0, 2000);
  EXPECT_NE(dom.find("data-broken-images=\"0\""), std::string::npos) << "some images failed to load";

  // The check has power: a corrupt image is reported as broken.
  std::ofstream(demo / "frames" / "frame_000.png") << "not a png";
  std::string broken = chromium_dom(demo / "report.html", d / "profile2");
  EXPECT_NE(broken.find("data-broken-images=\"1\""), std::string::npos) << "a corrupt PNG went unnoticed";

  // A screenshot for people, next to the test log.
  fs::path shot_dir = kBin.parent_path() / "Testing";
  fs::create_directories(shot_dir);
  const fs::path shot = shot_dir / "report_screenshot.png";
  fs::remove(shot);
  run(std::string(kChromium) + " --headless --no-sandbox --disable-gpu --disable-background-networking --disable-component-update"
                               " --disable-sync --no-first-run --hide-scrollbars --window-size=1280,2400 --user-data-dir=" +
          quote((d / "profile3").string()) + " --screenshot=" + quote(shot.string()) + " " +
          quote("file://" + (demo / "report.html").string()),
      120);
  ASSERT_TRUE(fs::exists(shot)) << "no screenshot written";
  EXPECT_GT(envmap::read_image(shot).width, 0);
}

}  // namespace
