// `bake bench --real DIR|VIDEO` and `bake bench --cavity` (bench.h): the methods on real footage,
// measured without truth, and on the synthetic cavity against its exact truth.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/stitching.hpp>
#include <opencv2/stitching/detail/util.hpp>

#include "bench.h"
#include "bench_measures.h"
#include "cli.h"
#include "error.h"
#include "frames.h"
#include "image.h"
#include "mosaic.h"
#include "mosaic_blend.h"
#include "synth_cavity.h"

namespace fs = std::filesystem;

namespace envmap {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// Pairs overlapping by less than this part of a frame are left out: a sliver's NCC says little.
constexpr double kMinOverlapFraction = 0.02;

long long min_overlap_px(const MosaicInput& in) {
  return (long long)(kMinOverlapFraction * in.frames[0].image.size().area());
}

nlohmann::json pairs_json(const std::vector<PairConsistency>& pairs) {
  nlohmann::json per = nlohmann::json::array();
  for (const auto& p : pairs) per.push_back({{"i", p.i}, {"j", p.j}, {"pixels", p.pixels}, {"ncc", p.ncc}});
  const double med = median_ncc(pairs);
  return {{"median_ncc", std::isfinite(med) ? nlohmann::json(med) : nlohmann::json(nullptr)}, {"pairs", per}};
}

nlohmann::json dropped_json(const MosaicInput& in, const std::vector<std::string>& dropped) {
  nlohmann::json d = nlohmann::json::object();
  for (size_t i = 0; i < dropped.size(); ++i)
    if (!dropped[i].empty()) d[std::to_string(i) + " " + in.frames[i].name] = dropped[i];
  return d;
}

// Our global method, with the measures every method gets, from its own warps.
nlohmann::json run_ours(const MosaicInput& in, MosaicResult* keep = nullptr, bool depth = true) {
  const auto t0 = Clock::now();
  MosaicOptions o;
  o.method = MosaicMethod::kGlobal;
  o.depth = depth;
  MosaicResult r = build_mosaic(in, o);
  nlohmann::json j = {{"status", r.ok ? "ok" : r.failure}, {"seconds", since(t0)}, {"stages_s", r.times}, {"model", r.model},
                      {"notes", r.notes}};
  if (!r.ok) {
    j["frames_kept"] = 0;
    return j;
  }
  j["frames_kept"] = r.used_count();
  j["depth_used"] = r.depth_used;
  j["dropped"] = dropped_json(in, r.dropped);
  j["reference"] = r.reference;
  const auto t1 = Clock::now();
  const std::vector<FrameMaps> maps = frame_maps(r, in.frames[0].image.size());
  const std::vector<WarpedFrame> warped = warp_frames(in, maps);
  j["overlap"] = pairs_json(overlap_consistency(warped, min_overlap_px(in)));
  j["coverage_frames"] = coverage_in_frames(warped);
  const cv::Matx33d K = camera_matrix(in, r.focal_px);
  j["solid_angle_sr"] = plane_solid_angle(r.coverage, K.inv() * r.canvas_from_ref.inv());
  j["solid_angle_from"] = std::string("the mosaic's coverage (raw canvas) through the reference camera's K, f = ") +
                          std::to_string(int(std::lround(r.focal_px))) + " px" + (r.focal_estimated ? " (estimated)" : " (given)");
  j["measure_s"] = since(t1);
  if (keep) *keep = std::move(r);
  return j;
}

// The Stitcher's own warps, rebuilt from its cameras the way composePanorama applies them at the
// original resolution: K and the warper's scale (the median focal) from work to full pixels.
// Checked against the panorama: the union of the warped frames must be its size.
nlohmann::json run_stitcher(const MosaicInput& in, cv::Stitcher::Mode mode) {
  std::vector<cv::Mat> imgs, masks;
  for (const MosaicFrame& f : in.frames) {
    imgs.push_back(f.image);
    masks.push_back(f.mask);
  }
  const auto t0 = Clock::now();
  cv::Ptr<cv::Stitcher> st = cv::Stitcher::create(mode);
  cv::Mat pano;
  cv::Stitcher::Status status;
  try {
    status = st->stitch(imgs, masks, pano);
  } catch (const cv::Exception& e) {
    return {{"status", "exception: " + std::string(e.what()).substr(0, 160)}, {"seconds", since(t0)}, {"frames_kept", 0}};
  }
  nlohmann::json j = {{"status", status == cv::Stitcher::OK ? "ok" : "status " + std::to_string(int(status))},
                      {"seconds", since(t0)}, {"masks", "the same validity masks as ours (feature detection)"}};
  if (status != cv::Stitcher::OK) {
    j["frames_kept"] = 0;
    return j;
  }
  const std::vector<int> comp = st->component();
  const auto cams = st->cameras();
  if (comp.size() != cams.size() || comp.empty()) {
    j["status"] = "no cameras after stitching";
    return j;
  }
  j["frames_kept"] = comp.size();
  std::vector<std::string> dropped(in.frames.size(), "not in the stitched component (the Stitcher names no reason)");
  for (int c : comp) dropped[c] = "";
  j["dropped"] = dropped_json(in, dropped);
  const auto t1 = Clock::now();
  const double ws = st->workScale();
  std::vector<double> focals;
  for (const auto& c : cams) focals.push_back(c.focal);
  std::sort(focals.begin(), focals.end());
  const size_t m = focals.size() / 2;
  const double scale = (focals.size() % 2 ? focals[m] : 0.5 * (focals[m - 1] + focals[m])) / ws;
  cv::Ptr<cv::detail::RotationWarper> warper = st->warper()->create(float(scale));
  std::vector<WarpedFrame> warped;
  std::vector<cv::Point> corners;
  std::vector<cv::Size> sizes;
  for (size_t k = 0; k < comp.size(); ++k) {
    cv::detail::CameraParams c = cams[k];
    c.focal /= ws;
    c.ppx /= ws;
    c.ppy /= ws;
    cv::Mat K, R;
    c.K().convertTo(K, CV_32F);
    c.R.convertTo(R, CV_32F);
    const MosaicFrame& f = in.frames[comp[k]];
    cv::Mat1b grey8;
    cv::cvtColor(f.image, grey8, cv::COLOR_BGR2GRAY);
    cv::Mat1f grey;
    grey8.convertTo(grey, CV_32F);
    WarpedFrame w;
    w.frame = comp[k];
    cv::Mat wg, wm;
    w.corner = warper->warp(grey, K, R, cv::INTER_LINEAR, cv::BORDER_REFLECT, wg);
    warper->warp(inner_mask(f.mask), K, R, cv::INTER_NEAREST, cv::BORDER_CONSTANT, wm);
    w.grey = wg;
    w.mask = wm;
    corners.push_back(w.corner);
    sizes.push_back(wm.size());
    warped.push_back(std::move(w));
  }
  const cv::Rect all = cv::detail::resultRoi(corners, sizes);
  j["warps_check"] = {{"union_of_warps", {all.width, all.height}}, {"panorama", {pano.cols, pano.rows}},
                      {"agree", std::abs(all.width - pano.cols) <= 2 && std::abs(all.height - pano.rows) <= 2}};
  j["overlap"] = pairs_json(overlap_consistency(warped, min_overlap_px(in)));
  j["coverage_frames"] = coverage_in_frames(warped);
  if (mode == cv::Stitcher::PANORAMA) {
    cv::Mat1b cover(all.size(), 0);
    for (const WarpedFrame& w : warped) {
      cv::Mat1b c = cover(cv::Rect(w.corner - all.tl(), w.mask.size()));
      c |= w.mask;
    }
    j["solid_angle_sr"] = spherical_solid_angle(cover, all.tl(), scale);
    j["solid_angle_from"] = "the union of its warped frames on its spherical canvas, under its own estimated focal (median " +
                            std::to_string(int(std::lround(scale))) + " px)";
  } else {
    j["solid_angle_sr"] = nullptr;
    j["solid_angle_from"] = "omitted: SCANS' model is affine with no camera, so its canvas pixels have no directions";
  }
  j["measure_s"] = since(t1);
  return j;
}

bool on_path(const char* program) {
  const std::string cmd = std::string("command -v ") + program + " >/dev/null 2>&1";
  return std::system(cmd.c_str()) == 0;
}

// Removes a scratch folder (extracted frames, Hugin's project) when the bench ends (and only that folder).
struct Scratch {
  fs::path dir;
  ~Scratch() {
    std::error_code ec;
    if (!dir.empty()) fs::remove_all(dir, ec);
  }
};

std::string file_text(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

const char* const kHuginTools[] = {"pto_gen", "cpfind", "cpclean", "pto_var", "autooptimiser", "pano_modify", "nona", "enblend", "verdandi"};

std::string hugin_missing() {
  for (const char* p : kHuginTools)
    if (!on_path(p)) return p;
  return "";
}

// The last non-empty line of a log (why a step failed).
std::string last_line(const fs::path& log) {
  std::istringstream text(file_text(log));
  std::string line, last;
  while (std::getline(text, line))
    if (line.find_first_not_of(" \t\r") != std::string::npos) last = line;
  return last.substr(0, 200);
}

// Runs one Hugin step in `dir`, its output into `log`; false when it fails.
bool hugin_step(const fs::path& dir, const std::string& cmd, const std::string& log) {
  const std::string line = "cd '" + dir.string() + "' && " + cmd + " >>'" + log + "' 2>&1";
  return std::system(line.c_str()) == 0;
}

// Hugin's frames kept: the largest set of images its control points (c lines, after cpclean)
// connect; the rest have nothing that places them.
std::vector<bool> hugin_connected(const fs::path& pto, int n) {
  std::vector<int> parent(n);
  for (int i = 0; i < n; ++i) parent[i] = i;
  std::function<int(int)> root = [&](int i) { return parent[i] == i ? i : parent[i] = root(parent[i]); };
  std::istringstream text(file_text(pto));
  std::string line;
  while (std::getline(text, line)) {
    if (line.rfind("c ", 0) != 0) continue;
    int a = -1, b = -1;
    std::istringstream ls(line);
    std::string tok;
    while (ls >> tok) {
      if (tok.size() > 1 && tok[0] == 'n') a = std::atoi(tok.c_str() + 1);
      if (tok.size() > 1 && tok[0] == 'N') b = std::atoi(tok.c_str() + 1);
    }
    if (a >= 0 && b >= 0 && a < n && b < n) parent[root(a)] = root(b);
  }
  std::vector<int> size(n, 0);
  for (int i = 0; i < n; ++i) ++size[root(i)];
  const int best = int(std::max_element(size.begin(), size.end()) - size.begin());
  std::vector<bool> kept(n);
  for (int i = 0; i < n; ++i) kept[i] = root(i) == best && size[best] > 1;
  return kept;
}

// The p line's canvas: equirect width (px for 360 deg) and the crop's left and top, or false.
bool hugin_canvas(const fs::path& pto, double& width, cv::Point& crop) {
  std::istringstream text(file_text(pto));
  std::string line;
  while (std::getline(text, line)) {
    if (line.rfind("p ", 0) != 0) continue;
    std::istringstream ls(line);
    std::string tok;
    bool equirect = false;
    int l = 0, t = 0, r = 0, bo = 0;
    while (ls >> tok) {
      if (tok == "f2") equirect = true;
      if (tok[0] == 'w') width = std::atof(tok.c_str() + 1);
      if (tok[0] == 'S' && std::sscanf(tok.c_str() + 1, "%d,%d,%d,%d", &l, &r, &t, &bo) == 4) crop = {l, t};
    }
    return equirect && width > 0;
  }
  return false;
}

// Hugin as the issue used it: pto_gen, cpfind --multirow, cpclean, autooptimiser over yaw, pitch,
// roll and translation, pano_modify (canvas and crop), nona into one layer per frame, enblend.
// The frames go in as RGBA with our validity masks as alpha (eroded as for the others), so every
// method sees the same pixels; nona's layers (full canvas, alpha = where the frame landed) are
// Hugin's own warps. Only where hugin-tools is installed: it is not a build dependency.
nlohmann::json run_hugin(const MosaicInput& in) {
  const fs::path dir = fs::temp_directory_path() / ("envmap_bench_hugin_" + std::to_string(getpid()));
  Scratch scratch{dir};
  fs::remove_all(dir);
  fs::create_directories(dir);
  const int n = int(in.frames.size());
  std::string names;
  for (int i = 0; i < n; ++i) {
    cv::Mat4b rgba;
    cv::cvtColor(in.frames[i].image, rgba, cv::COLOR_BGR2BGRA);
    const cv::Mat1b inner = inner_mask(in.frames[i].mask);
    cv::insertChannel(inner, rgba, 3);
    const std::string name = "f" + std::to_string(1000 + i) + ".png";
    if (!cv::imwrite((dir / name).string(), rgba)) return {{"status", "cannot write " + (dir / name).string()}, {"frames_kept", 0}};
    names += " " + name;
  }
  // Field of view: the camera's when known, else the 70 deg our estimator falls back to.
  const double hfov = in.camera_known ? 2 * std::atan(in.camera.width / (2 * in.camera.fx)) * 180 / CV_PI : 70.0;
  const std::string log = (dir / "hugin.log").string();
  const auto t0 = Clock::now();
  nlohmann::json j = {{"hfov_deg", hfov}, {"hfov_from", in.camera_known ? "the camera" : "fixed 70 deg (no camera given)"}};
  const std::vector<std::pair<std::string, std::string>> steps = {
      {"pto_gen", "pto_gen -o p.pto -f " + std::to_string(hfov) + names},
      {"cpfind", "cpfind --multirow -o p.pto p.pto"},
      {"cpclean", "cpclean -o p.pto p.pto"},
      {"pto_var", "pto_var --opt y,p,r,TrX,TrY,TrZ -o p.pto p.pto"},
      {"autooptimiser", "autooptimiser -n -o p.pto p.pto"},
      {"pano_modify", "pano_modify --canvas=AUTO --crop=AUTO -o p.pto p.pto"},
      // Full-canvas layers (no r:CROP): OpenCV does not read TIFF offsets.
      {"sed", "sed -i 's/ r:CROP//' p.pto"},
      {"nona", "nona -m TIFF_m -o layer p.pto"}};
  for (const auto& [name, cmd] : steps)
    if (!hugin_step(dir, cmd, log)) {
      j["status"] = name + " failed: " + last_line(log);
      j["seconds"] = since(t0);
      j["frames_kept"] = 0;
      return j;
    }
  j["seconds_to_warps"] = since(t0);
  std::string layers;
  const std::vector<bool> kept = hugin_connected(dir / "p.pto", n);
  for (int i = 0; i < n; ++i)
    if (kept[i]) layers += " " + cv::format("layer%04d.tif", i);
  // enblend refuses frames that overlap almost entirely (the lapchole stills): verdandi then, as
  // Hugin's own assistant falls back to.
  bool blended = !layers.empty() && hugin_step(dir, "enblend -o pano.tif" + layers, log);
  j["blender"] = "enblend";
  if (!blended && !layers.empty()) {
    j["enblend"] = last_line(log);
    j["blender"] = "verdandi";
    blended = hugin_step(dir, "verdandi -o pano.tif" + layers, log);
  }
  j["seconds"] = since(t0);
  j["status"] = blended ? "ok" : j["blender"].get<std::string>() + " failed: " + last_line(log);
  int count = 0;
  std::vector<std::string> dropped(n);
  for (int i = 0; i < n; ++i) {
    count += kept[i];
    if (!kept[i]) dropped[i] = "no control points connect it to the other frames (cpfind, cpclean)";
  }
  j["frames_kept"] = count;
  j["dropped"] = dropped_json(in, dropped);
  const auto t1 = Clock::now();
  std::vector<WarpedFrame> warped;
  for (int i = 0; i < n; ++i) {
    if (!kept[i]) continue;
    const cv::Mat layer = cv::imread((dir / cv::format("layer%04d.tif", i)).string(), cv::IMREAD_UNCHANGED);
    if (layer.empty() || layer.channels() != 4 || layer.depth() != CV_8U) {
      j["status"] = "nona's layer " + std::to_string(i) + " is not 8-bit RGBA";
      return j;
    }
    std::vector<cv::Mat> ch;
    cv::split(layer, ch);
    cv::Mat bgr, grey;
    cv::merge(std::vector<cv::Mat>{ch[0], ch[1], ch[2]}, bgr);
    cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
    WarpedFrame w;
    w.frame = i;
    grey.convertTo(w.grey, CV_32F);
    w.mask = ch[3] > 127;
    warped.push_back(std::move(w));
  }
  j["overlap"] = pairs_json(overlap_consistency(warped, min_overlap_px(in)));
  j["coverage_frames"] = coverage_in_frames(warped);
  double width = 0;
  cv::Point crop;
  if (!warped.empty() && hugin_canvas(dir / "p.pto", width, crop)) {
    cv::Mat1b cover(warped[0].mask.size(), uchar(0));
    for (const WarpedFrame& w : warped) cover |= w.mask;
    j["solid_angle_sr"] = spherical_solid_angle(cover, crop, width / (2 * CV_PI));
    j["solid_angle_from"] = "the union of nona's layers on its equirectangular canvas, under the field of view it was given";
  } else {
    j["solid_angle_sr"] = nullptr;
    j["solid_angle_from"] = "omitted: the panorama is not equirectangular";
  }
  j["measure_s"] = since(t1);
  j["cpu_note"] = "cpu_s and peak_rss_mb are the bench process's own, not Hugin's tools'";
  return j;
}

std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) out.push_back(item);
  return out;
}

