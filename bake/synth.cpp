// `bake synth`: writes the project's procedural ground truth (see synth.h).
#include <filesystem>
#include <iostream>

#include "cli.h"
#include "error.h"
#include "image.h"
#include "synth.h"
#include "synth_cavity.h"

namespace fs = std::filesystem;

namespace envmap {
namespace {

const char* kUsage = R"([--cavity | --liver | --chessboard] [--out DIR] [options]

Writes synthetic ground truth. Every output is a pure function of the options and --seed
(whatever --threads is).

  (default)      a laparoscope sequence (640x480, fx = fy = 500, barrel distortion k1 -0.18,
                 k2 0.03, circular field stop) in a procedural tissue cavity:
                 DIR/frame_000.png ..., camera.json (the true camera), poses.json (K, each frame's
                 R, t and homography_to_ref, see bake/poses.h), panorama.exr (the cavity seen from
                 its centre, equirect, linear)
  --cavity       a laparoscope sequence WITH PARALLAX (the study's main family): a scope pivoting
                 about a trocar in a ray-traced 3D cavity (lumpy wall, three organs), see below
  --liver        DIR/liver.obj (closed two-lobed mesh, UVs, normals) and DIR/liver_albedo.png
  --chessboard   DIR/board_00.png ... (9x6 inner corners, 10 mm squares, same camera as the
                 sequence), camera.json (the truth) and views.json (each view's rvec, tvec)
  --panorama-only FILE   only the cavity panorama (see below)

Common options:
  --out DIR        output folder, created if missing (default ./synth, ./synth_cavity,
                   ./synth_chessboard or ./synth_liver)
  --seed S         random seed (default 1)
  --threads T      worker threads, 0 = all (default 0); the output does not depend on it

Sequence options (see bake/synth.h for the cavity and why every homography is exact):
  --frames N        frame count (default 10)
  --motion M        pan (default): pure rotation about the cavity centre, a yaw sweep (at most
                    36 deg in all, so 10 frames overlap ~88%) with a slight pitch/roll drift;
                    rotate: pure rotation, the axis circling a cone (at most 20 deg) while rolling;
                    shake: the pan at half speed plus hand tremor (rotation only);
                    slide: translation sideways over the cavity's flat wall (slight yaw/roll);
                    forward: translation along the optical axis towards the flat wall;
                    static: a still camera (with --instruments 2 unless given)
                    pan/rotate/shake/static: H = K R_0 R_i^T K^-1; slide/forward: the wall's
                    plane homography (refused if a frame would see past the flat wall)
  --overlap F       consecutive-frame overlap, 0.05..0.98 (default 0.65; pan and rotate cap their sweep)
  --noise SIGMA     Gaussian sensor noise on the 8-bit [0, 1] scale (default 0.01)
  --blur PX         motion-blur length in pixels along the image motion (default 0)
  --exposure X      gain on the radiance; < 1 darker (default 1)
  --highlights X    specular strength of the wet surface (default 1; 0 = none)
  --contrast X      texture contrast about the mean tissue colour (default 1)
  --instruments N   grey tool shafts crossing the view, 0..8 (default 0)
  --width W --height H   frame size (default 640x480); K scales with it
  --panorama-width W     panorama.exr width, height W/2 (default 512)
  --panorama-only FILE   write only the cavity panorama (half-float EXR) to FILE, no frames
  Homographies map undistorted pixels of a frame to undistorted pixels of frame 0.

--cavity options (see bake/synth_cavity.h and bake/README.md):
  --frames N        1..40 (default 8): rows of a yaw sweep about the trocar, 9 frames a row,
                    insertion 4.8-7.2 cm and roll changing every frame; ~70% consecutive overlap
  --instruments N   grey metal shafts entering the view from their ports, 0..4 (default 0)
  --noise SIGMA     Gaussian sensor noise on the 8-bit [0, 1] scale (default 0.01)
  --blur PX         motion-blur length in pixels along the image motion (default 0)
  --smoke X         haze, extinction per cm, 0..1 (default 0; 0.02 light, 0.1 dense)
  --width W --height H   frame size (default 640x480); K scales with it
  --cube-size N     truth cube face size (default 256)
  Writes DIR/frame_000.png ..., depth_000.exr (camera z, m), direction_000.exr (unit direction
  from the trocar, world), instruments_000.png and highlights_000.png (masks), camera.json,
  poses.json (R, t; homography_to_ref = K R_0 R_i^T K^-1, exact only at infinity: the misfit of
  the best rotation-only and general homographies per consecutive pair is in "consecutive"),
  truth_lit/ and truth_unlit/ (the cavity without instruments seen from the environment point,
  px.exr ... nz.exr, lit by a light there / its albedo), panorama.exr (truth_lit as equirect),
  cavity.obj (wall + organs, normals, UVs) and cavity_albedo.png.

--chessboard options:
  --views N         photos, 3..100 (default 14), varied tilts (up to 35 deg) and placements
  --noise SIGMA     Gaussian noise on the 8-bit [0, 1] scale (default 0.01)
  --supersample S   S x S samples on pixels crossed by an edge (default 4)
  --width W --height H   photo size (default 640x480), the same camera as the sequence

--liver options:
  --grid N         quads per cube face edge: 12 N^2 triangles (default 32: 12288)
  --texture-tile T albedo atlas tile size: the PNG is 3T x 2T (default 320)
)";

void ensure_dir(const fs::path& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) throw Error(dir.string(), "cannot create output folder" + (ec ? ": " + ec.message() : ""));
}

int run_cavity(Args& a, uint32_t seed, int threads) {
  CavityOptions c;
  fs::path out = a.get("--out", "synth_cavity");
  c.frames = int(a.get_int("--frames", c.frames, 1, 40));
  c.instruments = int(a.get_int("--instruments", c.instruments, 0, 4));
  c.noise = a.get_double("--noise", c.noise, 0.0, 0.5);
  c.blur = a.get_double("--blur", c.blur, 0.0, 200.0);
  c.smoke = a.get_double("--smoke", c.smoke, 0.0, 1.0);
  c.width = int(a.get_int("--width", c.width, 64, 4096));
  c.height = int(a.get_int("--height", c.height, 48, 4096));
  c.cube_size = int(a.get_int("--cube-size", c.cube_size, 8, 4096));
  c.seed = seed;
  c.threads = threads;
  a.finish();
  CavitySequence s = make_cavity_sequence(c);  // any refusal comes before the output folder is made
  ensure_dir(out);
  write_cavity_sequence(out.string(), s);
  double overlap = 0, misfit = 0;
  for (const PairStats& p : s.consecutive) {
    overlap += p.overlap / double(s.consecutive.size());
    misfit = std::max(misfit, p.rotation_median);
  }
  std::cout << "wrote " << s.frames.size() << " cavity frames (" << c.width << "x" << c.height << ") with depth, direction and masks, "
            << "poses.json, truth_lit/, truth_unlit/ (" << c.cube_size << " px faces) and cavity.obj to " << out.string();
  if (!s.consecutive.empty())
    std::cout << "; mean consecutive overlap " << std::lround(100 * overlap) << "%, largest median rotation-only misfit " << misfit << " px";
  std::cout << "\n";
  return 0;
}

int run_synth(Args& a) {
  const bool liver = a.flag("--liver"), chessboard = a.flag("--chessboard"), cavity = a.flag("--cavity");
  if (int(liver) + int(chessboard) + int(cavity) > 1) throw Error("--liver", "give at most one of --cavity, --liver and --chessboard");
  const uint32_t seed = uint32_t(a.get_int("--seed", 1, 0, 4294967295LL));
  const int threads = thread_count(a);
  if (liver) {
    fs::path out = a.get("--out", "synth_liver");
    int grid = int(a.get_int("--grid", 32, 4, 128));
    int tile = int(a.get_int("--texture-tile", 320, 16, 2048));
    a.finish();
    ensure_dir(out);
    Mesh m = make_liver_mesh(seed, grid);
    write_obj(out / "liver.obj", m);
    write_image(out / "liver_albedo.png", make_liver_albedo(seed, tile, threads));
    std::cout << "wrote " << (out / "liver.obj").string() << " (" << m.triangle_count() << " triangles) and "
              << (out / "liver_albedo.png").string() << " (" << 3 * tile << "x" << 2 * tile << ")\n";
    return 0;
  }
  if (cavity) return run_cavity(a, seed, threads);
  if (chessboard) {
    ChessboardOptions c;
    fs::path out = a.get("--out", "synth_chessboard");
    c.views = int(a.get_int("--views", c.views, 3, 100));
    c.noise = a.get_double("--noise", c.noise, 0.0, 0.5);
    c.supersample = int(a.get_int("--supersample", c.supersample, 1, 16));
    c.width = int(a.get_int("--width", c.width, 64, 4096));
    c.height = int(a.get_int("--height", c.height, 48, 4096));
    c.seed = seed;
    c.threads = threads;
    a.finish();
    ChessboardSet set = make_chessboards(c);
    ensure_dir(out);
    write_chessboards(out.string(), set, c);
    std::cout << "wrote " << set.photos.size() << " chessboard photos (" << c.width << "x" << c.height
              << ", 9x6 inner corners, 10 mm), camera.json and views.json to " << out.string() << "\n";
    return 0;
  }
  SequenceOptions o;
  fs::path out = a.get("--out", "synth");
  o.frames = int(a.get_int("--frames", o.frames, 1, 1000));
  o.motion = a.get("--motion", o.motion);
  o.overlap = a.get_double("--overlap", o.overlap, 0.05, 0.98);
  o.noise = a.get_double("--noise", o.noise, 0.0, 0.5);
  o.blur = a.get_double("--blur", o.blur, 0.0, 200.0);
  o.exposure = a.get_double("--exposure", o.exposure, 0.0, 100.0);
  o.highlights = a.get_double("--highlights", o.highlights, 0.0, 100.0);
  o.contrast = a.get_double("--contrast", o.contrast, 0.0, 10.0);
  o.instruments = int(a.get_int("--instruments", o.motion == "static" ? 2 : 0, 0, 8));
  o.width = int(a.get_int("--width", o.width, 64, 4096));
  o.height = int(a.get_int("--height", o.height, 48, 4096));
  o.panorama_width = int(a.get_int("--panorama-width", o.panorama_width, 16, 8192)) / 2 * 2;
  o.seed = seed;
  o.threads = threads;
  const std::string pano_only = a.get("--panorama-only", "");
  a.finish();
  if (!pano_only.empty()) {
    // Only the cavity's environment (e.g. scenes/liver/cavity.exr), half float.
    require_writable_parent(pano_only);
    Image pano = make_cavity_panorama(o, o.panorama_width);
    write_image(pano_only, pano, WriteOptions{true});
    std::cout << "wrote " << pano_only << " (" << pano.width << "x" << pano.height << ")\n";
    return 0;
  }
  Sequence s = make_sequence(o);  // any refusal comes before the output folder is made
  ensure_dir(out);
  write_sequence(out.string(), s);
  std::cout << "wrote " << s.frames.size() << " frames (" << o.width << "x" << o.height << ", motion " << o.motion
            << "), camera.json, poses.json, panorama.exr (" << s.panorama.width << "x" << s.panorama.height << ") to "
            << out.string() << "\n";
  return 0;
}

CommandRegistration reg{{"synth", "synthetic ground truth: liver mesh, laparoscope sequences (rotation/plane, or a 3D cavity with parallax), chessboards", kUsage,
                         {"--cavity", "--liver", "--chessboard"}, run_synth}};

}  // namespace
}  // namespace envmap
