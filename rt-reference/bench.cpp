// rt-reference bench: throughput, scaling, convergence and memory of the path tracer, one JSON line.
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <iostream>
#include <thread>

#include <nlohmann/json.hpp>

#include "bench.h"
#include "cli.h"
#include "error.h"
#include "environment.h"
#include "renderer.h"
#include "uv_sphere.h"

namespace fs = std::filesystem;

namespace envmap {

namespace {

const char* kUsage =
    "SCENE.json [--spp N] [--crop N] [--environment CUBE_DIR|EQUIRECT] [--memory-triangles N]\n"
    "                          [--threads T] [--rounds R] [--env-seconds S] [--env-only] [--env-max-depth D]\n"
    "                          [--sampler independent|sobol] [--mis balance|power] [--coat-samples N]\n"
    "       rt-reference bench --peer cycles SCENE.json ... (against Blender Cycles: below)\n"
    "Prints one JSON line, all measured in this run on the scene's mesh. Throughput runs R rounds\n"
    "(default 5) of every measurement back to back (raw Embree, 1 thread, 2 threads, two independent\n"
    "renders, raw Embree again): rates are the best round's, ratios and scalings the median of each\n"
    "round's own, so that on a shared machine a burst of other work costs a round, not the figure;\n"
    "load_average_1min (start) and load_average_1min_end say how busy the machine was.\n"
    "  embree_rays_per_second   rtcIntersect1 on 1M random incoherent rays (1 thread; also per CPU second;\n"
    "                           the ratio's denominator: the mean of the runs before and after)\n"
    "  pt_rays_per_second_1t/2t the path tracer's rays (camera, bounce and shadow: every intersect and\n"
    "                           occlusion query) per second, full image, --spp N (default 4);\n"
    "                           pt_to_embree_ratio (per CPU second, 1 thread; _wall: per second) and\n"
    "                           scaling_2t (rays per second, 2 threads / 1 thread) from them;\n"
    "                           pt_rays_camera/bounce/shadow_fraction: what those rays are\n"
    "                           scaling_2t_cpu_normalised = 2 x (rays per CPU second, 2 threads / 1 thread)\n"
    "  scaling_2x1t_independent two independent 1-thread renders at once (own films) / one: what the\n"
    "                           machine gives two workers now; parallel_efficiency_2t = 2-thread rays\n"
    "                           per second / those of the two independent renders\n"
    "  spp_for_1pct, seconds_for_1pct: samples and time (T threads) to 1% relative RMSE (RMSE over\n"
    "                           pixels and RGB / mean radiance) at the scene's resolution, predicted from\n"
    "                           the render's per-pixel variance; checked on a centre crop (--crop, 32)\n"
    "                           rendered at that spp against a high-spp crop reference:\n"
    "                           crop_rel_rmse_predicted vs crop_rel_rmse_measured\n"
    "  env_is_gain              environment-only lighting (the scene's lights removed), centre crop, equal\n"
    "                           time (S CPU seconds, default 1, 1 thread; each MSE scaled to exactly S by\n"
    "                           its CPU time): RMSE with BSDF sampling only / RMSE with environment\n"
    "                           importance sampling + MIS; env_is_gain_vs_cosine: the same against\n"
    "                           cosine-only sampling (no GGX lobe sampling). Reference: importance\n"
    "                           sampling at 16x the test's spp. The environment is --environment, else\n"
    "                           the scene's, else (constant) a synthetic dark cavity with a bright opening;\n"
    "                           env_samples_above_horizon: the share of environment samples (drawn for\n"
    "                           the normal of the crop's first hits) above that normal, the rest are lost;\n"
    "                           env_sampler_build_cpu_seconds, env_sampler_mib: the sampler's tables;\n"
    "                           env_sampler, env_mis: what --sampler and --mis chose\n"
    "  --env-only               only the environment comparison (env_* keys)\n"
    "  --sampler K              the environment comparison's estimators take independent (default) or\n"
    "                           sobol samples (render --sampler); its reference is always independent\n"
    "  --mis H                  the environment comparison's importance-sampling estimator weighs by\n"
    "                           balance (default) or power (render --mis); its reference always by\n"
    "                           balance; the throughput and 1% parts render with the defaults\n"
    "  --env-max-depth D        scattering events in the environment comparison (default 8; 1: direct\n"
    "                           light only, to see what indirect light costs)\n"
    "  --memory-triangles N     also render a generated N-triangle sphere in a child process and report\n"
    "                           its peak_rss_mib";

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

double process_cpu_seconds() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

// CPU time of the calling thread: single-thread rates that a loaded machine does not distort.
double thread_cpu_seconds() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

// Rays per wall-clock and per CPU second of rtcIntersect1 on random rays through the mesh's box.
void raw_embree_rays_per_second(const RenderScene& rs, int count, double& wall, double& cpu) {
  glm::vec3 lo(1e30f), hi(-1e30f);
  for (const auto& p : rs.mesh.positions) {
    lo = glm::min(lo, p);
    hi = glm::max(hi, p);
  }
  glm::vec3 c = 0.5f * (lo + hi), e = 0.55f * (hi - lo);
  std::vector<glm::vec3> org(count), dir(count);
  Rng g(17, 3);
  for (int i = 0; i < count; ++i) {
    org[i] = c + e * glm::vec3(2 * g.uniform() - 1, 2 * g.uniform() - 1, 2 * g.uniform() - 1);
    float z = 2 * g.uniform() - 1, phi = 2 * kPi * g.uniform(), s = std::sqrt(std::max(0.0f, 1 - z * z));
    dir[i] = {s * std::cos(phi), s * std::sin(phi), z};
  }
  auto t0 = Clock::now();
  double c0 = thread_cpu_seconds();
  size_t hits = 0;
  for (int i = 0; i < count; ++i) {
    Hit h;
    hits += rs.tracer->intersect(org[i], dir[i], 0.0f, 1e30f, h);
  }
  cpu = count / (thread_cpu_seconds() - c0);
  wall = count / since(t0);
  if (hits == 0) throw Error("bench", "no random ray hit the mesh");
}

struct CropResult {
  Image image;
  double seconds = 0;
  uint64_t spp = 0;
};

CropResult render_crop(const RenderScene& rs, int x0, int y0, int size, uint64_t seed, uint64_t spp, int threads, double budget = 0) {
  Film film(RenderKey{size, size, seed, 0, spp}, 0, spp);
  RenderJob job;
  job.seed = seed;
  job.threads = threads;
  job.x0 = x0;
  job.y0 = y0;
  job.time_budget = budget;
  RenderStats s = render_film(rs, film, job);
  return {film_image(film), s.seconds, film.done};
}

double mean_radiance(const Image& img) {
  double s = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x)
      for (int c = 0; c < 3; ++c) s += img.at(x, y, c);
  return s / (3.0 * img.width * img.height);
}

double mean_variance(const Image& img, int x0 = 0, int y0 = 0, int size = 0) {
  int w = size ? size : img.width, h = size ? size : img.height;
  double s = 0;
  for (int y = y0; y < y0 + h; ++y)
    for (int x = x0; x < x0 + w; ++x)
      for (int c = 10; c < 13; ++c) s += img.at(x, y, c);
  return s / (3.0 * w * h);
}

double mean_radiance_in(const Image& img, int x0, int y0, int size) {
  double s = 0;
  for (int y = y0; y < y0 + size; ++y)
    for (int x = x0; x < x0 + size; ++x)
      for (int c = 0; c < 3; ++c) s += img.at(x, y, c);
  return s / (3.0 * size * size);
}

// A dark cavity lit through a small bright opening (about 1% of the sphere): the kind of
// environment where importance sampling matters. Used when the scene's environment is constant.
CubeMap synthetic_environment() {
  const int n = 32;
  CubeMap cube;
  cube.size = n;
  const glm::vec3 spot = glm::normalize(glm::vec3(0.4f, 1.0f, 0.3f));
  for (int f = 0; f < 6; ++f) {
    cube.faces[f] = Image(n, n, 3);
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        glm::vec3 d = cube_texel_direction(f, x, y, n);
        bool lit = glm::dot(d, spot) > 0.98f;
        cube.faces[f].set_rgb(x, y, lit ? glm::vec3(40.0f, 36.0f, 30.0f) : glm::vec3(0.05f, 0.03f, 0.03f));
      }
  }
  return cube;
}

