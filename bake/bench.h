#pragma once
// `bake bench`: times the mosaic methods against OpenCV's Stitcher (SCANS and PANORAMA) on the same
// synthetic frames, with registration errors against the exact truth, as one JSON line.
//
// The frames come from make_pan_sequence: a textured plane (multi-octave noise in tissue colours)
// seen by a camera that pans across it with a little roll and tilt. Every frame -> frame-0 map is
// an exact homography, whatever the resolution, and it costs a warp per frame to make.
#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include <opencv2/core.hpp>

#include "image.h"
#include "intrinsics.h"

namespace envmap {

struct PanSequence {
  std::vector<Image> frames;          // linear RGB
  std::vector<cv::Matx33d> to_ref;    // frame pixel -> frame 0 pixel, exact
  Intrinsics camera;                  // pinhole, no distortion
};

// `step` is the pan per frame as a fraction of the width (overlap = 1 - step).
PanSequence make_pan_sequence(int frames, int width, int height, double step = 0.2, uint32_t seed = 1,
                              double noise = 0.01);

// Runs `prepare` and then the job it returns in a child process, so that each method's peak memory
// and CPU time are its own: both count from when prepare returns (the inputs exist). The inputs are
// made in the child too: TBB's worker threads do not survive fork(), and inputs made by the parent
// with OpenCV's parallel code would leave every child on one thread. The job's JSON comes back with
// peak_rss_mb, cpu_s, threads and peak_since added; a crash gives {"status": "child failed (...)"}.
using BenchJob = std::function<nlohmann::json()>;
nlohmann::json run_isolated(const std::function<BenchJob()>& prepare);

// --frames "8,25" (each in [2, max]; `option`: the flag the Error names) and --size "WxH" (64..max
// per side); Errors name the option.
std::vector<int> parse_frame_counts(const std::string& list, int max, const std::string& option = "--frames");
cv::Size parse_bench_size(const std::string& size, int max);

// `bake bench --real VIDEO --count N,N,...`'s line from each count's `bake bench --real` JSON: per
// count and method the status, frames kept and dropped, seconds and median NCC; and per method
// counts_dropping_frames, the counts at which it failed or kept fewer than every frame (a method
// skipped there, as Hugin without its packages, is in neither).
nlohmann::json summarize_count_sweep(const std::vector<std::pair<int, nlohmann::json>>& runs);

class Args;
// `bake bench --real DIR|VIDEO` and `bake bench --cavity` (bench_real.cpp; usage in bench.cpp).
int run_real_bench(Args& args);
int run_cavity_bench(Args& args);

}  // namespace envmap