// A child's "error: ..." (a bad input) as the one line the command fails with.
void rethrow_child_error(const nlohmann::json& j) {
  const std::string status = j.value("status", "");
  if (status.rfind("error: ", 0) == 0) throw Error("", status.substr(7));
  if (status.rfind("child failed", 0) == 0) throw Error("bench", status);
}

std::vector<std::pair<int, int>> pair_keys(const nlohmann::json& m) {
  std::vector<std::pair<int, int>> k;
  for (const auto& p : m["overlap"]["pairs"]) k.emplace_back(p["i"].get<int>(), p["j"].get<int>());
  return k;  // sorted: overlap_consistency orders them
}

double median_over(const nlohmann::json& m, const std::vector<std::pair<int, int>>& keys) {
  std::vector<PairConsistency> sel;
  for (const auto& p : m["overlap"]["pairs"])
    if (std::binary_search(keys.begin(), keys.end(), std::make_pair(p["i"].get<int>(), p["j"].get<int>())))
      sel.push_back({p["i"].get<int>(), p["j"].get<int>(), p["pixels"].get<long long>(), p["ncc"].get<double>()});
  return median_ncc(sel);
}

// Ours against each peer on the pairs both measured (both kept the two frames and they overlap):
// the only NCC figures that compare, since a method that drops the hard frames drops their pairs.
nlohmann::json versus_ours(const nlohmann::json& runs) {
  nlohmann::json out = nlohmann::json::object();
  if (!runs.contains("global") || !runs["global"].contains("overlap")) return out;
  const nlohmann::json& ours = runs["global"];
  const auto mine = pair_keys(ours);
  for (const auto& [name, m] : runs.items()) {
    if (name == "global" || !m.contains("overlap")) continue;
    const auto theirs = pair_keys(m);
    std::vector<std::pair<int, int>> both;
    std::set_intersection(mine.begin(), mine.end(), theirs.begin(), theirs.end(), std::back_inserter(both));
    nlohmann::json v = {{"pairs", both.size()}};
    for (const auto& [who, run] : {std::pair<std::string, const nlohmann::json*>{"global", &ours}, {name, &m}}) {
      const double med = median_over(*run, both);
      v["median_ncc_" + who] = std::isfinite(med) ? nlohmann::json(med) : nlohmann::json(nullptr);
    }
    out[name] = v;
  }
  return out;
}

