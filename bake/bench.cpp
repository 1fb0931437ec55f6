// `bake bench` and the synthetic pan it runs on (bench.h).
#include "bench.h"

#include <malloc.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iostream>
#include <sstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/stitching.hpp>

#include "cli.h"
#include "color.h"
#include "error.h"
#include "mosaic.h"

namespace envmap {

PanSequence make_pan_sequence(int n, int w, int h, double step, uint32_t seed, double noise) {
  PanSequence s;
  const double f = 0.8 * w;
  s.camera.width = w;
  s.camera.height = h;
  s.camera.fx = s.camera.fy = f;
  s.camera.cx = w / 2.0;
  s.camera.cy = h / 2.0;
  // The texture: a strip wide enough for the pan, plus margins for the tilt.
  const int margin = w / 4;
  const int tw = int(w + step * w * (n - 1)) + 2 * margin, th = h + 2 * margin;
  cv::RNG rng(seed);
  cv::Mat1f lum(th, tw, 0.0f), vein(th, tw, 0.0f);
  for (int scale : {3, 6, 12, 24, 48, 96}) {
    cv::Mat1f coarse(th / scale + 2, tw / scale + 2), up;
    rng.fill(coarse, cv::RNG::UNIFORM, -1.0, 1.0);
    cv::resize(coarse, up, cv::Size(tw, th), 0, 0, cv::INTER_CUBIC);
    lum += up * 0.7f;
  }
  cv::Mat1f vcoarse(th / 40 + 2, tw / 40 + 2), vup;
  rng.fill(vcoarse, cv::RNG::UNIFORM, -1.0, 1.0);
  cv::resize(vcoarse, vup, cv::Size(tw, th), 0, 0, cv::INTER_CUBIC);
  // Veins: thin dark lines along a level set of a smooth field.
  cv::Mat3f tex(th, tw);
  for (int y = 0; y < th; ++y)
    for (int x = 0; x < tw; ++x) {
      const float l = 0.5f + 0.5f * std::tanh(lum(y, x));
      const float v = std::exp(-std::pow(vup(y, x) * 25.0f, 2.0f));
      const float r = (0.15f + 0.7f * l) * (1 - 0.6f * v), g = (0.03f + 0.35f * l * l) * (1 - 0.5f * v),
                  b = (0.03f + 0.25f * l * l) * (1 - 0.3f * v);
      tex(y, x) = cv::Vec3f(r, g, b);
    }
  const cv::Matx33d K(f, 0, w / 2.0, 0, f, h / 2.0, 0, 0, 1);
  std::vector<cv::Matx33d> frame_to_tex;
  for (int i = 0; i < n; ++i) {
    // Pan along x, a slow drift in y, and a little roll and tilt: a general homography.
    const double t = n > 1 ? double(i) / (n - 1) : 0;
    cv::Matx33d R;
    cv::Rodrigues(cv::Vec3d(0.03 * std::sin(2 * CV_PI * t), 0.02 * std::cos(3 * t), 0.04 * std::sin(5 * t)), R);
    const cv::Matx33d T(1, 0, margin + step * w * i, 0, 1, margin + 0.05 * h * std::sin(2 * CV_PI * t), 0, 0, 1);
    const cv::Matx33d H = T * K * R * K.inv();
    frame_to_tex.push_back(H);
    cv::Mat3f img;
    cv::warpPerspective(tex, img, cv::Mat(H), cv::Size(w, h), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_REFLECT);
    cv::Mat3f nz(h, w);
    rng.fill(nz, cv::RNG::NORMAL, 0.0, noise);
    Image out(w, h, 3);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const cv::Vec3f c = img(y, x);
        // Noise on the 8-bit (sRGB) scale, like a sensor.
        glm::vec3 v;
        for (int k = 0; k < 3; ++k) v[k] = srgb_to_linear(std::clamp(linear_to_srgb(c[k]) + nz(y, x)[k], 0.0f, 1.0f));
        out.set_rgb(x, y, v);
      }
    s.frames.push_back(std::move(out));
  }
  for (int i = 0; i < n; ++i) s.to_ref.push_back(frame_to_tex[0].inv() * frame_to_tex[i]);
  return s;
}

