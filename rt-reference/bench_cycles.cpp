// rt-reference bench --peer cycles: the same scene rendered by this path tracer and by Blender's
// Cycles, alternately, at a list of spp; agreement of the converged images and time to a given
// error for each, one JSON line. The scene goes to Blender through cycles_scene.py (embedded in
// the program at build time) and a spec of world-space data written here.
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <sstream>

#include <glm/trigonometric.hpp>
#include <nlohmann/json.hpp>

#include "bench.h"
#include "brdf.h"
#include "compare.h"
#include "cycles_script.h"
#include "environment.h"
#include "error.h"
#include "json_reader.h"
#include "renderer.h"

namespace fs = std::filesystem;
using nlohmann::json;

namespace envmap {

const char* const kPeerBenchUsage =
    "rt-reference bench --peer cycles SCENE.json [--scenes s1,s2,s1c,s2c,scene] [--spp 16,64,256]\n"
    "                   [--ref-spp N] [--rounds R] [--resolution WxH] [--threads T] [--max-depth D]\n"
    "                   [--sampler sobol|independent] [--mis balance|power] [--coat-samples N] [--coat principled|layered] [--target E]\n"
    "                   [--throughput-rounds R] [--blender PATH] [--work DIR]\n"
    "Renders matched scenes with this path tracer (in process) and with Blender Cycles (CPU, T\n"
    "threads, --max-depth D = Cycles' D - 1 bounces, box filter of one pixel, no denoising, adaptive\n"
    "sampling or clamping), ours and Cycles' runs alternating, R rounds per spp (medians). The scenes,\n"
    "from SCENE.json, all without its lights except `scene`: s1 Lambertian (ior 1) under a constant\n"
    "white environment; s2 Lambertian under the scene's equirect; s1c, s2c the same with the scene's\n"
    "coated material; scene: SCENE.json as it is. --coat: Cycles' coated material is Principled BSDF\n"
    "(principled, default; its specular layer at our IOR and roughness over its Disney diffuse) or\n"
    "that specular layer plus a Lambert base weighted by (1 - F(n.v)) times the coat's mean\n"
    "transmission (layered: closer to ours; README). Prints one JSON line;\n"
    "per scene:\n"
    "  error measure            rel = RMSE over the object's pixels (our reference's depth.Z > 0) and\n"
    "                           RGB, divided by the mean radiance there; abs = that RMSE itself (the\n"
    "                           honest one on dark scenes). Each renderer against its own reference\n"
    "                           (--ref-spp, default 4096, seed 1), less that reference's own noise\n"
    "                           (half the MSE between its seed-1 and seed-2 references)\n"
    "  ours/cycles.runs         per spp: median seconds, rel and abs error; seconds: ours = scene\n"
    "                           load (BVH, textures, environment tables; once) + render; Cycles = its\n"
    "                           render call (sync, BVH, textures, world map, samples), not Blender's\n"
    "                           start-up\n"
    "  ours/cycles.spp_to_target where rel reaches --target (default 0.01): log-log interpolation\n"
    "                           of the medians (extrapolated: true outside the list, from the last two);\n"
    "                           seconds_to_target = fixed_seconds + seconds_per_spp x spp_to_target, a\n"
    "                           least-squares line through the median runs' seconds;\n"
    "                           abs_rmse_at_target: the absolute RMSE that the target means here\n"
    "  time_ratio               ours / Cycles seconds to the target (< 1: ours is faster);\n"
    "                           time_ratio_measured: the same at the lowest rel both reached in their\n"
    "                           runs (interpolated in seconds, never extrapolated)\n"
    "  object, background       converged agreement: the mean of each renderer's two references\n"
    "                           against the other's; rel_rmse, abs_rmse, predicted_rel_noise (what\n"
    "                           the references' own noise alone gives), excess_rel_rmse (the part\n"
    "                           beyond it: a real difference), mean_ratio (Cycles / ours - 1);\n"
    "                           object: flip_mean (HDR-FLIP) and flip_ours_seed_to_seed (FLIP's floor)\n"
    "  throughput               the plain bench's pt_to_embree_ratio, scaling_2t, ... on s1's scene\n"
    "                           (--throughput-rounds, default 3; 0 skips it)\n"
    "Without blender on PATH (or --blender) it prints {\"peer\": \"cycles\", \"skipped\": \"blender not\n"
    "found\"} and exits 0, so that a bench script runs on machines without it.";

namespace {

using Clock = std::chrono::steady_clock;

// Options of the peer bench.
struct PeerOptions {
  std::vector<std::string> scenes;
  std::vector<uint64_t> spp;
  uint64_t ref_spp = 4096;
  int rounds = 3, threads = 2, max_depth = 8, throughput_rounds = 3, width = 0, height = 0;
  double target = 0.01;
  SamplerKind sampler = SamplerKind::kSobol;
  MisHeuristic mis = MisHeuristic::kBalance;
  int coat_samples = RenderSettings().coat_samples;
  std::string coat = "principled";
  fs::path blender, work;
};

std::vector<std::string> split_list(const std::string& text, char separator = ',') {
  std::vector<std::string> out;
  std::stringstream ss(text);
  for (std::string item; std::getline(ss, item, separator);) out.push_back(item);
  return out;
}

std::vector<uint64_t> parse_spp_list(const std::string& text) {
  std::vector<uint64_t> out;
  for (const std::string& item : split_list(text)) {
    char* end = nullptr;
    const long long v = std::strtoll(item.c_str(), &end, 10);
    if (item.empty() || *end || v < 1 || v > (1 << 20))
      throw Error("--spp", "expected a comma-separated list of sample counts in [1, 1048576], got '" + text + "'");
    out.push_back(uint64_t(v));
  }
  if (out.empty()) throw Error("--spp", "expected at least one sample count");
  std::sort(out.begin(), out.end());
  return out;
}

// An executable file named `name` on PATH; empty when there is none.
fs::path find_on_path(const std::string& name) {
  const char* path = std::getenv("PATH");
  for (const std::string& dir : split_list(path ? path : "", ':')) {
    const fs::path p = fs::path(dir.empty() ? "." : dir) / name;
    if (access(p.c_str(), X_OK) == 0 && fs::is_regular_file(p)) return p;
  }
  return {};
}

PeerOptions parse_options(Args& args) {
  PeerOptions o;
  if (args.get("--peer", "") != "cycles") throw Error("--peer", "the only peer is 'cycles', got '" + args.get("--peer", "") + "'");
  if (args.positional().size() != 1) throw Error("bench", "expected one SCENE.json (see --help)");
  o.scenes = split_list(args.get("--scenes", "s1,s2,s1c,s2c"));
  for (const std::string& s : o.scenes)
    if (s != "s1" && s != "s2" && s != "s1c" && s != "s2c" && s != "scene")
      throw Error("--scenes", "unknown scene '" + s + "' (expected s1, s2, s1c, s2c or scene)");
  o.spp = parse_spp_list(args.get("--spp", "16,64,256"));
  o.ref_spp = uint64_t(args.get_int("--ref-spp", 4096, 2, 1 << 20));
  o.rounds = int(args.get_int("--rounds", 3, 1, 100));
  o.threads = args.has("--threads") ? thread_count(args) : 2;
  o.max_depth = int(args.get_int("--max-depth", 8, 1, 1000));
  o.throughput_rounds = int(args.get_int("--throughput-rounds", 3, 0, 100));
  o.target = args.get_double("--target", 0.01, 1e-6, 1.0);
  o.sampler = parse_sampler(args.get("--sampler", "sobol"));
  o.mis = parse_mis(args.get("--mis", "balance"));
  o.coat_samples = int(args.get_int("--coat-samples", o.coat_samples, 0, 64));
  o.coat = args.get("--coat", "principled");
  if (o.coat != "principled" && o.coat != "layered") throw Error("--coat", "expected principled or layered, got '" + o.coat + "'");
  const std::string res = args.get("--resolution", "");
  char tail = 0;
  if (!res.empty() && (std::sscanf(res.c_str(), "%dx%d%c", &o.width, &o.height, &tail) != 2 || o.width < 1 ||
                       o.height < 1 || o.width > 16384 || o.height > 16384))
    throw Error("--resolution", "expected WxH (e.g. 512x512), got '" + res + "'");
  o.blender = args.get("--blender", "");
  if (!o.blender.empty() && access(o.blender.c_str(), X_OK) != 0)
    throw Error(o.blender.string(), "--blender: not an executable file");
  if (o.blender.empty()) o.blender = find_on_path("blender");
  o.work = args.get("--work", "");
  args.finish();
  if (o.ref_spp < 4 * o.spp.back())
    throw Error("--ref-spp", "must be at least 4x the largest --spp (" + std::to_string(o.spp.back()) + "), so that the references' noise stays small");
  return o;
}

// The matched scene `name` from the user's scene.
Scene derive_scene(const Scene& base, const std::string& name, const PeerOptions& o) {
  Scene s = base;
  if (o.width > 0) s.camera.width = o.width, s.camera.height = o.height;
  if (name == "scene") return s;
  s.lights.clear();
  if (name == "s1" || name == "s2") s.material.ior = 1.0f;  // Lambertian: no coat
  if (name == "s1" || name == "s1c") {
    s.environment = EnvironmentDesc{};
    s.environment.constant = glm::vec3(1.0f);
  }
  return s;
}

template <class T>
void write_raw(const fs::path& file, const std::vector<T>& v) {
  std::ofstream f(file, std::ios::binary);
  f.write(reinterpret_cast<const char*>(v.data()), std::streamsize(v.size() * sizeof(T)));
  if (!f) throw Error(file.string(), "cannot write");
}

json vec_json(const glm::vec3& v) { return json::array({v.x, v.y, v.z}); }

// Our environment direction -> Cycles' equirect direction, as rows: our rotation about +y
// (environment_lookup_direction), then our equirect axes onto Cycles' (u = 0.5 at our -z and at
// Cycles' +x, growing towards our +x and Cycles' -y; our +y is Cycles' +z, the top row).
json environment_rows(const EnvironmentDesc& env) {
  glm::vec3 col[3];
  for (int j = 0; j < 3; ++j) {
    glm::vec3 e(0.0f);
    e[j] = 1.0f;
    const glm::vec3 d = environment_lookup_direction(env, e);
    col[j] = glm::vec3(-d.z, -d.x, d.y);
  }
  json rows = json::array();
  for (int i = 0; i < 3; ++i) rows.push_back(json::array({col[0][i], col[1][i], col[2][i]}));
  return rows;
}

// Lights in Cycles' units: a point light of power P watts has radiant intensity P / (4 pi) W/sr;
// a spot's blend is the share of its half-angle's cosine range that our smoothstep spans.
json lights_json(const Scene& s) {
  json out = json::array();
  for (const LightDesc& l : s.lights) {
    const float peak = std::max({l.intensity.x, l.intensity.y, l.intensity.z});
    if (!(peak > 0.0f)) continue;
    const bool spot = l.type != LightType::kPoint && l.outer_deg < 180.0f;
    json j = {{"type", spot ? "spot" : "point"},
              {"position", vec_json(s.light_position(l))},
              {"direction", vec_json(s.light_direction(l))},
              {"energy", 4.0 * M_PI * peak},
              {"color", vec_json(l.intensity / peak)}};
    if (spot) {
      const double co = std::cos(glm::radians(double(l.outer_deg))), ci = std::cos(glm::radians(double(l.inner_deg)));
      j["spot_size"] = 2.0 * glm::radians(double(l.outer_deg));
      j["spot_blend"] = (ci - co) / (1.0 - co);
    }
    out.push_back(j);
  }
  return out;
}

json camera_json(const Camera& c) {
  const glm::vec3 r = c.right(), u = c.true_up(), b = -c.forward(), p = c.position;
  return {{"fov_y_rad", glm::radians(double(c.fov_y_deg))},
          {"matrix", {{r.x, u.x, b.x, p.x}, {r.y, u.y, b.y, p.y}, {r.z, u.z, b.z, p.z}, {0, 0, 0, 1}}}};
}

// Writes the mesh, the texture and the script into `dir`; returns the spec without spp, seed and
// output (set per run).
json export_scene(const RenderScene& rs, const PeerOptions& o, const fs::path& dir) {
  const Scene& s = rs.scene;
  if (s.enclosure) throw Error(s.file.string(), "bench --peer cycles does not export an enclosure");
  if (s.environment.proxy_radius > 0.0f) throw Error(s.file.string(), "bench --peer cycles does not export an environment proxy (Cycles' world is at infinity)");
  if (s.environment.kind == EnvironmentKind::kCube)
    throw Error(s.file.string(), "bench --peer cycles exports equirect and constant environments only (Cycles has no cube-map world)");
  const Mesh& m = rs.mesh;
  json mesh = {{"positions", (dir / "positions.f32").string()},
               {"normals", (dir / "normals.f32").string()},
               {"triangles", (dir / "triangles.u32").string()}};
  write_raw(dir / "positions.f32", m.positions);
  write_raw(dir / "normals.f32", m.normals);
  write_raw(dir / "triangles.u32", m.triangles);
  const SurfaceMaterial& mat = rs.materials[0];
  json material = {{"lambertian", mat.eta <= 1.0f}, {"alpha", mat.alpha}, {"ior", mat.eta}, {"base_color", vec_json(mat.base_color)},
                   {"coat", o.coat}, {"transmission_mean", coat_diffuse_transmission(mat.eta)}};
  if (mat.has_uvs && !mat.texture.empty()) {
    write_raw(dir / "uvs.f32", m.uvs);
    mesh["uvs"] = (dir / "uvs.f32").string();
    write_image(dir / "texture.exr", mat.texture);  // linear, as ours looks it up
    material["texture"] = (dir / "texture.exr").string();
  }
  json env = {{"kind", s.environment.kind == EnvironmentKind::kConstant ? "constant" : "equirect"},
              {"intensity", s.environment.intensity},
              {"color", vec_json(s.environment.constant)}};
  if (s.environment.kind == EnvironmentKind::kEquirect) {
    env["image"] = fs::absolute(s.environment.path).string();
    env["rows"] = environment_rows(s.environment);
  }
  write_text_file(dir / "cycles_scene.py", kCyclesScript);
  return {{"mesh", mesh}, {"material", material}, {"environment", env}, {"lights", lights_json(s)},
          {"camera", camera_json(s.camera)}, {"width", s.camera.width}, {"height", s.camera.height},
          {"threads", o.threads}, {"bounces", o.max_depth - 1}};
}

// The log's last line that says something (Blender ends a Python error with "script failed").
std::string last_line(const fs::path& log) {
  std::ifstream f(log);
  std::string line, last;
  while (std::getline(f, line))
    if (line.find_first_not_of(" \t\r") != std::string::npos && line.rfind("Error: script failed", 0) != 0) last = line;
  return last;
}

struct Run {
  Image rgb;
  double seconds = 0;
};

// One Cycles render: blender -b --factory-startup -P cycles_scene.py -- spec.json.
Run run_cycles(const PeerOptions& o, json spec, const fs::path& dir, uint64_t spp, uint64_t seed) {
  const std::string tag = std::to_string(spp) + "_" + std::to_string(seed);
  spec["spp"] = spp;
  spec["seed"] = seed;
  spec["output"] = (dir / ("cycles_" + tag + ".exr")).string();
  spec["timing"] = (dir / ("cycles_" + tag + ".json")).string();
  const fs::path spec_file = dir / "spec.json", log = dir / "blender.log", script = dir / "cycles_scene.py";
  write_json_file(spec_file, spec);
  const pid_t pid = fork();
  if (pid == 0) {
    if (!freopen(log.c_str(), "w", stdout) || dup2(fileno(stdout), 2) < 0) _exit(126);
    execl(o.blender.c_str(), o.blender.c_str(), "-b", "--factory-startup", "-noaudio", "--python-exit-code", "1", "-P",
          script.c_str(), "--", spec_file.c_str(), (char*)nullptr);
    _exit(127);
  }
  int status = 0;
  waitpid(pid, &status, 0);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
    throw Error(o.blender.string(), "Cycles render failed (" + log.string() + "): " + last_line(log));
  const fs::path out = spec["output"].get<std::string>();
  Run r{rgb_channels(read_image(out), out.string()), read_json_file(spec["timing"].get<std::string>())["seconds"].get<double>()};
  fs::remove(out);
  return r;
}

// One render of ours, in process; `full` gets the whole film image (AOVs, for the mask).
Run run_ours(const RenderScene& rs, const PeerOptions& o, uint64_t spp, uint64_t seed, double load_seconds, Image* full = nullptr) {
  const Camera& c = rs.scene.camera;
  Film film(RenderKey{c.width, c.height, seed, 0, spp}, 0, spp);
  RenderJob job;
  job.seed = seed;
  job.threads = o.threads;
  const RenderStats st = render_film(rs, film, job);
  Image img = film_image(film);
  Run r{rgb_channels(img, "ours"), load_seconds + st.seconds};
  if (full) *full = std::move(img);
  return r;
}

double masked_mean(const Image& img, const Mask& mask) {
  double s = 0;
  size_t n = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x)
      if (mask[size_t(y) * img.width + x]) {
        for (int c = 0; c < 3; ++c) s += img.at(x, y, c);
        ++n;
      }
  return n ? s / (3.0 * n) : 0.0;
}

// A renderer's seed-1 and seed-2 references and what its runs measure against them.
struct Reference {
  Image a, b;
  double noise2 = 0;  // MSE of one reference over the mask: half the MSE between the two
  double mean = 0;
};

Reference make_reference(Image a, Image b, const Mask& mask) {
  Reference r{std::move(a), std::move(b)};
  r.noise2 = 0.5 * mse(r.a, r.b, mask);
  r.mean = masked_mean(r.a, mask);
  return r;
}

// The run's RMSE against the reference, less the reference's own noise.
double run_rmse(const Image& run, const Reference& ref, const Mask& mask) {
  return std::sqrt(std::max(0.0, mse(ref.a, run, mask) - ref.noise2));
}

Image average(const Image& a, const Image& b) {
  Image m = a;
  for (size_t i = 0; i < m.pixels.size(); ++i) m.pixels[i] = 0.5f * (a.pixels[i] + b.pixels[i]);
  return m;
}

// Converged agreement over a mask: each renderer's mean of its two references, against the other's.
json agreement(const Reference& ours, const Reference& cyc, const Mask& mask) {
  const size_t n = size_t(std::count_if(mask.begin(), mask.end(), [](uint8_t m) { return m != 0; }));
  if (n == 0) return nullptr;
  const Image o = average(ours.a, ours.b), c = average(cyc.a, cyc.b);
  const double d2 = mse(o, c, mask), predicted = 0.5 * (ours.noise2 + cyc.noise2), mean = masked_mean(o, mask);
  return {{"pixels", n},
          {"rel_rmse", std::sqrt(d2) / mean},
          {"abs_rmse", std::sqrt(d2)},
          {"predicted_rel_noise", std::sqrt(predicted) / mean},
          {"excess_rel_rmse", std::sqrt(std::max(0.0, d2 - predicted)) / mean},
          {"mean_ours", mean},
          {"mean_ratio", masked_mean(c, mask) / mean - 1.0}};
}

double flip_mean(const Image& ref, const Image& test, const Mask& mask) {
  return summarize(flip_hdr(ref, test, flip_exposure_range(ref, mask)), mask).mean;
}

// Where the error (falling along xs) reaches `target`: log-log interpolation between the two
// points around it, else extrapolation from the nearest two.
double cross_at(const std::vector<double>& xs, const std::vector<double>& errs, double target, bool& extrapolated) {
  const size_t n = xs.size();
  if (n == 1) {  // one point: the Monte Carlo rate, error ~ x^-1/2
    extrapolated = true;
    return xs[0] * std::pow(errs[0] / target, 2.0);
  }
  size_t i = 0;
  while (i + 2 < n && errs[i + 1] > target) ++i;
  extrapolated = !(errs[i] >= target && errs[i + 1] <= target);
  const double lx0 = std::log(xs[i]), lx1 = std::log(xs[i + 1]);
  const double le0 = std::log(std::max(errs[i], 1e-30)), le1 = std::log(std::max(errs[i + 1], 1e-30));
  if (!(le0 > le1)) return NAN;  // not falling: no crossing to speak of
  return std::exp(lx0 + (lx1 - lx0) * (le0 - std::log(target)) / (le0 - le1));
}

// Where a renderer's median error (json runs) reaches `err`: in seconds (key "seconds") or spp.
double at_error(const json& runs, const char* key, double err, bool& extrapolated) {
  std::vector<double> x, e;
  for (const json& r : runs) x.push_back(r[key].get<double>()), e.push_back(r["rel"].get<double>());
  return cross_at(x, e, err, extrapolated);
}

// Seconds = a + b spp, least squares over the median runs: a renderer's fixed cost per render
// (scene load, sync) and its cost per sample.
void fit_seconds(const json& runs, double& a, double& b) {
  double n = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (const json& r : runs) {
    const double x = r["spp"], y = r["seconds"];
    n += 1, sx += x, sy += y, sxx += x * x, sxy += x * y;
  }
  const double det = n * sxx - sx * sx;
  b = det > 0 ? (n * sxy - sx * sy) / det : 0.0;
  a = (sy - b * sx) / n;
  if (b <= 0 || a < 0) a = 0, b = sxy / sxx;  // timing noise above the per-sample cost (tiny images): through 0
}

// Median seconds and errors per spp; spp to the target (log-log between the runs around it, else
// from the nearest two), and the seconds that many samples take by the fit above.
json summarize_runs(const std::vector<uint64_t>& spps, const std::vector<std::vector<double>>& seconds,
                    const std::vector<std::vector<double>>& rmse, const Reference& ref, double target) {
  json runs = json::array();
  for (size_t k = 0; k < spps.size(); ++k) {
    const double e = bench::median(rmse[k]) / ref.mean;
    runs.push_back({{"spp", double(spps[k])}, {"seconds", bench::median(seconds[k])}, {"rel", e}, {"abs", e * ref.mean}});
  }
  bool extrapolated = false;
  const double spp_to = at_error(runs, "spp", target, extrapolated);
  double a, b;
  fit_seconds(runs, a, b);
  return {{"runs", runs}, {"seconds_to_target", a + b * spp_to}, {"spp_to_target", spp_to}, {"extrapolated", extrapolated},
          {"fixed_seconds", a}, {"seconds_per_spp", b}, {"reference_rel_noise", std::sqrt(ref.noise2) / ref.mean}};
}

// The time ratio at the lowest error both renderers reached in their runs: measured, not
// extrapolated (the target may lie far beyond the spp list on a dark scene).
json ratio_at_common_error(const json& ours, const json& cyc) {
  double e = 0;
  for (const json* s : {&ours, &cyc}) {
    double lo = 1e30;
    for (const json& r : (*s)["runs"]) lo = std::min(lo, r["rel"].get<double>());
    e = std::max(e, lo);
  }
  bool x0 = false, x1 = false;
  const double to = at_error(ours["runs"], "seconds", e, x0), tc = at_error(cyc["runs"], "seconds", e, x1);
  return {{"rel", e}, {"ours_seconds", to}, {"cycles_seconds", tc}, {"time_ratio", to / tc}};
}

// Both renderers on one matched scene.
json bench_scene(const Scene& scene, const PeerOptions& o, const fs::path& dir) {
  RenderSettings settings;
  settings.sampler = o.sampler;
  settings.mis = o.mis;
  settings.coat_samples = o.coat_samples;
  settings.max_depth = o.max_depth;
  const auto t0 = Clock::now();
  const auto rs = load_render_scene(scene, settings);
  const double load = std::chrono::duration<double>(Clock::now() - t0).count();
  const json spec = export_scene(*rs, o, dir);
  // References first, alternating: seeds 1 and 2 of each renderer.
  Image full;
  Run oa = run_ours(*rs, o, o.ref_spp, 1, load, &full), ca = run_cycles(o, spec, dir, o.ref_spp, 1);
  Run ob = run_ours(*rs, o, o.ref_spp, 2, load), cb = run_cycles(o, spec, dir, o.ref_spp, 2);
  const Mask object = object_mask(full, "ours");
  Mask background(object.size());
  for (size_t i = 0; i < object.size(); ++i) background[i] = !object[i];
  const Reference ro = make_reference(std::move(oa.rgb), std::move(ob.rgb), object);
  const Reference rc = make_reference(std::move(ca.rgb), std::move(cb.rgb), object);
  if (!o.work.empty()) {  // kept for a look: both converged images
    write_image(dir / "ours_reference.exr", average(ro.a, ro.b));
    write_image(dir / "cycles_reference.exr", average(rc.a, rc.b));
  }
  // The runs: ours and Cycles' alternating, each at its own seed.
  const size_t k_n = o.spp.size();
  std::vector<std::vector<double>> ts[2] = {std::vector<std::vector<double>>(k_n), std::vector<std::vector<double>>(k_n)};
  std::vector<std::vector<double>> es[2] = {std::vector<std::vector<double>>(k_n), std::vector<std::vector<double>>(k_n)};
  for (int r = 0; r < o.rounds; ++r)
    for (size_t k = 0; k < k_n; ++k) {
      const uint64_t seed = 100 + uint64_t(r) * k_n + k;
      const Run a = run_ours(*rs, o, o.spp[k], seed, load), b = run_cycles(o, spec, dir, o.spp[k], seed);
      ts[0][k].push_back(a.seconds), es[0][k].push_back(run_rmse(a.rgb, ro, object));
      ts[1][k].push_back(b.seconds), es[1][k].push_back(run_rmse(b.rgb, rc, object));
    }
  json j = {{"ours", summarize_runs(o.spp, ts[0], es[0], ro, o.target)},
            {"cycles", summarize_runs(o.spp, ts[1], es[1], rc, o.target)},
            {"ours_load_seconds", load},
            {"abs_rmse_at_target", o.target * ro.mean},
            {"object", agreement(ro, rc, object)},
            {"background", agreement(make_reference(ro.a, ro.b, background), make_reference(rc.a, rc.b, background), background)}};
  j["time_ratio"] = j["ours"]["seconds_to_target"].get<double>() / j["cycles"]["seconds_to_target"].get<double>();
  j["time_ratio_measured"] = ratio_at_common_error(j["ours"], j["cycles"]);
  j["object"]["flip_mean"] = flip_mean(average(ro.a, ro.b), average(rc.a, rc.b), object);
  j["object"]["flip_ours_seed_to_seed"] = flip_mean(ro.a, ro.b, object);
  return j;
}

// A scratch folder removed at the end unless the user named it (--work).
struct WorkDir {
  fs::path path;
  bool keep = false;
  ~WorkDir() {
    std::error_code ec;
    if (!keep && !path.empty()) fs::remove_all(path, ec);
  }
};

}  // namespace

