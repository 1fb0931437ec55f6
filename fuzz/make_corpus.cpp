// Writes the seed corpus with the project's own writers: make_corpus OUT_DIR creates
// OUT_DIR/{scene,obj,camera,image}_fuzz/ with valid inputs of each kind.
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>

#include <nlohmann/json.hpp>

#include "image.h"
#include "intrinsics.h"
#include "json_reader.h"
#include "mesh.h"

namespace fs = std::filesystem;
using nlohmann::json;

static void put(const fs::path& p, const std::string& text) { std::ofstream(p, std::ios::binary) << text; }

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: make_corpus OUT_DIR\n";
    return 2;
  }
  const fs::path out = argv[1];
  for (const char* t : {"scene_fuzz", "obj_fuzz", "camera_fuzz", "image_fuzz"}) fs::create_directories(out / t);

  // Scenes: the names resolve in the fuzz target's temporary folder (mesh.obj, albedo.png, cube/).
  json cam = {{"position", {0, 0.06, 0.32}}, {"target", {0, 0, 0}}, {"up", {0, 1, 0}},
              {"fov_y_deg", 50}, {"resolution", {64, 48}}};
  json scene = {{"camera", cam},
                {"mesh", {{"obj", "mesh.obj"}, {"translate", {0, 0, 0}}, {"rotate_deg", {0, 90, 0}}, {"scale", 1}}},
                {"material", {{"base_texture", "albedo.png"}, {"roughness", 0.15}, {"ior", 1.38},
                              {"seed", {{"ambient", 0.2}, {"diffuse", 0.4}, {"specular", 0.4}, {"phong_exponent", 80}}}}},
                {"lights", {{{"type", "scope"}, {"intensity", {0.02, 0.02, 0.02}}},
                            {{"type", "spot"}, {"intensity", {1, 1, 1}}, {"position", {0, 1, 0}}, {"direction", {0, -1, 0}}, {"outer_deg", 30}, {"inner_deg", 20}},
                            {{"type", "point"}, {"intensity", {1, 1, 1}}, {"position", {0, 1, 0}}}}},
                {"environment", {{"cube", "cube"}, {"intensity", 1}, {"rotation_deg", 0}}},
                {"background", "skybox"}};
  put(out / "scene_fuzz/full.json", scene.dump(1));
  json s2 = scene;
  s2["material"] = {{"base_color", {0.5, 0.2, 0.1}}};
  s2["environment"] = {{"constant", {1, 1, 1}}};
  s2["background"] = "skydome";
  put(out / "scene_fuzz/constant.json", s2.dump());
  json s3 = s2;
  s3["environment"] = {{"equirect", "albedo.png"}, {"ibl", "cube"}};
  s3["mesh"]["ao"] = "mesh.obj";
  put(out / "scene_fuzz/equirect.json", s3.dump());
  json s4 = s2;
  s4["enclosure"] = {{"obj", "mesh.obj"}, {"scale", 3}, {"translate", {0, 0.1, 0}}, {"base_texture", "albedo.png"}, {"roughness", 0.06}, {"ior", 1.38}};
  put(out / "scene_fuzz/enclosure.json", s4.dump());

  // OBJs written by core write_obj, plus hand-shaped variants the writer does not produce.
  envmap::Mesh m;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  m.triangles = {{0, 1, 2}, {0, 2, 3}};
  m.uvs = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  envmap::compute_normals(m);
  envmap::write_obj(out / "obj_fuzz/quad.obj", m);
  put(out / "obj_fuzz/polygon.obj", "o a\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv -1 0.5 0\nvt 0 0\nvn 0 0 1\ng g1\nusemtl x\nf 1/1/1 2/1/1 3/1/1 4/1/1 5/1/1\nf -1 -2 -3\n");
  put(out / "obj_fuzz/negative.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf -3//-1 -2//-1 -1//-1\ns 1\nl 1 2\np 1\n");

  // Camera files written by Intrinsics::to_json.
  envmap::Intrinsics k;
  k.width = 640; k.height = 480; k.fx = 500; k.fy = 505; k.cx = 320; k.cy = 240;
  k.distortion = {-0.2, 0.05, 0.001, -0.001, 0.0};
  k.rms_px = 0.3;
  envmap::write_json_file(out / "camera_fuzz/camera.json", k.to_json());
  envmap::Intrinsics k2 = k;
  k2.rms_px = -1;
  json j2 = k2.to_json();
  j2.erase("distortion");
  j2["per_view_rms"] = {0.1, 0.2};
  envmap::write_json_file(out / "camera_fuzz/minimal.json", j2);

  // Tiny images written by core write_image; the corpus entry is the selector byte + the file.
  auto image_seed = [&](const std::string& name, int w, int h, int c, unsigned char sel, bool half) {
    envmap::Image img(w, h, c);
    for (size_t i = 0; i < img.pixels.size(); ++i) img.pixels[i] = float(i % 7) / 6.0f;
    const char* ext[] = {".png", ".exr", ".jpg"};
    fs::path tmp = out / ("tmp" + std::string(ext[sel % 3]));
    envmap::WriteOptions wo;
    wo.half = half;
    envmap::write_image(tmp, img, wo);
    std::ifstream f(tmp, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    fs::remove(tmp);
    put(out / "image_fuzz" / name, std::string(1, char(sel)) + bytes);
  };
  image_seed("rgb.png", 4, 3, 3, 0, false);
  image_seed("rgba.png", 2, 2, 4, 3 + 6, false);
  image_seed("grey.png", 3, 1, 1, 6 * 3, false);
  image_seed("rgb.exr", 4, 3, 3, 1, false);
  image_seed("half.exr", 2, 5, 4, 1 + 6 * 2, true);
  image_seed("rgb.jpg", 8, 8, 3, 2, false);
  image_seed("grey.jpg", 8, 1, 1, 2 + 6 * 4, false);
  return 0;
}