namespace {

// Peak resident memory since the last reset_peak_rss() (VmHWM), in MB.
double peak_rss_mb() {
  std::ifstream f("/proc/self/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind("VmHWM:", 0) == 0) return std::strtod(line.c_str() + 6, nullptr) / 1024.0;  // kB
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024.0;
}

// Linux: writing 5 to clear_refs resets VmHWM to the current RSS, so that the peak measured is
// the method's, not that of making its frames.
bool reset_peak_rss() {
  std::ofstream f("/proc/self/clear_refs");
  f << "5";
  f.flush();
  return bool(f);
}

// CPU seconds (user + system) of this process so far: on a loaded machine a steadier figure than
// the wall clock, though it hides how well a method uses both cores.
double cpu_seconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + u.ru_stime.tv_sec + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

// Both ours and the Stitcher's runs start from the same 8-bit frames (converted before timing);
// ours includes finding the validity masks.
nlohmann::json run_ours(const PanSequence& s, const std::vector<cv::Mat3b>& bgr, MosaicMethod method, FeatureType features,
                        bool refine, double work_mp, bool depth) {
  const auto t0 = std::chrono::steady_clock::now();
  MosaicInput in = input_from_bgr(bgr, &s.camera);
  MosaicOptions o;
  o.method = method;
  o.depth = depth;
  o.features.type = features;
  o.refine_matches = refine;
  if (work_mp > 0) o.work_megapixels = work_mp;
  const MosaicResult r = build_mosaic(in, o);
  const double total = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  nlohmann::json j = {{"status", r.ok ? "ok" : r.failure}, {"seconds", total}, {"stages_s", r.times}, {"model", r.model},
                      {"features", feature_type_name(o.features.type)}, {"refine", refine ? "lk" : "none"},
                      {"frames_used", r.used_count()}, {"depth_used", r.depth_used}};
  if (r.ok) {
    std::vector<cv::Matx33d> truth = s.to_ref;
    for (auto& h : truth) h = s.to_ref[r.reference].inv() * h;
    const cv::Size size(s.camera.width, s.camera.height);
    j["corner_error_px"] = corner_error(r.to_ref, truth, size, r.dropped);
    nlohmann::json per = nlohmann::json::array();
    for (size_t i = 0; i < truth.size(); ++i) {
      std::vector<std::string> only(truth.size(), "x");
      only[i] = r.dropped[i];
      per.push_back(r.dropped[i].empty() ? nlohmann::json(corner_error(r.to_ref, truth, size, only)) : nlohmann::json(r.dropped[i]));
    }
    j["corner_error_per_frame_px"] = per;
    j["residual_px"] = r.residual_px;
    j["mosaic_size"] = {r.inpainted.cols, r.inpainted.rows};
  }
  return j;
}

nlohmann::json run_stitcher(const PanSequence& s, const std::vector<cv::Mat3b>& bgr, cv::Stitcher::Mode mode) {
  std::vector<cv::Mat> imgs(bgr.begin(), bgr.end());
  const auto t0 = std::chrono::steady_clock::now();
  cv::Ptr<cv::Stitcher> st = cv::Stitcher::create(mode);
  cv::Mat pano;
  const cv::Stitcher::Status status = st->stitch(imgs, pano);
  const double total = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  nlohmann::json j = {{"status", status == cv::Stitcher::OK ? "ok" : "status " + std::to_string(int(status))}, {"seconds", total}};
  if (status != cv::Stitcher::OK) return j;
  j["mosaic_size"] = {pano.cols, pano.rows};
  // Registration in full-resolution pixels: the cameras are at the work scale. PANORAMA: frame i
  // maps to the panorama by R_i K_i^-1 (rays), so frame i -> frame c0 is K_c0 R_c0^-1 R_i K_i^-1.
  // SCANS: R holds affine maps with K = I that take the stitcher's reference frame to frame i, so
  // i -> c0 is R_c0 R_i^-1 (checked on the pan: the other three orders miss its translations by
  // hundreds of pixels; this one by under 2 px).
  const std::vector<int> comp = st->component();
  const auto cams = st->cameras();
  const double ws = st->workScale();
  const cv::Matx33d S(ws, 0, 0, 0, ws, 0, 0, 0, 1);
  std::vector<cv::Matx33d> est(bgr.size(), cv::Matx33d::eye());
  std::vector<std::string> dropped(bgr.size(), "not in the stitched component");
  if (comp.empty() || comp.size() != cams.size()) return j;
  auto Kd = [](const cv::detail::CameraParams& c) { cv::Mat k; c.K().convertTo(k, CV_64F); return cv::Matx33d(k); };
  auto Rd = [](const cv::detail::CameraParams& c) { cv::Mat r; c.R.convertTo(r, CV_64F); return cv::Matx33d(r); };
  const cv::Matx33d ref = Kd(cams[0]) * Rd(cams[0]).inv();
  for (size_t k = 0; k < comp.size(); ++k) {
    const cv::Matx33d Hw = mode == cv::Stitcher::SCANS ? Rd(cams[0]) * Rd(cams[k]).inv() : ref * Rd(cams[k]) * Kd(cams[k]).inv();
    est[comp[k]] = S.inv() * Hw * S;
    dropped[comp[k]] = "";
  }
  std::vector<cv::Matx33d> truth = s.to_ref;
  for (auto& h : truth) h = s.to_ref[comp[0]].inv() * h;
  j["corner_error_px"] = corner_error(est, truth, cv::Size(s.camera.width, s.camera.height), dropped);
  j["frames_used"] = comp.size();
  return j;
}

// The frames every method gets.
struct BenchFrames {
  PanSequence s;
  std::vector<cv::Mat3b> bgr;
};

BenchFrames make_bench_frames(int n, int w, int h) {
  BenchFrames f;
  f.s = make_pan_sequence(n, w, h);
  for (const Image& im : f.s.frames) f.bgr.push_back(linear_to_bgr8(im));
  std::vector<Image>().swap(f.s.frames);  // only the 8-bit frames are the methods' input
  malloc_trim(0);
  return f;
}

nlohmann::json isolated(int n, int w, int h, const std::function<nlohmann::json(const BenchFrames&)>& job) {
  return run_isolated([&]() -> BenchJob {
    auto frames = std::make_shared<const BenchFrames>(make_bench_frames(n, w, h));
    return [frames, &job] { return job(*frames); };
  });
}

}  // namespace

nlohmann::json run_isolated(const std::function<BenchJob()>& prepare) {
  int fds[2];
  if (pipe(fds) != 0) return {{"status", "pipe failed"}};
  const pid_t pid = fork();
  if (pid < 0) {
    close(fds[0]);
    close(fds[1]);
    return {{"status", "fork failed"}};
  }
  if (pid == 0) {
    close(fds[0]);
    nlohmann::json j;
    try {
      const BenchJob job = prepare();
      const bool reset = reset_peak_rss();
      const double cpu0 = cpu_seconds();
      j = job();
      j["peak_since"] = reset ? "frames made" : "process start (clear_refs not writable)";
      j["cpu_s"] = cpu_seconds() - cpu0;
      j["threads"] = cv::getNumThreads();
    } catch (const std::exception& e) {
      j = {{"status", std::string("error: ") + e.what()}};
    }
    j["peak_rss_mb"] = peak_rss_mb();
    const std::string text = j.dump();
    size_t off = 0;
    while (off < text.size()) {
      const ssize_t k = write(fds[1], text.data() + off, text.size() - off);
      if (k <= 0) break;
      off += size_t(k);
    }
    close(fds[1]);
    _exit(0);
  }
  close(fds[1]);
  std::string text;
  char buf[4096];
  ssize_t k;
  while ((k = read(fds[0], buf, sizeof buf)) > 0) text.append(buf, size_t(k));
  close(fds[0]);
  int st = 0;
  waitpid(pid, &st, 0);
  try {
    return nlohmann::json::parse(text);
  } catch (...) {
    const std::string how = WIFSIGNALED(st) ? "killed by signal " + std::to_string(WTERMSIG(st))
                                            : "exit status " + std::to_string(WEXITSTATUS(st));
    return {{"status", "child failed (" + how + ")"}};
  }
}

namespace {

}  // namespace

std::vector<int> parse_frame_counts(const std::string& list, int max, const std::string& option) {
  std::vector<int> counts;
  std::stringstream ss(list);
  std::string item;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const long v = std::strtol(item.c_str(), &end, 10);
    if (item.empty() || *end || v < 2 || v > max)
      throw Error(option, "expected a comma-separated list of frame counts in [2, " + std::to_string(max) + "], got '" + item + "'");
    counts.push_back(int(v));
  }
  if (counts.empty()) throw Error(option, "expected a comma-separated list of frame counts");
  return counts;
}

