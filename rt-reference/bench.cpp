// rt-reference bench: throughput, scaling, convergence and memory of the path tracer, one JSON line.
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <iostream>

#include <nlohmann/json.hpp>

#include "cli.h"
#include "error.h"
#include "environment.h"
#include "renderer.h"
#include "uv_sphere.h"

namespace fs = std::filesystem;

namespace envmap {

namespace {

const char* kUsage =
    "rt-reference bench SCENE.json [--spp N] [--crop N] [--environment CUBE_DIR|EQUIRECT] [--memory-triangles N]\n"
    "                   [--threads T]\n"
    "Prints one JSON line, all measured in this run on the scene's mesh:\n"
    "  embree_rays_per_second   rtcIntersect1 on 1M random incoherent rays (1 thread; also per CPU second)\n"
    "  pt_rays_per_second_1t/2t the path tracer's rays (camera, bounce, shadow) per second, full image,\n"
    "                           --spp N (default 4); pt_to_embree_ratio (per CPU second, 1 thread) and\n"
    "                           scaling_2t (wall time 1 thread / 2 threads) from them;\n"
    "                           scaling_2t_cpu_normalised = 2 x (rays per CPU second, 2 threads / 1 thread)\n"
    "  spp_for_1pct, seconds_for_1pct: samples and time (T threads) to 1% relative RMSE (RMSE over\n"
    "                           pixels and RGB / mean radiance) at the scene's resolution, predicted from\n"
    "                           the render's per-pixel variance; checked on a centre crop (--crop, 32)\n"
    "                           rendered at that spp against a high-spp crop reference:\n"
    "                           crop_rel_rmse_predicted vs crop_rel_rmse_measured\n"
    "  env_is_gain              environment-only lighting, centre crop, equal time (1 thread): RMSE with\n"
    "                           BSDF sampling only / RMSE with environment importance sampling + MIS;\n"
    "                           the environment is --environment, else the scene's, else (constant) a\n"
    "                           synthetic dark cavity with a bright opening\n"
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

int run_bench(Args& args) {
  if (args.positional().size() != 1) throw Error("bench", "expected one SCENE.json (see --help)");
  const uint64_t spp = uint64_t(args.get_int("--spp", 4, 1, 1 << 16));
  const int crop = int(args.get_int("--crop", 32, 8, 512));
  const long long mem_tris = args.get_int("--memory-triangles", 0, 0, 50000000);
  const int threads = args.has("--threads") ? thread_count(args) : 2;
  const fs::path env_file = args.get("--environment", "");
  args.finish();
  const Scene scene = load_scene(args.positional()[0]);
  nlohmann::json j;
  if (mem_tris > 0) {
    j["memory_triangles"] = mem_tris;
    j["peak_rss_mib"] = peak_rss_mib(scene, mem_tris, threads);
  }
  const auto rs = load_render_scene(scene);
  const Camera& cam = scene.camera;
  j["scene"] = scene.file.string();
  j["triangles"] = rs->mesh.triangle_count();
  j["width"] = cam.width;
  j["height"] = cam.height;

  double load[1] = {0};
  if (getloadavg(load, 1) == 1) j["load_average_1min"] = load[0];
  double raw, raw_cpu;
  raw_embree_rays_per_second(*rs, 1000000, raw, raw_cpu);
  j["embree_rays_per_second"] = raw;
  j["embree_rays_per_cpu_second"] = raw_cpu;

  double rate[3] = {0, 0, 0}, seconds[3] = {0, 0, 0}, pt_cpu = 0, pt_cpu_2t = 0;
  Image full;
  for (int t : {1, 2}) {
    Film film(RenderKey{cam.width, cam.height, 1, 0, spp}, 0, spp);
    RenderJob job;
    job.threads = t;
    double c0 = thread_cpu_seconds(), p0 = process_cpu_seconds();
    RenderStats s = render_film(*rs, film, job);
    if (t == 1) pt_cpu = s.rays / (thread_cpu_seconds() - c0);
    else pt_cpu_2t = s.rays / (process_cpu_seconds() - p0);
    rate[t] = s.rays / s.seconds;
    seconds[t] = s.seconds;
    if (t == 2) full = film_image(film);
  }
  j["pt_rays_per_second_1t"] = rate[1];
  j["pt_rays_per_second_2t"] = rate[2];
  j["pt_rays_per_cpu_second_1t"] = pt_cpu;
  j["pt_to_embree_ratio"] = pt_cpu / raw_cpu;  // CPU time: fair even when the machine is shared
  j["scaling_2t"] = seconds[1] / seconds[2];
  // What 2 threads would give on 2 free cores: twice the per-CPU-second rate ratio. On a shared
  // machine the wall-clock scaling above only shows how many cores the bench got.
  j["scaling_2t_cpu_normalised"] = 2.0 * pt_cpu_2t / pt_cpu;
  j["spp_bench"] = spp;

  // 1% relative RMSE: the variance of the pixel mean falls as 1/spp.
  const double mean = mean_radiance(full), rel_mse = mean_variance(full) / (mean * mean);
  const double spp_1pct = std::max(1.0, std::ceil(spp * rel_mse / 1e-4));
  j["rel_rmse_at_bench_spp"] = std::sqrt(rel_mse);
  j["spp_for_1pct"] = spp_1pct;
  j["seconds_for_1pct"] = seconds[2] * spp_1pct / spp * 2.0 / threads;  // assumes linear scaling beyond 2
  const int cx = std::max(0, cam.width / 2 - crop / 2), cy = std::max(0, cam.height / 2 - crop / 2);
  const int cs = std::min(crop, std::min(cam.width, cam.height));
  const uint64_t ref_spp = uint64_t(std::min(16.0 * spp_1pct, 4e6 / (cs * cs)));
  CropResult ref = render_crop(*rs, cx, cy, cs, 101, std::max<uint64_t>(ref_spp, 64), threads);
  CropResult test = render_crop(*rs, cx, cy, cs, 202, uint64_t(spp_1pct), threads);
  j["crop"] = cs;
  j["crop_ref_spp"] = ref.spp;
  // The prediction for the crop's own pixels, from the same variance, against the measurement.
  j["crop_rel_rmse_predicted"] = std::sqrt(mean_variance(full, cx, cy, cs) * spp / spp_1pct) / mean_radiance_in(full, cx, cy, cs);
  j["crop_rel_rmse_measured"] = rmse_against(test.image, ref.image) / mean_radiance(ref.image);

  // Environment importance sampling against BSDF-only sampling, environment light alone.
  Scene env_only = scene;
  env_only.lights.clear();
  RenderSettings with_is, without_is;
  without_is.env_sampling = false;
  auto rs_is = make_render_scene(env_only, rs->mesh, with_is);
  auto rs_bsdf = make_render_scene(env_only, rs->mesh, without_is);
  if (!env_file.empty()) {
    EnvironmentDesc d = scene.environment;
    d.kind = fs::is_directory(env_file) ? EnvironmentKind::kCube : EnvironmentKind::kEquirect;
    d.path = env_file;
    d.intensity = 1.0f;
    rs_is->env = std::make_unique<EnvironmentLight>(load_environment(d), d);
    rs_bsdf->env = std::make_unique<EnvironmentLight>(load_environment(d), d);
    j["env_source"] = env_file;
  } else if (scene.environment.kind == EnvironmentKind::kConstant) {
    rs_is->env = std::make_unique<EnvironmentLight>(synthetic_environment(), scene.environment);
    rs_bsdf->env = std::make_unique<EnvironmentLight>(synthetic_environment(), scene.environment);
    j["env_source"] = "synthetic: dark cavity, bright opening of ~1% of the sphere (the scene's is constant)";
  } else {
    j["env_source"] = "scene";
  }
  CropResult env_ref = render_crop(*rs_is, cx, cy, cs, 303, uint64_t(std::max(256.0, 1e6 / (cs * cs))), threads);
  const double budget = std::max(2.0, 64 * env_ref.seconds / env_ref.spp);  // >= 2 s: timer noise stays small
  CropResult a = render_crop(*rs_is, cx, cy, cs, 404, 1u << 30, 1, budget);
  CropResult b = render_crop(*rs_bsdf, cx, cy, cs, 505, 1u << 30, 1, budget);
  double rmse_is = rmse_against(a.image, env_ref.image), rmse_bsdf = rmse_against(b.image, env_ref.image);
  j["env_ref_spp"] = env_ref.spp;
  j["env_equal_time_seconds"] = budget;
  j["env_is_spp"] = a.spp;
  j["env_bsdf_only_spp"] = b.spp;
  j["env_is_rmse"] = rmse_is;
  j["env_bsdf_only_rmse"] = rmse_bsdf;
  j["env_is_gain"] = rmse_is > 0 ? rmse_bsdf / rmse_is : 0.0;

  j["threads"] = threads;
  std::cout << j.dump() << std::endl;
  return 0;
}

CommandRegistration reg{{"bench", "path tracer throughput, scaling, convergence and memory (one JSON line)", kUsage, {}, run_bench}};

}  // namespace

}  // namespace envmap
