// `bake ibl-bench`: the speed of the IBL data a renderer computes on load, as one JSON line: the
// DFG table (fast product rule and the 1024-sample reference, and Filament's cmgen when it is
// installed, timed in the same run) and the whole on-load computation for 128 and 256 px faces.
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <string>
#include <unistd.h>

#include <glm/geometric.hpp>
#include <nlohmann/json.hpp>

#include "cli.h"
#include "error.h"
#include "ibl_bake.h"

namespace fs = std::filesystem;

namespace envmap {
namespace {

template <class F>
double best_seconds(int repeats, F&& f) {
  double best = 1e30;
  for (int r = 0; r < repeats; ++r) {
    auto t0 = std::chrono::steady_clock::now();
    f();
    best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  return best;
}

// A sky with a small bright sun: the prefilter's cost does not depend on the content.
CubeMap test_sky(int n) {
  CubeMap c;
  c.size = n;
  const glm::vec3 sun = glm::normalize(glm::vec3(0.4f, 0.85f, 0.3f));
  for (int f = 0; f < 6; ++f) {
    c.faces[f] = Image(n, n, 3);
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        glm::vec3 w = cube_texel_direction(f, x, y, n);
        c.faces[f].set_rgb(x, y, glm::vec3(0.3f + 0.2f * w.y) + glm::vec3(10.0f * std::exp(20.0f * (glm::dot(w, sun) - 1.0f))));
      }
  }
  return c;
}

int run_ibl_bench(Args& args) {
  const int threads = thread_count(args);
  const int repeats = int(args.get_int("--repeats", 3, 1, 100));
  args.finish();
  nlohmann::json j = {{"bench", "ibl"}, {"threads", threads}, {"repeats", repeats}};
  j["dfg_fast_128_s"] = best_seconds(repeats, [&] { dfg_lut(128, threads); });
  j["dfg_reference_128_1024_s"] = best_seconds(repeats, [&] { dfg_lut_reference(128, 1024, threads); });
  if (std::system("command -v cmgen >/dev/null 2>&1") == 0) {
    const fs::path out = fs::temp_directory_path() / ("envmap_cmgen_dfg_" + std::to_string(::getpid()) + ".png");
    const std::string cmd = "cmgen --quiet --ibl-dfg=" + out.string() + " --size=128 >/dev/null 2>&1";
    int rc = 0;
    j["cmgen_dfg_128_s"] = best_seconds(repeats, [&] { rc = std::system(cmd.c_str()); });
    if (rc != 0) j["cmgen_dfg_128_s"] = nullptr, j["cmgen"] = "failed: " + cmd;
    std::error_code ec;
    fs::remove(out, ec);
  } else {
    j["cmgen"] = "not installed (Debian libfilament-tools): skipped";
  }
  for (int face : {128, 256}) {
    const CubeMap sky = test_sky(face);
    IblSettings s;
    s.face = face;
    s.threads = threads;
    IblTimings t;
    const double total = best_seconds(repeats, [&] { compute_ibl(sky, s, &t); });
    const std::string k = "on_load_" + std::to_string(face) + "px_";
    j[k + "s"] = total;
    j[k + "prefilter_s"] = t.prefilter;
    j[k + "sh9_s"] = t.sh9;
  }
  std::cout << j.dump() << "\n";
  return 0;
}

CommandRegistration reg{{"ibl-bench", "speed of the on-load IBL data: DFG (fast, reference, cmgen) and prefilter (JSON)",
                         "[--threads T] [--repeats N]\n"
                         "  One JSON line: dfg_fast_128_s (the default table), dfg_reference_128_1024_s (1024 samples),\n"
                         "  cmgen_dfg_128_s (Filament's cmgen --ibl-dfg, same run, when installed; else skipped),\n"
                         "  on_load_{128,256}px_s: the whole compute_ibl (SH9, prefilter, DFG). Best of N runs (default 3).",
                         {}, run_ibl_bench}};

}  // namespace
}  // namespace envmap
