// `realtime render SCENE --mode MODE --out IMAGE.exr [--png IMAGE.png] [--msaa N]`: the scene's view,
// headless through EGL, linear radiance without tone mapping.
#include <iostream>
#include <system_error>
#include <vector>

#include "cli.h"
#include "error.h"
#include "gl_context.h"
#include "renderer.h"

namespace fs = std::filesystem;

namespace envmap {
namespace {

// Outputs never replace an input: the scene file, its mesh, texture or environment images.
void refuse_overwriting_inputs(const fs::path& out, const Scene& scene) {
  std::vector<fs::path> inputs = {scene.file, scene.mesh.obj, scene.mesh.ao, scene.material.base_texture};
  if (scene.environment.kind == EnvironmentKind::kEquirect) inputs.push_back(scene.environment.path);
  if (scene.environment.kind == EnvironmentKind::kCube)
    for (const char* f : kFaceNames)
      for (const char* ext : {".exr", ".png", ".hdr", ".jpg"}) inputs.push_back(scene.environment.path / (std::string(f) + ext));
  std::error_code ec;
  for (const auto& in : inputs)
    if (!in.empty() && fs::exists(in, ec) && fs::exists(out, ec) && fs::equivalent(in, out, ec))
      throw Error(out.string(), "is an input of the scene; refusing to overwrite it");
}

int run_render(Args& args) {
  if (args.positional().size() != 1) throw Error("realtime render", "expected one scene file, got " + std::to_string(args.positional().size()));
  const fs::path scene_file = args.positional()[0];
  const Mode mode = parse_mode(args.require("--mode"));
  const fs::path out = args.require("--out");
  const std::string png = args.get("--png", "");
  const int msaa = int(args.get_int("--msaa", 4, 0, 16));
  const bool multiscatter = args.flag("--multiscatter");
  const PrefilterDevice prefilter = parse_prefilter_device(args.get("--prefilter", to_string(kDefaultPrefilter)));
  args.finish();
  if (out.extension() != ".exr") throw Error(out.string(), "--out must be a .exr file (linear radiance)");
  if (!png.empty() && fs::path(png).extension() != ".png") throw Error(png, "--png must be a .png file");
  require_writable_parent(out);
  if (!png.empty()) require_writable_parent(png);

  SceneData data = load_scene_data(load_scene(scene_file), is_ibl(mode), prefilter);
  refuse_overwriting_inputs(out, data.scene);
  if (!png.empty()) refuse_overwriting_inputs(png, data.scene);
  std::string missing = missing_ibl_data(data, mode);
  if (!missing.empty()) throw Error(scene_file.string(), missing);
  HeadlessContext context;
  Image rgba = render_image(data, mode, msaa, multiscatter);
  check_rendered_image(rgba, out.string());
  Image rgb(rgba.width, rgba.height, 3);
  for (int y = 0; y < rgb.height; ++y)
    for (int x = 0; x < rgb.width; ++x) rgb.set_rgb(x, y, rgba.rgb(x, y));
  write_image(out, rgb);
  if (!png.empty()) write_image(png, rgb);
  std::cerr << "realtime render: " << to_string(mode) << " " << rgb.width << "x" << rgb.height << " (" << context.info().renderer
            << ") -> " << out.string() << (png.empty() ? "" : " + " + png) << "\n";
  return 0;
}

CommandRegistration reg{{"render", "headless render of the scene's view (EGL): linear EXR, optional sRGB PNG",
                         "SCENE.json --mode local|seed|ibl|ibl-noao|ibl-sampled --out IMAGE.exr [--png IMAGE.png] [--msaa N] [--multiscatter]\n"
                         "  Same view and resolution as rt-reference render, linear radiance, no tone mapping.\n"
                         "  --msaa N   multisample anti-aliasing samples (default 4, 0 = off)\n"
                         "  --multiscatter  ibl modes: multiscatter energy compensation of the environment specular\n"
                         "             (off by default: the path-traced reference's BSDF is single-scattering)\n"
                         "  ibl, ibl-noao and ibl-sampled read environment.ibl (and all but ibl-noao mesh.ao) from `bake ibl`; a scene without them\n"
                         "  gets them computed on load with bake ibl's defaults, cached in SCENE_DIR/.envmap-cache/.\n"
                         "  --prefilter cpu|gpu  where that computes the prefiltered levels (default gpu: a fragment\n"
                         "             shader, faster than the CPU loop even on llvmpipe; cached apart from cpu's)\n"
                         "  The shaders are built in; ENVMAP_SHADER_DIR=DIR reads DIR/*.vert|frag|glsl instead.",
                         {"--multiscatter"}, run_render}};

}  // namespace
}  // namespace envmap