void write_summary(const std::string& out_dir, const nlohmann::json& j) {
  if (out_dir.empty()) return;
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (!fs::is_directory(out_dir)) throw Error(out_dir, "cannot create the output folder");
  write_text_file(fs::path(out_dir) / "summary.json", j.dump(2) + "\n");
}

}  // namespace

namespace {
struct RealBenchOptions {
  bool has_camera = false;
  fs::path camera;
  std::vector<std::string> methods;
};

// One count: the frames (a video sampled into `count` as `bake frames` samples it; a folder's, all
// of them) through every method asked for, each in a child of its own.
nlohmann::json real_bench(const std::string& source, int count, const RealBenchOptions& o) {
  auto wanted = [&](const char* m) { return std::find(o.methods.begin(), o.methods.end(), m) != o.methods.end(); };
  nlohmann::json out = {{"bench", "mosaic_real"}, {"input", source}};
  // A video is sampled as `bake frames` samples it (into a scratch folder), in a child of its own:
  // the parent stays free of OpenCV's thread pool (run_isolated).
  Scratch scratch;
  std::string frames_source = source;
  if (!fs::is_directory(source)) {
    scratch.dir = fs::temp_directory_path() / ("envmap_bench_frames_" + std::to_string(getpid()));
    fs::remove_all(scratch.dir);
    const fs::path dir = scratch.dir;
    const nlohmann::json ex = run_isolated([&]() -> BenchJob {
      FramesOptions fo;
      fo.count = count;
      const FramesResult fr = extract_frames(source, dir, fo);
      return [fr] { return nlohmann::json{{"status", "ok"}, {"frames", fr.to_json()}}; };
    });
    rethrow_child_error(ex);
    out["frames_extracted"] = ex["frames"];
    frames_source = dir.string();
  }
  auto load = [&] {
    MosaicInput in = load_mosaic_input({frames_source}, o.has_camera ? &o.camera : nullptr, count);
    undistort_input(in);
    return std::make_shared<const MosaicInput>(std::move(in));
  };
  const nlohmann::json names = run_isolated([&]() -> BenchJob {
    auto in = load();
    return [in] {
      nlohmann::json n = nlohmann::json::array();
      for (const auto& f : in->frames) n.push_back(f.name);
      return nlohmann::json{{"status", "ok"}, {"names", n}, {"camera_known", in->camera_known},
                            {"size", {in->frames[0].image.cols, in->frames[0].image.rows}}};
    };
  });
  rethrow_child_error(names);
  out["frames"] = names["names"];
  out["size"] = names["size"];
  out["camera_known"] = names["camera_known"];
  nlohmann::json runs = nlohmann::json::object();
  auto with_input = [&](const std::function<nlohmann::json(const MosaicInput&)>& job) {
    return run_isolated([&]() -> BenchJob {
      auto in = load();
      return [in, &job] { return job(*in); };
    });
  };
  if (wanted("global")) runs["global"] = with_input([](const MosaicInput& in) { return run_ours(in); });
  if (wanted("scans")) runs["stitcher_scans"] = with_input([](const MosaicInput& in) { return run_stitcher(in, cv::Stitcher::SCANS); });
  if (wanted("panorama"))
    runs["stitcher_panorama"] = with_input([](const MosaicInput& in) { return run_stitcher(in, cv::Stitcher::PANORAMA); });
  if (wanted("hugin")) {
    const std::string missing = hugin_missing();
    if (!missing.empty()) runs["hugin"] = {{"status", "skipped: " + missing + " not installed (Debian hugin-tools, enblend)"}};
    else runs["hugin"] = with_input([](const MosaicInput& in) { return run_hugin(in); });
  }
  out["methods"] = runs;
  out["shared_pairs"] = versus_ours(runs);
  out["min_overlap_fraction"] = kMinOverlapFraction;
  return out;
}

// Several counts: each count's bench in turn, summarised (summarize_count_sweep).
nlohmann::json count_sweep(const std::string& source, const std::vector<int>& counts, const RealBenchOptions& o) {
  std::vector<std::pair<int, nlohmann::json>> runs;
  for (int count : counts) runs.emplace_back(count, real_bench(source, count, o));
  nlohmann::json out = summarize_count_sweep(runs);
  out["input"] = source;
  return out;
}
}  // namespace

