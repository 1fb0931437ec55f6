// `bake study`: the degradation study of issue 7. One factor at a time is pushed from easy to
// hostile on `bake synth` sequences with known poses; each level is registered by the seed and
// global mosaic methods and by OpenCV's Stitcher (SCANS and PANORAMA) as peers. For every run it
// records success or the named failure, the mean corner registration error against poses.json,
// and whether a "success" was wrong (error > 5 px). Writes study.csv and one chart per factor.
#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <numeric>
#include <random>
#include <sstream>

#include <opencv2/stitching.hpp>

#include "cli.h"
#include "error.h"
#include "image.h"
#include "mosaic.h"
#include "poses.h"
#include "synth.h"

namespace fs = std::filesystem;

namespace envmap {
namespace {

constexpr double kWrongPx = 5.0;  // a "success" whose corners are off by more than this is wrong

struct Level {
  std::string label;                       // as written in the CSV and on the chart's x axis
  std::function<void(SequenceOptions&)> apply;
  bool shuffle = false;                    // frames given to the methods in a shuffled order
};

struct Factor {
  std::string name, axis;
  std::vector<Level> levels;
};

std::string num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

template <class F>
Level level(double v, F f) {
  return {num(v), [v, f](SequenceOptions& o) { f(o, v); }};
}

// The sweeps. `quick` keeps the easiest and the hardest level of each (the ctest version).
std::vector<Factor> factors(bool quick) {
  auto numeric = [&](std::string name, std::string axis, std::vector<double> full, std::vector<double> small,
                     void (*set)(SequenceOptions&, double)) {
    Factor f{std::move(name), std::move(axis), {}};
    for (double v : quick ? small : full) f.levels.push_back(level(v, set));
    return f;
  };
  std::vector<Factor> out;
  out.push_back(numeric("overlap", "overlap between consecutive frames", {0.9, 0.75, 0.6, 0.45, 0.3, 0.15}, {0.75, 0.2},
                        [](SequenceOptions& o, double v) { o.overlap = v; }));
  out.push_back(numeric("noise", "image noise sigma (8-bit [0,1] scale)", {0.0, 0.02, 0.05, 0.1, 0.2}, {0.01, 0.15},
                        [](SequenceOptions& o, double v) { o.noise = v; }));
  out.push_back(numeric("blur", "motion-blur length (px)", {0, 4, 8, 16, 32}, {0, 24},
                        [](SequenceOptions& o, double v) { o.blur = v; }));
  out.push_back(numeric("exposure", "exposure gain (darkness)", {1.0, 0.5, 0.25, 0.1, 0.05, 0.02}, {1.0, 0.03},
                        [](SequenceOptions& o, double v) { o.exposure = v; }));
  out.push_back(numeric("highlights", "specular highlight strength", {0, 1, 2, 4, 8}, {1, 8},
                        [](SequenceOptions& o, double v) { o.highlights = v; }));
  out.push_back(numeric("contrast", "texture contrast", {1.0, 0.5, 0.25, 0.1, 0.05}, {1.0, 0.05},
                        [](SequenceOptions& o, double v) { o.contrast = v; }));
  {
    Factor f{"motion", "camera motion (rotation about the centre vs translation)", {}};
    std::vector<std::string> motions = quick ? std::vector<std::string>{"pan", "forward"}
                                             : std::vector<std::string>{"pan", "rotate", "shake", "forward"};
    for (const auto& m : motions) f.levels.push_back({m, [m](SequenceOptions& o) { o.motion = m; }});
    out.push_back(f);
  }
  out.push_back(numeric("frames", "frame count", {20, 10, 5, 3, 2}, {5, 2},
                        [](SequenceOptions& o, double v) { o.frames = int(v); }));
  {
    Factor f{"order", "frame order", {}};
    f.levels.push_back({"in order", [](SequenceOptions&) {}, false});
    f.levels.push_back({"shuffled", [](SequenceOptions&) {}, true});
    out.push_back(f);
  }
  out.push_back(numeric("instruments", "static camera, moving instruments (count)", {0, 1, 2, 4}, {0, 3},
                        [](SequenceOptions& o, double v) {
                          o.motion = "static";
                          o.instruments = int(v);
                        }));
  return out;
}

struct Run {
  std::string factor, level, method;
  int seed = 0;
  bool ok = false;
  std::string failure;      // named failure when !ok
  int registered = 0, frames = 0;
  double error_px = -1;     // mean corner error of the registered frames, -1 if none
  double seconds = 0;
  bool wrong() const { return ok && (error_px < 0 || error_px > kWrongPx); }
};

std::string csv_field(std::string s) {
  std::replace(s.begin(), s.end(), '\n', ' ');
  if (s.find_first_of(",\"") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

cv::Matx33d matx(const std::array<double, 9>& a) {
  return cv::Matx33d(a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8]);
}

// OpenCV's Stitcher, registration only (estimateTransform: no compositing). PANORAMA: frame i maps
// to the reference r by K_r R_r^-1 R_i K_i^-1; SCANS: R holds affine maps (K = I), i -> r is R_r R_i^-1.
void run_stitcher(const MosaicInput& input, cv::Stitcher::Mode mode, std::vector<cv::Matx33d>& to_ref,
                  std::vector<std::string>& dropped, int& reference, Run& run) {
  cv::Ptr<cv::Stitcher> st = cv::Stitcher::create(mode);
  st->setRegistrationResol(-1);  // full resolution: the cameras are in input pixels
  std::vector<cv::Mat> images, masks;
  for (const auto& f : input.frames) {
    images.push_back(f.image);
    masks.push_back(f.mask);
  }
  cv::Stitcher::Status status;
  try {
    status = st->estimateTransform(images, masks);
  } catch (const cv::Exception& e) {
    run.failure = "stitcher_exception: " + std::string(e.what()).substr(0, 120);
    return;
  }
  switch (status) {
    case cv::Stitcher::OK: break;
    case cv::Stitcher::ERR_NEED_MORE_IMGS: run.failure = "need_more_images"; return;
    case cv::Stitcher::ERR_HOMOGRAPHY_EST_FAIL: run.failure = "homography_estimation_failed"; return;
    case cv::Stitcher::ERR_CAMERA_PARAMS_ADJUST_FAIL: run.failure = "camera_adjustment_failed"; return;
    default: run.failure = "stitcher_status_" + std::to_string(int(status)); return;
  }
  const std::vector<int> comp = st->component();
  const std::vector<cv::detail::CameraParams> cams = st->cameras();
  if (comp.empty() || cams.size() != comp.size()) {
    run.failure = "no_cameras";
    return;
  }
  auto k_of = [](const cv::detail::CameraParams& c) { return cv::Matx33d(cv::Mat(c.K())); };
  auto r_of = [](const cv::detail::CameraParams& c) {
    cv::Mat r;
    c.R.convertTo(r, CV_64F);
    return cv::Matx33d(r);
  };
  reference = comp[0];
  const cv::Matx33d k_r = k_of(cams[0]), r_inv = r_of(cams[0]).inv();
  dropped.assign(input.frames.size(), "not in the stitcher's panorama component");
  to_ref.assign(input.frames.size(), cv::Matx33d::eye());
  for (size_t k = 0; k < comp.size(); ++k) {
    // The affine estimator's R takes its reference frame to frame i (K = I): i -> c0 is R_c0 R_i^-1.
    to_ref[comp[k]] = mode == cv::Stitcher::SCANS ? r_of(cams[0]) * r_of(cams[k]).inv()
                                                  : k_r * r_inv * r_of(cams[k]) * k_of(cams[k]).inv();
    dropped[comp[k]] = "";
  }
  run.ok = true;
}

// One method on one prepared input; `truth[i]` maps input frame i to poses.json's frame 0.
Run run_method(const std::string& method, const MosaicInput& input, const std::vector<cv::Matx33d>& truth) {
  Run run;
  run.method = method;
  run.frames = int(input.frames.size());
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<cv::Matx33d> to_ref;
  std::vector<std::string> dropped;
  int reference = 0;
  const std::string base = method.substr(0, method.find(':'));
  if (base == "seed" || base == "global") {
    MosaicOptions o;
    o.method = base == "seed" ? MosaicMethod::kSeed : MosaicMethod::kGlobal;
    // "global:orb": the method with another detector than SIFT.
    if (base != method) o.features.type = parse_feature_type(method.substr(base.size() + 1), "--methods");
    MosaicResult r = build_mosaic(input, o);
    run.ok = r.ok;
    run.failure = r.failure;
    to_ref = r.to_ref;
    dropped = r.dropped;
    reference = r.reference;
  } else {
    run_stitcher(input, method == "stitcher-scans" ? cv::Stitcher::SCANS : cv::Stitcher::PANORAMA, to_ref, dropped,
                 reference, run);
  }
  if (run.ok && to_ref.size() == input.frames.size() && reference >= 0 && reference < run.frames) {
    // Truth relative to the method's own reference frame, so that the error is in its pixels.
    std::vector<cv::Matx33d> rel(truth.size());
    for (size_t i = 0; i < truth.size(); ++i) rel[i] = truth[reference].inv() * truth[i];
    run.error_px = corner_error(to_ref, rel, input.frames[0].image.size(), dropped);
    for (const auto& d : dropped) run.registered += d.empty();
  } else if (run.ok) {
    run.failure = "no transforms reported";
    run.ok = false;
  }
  run.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return run;
}

void write_chart(const fs::path& dir, const Factor& f, const std::vector<Run>& runs,
                 const std::vector<std::string>& methods) {
  // Data: one block per method; rows: level index, success rate, mean error of successes.
  std::ostringstream data;
  for (const auto& m : methods) {
    data << "# " << m << "\n";
    for (size_t li = 0; li < f.levels.size(); ++li) {
      int n = 0, ok = 0, with_error = 0;
      double err = 0;
      for (const auto& r : runs)
        if (r.factor == f.name && r.method == m && r.level == f.levels[li].label) {
          ++n;
          ok += r.ok;
          if (r.ok && r.error_px >= 0) {
            err += r.error_px;
            ++with_error;
          }
        }
      data << li << " " << (n ? double(ok) / n : 0.0) << " ";
      if (with_error) data << err / with_error << "\n";
      else data << "NaN\n";
    }
    data << "\n\n";
  }
  write_text_file(dir / (f.name + ".dat"), data.str());
  std::ostringstream xt;
  for (size_t li = 0; li < f.levels.size(); ++li) xt << (li ? ", " : "") << "\"" << f.levels[li].label << "\" " << li;
  std::ostringstream gp;
  gp << "set terminal svg size 900,420 font 'sans,11'\n"
     << "set output '" << (dir / (f.name + ".svg")).string() << "'\n"
     << "set multiplot layout 1,2 title '" << f.name << ": " << f.axis << "'\n"
     << "set xtics (" << xt.str() << ")\nset xrange [-0.3:" << f.levels.size() - 0.7 << "]\nset key bottom left\n"
     << "set ylabel 'success rate'\nset yrange [-0.05:1.05]\n"
     << "plot for [i=0:" << methods.size() - 1 << "] '" << (dir / (f.name + ".dat")).string()
     << "' index i using 1:2 with linespoints title word('" ;
  for (size_t i = 0; i < methods.size(); ++i) gp << (i ? " " : "") << methods[i];
  gp << "', i+1)\n"
     << "set ylabel 'mean corner error of successes (px)'\nset logscale y\nset yrange [*:*]\n"
     << "set arrow from graph 0, first " << kWrongPx << " to graph 1, first " << kWrongPx << " nohead dt 2\n"
     << "plot for [i=0:" << methods.size() - 1 << "] '" << (dir / (f.name + ".dat")).string()
     << "' index i using 1:3 with linespoints title word('";
  for (size_t i = 0; i < methods.size(); ++i) gp << (i ? " " : "") << methods[i];
  gp << "', i+1)\nunset multiplot\n";
  const fs::path script = dir / (f.name + ".gp");
  write_text_file(script, gp.str());
  const std::string cmd = "gnuplot '" + script.string() + "' 2>'" + (dir / (f.name + ".gnuplot.log")).string() + "'";
  if (std::system(cmd.c_str()) != 0)
    throw Error(script.string(), "gnuplot failed (see " + (dir / (f.name + ".gnuplot.log")).string() + ")");
  fs::remove(dir / (f.name + ".gnuplot.log"));
}

int run_study(Args& args) {
  const bool quick = args.flag("--quick");
  const fs::path out = args.require("--out");
  const int seeds = int(args.get_int("--seeds", quick ? 1 : 2, 1, 20));
  const std::string only = args.get("--factor", "");
  const int threads = thread_count(args);
  const std::vector<std::string> known = {"seed", "global", "stitcher-scans", "stitcher-panorama"};
  std::vector<std::string> methods;
  {
    std::stringstream list(args.get("--methods", "seed,global,stitcher-scans,stitcher-panorama"));
    for (std::string m; std::getline(list, m, ',');) {
      const std::string base = m.substr(0, m.find(':'));
      if (std::find(known.begin(), known.end(), base) == known.end())
        throw Error("--methods", "unknown method '" + m + "' (seed, global, stitcher-scans, stitcher-panorama)");
      if (m != base && base != "seed" && base != "global") throw Error("--methods", "only seed and global take a detector: '" + m + "'");
      if (m != base) parse_feature_type(m.substr(base.size() + 1), "--methods");
      if (std::find(methods.begin(), methods.end(), m) != methods.end()) throw Error("--methods", "'" + m + "' is given twice");
      methods.push_back(m);
    }
    if (methods.empty()) throw Error("--methods", "no method given");
  }
  args.finish();

  std::vector<Factor> all = factors(quick);
  if (!only.empty()) {
    auto it = std::find_if(all.begin(), all.end(), [&](const Factor& f) { return f.name == only; });
    if (it == all.end()) throw Error("--factor", "unknown factor '" + only + "'");
    all = {*it};
  }
  std::error_code ec;
  fs::create_directories(out, ec);
  if (!fs::is_directory(out)) throw Error(out.string(), "cannot create the output folder");
  require_writable_parent(out / "study.csv");
  const fs::path work = out / "sequences";

  std::vector<Run> runs;
  for (const auto& f : all) {
    for (const auto& lv : f.levels) {
      for (int s = 1; s <= seeds; ++s) {
        SequenceOptions so;
        if (quick) {
          so.width = 320;
          so.height = 240;
          so.panorama_width = 512;
        }
        so.frames = quick ? 5 : 8;
        so.seed = uint32_t(s);
        so.threads = threads;
        lv.apply(so);
        // Each level is written by the synth's own writer and read back like any user input.
        const fs::path dir = work / (f.name + "_" + std::to_string(&lv - f.levels.data()) + "_seed" + std::to_string(s));
        fs::remove_all(dir, ec);
        fs::create_directories(dir);
        std::vector<Run> level_runs;
        try {
          write_sequence(dir.string(), make_sequence(so));
        } catch (const Error& e) {
          throw Error(dir.string(), "bake synth could not make level " + lv.label + " of " + f.name + ": " + e.what());
        }
        SequenceTruth truth = read_poses(dir / "poses.json");
        std::vector<std::string> files;
        std::vector<cv::Matx33d> truth_h;
        for (const auto& fp : truth.frames) {
          files.push_back((dir / fp.file).string());
          truth_h.push_back(matx(fp.homography_to_ref));
        }
        if (lv.shuffle) {
          std::vector<size_t> perm(files.size());
          std::iota(perm.begin(), perm.end(), 0);
          std::mt19937 rng(uint32_t(1000 + s));
          std::shuffle(perm.begin(), perm.end(), rng);
          std::vector<std::string> f2;
          std::vector<cv::Matx33d> h2;
          for (size_t i : perm) {
            f2.push_back(files[i]);
            h2.push_back(truth_h[i]);
          }
          files.swap(f2);
          truth_h.swap(h2);
        }
        const fs::path camera = dir / "camera.json";
        MosaicInput input = load_mosaic_input(files, &camera, 0);
        undistort_input(input);
        for (const auto& m : methods) {
          Run r = run_method(m, input, truth_h);
          r.factor = f.name;
          r.level = lv.label;
          r.seed = s;
          std::cerr << "bake study: " << f.name << " = " << lv.label << " (seed " << s << "), " << m << ": "
                    << (r.ok ? (r.wrong() ? "WRONG success" : "success") : "failed: " + r.failure)
                    << (r.error_px >= 0 ? ", corner error " + num(r.error_px) + " px" : "") << "\n";
          runs.push_back(r);
        }
        fs::remove_all(dir, ec);
      }
    }
  }
  fs::remove_all(work, ec);

  std::ostringstream csv;
  csv << "factor,level,seed,method,success,failure,registered,frames,mean_corner_error_px,wrong_success,seconds\n";
  for (const auto& r : runs)
    csv << r.factor << "," << csv_field(r.level) << "," << r.seed << "," << r.method << "," << r.ok << ","
        << csv_field(r.failure) << "," << r.registered << "," << r.frames << "," << r.error_px << "," << r.wrong()
        << "," << r.seconds << "\n";
  write_text_file(out / "study.csv", csv.str());
  for (const auto& f : all) write_chart(out, f, runs, methods);

  int wrong_own = 0;
  for (const auto& r : runs) wrong_own += r.wrong() && (r.method.rfind("seed", 0) == 0 || r.method.rfind("global", 0) == 0);
  std::cout << "bake study: " << runs.size() << " runs, " << wrong_own << " wrong successes by the tool's own methods -> "
            << (out / "study.csv").string() << "\n";
  return 0;
}

CommandRegistration reg{{"study", "degradation study: where each registration method breaks (CSV + charts)",
                         R"(--out DIR [--quick] [--seeds N] [--factor NAME] [--methods LIST] [--threads T]

Sweeps one factor at a time on `bake synth` sequences with known poses (overlap, noise, blur,
exposure, highlights, contrast, motion, frames, order, instruments) and registers each level with
the seed and global mosaic methods and OpenCV's Stitcher (SCANS, PANORAMA; registration only).
DIR/study.csv: factor, level, seed, method, success, failure (named), registered frames, mean
corner error against poses.json (px), wrong_success (a success with error > 5 px), seconds.
DIR/<factor>.svg: success rate and error against the level, per method (gnuplot).
  --quick      two levels per factor, 320x240 frames, 5 frames, 1 seed (the ctest version)
  --seeds N    sequences per level (default 2; 1 with --quick)
  --factor F   one factor only
  --methods L  comma-separated subset of seed,global,stitcher-scans,stitcher-panorama (all);
               seed and global take another detector than SIFT as global:orb etc.)",
                         {"--quick"}, run_study}};

}  // namespace
}  // namespace envmap