cv::Size parse_bench_size(const std::string& size, int max) {
  int w = 0, h = 0;
  if (std::sscanf(size.c_str(), "%dx%d", &w, &h) != 2 || w < 64 || h < 64 || w > max || h > max)
    throw Error("--size", "expected WxH between 64x64 and " + std::to_string(max) + "x" + std::to_string(max));
  return {w, h};
}

namespace {

int run_bench(Args& args) {
  if (args.has("--real")) return run_real_bench(args);
  if (args.flag("--cavity")) return run_cavity_bench(args);
  const std::vector<int> counts = parse_frame_counts(args.get("--frames", "8,25"), 200);
  const cv::Size wh = parse_bench_size(args.get("--size", "1280x720"), 8192);
  const int w = wh.width, h = wh.height;
  const bool no_stitcher = args.flag("--no-stitcher");
  std::vector<std::string> methods;
  {
    std::stringstream ss(args.get("--methods", "seed,global,global-fast,scans,panorama"));
    std::string item;
    while (std::getline(ss, item, ','))
      if (item == "seed" || item == "global" || item == "global-fast" || item == "scans" || item == "panorama") methods.push_back(item);
      else throw Error("--methods", "expected a comma-separated list of seed, global, global-fast, scans, panorama; got '" + item + "'");
  }
  const FeatureType features = parse_feature_type(args.get("--features", "sift"), "--features");
  const bool refine = parse_refine(args.get("--refine", "none"), "--refine");
  const double work_mp = args.get_double("--work-mp", 0, 0.01, 100);
  const bool depth = args.get_on_off("--depth", true);
  auto wanted = [&](const char* m) { return std::find(methods.begin(), methods.end(), m) != methods.end(); };
  args.finish();
  nlohmann::json out = {{"bench", "mosaic"}, {"size", {w, h}}, {"runs", nlohmann::json::array()}};
  for (int n : counts) {
    nlohmann::json run = {{"frames", n}};
    auto ours = [&](MosaicMethod m, FeatureType type, bool lk) {
      return isolated(n, w, h, [&](const BenchFrames& f) { return run_ours(f.s, f.bgr, m, type, lk, work_mp, depth); });
    };
    auto stitcher = [&](cv::Stitcher::Mode m) {
      return isolated(n, w, h, [&](const BenchFrames& f) { return run_stitcher(f.s, f.bgr, m); });
    };
    if (wanted("seed")) run["seed"] = ours(MosaicMethod::kSeed, features, false);
    if (wanted("global")) run["global"] = ours(MosaicMethod::kGlobal, features, refine);
    // ORB, as SCANS uses, with the Lucas-Kanade refinement: for scenes a homography fits exactly.
    if (wanted("global-fast")) run["global_fast"] = ours(MosaicMethod::kGlobal, FeatureType::kOrb, true);
    if (!no_stitcher && wanted("scans")) run["stitcher_scans"] = stitcher(cv::Stitcher::SCANS);
    if (!no_stitcher && wanted("panorama")) run["stitcher_panorama"] = stitcher(cv::Stitcher::PANORAMA);
    // The goal's ratios, from this run: Stitcher SCANS' seconds over ours, and its corner error over
    // ours; only where both registered every frame (an error over fewer frames compares nothing).
    auto all_frames = [&](const char* key) {
      return run.contains(key) && run[key].contains("corner_error_px") && run[key].value("frames_used", 0) == n;
    };
    if (all_frames("stitcher_scans"))
      for (const char* key : {"global", "global_fast"}) {
        if (!all_frames(key)) continue;
        nlohmann::json& g = run[key];
        const nlohmann::json& sc = run["stitcher_scans"];
        g["speedup_vs_scans"] = sc["seconds"].get<double>() / g["seconds"].get<double>();
        g["error_ratio_vs_scans"] = sc["corner_error_px"].get<double>() / std::max(1e-9, g["corner_error_px"].get<double>());
      }
    out["runs"].push_back(run);
  }
  std::cout << out.dump() << "\n";
  return 0;
}

CommandRegistration reg{{"bench", "mosaic speed, memory and registration error against OpenCV's Stitcher (JSON)",
    "[--frames 8,25] [--size 1280x720] [--methods seed,global,global-fast,scans,panorama] [--features sift|akaze|orb]\n"
    "[--refine none|lk] [--work-mp MP] [--depth on|off] [--no-stitcher]\n"
    "Synthetic pans (exact homographies) of each frame count; the seed and global methods (with\n"
    "--features, default sift; global with --refine, default none), global-fast (orb with the lk\n"
    "refinement) and\n"
    "cv::Stitcher SCANS and PANORAMA on the same frames, each in its own process: seconds, time per\n"
    "stage, CPU seconds, peak resident memory (VmHWM from when the frames exist), mean corner\n"
    "registration error. The global entries carry speedup_vs_scans and error_ratio_vs_scans (SCANS'\n"
    "seconds and corner error over ours, this run) where both registered every frame. One JSON line.\n"
    "\n"
    "bake bench --real DIR|VIDEO [--count 8|N,N,...] [--camera FILE] [--methods global,scans,panorama,hugin] [--out DIR]\n"
    "Real footage, no truth: a `bake frames` folder, a folder of images, or a video (sampled into\n"
    "--count frames as `bake frames` does). Per method (ours global, Stitcher SCANS and PANORAMA, each\n"
    "in its own process; Hugin (cpfind, autooptimiser, nona, enblend) only where hugin-tools and\n"
    "enblend are installed, else skipped; see bake/README.md): frames kept and\n"
    "dropped with reasons, seconds, solid angle covered (sr; ours through the reference camera's K,\n"
    "PANORAMA on its spherical canvas under its own focal, SCANS omitted: affine), and overlap\n"
    "consistency: NCC of each pair of warped frames in their overlap (from each method's own warps;\n"
    "NCC is gain-invariant), per pair and the median, plus ours and each peer's median over the pairs\n"
    "both measured (shared_pairs); coverage_frames: the union of the warped frames over their mean.\n"
    "One JSON line; with --out, DIR/summary.json too. --count 6,8,16,... (a video): each count in\n"
    "turn, and one JSON line with, per count and method, the frames kept and\n"
    "dropped, seconds and median NCC (each method's own, over the pairs it kept), and per method\n"
    "counts_dropping_frames: the counts at which it failed or did not keep every frame.\n"
    "\n"
    "bake bench --cavity [--frames 8,25] [--size 640x480] [--instruments 2] [--seed 1] [--depth on|off] [--out DIR]\n"
    "The global method on `bake synth --cavity` sequences (made in memory, not timed): frames kept,\n"
    "median and p95 angular error of each mosaic pixel's direction from the reference camera\n"
    "against the truth, instrument pixels left (share of the mosaic that differs from an oracle fusion\n"
    "of the same frames with the true instrument masks left out; with and without the instrument\n"
    "removal; see bake/README.md), instrument and highlight reach (upper bounds), overlap NCC.\n"
    "--depth off: the global method without its depth stage (bake mosaic --depth off), to compare.",
    {"--no-stitcher", "--cavity"}, run_bench}};

}  // namespace
}  // namespace envmap