// RMSE against a noisy reference, less the reference's own expected error.
double rmse_against(const Image& img, const Image& ref) {
  double s = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x)
      for (int c = 0; c < 3; ++c) {
        double d = img.at(x, y, c) - ref.at(x, y, c);
        s += d * d;
      }
  return std::sqrt(std::max(0.0, s / (3.0 * img.width * img.height) - mean_variance(ref)));
}

// Writes a UV sphere of about `triangles` triangles and a scene around it.
void write_sphere_scene(const fs::path& dir, const Scene& base, long long triangles) {
  Mesh m = uv_sphere(std::max(4, int(std::sqrt(triangles / 4.0)) + 1), 0.1f, false);
  write_obj(dir / "sphere.obj", m);
  write_text_file(dir / "scene.json",
                  "{\"camera\": {\"position\": [0, 0.05, 0.3], \"target\": [0, 0, 0], \"fov_y_deg\": 50, \"resolution\": [" +
                      std::to_string(base.camera.width) + ", " + std::to_string(base.camera.height) +
                      "]}, \"mesh\": {\"obj\": \"sphere.obj\"}, \"material\": {\"base_color\": [0.6, 0.3, 0.2]},"
                      " \"lights\": [{\"type\": \"scope\", \"intensity\": [0.02, 0.02, 0.02]}], \"environment\": {\"constant\": [0.5, 0.5, 0.5]}}");
}

