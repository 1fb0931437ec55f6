// `bake scene`: derives a scene file from another one, with the environment, IBL data or AO that
// a bake produced. Both renderers then read the same new file.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <system_error>

#include <unistd.h>

#include "cavity_placement.h"
#include "cli.h"
#include "error.h"
#include "footage_frame.h"
#include "proxy_distance.h"
#include "cubemap.h"
#include "image.h"
#include "json_reader.h"
#include "relight.h"
#include "scene.h"

#include <glm/geometric.hpp>

namespace fs = std::filesystem;

namespace envmap {
namespace {

// Re-expresses a path of the base scene relative to the folder of the new one.
std::string rebase(const nlohmann::json& value, const fs::path& from_dir, const fs::path& to_dir) {
  fs::path p = value.get<std::string>();
  if (p.is_relative()) p = from_dir / p;
  return fs::relative(fs::weakly_canonical(p), to_dir).generic_string();
}

std::string relative_to(const fs::path& p, const fs::path& to_dir) {
  std::error_code ec;
  if (!fs::exists(p, ec)) throw Error(p.string(), "no such file or folder");
  return fs::relative(fs::weakly_canonical(p), to_dir).generic_string();
}

// Floats written with the digits they hold (0.06, not 0.0599999986588955).
double tidy(float v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.7g", v);
  return std::strtod(buf, nullptr);
}
nlohmann::json vec_json(const glm::vec3& v) { return {tidy(v.x), tidy(v.y), tidy(v.z)}; }

// Places the liver, camera and scope light in a `bake synth --cavity` output (cavity_placement.h),
// and with `enclosure` adds the cavity as the scene's enclosure.
void place_in_cavity_json(nlohmann::json& j, const Scene& base, const fs::path& cavity, bool enclosure, const fs::path& to_dir) {
  MeshDesc rotation_only;
  rotation_only.rotate_deg = base.mesh.rotate_deg;
  Mesh liver = load_obj(base.mesh.obj);
  transform_mesh(liver, rotation_only.transform());
  const CavityPlacement p = place_in_cavity(cavity, liver, base.camera.fov_y_deg);
  j["mesh"]["scale"] = tidy(p.scale);
  j["mesh"]["translate"] = vec_json(p.translate);
  j["camera"]["position"] = vec_json(p.camera.position);
  j["camera"]["target"] = vec_json(p.camera.target);
  j["lights"] = nlohmann::json::array(
      {{{"type", "scope"}, {"intensity", vec_json(p.scope.intensity)}, {"inner_deg", tidy(p.scope.inner_deg)}, {"outer_deg", tidy(p.scope.outer_deg)}}});
  j.erase("enclosure");  // the base's, if any, is another cavity's (or this one's: added again below)
  if (enclosure)
    j["enclosure"] = {{"obj", relative_to(p.enclosure.mesh.obj, to_dir)},
                      {"base_texture", relative_to(p.enclosure.material.base_texture, to_dir)},
                      {"roughness", tidy(p.enclosure.material.roughness)},
                      {"ior", tidy(p.enclosure.material.ior)}};
  std::cerr << "placed the liver at scale " << p.scale << " in " << cavity.string() << ", camera "
            << glm::length(p.camera.position - p.camera.target) << " m from it\n";
}

// The distance cube's face size: 32 texels (2.8 degrees) resolve the organs beside the liver; the
// footage's points sample it densely (every 4th pixel of every frame).
constexpr int kDistanceCubeSize = 32;

// A cube written as the folder `dir`, under a temporary name and renamed into place, so that a
// failure leaves no folder and a rerun never mixes old faces with new ones.
void write_cube_folder(const fs::path& dir, const CubeMap& cube, const std::string& what) {
  const fs::path tmp = dir.string() + ".tmp" + std::to_string(::getpid());
  std::error_code ec;
  fs::remove_all(tmp, ec);
  fs::create_directories(tmp, ec);
  if (!fs::is_directory(tmp)) throw Error(dir.string(), "cannot create the " + what + "'s folder");
  try {
    save_cubemap(tmp, cube, false);
  } catch (...) {
    fs::remove_all(tmp, ec);
    throw;
  }
  fs::remove_all(dir, ec);
  fs::rename(tmp, dir, ec);
  if (ec) {
    fs::remove_all(tmp, ec);
    throw Error(dir.string(), "cannot move the " + what + " into place");
  }
}

// A cube baked from the cavity's own frames sits in its mosaic's reference camera: turn it into the
// world, and with `proxy` keep it at the distance that camera saw the tissue.
// proxy: "camera" (a sphere about the reference camera), "liver" (about the liver's centre), or
// empty (at infinity); either radius is the median distance from its centre to what the frames saw.
// "depth": the distance cube of what the frames saw (proxy_distance.h) from the reference camera,
// written as NEW.distance/ (out, to_dir), inside a bounding sphere about that camera.
void place_footage_cube(nlohmann::json& j, const fs::path& cube, const fs::path& cavity, const std::string& proxy,
                        const fs::path& out, const fs::path& to_dir) {
  const FootageFrame f = footage_frame(cube, cavity);
  nlohmann::json& env = j["environment"];
  nlohmann::json o = nlohmann::json::array();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) o.push_back(tidy(f.orientation[c][r]));
  env["orientation"] = o;
  env.erase("rotation_deg");
  env.erase("proxy");
  std::string how;
  if (proxy == "depth") {
    const CubeMap d = distance_cube(f.seen, f.capture, glm::transpose(f.orientation), kDistanceCubeSize);
    float far = 0.0f;
    for (const Image& face : d.faces)
      for (float v : face.pixels) far = std::max(far, v);
    const fs::path dir = to_dir / (out.stem().string() + ".distance");
    write_cube_folder(dir, d, "distance cube");
    env["proxy"] = {{"center", vec_json(f.capture)}, {"radius", tidy(1.5f * far)}, {"capture", vec_json(f.capture)},
                    {"distance", relative_to(dir, to_dir)}};
    j["background"] = "skydome";
    how = ", proxy: the frames' depth from the reference camera (" + dir.string() + ", farthest " + std::to_string(far) + " m)";
  } else if (!proxy.empty()) {
    const nlohmann::json& target = j["camera"]["target"];  // place_in_cavity aims it at the liver's centre
    const glm::vec3 center = proxy == "camera" ? f.capture : glm::vec3(target[0].get<float>(), target[1].get<float>(), target[2].get<float>());
    float radius = median_distance(f.seen, center);
    // The capture point must lie inside: a sphere about the liver reaches at least past the camera.
    radius = std::max(radius, 1.05f * glm::length(f.capture - center));
    env["proxy"] = {{"center", vec_json(center)}, {"radius", tidy(radius)}, {"capture", vec_json(f.capture)}};
    j["background"] = "skydome";  // the realtime skybox draws the faces at infinity; the dome looks the proxy up
    how = ", proxy sphere of radius " + std::to_string(radius) + " m about the " + proxy;
  }
  std::cerr << "the cube from " << cube.string() << " turned into the cavity's world" << how << "\n";
}

// The cube relit for the scene's lights (relight.h), written beside the new scene as
// NEW.relit/, which the scene then names.
void relight_json(nlohmann::json& j, const fs::path& cube, const fs::path& out, const fs::path& to_dir, const RelightOptions& options) {
  const Scene s = parse_scene(j.dump(), to_dir / out.filename());
  const fs::path dir = to_dir / (out.stem().string() + ".relit");
  write_cube_folder(dir, relight_for_scene(load_cubemap(cube), s, options), "relit cube");
  j["environment"]["cube"] = relative_to(dir, to_dir);
  std::cerr << "relit the cube for the scene's lights -> " << dir.string() << "\n";
}

int run_scene(Args& args) {
  if (args.positional().size() != 1) throw Error("bake scene", "expected one BASE.json");
  const fs::path base = args.positional()[0];
  const fs::path out = args.require("--out");
  const std::string cube = args.get("--cube", ""), equirect = args.get("--equirect", "");
  const std::string ibl = args.get("--ibl", ""), ao = args.get("--ao", "");
  const std::string cavity = args.get("--cavity", "");
  const bool enclosure = args.flag("--enclosure");
  const std::string proxy = args.get("--proxy", "");
  const bool relight = args.flag("--relight");
  RelightOptions relight_options;
  relight_options.interreflection = !args.flag("--direct-only");
  if (!relight_options.interreflection && !relight) throw Error("--direct-only", "is an option of --relight");
  args.finish();
  if (!proxy.empty() && proxy != "camera" && proxy != "liver" && proxy != "depth")
    throw Error("--proxy", "expected camera, liver or depth, got '" + proxy + "'");
  if (relight && proxy.empty()) throw Error("--relight", "needs --proxy camera|liver|depth (the texels' positions)");
  if (relight && !ibl.empty()) throw Error("--ibl", "IBL data baked from the filmed cube does not fit the relit one: leave it out (the renderers compute it on load)");
  if (!proxy.empty() && (cavity.empty() || cube.empty())) throw Error("--proxy", "needs --cavity DIR and --cube CUBE (a cube baked from DIR's frames)");
  if (!cube.empty() && !equirect.empty()) throw Error("--equirect", "give --cube or --equirect, not both");
  if (enclosure && cavity.empty()) throw Error("--enclosure", "needs --cavity DIR (the enclosure is that cavity)");

  if (!proxy.empty() && !fs::exists(fs::path(cube) / "orientation.json"))
    throw Error(cube, "has no orientation.json: --proxy needs a cube that `bake cubemap --mapping sphere` baked from the cavity's frames");
  const Scene base_scene = load_scene(base);  // the base must be valid before anything is derived from it
  std::error_code ec;
  if (fs::exists(out, ec) && fs::equivalent(out, base, ec)) throw Error(out.string(), "refusing to overwrite the base scene");
  require_writable_parent(fs::absolute(out));

  nlohmann::json j = read_json_file(base);
  const fs::path from_dir = fs::weakly_canonical(base).parent_path();
  const fs::path to_dir = fs::weakly_canonical(fs::absolute(out)).parent_path();
  auto rebase_key = [&](nlohmann::json& obj, const char* key) {
    if (obj.contains(key)) obj[key] = rebase(obj[key], from_dir, to_dir);
  };
  rebase_key(j["mesh"], "obj");
  rebase_key(j["mesh"], "ao");
  rebase_key(j["material"], "base_texture");
  if (j.contains("enclosure")) {
    rebase_key(j["enclosure"], "obj");
    rebase_key(j["enclosure"], "base_texture");
  }
  for (const char* key : {"cube", "equirect", "ibl"}) rebase_key(j["environment"], key);
  if (j["environment"].contains("proxy") && j["environment"]["proxy"].is_object()) rebase_key(j["environment"]["proxy"], "distance");

  nlohmann::json& env = j["environment"];
  if (!cube.empty() || !equirect.empty()) {
    env.erase("cube");
    env.erase("equirect");
    env.erase("constant");
    env.erase("ibl");  // IBL data belongs to the old environment
    // So do the frame a baked map sits in and the proxy it was filmed from: kept, they would place
    // another map by the old footage's pose (--cavity gives a baked cube its own again).
    env.erase("orientation");
    env.erase("proxy");
    if (!cube.empty()) env["cube"] = relative_to(cube, to_dir);
    else env["equirect"] = relative_to(equirect, to_dir);
  }
  if (!ibl.empty()) env["ibl"] = relative_to(ibl, to_dir);
  if (!ao.empty()) j["mesh"]["ao"] = relative_to(ao, to_dir);
  if (!cavity.empty()) place_in_cavity_json(j, base_scene, cavity, enclosure, to_dir);
  if (!cavity.empty() && !cube.empty() && fs::exists(fs::path(cube) / "orientation.json")) place_footage_cube(j, cube, cavity, proxy, out, to_dir);

  if (relight) relight_json(j, cube, out, to_dir, relight_options);
  // Validate what we are about to write, under its final name's folder, before writing it.
  parse_scene(j.dump(), to_dir / out.filename());
  write_json_file(out, j);
  std::cout << "wrote " << out.string() << "\n";
  return 0;
}

CommandRegistration reg{{"scene", "derive a scene file with a baked environment, IBL data or AO",
                         "BASE.json --out NEW.json [--cube DIR | --equirect IMAGE] [--ibl DIR] [--ao FILE]\n"
                         "    [--cavity DIR [--enclosure] [--proxy camera|liver|depth [--relight [--direct-only]]]]\n"
                         "  Copies BASE.json, replacing the environment (and dropping its old IBL data,\n"
                         "  orientation and proxy) and/or adding IBL data and per-vertex AO; every path is\n"
                         "  rewritten relative to NEW.json, and the result is validated before it is written.\n"
                         "  --cavity DIR (a `bake synth --cavity` output): the liver scaled to fit and centred\n"
                         "  at the cavity's environment point, the camera towards the trocar, the scope light\n"
                         "  alone (the cavity's intensity and cone); --enclosure adds the cavity as the scene's\n"
                         "  enclosure (the in-cavity truth). Without it, give --cube DIR/truth_lit for the\n"
                         "  environment-at-infinity approximation of the same view. A --cube that `bake cubemap\n"
                         "  --mapping sphere` baked from DIR's frames (it has orientation.json) is turned into\n"
                         "  the cavity's world by its reference frame's pose; --proxy keeps it on a sphere about\n"
                         "  that camera or the liver's centre (environment.proxy), of the median distance from\n"
                         "  there to what the frames' depth maps see, instead of at infinity; --proxy depth\n"
                         "  writes NEW.distance/, the distance from that camera to what the frames saw in each\n"
                         "  direction (environment.proxy.distance), and puts the cube on that surface. --relight writes\n"
                         "  NEW.relit/, the cube relit for the scene's lights instead of the filming scope's\n"
                         "  (bake/relight.h), and names it: the lights' direct light and the cavity's interreflection\n"
                         "  (as an integrating sphere's), or the direct light alone with --direct-only.",
                         {"--enclosure", "--relight", "--direct-only"}, run_scene}};

}  // namespace
}  // namespace envmap
