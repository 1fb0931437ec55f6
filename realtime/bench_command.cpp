// `realtime bench SCENE --mode MODE [--frames N] [--msaa N]`: frame times at 1280x720, headless.
// Each frame is drawn and glFinish'ed, so the time is the whole frame's GPU (or llvmpipe) work.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <numeric>

#include <time.h>

#include <nlohmann/json.hpp>

#include "cli.h"
#include "error.h"
#include "gl_context.h"
#include "renderer.h"

namespace envmap {
namespace {

int run_bench(Args& args) {
  if (args.positional().size() != 1) throw Error("realtime bench", "expected one scene file, got " + std::to_string(args.positional().size()));
  const std::string scene_file = args.positional()[0];
  const Mode mode = parse_mode(args.require("--mode"));
  const int frames = int(args.get_int("--frames", 200, 1, 100000));
  const int width = int(args.get_int("--width", 1280, 16, 8192)), height = int(args.get_int("--height", 720, 16, 8192));
  const int msaa = int(args.get_int("--msaa", 0, 0, 16));
  const std::string format = args.get("--format", "rgba16f");
  const std::string part = args.get("--part", "frame");
  const std::string path = args.get("--ibl-path", "deferred");
  const bool culling = args.get_on_off("--culling", true);
  const PrefilterDevice prefilter = parse_prefilter_device(args.get("--prefilter", to_string(kDefaultPrefilter)));
  args.finish();
  int parts = Renderer::kFrame;
  if (part == "mesh") parts = Renderer::kMesh;
  else if (part == "background") parts = Renderer::kBackground;
  else if (part == "clear") parts = Renderer::kClearOnly;
  else if (part != "frame") throw Error("--part", "expected frame, mesh, background or clear, got '" + part + "'");
  if (path != "deferred" && path != "forward") throw Error("--ibl-path", "expected deferred or forward, got '" + path + "'");
  if (format != "rgba16f" && format != "rgba32f") throw Error("--format", "expected rgba16f or rgba32f, got '" + format + "'");

  SceneData data = load_scene_data(load_scene(scene_file), is_ibl(mode), prefilter);
  std::string missing = missing_ibl_data(data, mode);
  if (!missing.empty()) throw Error(scene_file, missing);
  HeadlessContext context;
  Renderer renderer(data);
  renderer.prepare(mode);
  renderer.set_deferred(path == "deferred");
  renderer.set_culling(culling);
  Framebuffer fb(width, height, msaa, format == "rgba16f" ? GL_RGBA16F : GL_RGBA32F);
  Camera camera = data.scene.camera;  // same view, bench resolution (the vertical field of view is kept)
  camera.width = width;
  camera.height = height;

  for (int i = 0; i < 5; ++i) renderer.draw(mode, camera, data.scene.background, parts);  // warm-up: JIT, uploads
  glFinish();
  // Process CPU time as well: on a shared machine wall time includes other programs' turns, while
  // llvmpipe's CPU time per frame is the work itself (wall ~ cpu / cores on an idle machine).
  auto cpu_now = [] {
    timespec t{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return double(t.tv_sec) * 1e3 + double(t.tv_nsec) * 1e-6;
  };
  std::vector<double> ms;
  ms.reserve(frames);
  const double cpu0 = cpu_now();
  for (int i = 0; i < frames; ++i) {
    auto t0 = std::chrono::steady_clock::now();
    renderer.draw(mode, camera, data.scene.background, parts);
    glFinish();
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  const double cpu_ms = (cpu_now() - cpu0) / frames;
  // The path the frames took (deferred falls back to forward where the target or the mesh does not allow it).
  const std::string path_taken = !is_ibl(mode) ? "forward" : renderer.last_draw_deferred() ? "deferred" : "forward";
  // The share of pixels the mesh covers (alpha 1): what the background pass leaves to early depth.
  double coverage = 0.0;
  if (parts != Renderer::kClearOnly) {
    Image last = fb.read_rgba();
    check_rendered_image(last, scene_file);
    for (size_t i = 3; i < last.pixels.size(); i += 4) coverage += last.pixels[i] > 0.5f ? 1.0 : 0.0;
    coverage /= double(size_t(width) * size_t(height));
  }
  std::vector<double> sorted = ms;
  std::sort(sorted.begin(), sorted.end());
  const double mean = std::accumulate(ms.begin(), ms.end(), 0.0) / frames;
  const double p95 = sorted[std::min(sorted.size() - 1, size_t(std::ceil(0.95 * frames)) - 1)];
  nlohmann::json j = {{"mode", to_string(mode)}, {"width", width}, {"height", height}, {"frames", frames},
                      {"mean_ms", mean}, {"p95_ms", p95}, {"cpu_ms", cpu_ms}, {"msaa", msaa}, {"format", format}, {"part", part}, {"ibl_path", path_taken}, {"culled", renderer.last_draw_culled()}, {"mesh_coverage", coverage}, {"gl_renderer", context.info().renderer},
                      {"gl_version", context.info().version}, {"triangles", renderer.triangles()}};
  std::cout << j.dump() << std::endl;
  return 0;
}

CommandRegistration reg{{"bench", "frame time of one mode at 1280x720, headless: one JSON line",
                         "SCENE.json --mode local|seed|ibl|ibl-noao|ibl-sampled [--frames N] [--width W --height H] [--msaa N]\n"
                         "           [--format rgba16f|rgba32f]   (the colour target; render writes rgba32f)\n"
                         "           [--part frame|mesh|background|clear]   (cost split: default the whole frame)\n"
                         "           [--ibl-path deferred|forward]   (ibl modes: visibility buffer then shading, the default, or one pass)\n"
                         "           [--prefilter cpu|gpu]   (where IBL computed on load is prefiltered; see render)\n"
                         "           [--culling on|off]   (on: a closed mesh's back faces culled from outside its bounding sphere, see culled)\n"
                         "  Draws N frames (default 200) after 5 warm-up frames, glFinish after each, and prints\n"
                         "  {\"mode\",\"width\",\"height\",\"frames\",\"mean_ms\",\"p95_ms\",\"cpu_ms\",\"msaa\",\"format\",\"part\",\"ibl_path\",\"culled\",\"mesh_coverage\",\"gl_renderer\",\"gl_version\",\"triangles\"}.",
                         {}, run_bench}};

}  // namespace
}  // namespace envmap
