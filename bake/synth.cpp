// `bake synth`: writes the project's procedural ground truth (see synth.h).
#include <filesystem>
#include <iostream>

#include "cli.h"
#include "error.h"
#include "image.h"
#include "synth.h"

namespace fs = std::filesystem;

namespace envmap {
namespace {

const char* kUsage = R"([--liver | --chessboard] [--out DIR] [options]

Writes synthetic ground truth. Every output is a pure function of the options and --seed
(whatever --threads is).

  (default)      a laparoscope sequence in a procedural tissue cavity:
                 DIR/frame_000.png ..., camera.json (the true camera), poses.json (K, each frame's
                 R, t and homography_to_ref, see bake/poses.h), panorama.exr (the cavity seen from
                 its centre, equirect, linear)
  --liver        DIR/liver.obj (closed two-lobed mesh, UVs, normals) and DIR/liver_albedo.png
  --chessboard   DIR/board_00.png ... (9x6 inner corners, 10 mm squares, same camera as the
                 sequence), camera.json (the truth) and views.json (each view's rvec, tvec)

Common options:
  --out DIR        output folder (default synth, or the current folder's synth_chessboard /
                   synth_liver for the other modes); created if missing
  --seed S         random seed (default 1)
  --threads T      worker threads, 0 = all (default 0); the output does not depend on it

--liver options:
  --grid N         quads per cube face edge: 12 N^2 triangles (default 32: 12288)
  --texture-tile T albedo atlas tile size: the PNG is 3T x 2T (default 320)
)";

void ensure_dir(const fs::path& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) throw Error(dir.string(), "cannot create output folder" + (ec ? ": " + ec.message() : ""));
}

int run_synth(Args& a) {
  const bool liver = a.flag("--liver"), chessboard = a.flag("--chessboard");
  if (liver && chessboard) throw Error("--liver", "give at most one of --liver and --chessboard");
  const uint32_t seed = uint32_t(a.get_int("--seed", 1, 0, 4294967295LL));
  const int threads = thread_count(a);
  if (liver) {
    fs::path out = a.get("--out", "synth_liver");
    int grid = int(a.get_int("--grid", 32, 4, 128));
    int tile = int(a.get_int("--texture-tile", 320, 16, 2048));
    a.finish();
    ensure_dir(out);
    (void)threads;
    Mesh m = make_liver_mesh(seed, grid);
    write_obj(out / "liver.obj", m);
    write_image(out / "liver_albedo.png", make_liver_albedo(seed, tile));
    std::cout << "wrote " << (out / "liver.obj").string() << " (" << m.triangle_count() << " triangles) and "
              << (out / "liver_albedo.png").string() << " (" << 3 * tile << "x" << 2 * tile << ")\n";
    return 0;
  }
  throw Error("bake synth", "only --liver is built so far");
}

CommandRegistration reg{{"synth", "synthetic ground truth: liver mesh, laparoscope sequence, chessboards", kUsage,
                         {"--liver", "--chessboard"}, run_synth}};

}  // namespace
}  // namespace envmap