nlohmann::json summarize_count_sweep(const std::vector<std::pair<int, nlohmann::json>>& runs) {
  nlohmann::json out_runs = nlohmann::json::array(), dropping = nlohmann::json::object();
  for (const auto& [count, one] : runs) {
    const int frames = int(one["frames"].size());
    nlohmann::json methods = nlohmann::json::object();
    for (const auto& [name, m] : one["methods"].items()) {
      const std::string status = m.value("status", "");
      nlohmann::json s = {{"status", status}};
      for (const char* k : {"frames_kept", "dropped", "seconds"})
        if (m.contains(k)) s[k] = m[k];
      if (m.contains("overlap")) s["median_ncc"] = m["overlap"].value("median_ncc", nlohmann::json());
      methods[name] = s;
      if (status.rfind("skipped", 0) == 0) continue;  // not run: neither kept nor dropped
      // A failed run (whether or not it says how many it kept) dropped the frames too.
      const bool all = status == "ok" && m.contains("frames_kept") && m["frames_kept"].get<int>() >= frames;
      if (!dropping.contains(name)) dropping[name] = nlohmann::json::array();
      if (!all) dropping[name].push_back(count);
    }
    out_runs.push_back({{"count", count}, {"frames", frames}, {"methods", methods}});
  }
  return {{"bench", "mosaic_real_counts"}, {"runs", out_runs}, {"counts_dropping_frames", dropping}};
}