// Renders a generated sphere in a child process and returns its peak RSS. Called before the bench
// loads anything: a child's maxrss also counts the address space it was forked from, so both the
// mesh writer and the render are forked from the still-small bench process.
double peak_rss_mib(const Scene& base, long long triangles, int threads) {
  fs::path dir = fs::temp_directory_path() / ("envmap_rt_bench_" + std::to_string(getpid()));
  fs::create_directories(dir);
  int status = 0;
  pid_t writer = fork();
  if (writer == 0) {
    try {
      write_sphere_scene(dir, base, triangles);
    } catch (...) {
      _exit(1);
    }
    _exit(0);
  }
  waitpid(writer, &status, 0);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) throw Error(dir.string(), "cannot write the generated mesh");
  std::string self = fs::read_symlink("/proc/self/exe").string(), scene = (dir / "scene.json").string(),
              out = (dir / "out.exr").string(), t = std::to_string(threads);
  pid_t pid = fork();
  if (pid == 0) {
    freopen("/dev/null", "w", stderr);
    execl(self.c_str(), self.c_str(), "render", scene.c_str(), "--out", out.c_str(), "--spp", "2", "--threads", t.c_str(), (char*)nullptr);
    _exit(127);
  }
  struct rusage ru {};
  wait4(pid, &status, 0, &ru);
  fs::remove_all(dir);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) throw Error("bench", "the " + std::to_string(triangles) + "-triangle render failed");
  return ru.ru_maxrss / 1024.0;  // KiB on Linux
}

// The best of each throughput figure over the rounds (rays per second; seconds: the fastest).
struct Throughput {
  double raw_wall = 0, raw_cpu = 0, pt_wall_1t = 0, pt_cpu_1t = 0, pt_wall_2t = 0, pt_cpu_2t = 0, independent = 0;
  double seconds_2t = 1e30;
};