int run_peer_bench(Args& args) {
  const PeerOptions o = parse_options(args);
  const Scene base = load_scene(args.positional()[0]);
  if (o.blender.empty()) {
    std::cout << json{{"peer", "cycles"}, {"skipped", "blender not found"}}.dump() << std::endl;
    return 0;
  }
  WorkDir work{o.work.empty() ? fs::temp_directory_path() / ("envmap_peer_" + std::to_string(getpid())) : o.work, !o.work.empty()};
  fs::create_directories(work.path);
  json j = {{"peer", "cycles"}, {"blender", o.blender.string()}, {"scene", base.file.string()}, {"spp", o.spp},
            {"ref_spp", o.ref_spp}, {"rounds", o.rounds}, {"threads", o.threads}, {"max_depth", o.max_depth},
            {"cycles_bounces", o.max_depth - 1}, {"sampler", to_string(o.sampler)}, {"mis", to_string(o.mis)}, {"coat_samples", o.coat_samples}, {"coat", o.coat}, {"target_rel_rmse", o.target},
            {"load_average_1min", bench::load_average()}};
  for (const std::string& name : o.scenes) {
    const Scene s = derive_scene(base, name, o);
    const fs::path dir = work.path / name;
    fs::create_directories(dir);
    j["scenes"][name] = bench_scene(s, o, dir);
    j["width"] = s.camera.width, j["height"] = s.camera.height;
  }
  if (o.throughput_rounds > 0) {
    const auto rs = load_render_scene(derive_scene(base, "s1", o));
    json t;
    bench::measure_throughput(*rs, 4, o.throughput_rounds, t);
    j["throughput"] = t;
  }
  j["load_average_1min_end"] = bench::load_average();
  std::cout << j.dump() << std::endl;
  return 0;
}

}  // namespace envmap