int run_real_bench(Args& args) {
  const std::string source = args.require("--real");
  const std::vector<int> counts = parse_frame_counts(args.get("--count", "8"), 200, "--count");
  RealBenchOptions o;
  o.has_camera = args.has("--camera");
  o.camera = args.get("--camera", "");
  const std::string out_dir = args.get("--out", "");
  o.methods = split_list(args.get("--methods", "global,scans,panorama,hugin"));
  for (const auto& m : o.methods)
    if (m != "global" && m != "scans" && m != "panorama" && m != "hugin")
      throw Error("--methods", "expected a comma-separated list of global, scans, panorama, hugin; got '" + m + "'");
  args.finish();
  if (!fs::exists(source)) throw Error(source, "no such file or folder");
  if (counts.size() > 1 && fs::is_directory(source))
    throw Error("--count", "several counts need a video: a folder's frames are all used, whatever the count");
  const nlohmann::json out = counts.size() == 1 ? real_bench(source, counts[0], o) : count_sweep(source, counts, o);
  write_summary(out_dir, out);
  std::cout << out.dump() << "\n";
  return 0;
}

namespace {

cv::Mat1b to_mask(const Image& m) {
  cv::Mat1b out(m.height, m.width);
  for (int y = 0; y < m.height; ++y)
    for (int x = 0; x < m.width; ++x) out(y, x) = m.at(x, y, 0) > 0.5f ? 255 : 0;
  return out;
}

// Masks on the frames' distorted pixels -> undistorted, exactly as the frames are (undistort_input).
std::vector<cv::Mat1b> undistort_masks(const Intrinsics& camera, const std::vector<cv::Mat1b>& masks) {
  MosaicInput m;
  m.camera = camera;
  m.camera_known = true;
  for (const auto& k : masks) m.frames.push_back({"", cv::Mat3b(k.size(), cv::Vec3b(0, 0, 0)), k.clone()});
  undistort_input(m);
  std::vector<cv::Mat1b> out;
  for (const auto& f : m.frames) out.push_back(f.mask);
  return out;
}

nlohmann::json angles_json(const AngleStats& a) {
  return {{"samples", a.samples}, {"median_deg", a.median_deg}, {"p95_deg", a.p95_deg}, {"max_deg", a.max_deg}};
}

// The kept frames fused again from the registration in `r` (same maps, fields, gains and canvas),
// with or without the instrument removal and leaving out `exclude` (per frame, frame pixels).
BlendedMosaic refuse(const MosaicInput& in, const MosaicResult& r, bool remove, const std::vector<cv::Mat1b>& exclude) {
  MosaicOptions o;
  o.method = MosaicMethod::kGlobal;
  o.remove_instruments = remove;
  std::vector<bool> active;
  for (const std::string& d : r.dropped) active.push_back(d.empty());
  return blend_frames(in, {r.to_ref, r.local, active, r.channel_gains, exclude}, o);
}

// What is left of the instruments in the output: the mosaic against an oracle fusion of the same
// kept frames with the true instrument masks (dilated 2 px: the undistortion's and the warp's
// interpolation mix an instrument's edge into its neighbours) left out, for the default (removal
// on) and with the removal off. Only pixels within 4 px of where an instrument pixel lands
// (`reach`) can show one; a difference farther away is the removal's harm to the rest of the
// mosaic, counted apart, and there apart again on the true highlights' reach (`highlights`; a
// moving highlight removed is no harm, but there is no truth for it here).
nlohmann::json instruments_left(const MosaicInput& in, const MosaicResult& r, const std::vector<cv::Mat1b>& instruments,
                                const cv::Mat1b& reach, const cv::Mat1b& highlights) {
  constexpr int kThreshold = 8;  // levels of 255: sRGB-coded, a difference a viewer sees on tissue
  std::vector<cv::Mat1b> exclude;
  for (const cv::Mat1b& m : instruments) {
    cv::Mat1b d;
    cv::dilate(m, d, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(5, 5)));
    exclude.push_back(d);
  }
  const BlendedMosaic oracle = refuse(in, r, false, exclude);
  cv::Mat1b near;
  cv::dilate(reach, near, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(9, 9)));
  const cv::Mat1b elsewhere = ~near, off_highlights = elsewhere & ~highlights;
  auto share = [](const cv::Mat1b& part, const cv::Mat1b& whole) {
    const int n = cv::countNonZero(whole);
    return n ? double(cv::countNonZero(part & whole)) / n : 0.0;
  };
  auto measures = [&](const cv::Mat3b& raw, const cv::Mat1b& coverage) {
    nlohmann::json m = nlohmann::json::object();
    for (int t : {4, kThreshold, 16, 32})
      m["left_at_" + std::to_string(t)] = share(differing_pixels(raw, coverage, oracle.raw, oracle.coverage, t) & near, coverage);
    m["left"] = m["left_at_" + std::to_string(kThreshold)];
    m["left_unseen"] = share(coverage & ~oracle.coverage & near, coverage);
    const cv::Mat1b differs = differing_pixels(raw, coverage, oracle.raw, oracle.coverage, kThreshold);
    m["changed_elsewhere"] = share(differs, coverage & elsewhere);
    m["changed_elsewhere_off_highlights"] = share(differs, coverage & off_highlights);
    m["holes"] = share(oracle.coverage & ~coverage, oracle.coverage);
    return m;
  };
  const BlendedMosaic keep = refuse(in, r, false, {});
  nlohmann::json j;
  j["instrument_pixels_left"] = measures(r.raw, r.coverage)["left"];
  j["instruments_left"] = {{"default", measures(r.raw, r.coverage)}, {"removal_off", measures(keep.raw, keep.coverage)},
                           {"threshold", kThreshold}, {"removed_frame_pixels", r.instrument_pixels},
                           {"from", "left: share of the mosaic's covered pixels (raw canvas) within 4 px of where an instrument pixel "
                                    "lands, where it is covered and the oracle (the same kept frames, maps, gains and canvas, fused with the "
                                    "true instrument masks dilated 2 px left out) is not, or differs by more than `threshold` levels of 255 in "
                                    "a channel; changed_elsewhere: share of the covered pixels farther away that differ so (the removal's "
                                    "harm), _off_highlights: of those also off the true highlights' reach; holes: share of the oracle's "
                                    "coverage left uncovered (inpainted from the surrounding tissue); left_unseen: the part of `left` where "
                                    "the oracle is uncovered (an instrument no frame sees past)"}};
  return j;
}

