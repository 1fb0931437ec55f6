#include "ibl_bake.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iostream>
#include <system_error>

#include <glm/geometric.hpp>
#include <nlohmann/json.hpp>

#include "cli.h"
#include "error.h"
#include "json_reader.h"

namespace fs = std::filesystem;

namespace envmap {

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void require_finite(const CubeMap& cube, const fs::path& dir) {
  for (int f = 0; f < 6; ++f)
    for (float v : cube.faces[f].pixels)
      if (!std::isfinite(v)) throw Error((dir / kFaceNames[f]).string(), "cube face contains non-finite values");
}

// How well 9 terms fit this map: relative error of luminance against brute force over 384 normals,
// measured on a 32 px copy (the fit error hardly depends on resolution; brute force does).
void sh9_fit_error(const CubeMap& cube, double& mean, double& max) {
  const CubeMap small = resample_cubemap(cube, std::min(cube.size, 32));
  const Sh9 sh_small = sh9_irradiance(small);
  auto lum = [](const glm::dvec3& c) { return 0.2126 * c.r + 0.7152 * c.g + 0.0722 * c.b; };
  double sum = 0.0;
  int n = 0;
  max = 0.0;
  for (int k = 0; k < 6 * 64; ++k) {
    glm::dvec3 d = cube_texel_direction(k / 64, k % 8, (k % 64) / 8, 8);
    double ref = lum(irradiance_brute_force(small, d));
    if (ref <= 0.0) continue;
    double e = std::abs(lum(sh9_eval(sh_small, d)) - ref) / ref;
    sum += e;
    max = std::max(max, e);
    ++n;
  }
  mean = n ? sum / n : 0.0;
}

int run_ibl(Args& args) {
  if (args.positional().size() != 1) throw Error("bake ibl", "expected one CUBE_DIR (see --help)");
  const fs::path cube_dir = args.positional()[0];
  const fs::path out_dir = args.require("--out");
  const std::string mesh_arg = args.get("--mesh", "");
  const std::string ao_arg = args.get("--ao-out", "");
  IblSettings settings;
  settings.samples = int(args.get_int("--samples", 512, 1, 1 << 20));
  AoOptions aoo;
  aoo.rays = int(args.get_int("--ao-rays", 128, 1, 1 << 20));
  aoo.seed = uint32_t(args.get_int("--seed", 0, 0, 0xFFFFFFFFll));
  aoo.max_distance = args.get_double("--ao-distance", 1.0, 1e-6, 1e6);
  settings.threads = aoo.threads = thread_count(args);
  const long long face_arg = args.get_int("--face", 0, 16, 4096);
  settings.dfg_samples = int(args.get_int("--dfg-samples", 0, 0, 1 << 20));
  const std::string json_arg = args.get("--json", "");
  args.finish();
  if (!ao_arg.empty() && mesh_arg.empty()) throw Error("--ao-out", "needs --mesh");

  auto t0 = std::chrono::steady_clock::now();
  CubeMap input = load_cubemap(cube_dir);
  require_finite(input, cube_dir);
  const int face = face_arg ? int(face_arg) : std::min(input.size, 256);
  if (face < 16) throw Error(cube_dir.string(), "cube faces are " + std::to_string(face) + " px; bake ibl needs at least 16 px");
  settings.face = face;
  Mesh mesh;
  fs::path ao_path;
  if (!mesh_arg.empty()) {
    mesh = load_obj(mesh_arg);
    ao_path = ao_arg.empty() ? fs::path(mesh_arg + ".ao.json") : fs::path(ao_arg);
    std::error_code ec;
    if (fs::equivalent(ao_path, mesh_arg, ec)) throw Error(ao_path.string(), "AO output would overwrite the mesh");
  }
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (!fs::is_directory(out_dir)) throw Error(out_dir.string(), "cannot create output folder");
  require_writable_parent(out_dir / "ibl.json");
  if (!ao_path.empty()) require_writable_parent(ao_path);
  const double t_load = seconds_since(t0);

  IblTimings times;
  const IblData ibl = compute_ibl(input, settings, &times);
  t0 = std::chrono::steady_clock::now();
  double err_mean = 0.0, err_max = 0.0;
  sh9_fit_error(ibl.prefiltered[0], err_mean, err_max);
  times.sh9 += seconds_since(t0);

  std::vector<float> ao;
  double t_ao = 0.0;
  if (!mesh_arg.empty()) {
    t0 = std::chrono::steady_clock::now();
    ao = vertex_ao(mesh, aoo);
    t_ao = seconds_since(t0);
  }

  const int levels = int(ibl.prefiltered.size());
  if (!ao.empty()) write_json_file(ao_path, vertex_ao_json(ao, mesh_arg, aoo.rays));
  write_ibl_folder(out_dir, ibl);

  double ao_mean = 0.0;
  for (float a : ao) ao_mean += a;
  if (!ao.empty()) ao_mean /= ao.size();
  const auto& l00 = ibl.sh9[0];
  nlohmann::json summary = {{"face_size", face}, {"input_face_size", input.size}, {"levels", levels},
                            {"samples", settings.samples}, {"threads", settings.threads},
                            {"dfg", settings.dfg_samples ? "reference " + std::to_string(settings.dfg_samples) + " samples" : std::string("fast")},
                            {"sh9_rel_error_mean", err_mean}, {"sh9_rel_error_max", err_max},
                            {"ao_vertices", ao.size()}, {"ao_rays", aoo.rays}, {"ao_mean", ao_mean},
                            {"seconds", {{"load", t_load}, {"sh9", times.sh9}, {"prefilter", times.prefilter}, {"dfg", times.dfg}, {"ao", t_ao}}}};
  std::cout << "bake ibl: " << out_dir.string() << "/ibl.json: face " << face << " px, " << levels << " levels, "
            << settings.samples << " samples, L00 = (" << l00.r << ", " << l00.g << ", " << l00.b << "), SH9 fit error mean "
            << 100.0 * err_mean << "% max " << 100.0 * err_max << "%\n"
            << "bake ibl: prefilter " << times.prefilter << " s, DFG " << times.dfg << " s";
  if (!ao.empty()) std::cout << ", AO " << ao.size() << " vertices x " << aoo.rays << " rays " << t_ao << " s (mean " << ao_mean << ") -> " << ao_path.string();
  std::cout << "\n";
  if (!json_arg.empty()) write_json_file(json_arg, summary);
  return 0;
}

CommandRegistration reg{{"ibl", "cube map -> SH9 irradiance, GGX-prefiltered mips, DFG table, per-vertex AO",
                         "CUBE_DIR --out DIR [--mesh OBJ] [--ao-out FILE] [--samples N] [--ao-rays R] [--ao-distance F]\n"
                         "  [--seed S] [--threads T] [--face N] [--dfg-samples N] [--json F]\n"
                         "  CUBE_DIR holds px nx py ny pz nz (.exr or .png). Writes DIR/ibl.json, DIR/prefiltered_{level}_{face}.exr\n"
                         "  (half float; level i: face N >> i, GGX alpha (i/(L-1))^2), DIR/dfg.exr (128x128, R = scale, G = bias).\n"
                         "  --face N: face size of level 0 (default: the input's, at most 256). --samples: at most N GGX samples per\n"
                         "  texel (512; a level of GGX alpha a draws 2048 a of them, at least 64). --mesh: per-vertex AO (--ao-rays cosine rays, default 128; --ao-distance: ray length\n"
                         "  as a fraction of the bounding-box diagonal, default 1) to --ao-out (default OBJ.ao.json).\n"
                         "  --dfg-samples N: the DFG table from N visible-normal samples per entry (the slow reference); default\n"
                         "  0: the fast product rule (core/ibl_bake.h dfg_lut), as accurate as 1024 samples or better.",
                         {},
                         run_ibl}};

}  // namespace

}  // namespace envmap
