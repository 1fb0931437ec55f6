#pragma once
// `bake synth --cavity`: synthetic laparoscope footage with real parallax, the ground truth of the
// mosaic study's main sequence family.
//
// The scene (world axes y up, metres) is ray traced with Embree (core/raytrace.h) over triangle
// meshes: a closed, lumpy abdominal wall (a displaced ellipsoid 20 x 13 x 17 cm about the origin)
// and three organs (displaced ellipsoids) resting on its floor in a ring around the environment
// point (where a simulator's liver would sit). All carry the solid tissue texture of
// synth_tissue.h (organs tinted) under the wet coat of core/brdf.h.
//
// The scope pivots about a fixed trocar point in the upper front wall and slides in and out along
// its axis: its tip (the camera) is 4.8-7.2 cm past the trocar, the tissue it looks at 3-10 cm
// in front. Frames sweep rows of yaw about the trocar (serpentine, one row per 9 frames, rows a
// pitch step apart), with insertion and slight roll changing every frame, so every frame pair has
// parallax and no homography is exact.
//
// Light: the scope light at the camera (inverse-square, a cone), the lens's vignetting, the black
// circular field stop; optional grey metal instruments entering from their own ports, haze
// (single scattering of the scope light), motion blur and sensor noise.
#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "cubemap.h"
#include "image.h"
#include "mesh.h"
#include "poses.h"

namespace envmap {

struct CavityOptions {
  int frames = 8;          // 1..40
  int instruments = 0;     // 0..4 grey tool shafts
  double noise = 0.01;     // Gaussian sigma on the 8-bit [0, 1] scale
  double blur = 0.0;       // motion-blur length in px along the image motion
  double smoke = 0.0;      // haze: extinction per cm (0 = clear, 0.05 light, 0.3 thick)
  int width = 640, height = 480;
  int cube_size = 256;     // truth cube faces
  int grid = 64;           // cube-sphere quads per face edge of the wall (organs: 5/8 of it)
  int atlas_tile = 128;    // cavity_albedo.png: 6 x 4 tiles of this size
  uint32_t seed = 1;
  int threads = 0;         // 0 = all; the output does not depend on it
};

struct CavityFrame {
  Image rgb;          // linear RGB, rim, blur, exposure and noise applied (written as sRGB PNG)
  Image depth;        // 1 channel: the seen point's z in the camera (m), 0 outside the field stop
  Image direction;    // 3 channels: unit direction (world axes) from the trocar to the point seen
  Image instruments;  // 1 channel: 1 where an instrument is seen
  Image highlights;   // 1 channel: 1 where the tissue's specular coat outshines its diffuse base
};

struct PairStats {
  int i = 0, j = 0;
  double overlap = 0;             // fraction of frame i's field seen (unoccluded) in frame j
  int points = 0;                 // depth-derived correspondences used
  double rotation_median = 0, rotation_p95 = 0;      // px misfit, best rotation-only homography
  double homography_median = 0, homography_p95 = 0;  // px misfit, best general homography
};

struct CavitySequence {
  SequenceTruth truth;               // camera, per-frame R, t, homography_to_ref (see below)
  std::vector<CavityFrame> frames;
  CubeMap env_lit, env_unlit;        // the truth environment seen from the environment point
  Image panorama;                    // env_lit as an equirect (poses.json's "panorama")
  Mesh cavity;                       // wall + organs, for cavity.obj (positions, normals, UVs)
  Image atlas;                       // albedo of cavity.obj's UV atlas (linear RGB)
  std::vector<PairStats> consecutive;  // frames (i, i + 1)
  nlohmann::json info;               // poses.json's further keys
};

// Refuses bad options (one Error naming the option). homography_to_ref is K R_0 R_i^T K^-1, the
// homography of the rotation between the frames (exact for points at infinity only): with parallax
// no homography is exact, and the rotation is what maps a pixel's direction from frame i to frame 0.
CavitySequence make_cavity_sequence(const CavityOptions& o);
// frame_000.png ..., depth_000.exr, direction_000.exr, instruments_000.png, highlights_000.png,
// camera.json, poses.json, truth_lit/ and truth_unlit/ (px.exr ... nz.exr), panorama.exr,
// cavity.obj and cavity_albedo.png.
void write_cavity_sequence(const std::string& dir, const CavitySequence& s);

// Depth-derived correspondences from frame i to frame j: frame i's pixels on a grid of `step` px,
// back-projected with their depth and the poses, kept where frame j sees the same point
// (unoccluded: j's depth there agrees within 1 %). Undistorted pixels (x = K ray / ray.z).
struct Correspondences {
  std::vector<cv::Point2d> from, to;
  int field = 0;  // frame i's grid pixels inside its field stop
};
Correspondences cavity_correspondences(const CavitySequence& s, int i, int j, int step);
// The misfit (px) of the best rotation-only homography K R K^-1 (R by Gauss-Newton on the
// pixel error, from the Wahba solution) and of the best general homography (cv::findHomography,
// least squares) on the correspondences.
PairStats cavity_parallax(const Correspondences& c, const Intrinsics& k);

}  // namespace envmap