struct CavityRun {
  CavitySequence seq;
  MosaicInput input;
  double generate_s = 0;
  bool depth = true;
};

nlohmann::json run_cavity(const CavityRun& c) {
  MosaicResult r;
  nlohmann::json j = run_ours(c.input, &r, c.depth);
  j["generate_s"] = c.generate_s;
  if (!r.ok) return j;
  const auto t0 = Clock::now();
  std::vector<Image> depth, instruments, highlights;
  std::vector<cv::Mat1b> inst_masks, high_masks;
  for (const CavityFrame& f : c.seq.frames) {
    depth.push_back(f.depth);
    instruments.push_back(f.instruments);
    inst_masks.push_back(to_mask(f.instruments));
    high_masks.push_back(to_mask(f.highlights));
  }
  const Intrinsics& cam = c.seq.truth.camera;
  const cv::Matx33d K(cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1);
  const TrueDirection point = pose_truth(c.seq.truth, r.reference, &depth, &instruments);
  std::vector<AngleStats> per;
  j["direction_error"] = angles_json(direction_error(c.input, r, K, point, 1, true, &per));
  j["direction_error_median_per_frame_deg"] = nlohmann::json::array();
  for (const AngleStats& a : per)
    j["direction_error_median_per_frame_deg"].push_back(a.samples ? nlohmann::json(a.median_deg) : nlohmann::json(nullptr));
  j["direction_error_without_reference"] = angles_json(direction_error(c.input, r, K, point, 1, false));
  j["direction_error_from"] = "each kept frame's valid, non-instrument pixel: its mosaic direction against the seen point's true direction from the reference camera";
  j["direction_error_rotation"] = angles_json(direction_error(c.input, r, K, pose_truth(c.seq.truth, r.reference, nullptr, nullptr), 1));
  j["direction_error_rotation_from"] = "the same pixels against the frame's own ray rotated into the reference camera (parallax-free)";
  const std::vector<FrameMaps> maps = frame_maps(r, c.input.frames[0].image.size());
  const std::vector<cv::Mat1b> inst_undistorted = undistort_masks(cam, inst_masks);
  const cv::Mat1b reach = flagged_map(c.input, r, maps, inst_undistorted);
  j["instrument_reach"] = flagged_fraction(c.input, r, maps, inst_undistorted);
  const cv::Mat1b highlight_reach = flagged_map(c.input, r, maps, undistort_masks(cam, high_masks));
  j["highlight_reach"] = flagged_fraction(c.input, r, maps, undistort_masks(cam, high_masks));
  j["reach_from"] = "share of the mosaic's covered pixels onto which a kept frame's valid pixel lands from a masked pixel (an upper bound of what is left)";
  const nlohmann::json left = instruments_left(c.input, r, inst_undistorted, reach, highlight_reach);
  for (const auto& [k, v] : left.items()) j[k] = v;
  j["truth_s"] = since(t0);
  return j;
}

}  // namespace

