// rt-reference render: the path-traced ground truth of a scene.
#include <cstdio>
#include <iostream>

#include <nlohmann/json.hpp>

#include "cli.h"
#include "error.h"
#include "json_reader.h"
#include "renderer.h"

namespace fs = std::filesystem;

namespace envmap {

namespace {

const char* kUsage =
    "SCENE.json --out IMAGE.exr [--spp N] [--seed S] [--threads T] [--json F]\n"
    "                           [--shard i/n] [--checkpoint SECONDS] [--resume] [--max-depth D]\n"
    "                           [--sampler sobol|independent] [--mis balance|power] [--coat-samples N]\n"
    "  --spp N          samples per pixel of the whole render (default 64)\n"
    "  --seed S         random seed; the image is bit-identical for any --threads (default 1)\n"
    "  --shard i/n      render only shard i (0-based) of n: a disjoint range of sample indices;\n"
    "                   writes IMAGE.exr and IMAGE.exr.accum, combine with `rt-reference merge`\n"
    "  --checkpoint S   every S seconds write IMAGE.exr and IMAGE.exr.accum (the exact sample sums)\n"
    "  --resume         continue from IMAGE.exr.accum; the result equals an uninterrupted render\n"
    "  --max-depth D    scattering events per path (default 8)\n"
    "  --sampler K      sobol (default): Owen-scrambled Sobol points, stratified per pixel (pixel\n"
    "                   position, every bounce's directions): on the liver 2.5x lower relative RMSE\n"
    "                   over the object at 64 spp (2.9x on its outline), but variance.RGB overstates\n"
    "                   the error; independent: PCG32 numbers, so variance.RGB estimates the error of\n"
    "                   the pixel mean (the earlier default: --resume of its checkpoints needs it)\n"
    "  --mis H          how the environment sample and the BSDF sample are weighted: balance\n"
    "                   (default; at equal time 1.2-1.5x lower RMSE than power on the real maps,\n"
    "                   and no worse on a synthetic bright opening) or power (beta 2, the earlier\n"
    "                   estimator: --resume of its checkpoints needs --mis power)\n"
    "  --coat-samples N extra samples of the coat lobe for the environment's light at the first\n"
    "                   hit, N at a grazing view and fewer where the coat's share is smaller,\n"
    "                   weighted with the environment and BSDF samples by multi-sample MIS\n"
    "                   (default 8: over the coated liver under its cavity map a given error\n"
    "                   comes 3.5x sooner than with 0, over the whole image 1.6x; 0 is the\n"
    "                   earlier estimator: checkpoints made before coat samples resume with 0)\n"
    "  --json F         timing and variance summary\n"
    "Channels: R G B, albedo.RGB, normal.XYZ, depth.Z (0 = escaped), variance.RGB (of the pixel mean).";

void parse_shard(const std::string& text, uint64_t& i, uint64_t& n) {
  unsigned long long a = 0, b = 0;
  char tail = 0;
  if (std::sscanf(text.c_str(), "%llu/%llu%c", &a, &b, &tail) != 2 || text.find('-') != std::string::npos)
    throw Error("--shard", "expected i/n with 0 <= i < n, got '" + text + "'");
  if (b < 1 || a >= b) throw Error("--shard", "index " + std::to_string(a) + " out of range for " + std::to_string(b) + " shards (0.." + std::to_string(b ? b - 1 : 0) + ")");
  i = a;
  n = b;
}

int run_render(Args& args) {
  if (args.positional().size() != 1) throw Error("render", "expected one SCENE.json (see --help)");
  const fs::path scene_file = args.positional()[0];
  const fs::path out = args.require("--out");
  const uint64_t spp = uint64_t(args.get_int("--spp", 64, 1, 1LL << 32));
  RenderJob job;
  job.seed = uint64_t(args.get_int("--seed", 1, 0, (1LL << 62)));
  job.threads = thread_count(args);
  RenderSettings settings;
  settings.max_depth = int(args.get_int("--max-depth", 8, 1, 1000));
  settings.sampler = parse_sampler(args.get("--sampler", "sobol"));
  settings.mis = parse_mis(args.get("--mis", "balance"));
  settings.coat_samples = int(args.get_int("--coat-samples", settings.coat_samples, 0, 64));
  const std::string json_out = args.get("--json", "");
  uint64_t shard_i = 0, shard_n = 1;
  const bool sharded = args.has("--shard");
  if (sharded) parse_shard(args.get("--shard", ""), shard_i, shard_n);
  job.checkpoint_seconds = args.get_double("--checkpoint", 0, 0, 1e7);
  const bool resume = args.flag("--resume");
  args.finish();

  if (out.extension() != ".exr") throw Error(out.string(), "the output must be an .exr file");
  require_writable_parent(out);
  if (!json_out.empty()) require_writable_parent(json_out);
  std::error_code ec;
  if (fs::equivalent(out, scene_file, ec)) throw Error(out.string(), "refusing to overwrite the scene file");

  const Scene scene = load_scene(scene_file);
  for (const fs::path& input : {scene.mesh.obj, scene.material.base_texture, scene.environment.path})
    if (!input.empty() && fs::equivalent(out, input, ec)) throw Error(out.string(), "refusing to overwrite an input of the scene");
  const auto rs = load_render_scene(scene, settings);
  // The settings the render takes (make_render_scene may turn environment sampling off): a
  // checkpoint or shard of another estimator is another render.
  RenderKey key{scene.camera.width, scene.camera.height, job.seed, render_hash(scene, rs->settings), spp};
  uint64_t first, end;
  shard_range(spp, shard_i, shard_n, first, end);
  if (first == end)
    throw Error("--shard", "shard " + std::to_string(shard_i) + "/" + std::to_string(shard_n) + " has no samples: --spp " +
                               std::to_string(spp) + " is less than the shard count");
  const fs::path state = state_path(out);
  Film film;
  if (resume) {
    if (!fs::exists(state, ec)) throw Error(state.string(), "no checkpoint to resume from (render with --checkpoint first)");
    film = load_film(state);
    if (film.key.width != key.width || film.key.height != key.height || film.key.seed != key.seed ||
        film.key.scene_hash != key.scene_hash || film.key.spp != key.spp || film.first != first || film.end != end)
      throw Error(state.string(), "checkpoint belongs to a different render (scene, seed, spp, shard or settings)");
  } else {
    film = Film(key, first, end);
  }

  const bool keep_state = sharded || job.checkpoint_seconds > 0;
  job.progress = true;
  job.on_checkpoint = [&](const Film& f) {
    save_film(state, f);  // the sums first: the image alone cannot be resumed
    write_image(out, film_image(f));
  };
  RenderStats stats = render_film(*rs, film, job);
  if (keep_state || resume) save_film(state, film);
  write_image(out, film_image(film));

  if (!json_out.empty()) {
    double vmean, vmax;
    film_variance_stats(film, vmean, vmax);
    nlohmann::json j = {{"seconds", stats.seconds},
                        {"spp", film.done},
                        {"rays", stats.rays},
                        {"rays_per_second", stats.seconds > 0 ? stats.rays / stats.seconds : 0.0},
                        {"variance_mean", vmean},
                        {"variance_max", vmax},
                        {"rejected_samples", film.rejected},
                        {"width", key.width},
                        {"height", key.height},
                        {"seed", job.seed},
                        {"threads", job.threads},
                        {"max_depth", settings.max_depth},
                        {"sampler", to_string(settings.sampler)},
                        {"mis", to_string(settings.mis)},
                        {"coat_samples", settings.coat_samples},
                        {"env_sampling", rs->settings.env_sampling},
                        {"samples_first", film.first},
                        {"samples_end", film.end},
                        {"shard", std::to_string(shard_i) + "/" + std::to_string(shard_n)}};
    write_json_file(json_out, j);
  }
  return 0;
}

CommandRegistration reg{{"render", "path-trace a scene into a linear EXR with AOVs and variance", kUsage, {"--resume"}, run_render}};

}  // namespace

}  // namespace envmap