// Two 1-thread renders of the bench image at the same time, each with its own film: their rays
// together per wall-clock second.
double independent_renders_rays_per_second(const RenderScene& rs, uint64_t spp) {
  const Camera& cam = rs.scene.camera;
  std::vector<Film> films(2, Film(RenderKey{cam.width, cam.height, 1, 0, spp}, 0, spp));
  RenderStats st[2];
  std::atomic<bool> go{false};
  auto one = [&](int i) {
    while (!go.load()) std::this_thread::yield();
    RenderJob job;
    job.seed = 1 + i;
    job.threads = 1;
    st[i] = render_film(rs, films[i], job);
  };
  std::thread other(one, 1);
  const auto t0 = Clock::now();
  go = true;
  one(0);
  other.join();
  return (st[0].rays + st[1].rays) / since(t0);
}

}  // namespace

namespace bench {

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n == 0 ? 0.0 : n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

double load_average() {
  double load[1] = {0};
  return getloadavg(load, 1) == 1 ? load[0] : -1.0;
}

ThroughputResult measure_throughput(const RenderScene& rs, uint64_t spp, int rounds, nlohmann::json& j) {
  const Camera& cam = rs.scene.camera;
  j["rounds"] = rounds;

  // Throughput: `rounds` rounds of every measurement back to back. Rates: the best of the rounds;
  // ratios and scalings: the median of each round's own, so that a burst of other work on a shared
  // machine costs a round, not the figure, and neither side of a ratio gets a quieter moment.
  Throughput best;
  RenderStats mix;  // what the path tracer's rays are
  Image full;
  std::vector<double> ratio_cpu, ratio_wall, scaling, scaling_cpu, scaling_independent, efficiency;
  for (int r = 0; r < rounds; ++r) {
    // Raw Embree before and after the renders of the round: their mean is what the renders are
    // compared with, under the same load.
    double raw_wall[2], raw_cpu[2], pt_wall[3] = {0, 0, 0}, pt_cpu[3] = {0, 0, 0};
    raw_embree_rays_per_second(rs, 1000000, raw_wall[0], raw_cpu[0]);
    for (int t : {1, 2}) {
      Film film(RenderKey{cam.width, cam.height, 1, 0, spp}, 0, spp);
      RenderJob job;
      job.threads = t;
      double c0 = thread_cpu_seconds(), p0 = process_cpu_seconds();
      RenderStats st = render_film(rs, film, job);
      pt_cpu[t] = st.rays / (t == 1 ? thread_cpu_seconds() - c0 : process_cpu_seconds() - p0);
      pt_wall[t] = st.rays / st.seconds;
      if (t == 1) mix = st;
      if (t == 2) {
        best.seconds_2t = std::min(best.seconds_2t, st.seconds);
        if (r == rounds - 1) full = film_image(film);
      }
    }
    const double independent = independent_renders_rays_per_second(rs, spp);
    raw_embree_rays_per_second(rs, 1000000, raw_wall[1], raw_cpu[1]);
    best.raw_wall = std::max({best.raw_wall, raw_wall[0], raw_wall[1]});
    best.raw_cpu = std::max({best.raw_cpu, raw_cpu[0], raw_cpu[1]});
    best.pt_wall_1t = std::max(best.pt_wall_1t, pt_wall[1]);
    best.pt_cpu_1t = std::max(best.pt_cpu_1t, pt_cpu[1]);
    best.pt_wall_2t = std::max(best.pt_wall_2t, pt_wall[2]);
    best.pt_cpu_2t = std::max(best.pt_cpu_2t, pt_cpu[2]);
    best.independent = std::max(best.independent, independent);
    ratio_cpu.push_back(pt_cpu[1] / (0.5 * (raw_cpu[0] + raw_cpu[1])));
    ratio_wall.push_back(pt_wall[1] / (0.5 * (raw_wall[0] + raw_wall[1])));
    scaling.push_back(pt_wall[2] / pt_wall[1]);
    scaling_cpu.push_back(2.0 * pt_cpu[2] / pt_cpu[1]);
    scaling_independent.push_back(independent / pt_wall[1]);
    efficiency.push_back(pt_wall[2] / independent);
  }
  j["embree_rays_per_second"] = best.raw_wall;
  j["embree_rays_per_cpu_second"] = best.raw_cpu;
  j["pt_rays_per_second_1t"] = best.pt_wall_1t;
  j["pt_rays_per_second_2t"] = best.pt_wall_2t;
  j["pt_rays_per_cpu_second_1t"] = best.pt_cpu_1t;
  // Ratios: the median over the rounds of each round's own (its measurements back to back).
  j["pt_to_embree_ratio"] = median(ratio_cpu);  // CPU time: fair even when the machine is shared
  j["pt_to_embree_ratio_wall"] = median(ratio_wall);
  j["scaling_2t"] = median(scaling);
  // What 2 threads would give on 2 free cores: twice the per-CPU-second rate ratio. On a shared
  // machine the wall-clock scaling above only shows how many cores the bench got.
  j["scaling_2t_cpu_normalised"] = median(scaling_cpu);
  // Two independent 1-thread renders at once (own films, own workers): what this machine gives two
  // workers right now. The renderer's own loss is the gap between the two scalings.
  j["independent_2x1t_rays_per_second"] = best.independent;
  j["scaling_2x1t_independent"] = median(scaling_independent);
  j["parallel_efficiency_2t"] = median(efficiency);
  j["spp_bench"] = spp;
  // The rays counted: camera rays (traced 16 to a packet; the AOV ray of every pixel included),
  // bounce rays (one at a time) and shadow rays (occlusion, up to 4 to a packet from one point).
  j["pt_rays_camera_fraction"] = double(mix.camera_rays) / mix.rays;
  j["pt_rays_bounce_fraction"] = double(mix.rays - mix.camera_rays - mix.shadow_rays) / mix.rays;
  j["pt_rays_shadow_fraction"] = double(mix.shadow_rays) / mix.rays;
  return {full, best.seconds_2t};
}

}  // namespace bench