int run_cavity_bench(Args& args) {
  const std::vector<int> counts = parse_frame_counts(args.get("--frames", "8,25"), 40);
  const cv::Size wh = parse_bench_size(args.get("--size", "640x480"), 4096);
  const int w = wh.width, h = wh.height;
  CavityOptions base;
  base.width = w;
  base.height = h;
  base.instruments = int(args.get_int("--instruments", 2, 0, 4));
  base.seed = uint32_t(args.get_int("--seed", 1, 0, 1LL << 31));
  base.cube_size = 32;  // the truth cube maps are not used here
  const bool depth = args.get_on_off("--depth", true);
  const std::string out_dir = args.get("--out", "");
  args.finish();
  nlohmann::json out = {{"bench", "mosaic_cavity"}, {"size", {w, h}}, {"instruments", base.instruments}, {"seed", base.seed},
                        {"depth", depth}, {"runs", nlohmann::json::array()}};
  for (int n : counts) {
    CavityOptions o = base;
    o.frames = n;
    nlohmann::json run = run_isolated([&]() -> BenchJob {
      auto c = std::make_shared<CavityRun>();
      const auto t0 = Clock::now();
      c->seq = make_cavity_sequence(o);
      std::vector<cv::Mat3b> bgr;
      for (const CavityFrame& f : c->seq.frames) bgr.push_back(linear_to_bgr8(f.rgb));
      c->input = input_from_bgr(bgr, &c->seq.truth.camera);
      undistort_input(c->input);
      c->generate_s = since(t0);
      c->depth = depth;
      return [c] { return run_cavity(*c); };
    });
    rethrow_child_error(run);
    run["frames"] = n;
    out["runs"].push_back(run);
  }
  write_summary(out_dir, out);
  std::cout << out.dump() << "\n";
  return 0;
}

}  // namespace envmap
