// `realtime bench-prefilter SCENE.json [--face N]`: the on-load IBL cost split (SH9, prefilter on the
// CPU and on the GPU, DFG) for the scene's environment, and how far the GPU levels are from the
// CPU's. One JSON line.
#include <chrono>
#include <cmath>
#include <iostream>
#include <memory>

#include <time.h>

#include <nlohmann/json.hpp>

#include "cli.h"
#include "environment.h"
#include "error.h"
#include "gl_context.h"
#include "gpu_prefilter.h"
#include "ibl_cache.h"
#include "scene.h"

namespace envmap {
namespace {

double process_cpu_seconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return double(t.tv_sec) + double(t.tv_nsec) * 1e-9;
}

// Wall seconds of f; `cpu` (when given) receives the process's CPU seconds over it, llvmpipe's
// threads included: on a shared machine the work itself, where wall time includes others' turns.
template <class F>
double seconds(F&& f, double* cpu = nullptr) {
  const double c0 = process_cpu_seconds();
  const auto t0 = std::chrono::steady_clock::now();
  f();
  if (cpu) *cpu = process_cpu_seconds() - c0;
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

int run_bench_prefilter(Args& args) {
  if (args.positional().size() != 1) throw Error("realtime bench-prefilter", "expected one scene file, got " + std::to_string(args.positional().size()));
  const std::string scene_file = args.positional()[0];
  const Scene scene = load_scene(scene_file);
  EnvironmentDesc unit = scene.environment;
  unit.intensity = 1.0f;
  const CubeMap env = load_environment(unit);
  IblSettings s = on_load_ibl_settings(env.size);
  s.face = int(args.get_int("--face", s.face, 16, 4096));
  s.samples = int(args.get_int("--samples", s.samples, 1, 1 << 16));
  args.finish();
  const CubeMap cube = resample_cubemap(env, s.face);
  const PrefilterOptions options{s.samples, s.threads};

  std::vector<CubeMap> cpu, gpu;
  const double sh9_s = seconds([&] { sh9_irradiance(cube); });
  const double dfg_s = seconds([&] { dfg_lut(s.dfg_size, s.threads); });
  double cpu_work = 0.0, gpu_work = 0.0;
  const double cpu_s = seconds([&] { cpu = prefilter_ggx(cube, options); }, &cpu_work);
  // What a load pays: a headless context of its own, then upload, draws and read-back.
  double context_s = 0.0, gpu_s = 0.0;
  std::string renderer;
  {
    std::unique_ptr<HeadlessContext> context;
    context_s = seconds([&] { context = std::make_unique<HeadlessContext>(); });
    renderer = context->info().renderer;
    gpu_s = seconds([&] { gpu = gpu_prefilter_ggx(cube, options); }, &gpu_work);
  }
  // Relative RMSE of each GPU level against the CPU's: sqrt(mean (g - c)^2 / mean c^2).
  nlohmann::json rel_rmse = nlohmann::json::array();
  for (size_t l = 0; l < cpu.size(); ++l) {
    double d2 = 0.0, c2 = 0.0;
    for (int f = 0; f < 6; ++f)
      for (size_t i = 0; i < cpu[l].faces[f].pixels.size(); ++i) {
        const double c = cpu[l].faces[f].pixels[i], g = gpu[l].faces[f].pixels[i];
        d2 += (g - c) * (g - c);
        c2 += c * c;
      }
    rel_rmse.push_back(c2 > 0.0 ? std::sqrt(d2 / c2) : std::sqrt(d2));
  }
  nlohmann::json j = {{"face", s.face}, {"levels", cpu.size()}, {"samples", s.samples}, {"threads", s.threads},
                      {"cpu_prefilter_s", cpu_s}, {"gpu_prefilter_s", gpu_s}, {"gpu_context_s", context_s},
                      {"cpu_prefilter_cpu_s", cpu_work}, {"gpu_prefilter_cpu_s", gpu_work},
                      {"sh9_s", sh9_s}, {"dfg_s", dfg_s}, {"level_rel_rmse", rel_rmse}, {"gl_renderer", renderer}};
  std::cout << j.dump() << std::endl;
  return 0;
}

CommandRegistration reg{{"bench-prefilter", "on-load IBL cost: SH9, prefilter on CPU and GPU, DFG; one JSON line",
                         "SCENE.json [--face N] [--samples N]\n"
                         "  The scene's environment at intensity 1, resampled to face N (default: the on-load size,\n"
                         "  at most 256), prefiltered once on the CPU (all threads) and once by the GPU path (after\n"
                         "  making its own headless context, timed apart), and prints\n"
                         "  {\"face\",\"levels\",\"samples\",\"threads\",\"cpu_prefilter_s\",\"gpu_prefilter_s\",\"gpu_context_s\",\n"
                         "   \"cpu_prefilter_cpu_s\",\"gpu_prefilter_cpu_s\" (process CPU seconds, llvmpipe's threads included),\n"
                         "   \"sh9_s\",\"dfg_s\",\"level_rel_rmse\",\"gl_renderer\"}; level_rel_rmse[i] is level i's\n"
                         "  sqrt(mean (gpu - cpu)^2 / mean cpu^2).",
                         {}, run_bench_prefilter}};

}  // namespace
}  // namespace envmap