namespace {

int run_bench(Args& args) {
  if (args.has("--peer")) return run_peer_bench(args);
  if (args.positional().size() != 1) throw Error("bench", "expected one SCENE.json (see --help)");
  const uint64_t spp = uint64_t(args.get_int("--spp", 4, 1, 1 << 16));
  const int crop = int(args.get_int("--crop", 32, 8, 512));
  const long long mem_tris = args.get_int("--memory-triangles", 0, 0, 50000000);
  const int threads = args.has("--threads") ? thread_count(args) : 2;
  const int rounds = int(args.get_int("--rounds", 5, 1, 100));
  const double env_seconds = args.get_double("--env-seconds", 1.0, 0.05, 600.0);
  const fs::path env_file = args.get("--environment", "");
  const bool env_only = args.flag("--env-only");
  const int env_depth = int(args.get_int("--env-max-depth", RenderSettings{}.max_depth, 1, 1000));
  const SamplerKind sampler = parse_sampler(args.get("--sampler", "independent"));
  const MisHeuristic mis = parse_mis(args.get("--mis", "balance"));
  RenderSettings bench_settings;  // the scene's own renders (throughput) and the importance-sampled estimator
  bench_settings.coat_samples = int(args.get_int("--coat-samples", bench_settings.coat_samples, 0, 64));
  args.finish();
  const Scene scene = load_scene(args.positional()[0]);
  nlohmann::json j;
  if (mem_tris > 0) {
    j["memory_triangles"] = mem_tris;
    j["peak_rss_mib"] = peak_rss_mib(scene, mem_tris, threads);
  }
  const auto rs = load_render_scene(scene, bench_settings);
  const Camera& cam = scene.camera;
  j["scene"] = scene.file.string();
  j["coat_samples"] = bench_settings.coat_samples;
  j["triangles"] = rs->mesh.triangle_count();
  j["width"] = cam.width;
  j["height"] = cam.height;

  const int cx = std::max(0, cam.width / 2 - crop / 2), cy = std::max(0, cam.height / 2 - crop / 2);
  const int cs = std::min(crop, std::min(cam.width, cam.height));
  j["load_average_1min"] = bench::load_average();
  if (!env_only) {
    const bench::ThroughputResult tr = bench::measure_throughput(*rs, spp, rounds, j);
    const Image& full = tr.full;

    // 1% relative RMSE: the variance of the pixel mean falls as 1/spp.
    const double mean = mean_radiance(full), rel_mse = mean_variance(full) / (mean * mean);
    const double spp_1pct = std::max(1.0, std::ceil(spp * rel_mse / 1e-4));
    j["rel_rmse_at_bench_spp"] = std::sqrt(rel_mse);
    j["spp_for_1pct"] = spp_1pct;
    j["seconds_for_1pct"] = tr.seconds_2t * spp_1pct / spp * 2.0 / threads;  // assumes linear scaling beyond 2
    const uint64_t ref_spp = uint64_t(std::min(16.0 * spp_1pct, 4e6 / (cs * cs)));
    CropResult ref = render_crop(*rs, cx, cy, cs, 101, std::max<uint64_t>(ref_spp, 64), threads);
    CropResult test = render_crop(*rs, cx, cy, cs, 202, uint64_t(spp_1pct), threads);
    j["crop"] = cs;
    j["crop_ref_spp"] = ref.spp;
    // The prediction for the crop's own pixels, from the same variance, against the measurement.
    j["crop_rel_rmse_predicted"] = std::sqrt(mean_variance(full, cx, cy, cs) * spp / spp_1pct) / mean_radiance_in(full, cx, cy, cs);
    j["crop_rel_rmse_measured"] = rmse_against(test.image, ref.image) / mean_radiance(ref.image);
  }

  // Environment importance sampling + MIS against BSDF sampling alone and against cosine-only
  // sampling (the goal's baseline), the environment the only light: the scene's delta lights (the
  // scope light above all) would otherwise swamp how well the environment itself is estimated.
  Scene env_scene = scene;
  env_scene.lights.clear();
  RenderSettings with_is, bsdf_only, cosine_only, reference;
  with_is.max_depth = bsdf_only.max_depth = cosine_only.max_depth = reference.max_depth = env_depth;
  // The reference takes independent samples: its per-pixel variance, which rmse_against subtracts,
  // is then an unbiased estimate of its own error (scrambled Sobol points make it an overestimate).
  reference.sampler = SamplerKind::kIndependent;
  with_is.sampler = bsdf_only.sampler = cosine_only.sampler = sampler;
  with_is.mis = mis;
  with_is.coat_samples = bench_settings.coat_samples;
  reference.mis = MisHeuristic::kBalance;  // whatever --mis says: one yardstick for both
  // (and the default coat samples whatever --coat-samples says: unbiased either way)
  bsdf_only.env_sampling = false;
  cosine_only.env_sampling = false;
  cosine_only.cosine_only = true;
  std::unique_ptr<RenderScene> estimators[4];
  int k = 0;
  for (const RenderSettings& settings : {with_is, bsdf_only, cosine_only, reference}) {
    auto& e = estimators[k++];
    // An enclosure is reloaded with its own mesh; without one the loaded liver is reused.
    e = env_scene.enclosure ? load_render_scene(env_scene, settings) : make_render_scene(env_scene, rs->mesh, settings);
    if (!env_file.empty()) {
      EnvironmentDesc d = scene.environment;
      d.kind = fs::is_directory(env_file) ? EnvironmentKind::kCube : EnvironmentKind::kEquirect;
      d.path = env_file;
      d.intensity = 1.0f;
      e->env = std::make_unique<EnvironmentLight>(load_environment_map(d), d);
    } else if (scene.environment.kind == EnvironmentKind::kConstant) {
      e->env = std::make_unique<EnvironmentLight>(synthetic_environment(), scene.environment);
    }
    e->settings.env_sampling = settings.env_sampling;  // the map is no longer the scene's constant
  }
  {  // What the sampler's tables cost: built again from the same map, timed (1 thread).
    EnvironmentMap map = estimators[0]->env->map();
    const double c0 = thread_cpu_seconds();
    EnvironmentLight again(std::move(map), scene.environment);
    j["env_sampler_build_cpu_seconds"] = thread_cpu_seconds() - c0;
    j["env_sampler_mib"] = again.memory_bytes() / 1048576.0;
    j["env_face_size"] = again.cube().size;
  }
  if (!env_file.empty()) j["env_source"] = env_file;
  else if (scene.environment.kind == EnvironmentKind::kConstant)
    j["env_source"] = "synthetic: dark cavity, bright opening of ~1% of the sphere (the scene's is constant)";
  else j["env_source"] = "scene";
  // Equal time: each estimator renders on one thread for the same budget; its MSE is then scaled to
  // exactly that budget by the CPU time it took (the variance falls as 1/time), so neither the last
  // pass's overshoot nor other processes' bursts favour one of them.
  const double budget = env_seconds;
  CropResult timed[3];
  double cpu[3];
  for (int e = 0; e < 3; ++e) {
    double c0 = thread_cpu_seconds();
    timed[e] = render_crop(*estimators[e], cx, cy, cs, 404 + 101 * e, 1u << 30, 1, budget);
    cpu[e] = thread_cpu_seconds() - c0;
  }
  // The reference: importance sampling at 16x the test's samples, so that its own noise (which
  // rmse_against subtracts) is small next to every estimator's.
  CropResult env_ref = render_crop(*estimators[3], cx, cy, cs, 303, std::max<uint64_t>(256, 16 * timed[0].spp), threads);
  // How many environment samples can light the crop at all: above the normal of its first hits.
  {
    Film aov(RenderKey{cs, cs, 1, 0, 1}, 0, 1);
    RenderJob job;
    job.x0 = cx;
    job.y0 = cy;
    render_film(*estimators[0], aov, job);
    Rng g(23, 5);
    uint64_t above = 0, total = 0;
    for (size_t p = 0; p < size_t(cs) * cs; ++p) {
      const float* o = &aov.aov[p * 7];
      if (!(o[6] > 0.0f)) continue;  // the ray escaped: no surface
      const glm::vec3 n(o[3], o[4], o[5]);
      for (int i = 0; i < 256; ++i) {
        glm::vec3 wi;
        float pdf;
        const uint32_t u1 = g.next_u32(), u2 = g.next_u32();
        if (!estimators[0]->env->sample(n, u1, u2, wi, pdf)) continue;
        ++total;
        above += glm::dot(n, wi) > 0.0f;
      }
    }
    j["env_samples_above_horizon"] = total ? double(above) / total : 0.0;
  }
  double rmse[3];
  for (int e = 0; e < 3; ++e) {
    double r = rmse_against(timed[e].image, env_ref.image);
    rmse[e] = std::sqrt(r * r * cpu[e] / budget);
  }
  j["env_ref_spp"] = env_ref.spp;
  j["env_equal_time_seconds"] = budget;
  j["env_max_depth"] = env_depth;
  j["env_sampler"] = to_string(sampler);
  j["env_mis"] = to_string(mis);
  j["env_is_spp"] = timed[0].spp;
  j["env_bsdf_only_spp"] = timed[1].spp;
  j["env_cosine_only_spp"] = timed[2].spp;
  j["env_is_cpu_seconds"] = cpu[0];
  j["env_bsdf_only_cpu_seconds"] = cpu[1];
  j["env_cosine_only_cpu_seconds"] = cpu[2];
  j["env_is_rmse"] = rmse[0];
  j["env_bsdf_only_rmse"] = rmse[1];
  j["env_cosine_only_rmse"] = rmse[2];
  j["env_is_gain"] = rmse[0] > 0 ? rmse[1] / rmse[0] : 0.0;
  j["env_is_gain_vs_cosine"] = rmse[0] > 0 ? rmse[2] / rmse[0] : 0.0;
  j["load_average_1min_end"] = bench::load_average();

  j["threads"] = threads;
  std::cout << j.dump() << std::endl;
  return 0;
}

CommandRegistration reg{{"bench", "path tracer throughput, scaling, convergence and memory (one JSON line)",
                         std::string(kUsage) + "\n\n" + kPeerBenchUsage, {"--env-only"}, run_bench}};

}  // namespace

}  // namespace envmap
