#pragma once
// `bake synth`: the project's procedural ground truth.
//  - the liver (closed two-lobed mesh with UVs and normals) and its albedo texture;
//  - a synthetic laparoscope sequence in a tissue cavity, with the true camera, poses and the
//    cavity's own panorama (bake/poses.h);
//  - synthetic chessboard photos seen by the same camera.
// Every generator is a pure function of its options and seed (and never of the thread count).
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "image.h"
#include "intrinsics.h"
#include "mesh.h"
#include "poses.h"

namespace envmap {

// ---- liver -----------------------------------------------------------------------------------
// Cube-sphere around the lobes' junction: 6 faces of n x n quads (12 n^2 triangles), one UV tile
// per face in a 3 x 2 atlas (vertices duplicated along face seams, so positions still close the
// surface). Centred at the origin, y up, about 0.2 m across (x), right lobe (-x) larger.
Mesh make_liver_mesh(uint32_t seed, int n = 32);
// The atlas painted from a solid texture evaluated on the mesh surface itself, so face seams do
// not show. Size 3 * tile x 2 * tile, linear RGB.
Image make_liver_albedo(uint32_t seed, int tile = 320, int threads = 0);

// ---- the default laparoscope -----------------------------------------------------------------
// Shared by the sequence and the chessboard photos: fx = fy = 0.78125 W, principal point slightly
// off centre, barrel distortion k1 = -0.18, k2 = 0.03 (p1 = p2 = k3 = 0).
Intrinsics default_laparoscope(int width = 640, int height = 480);
// Distorted pixel (OpenCV convention: pixel centres at integers) -> unit ray in camera axes
// (x right, y down, z forward). Inverts the radial model by Newton iteration.
cv::Vec3d pixel_to_ray(const Intrinsics& k, double x, double y);
// Camera-space point (z > 0) -> distorted pixel.
cv::Vec2d project_point(const Intrinsics& k, const cv::Vec3d& p_cam);

// ---- the cavity sequence ---------------------------------------------------------------------
struct SequenceOptions {
  int frames = 10;
  std::string motion = "pan";  // pan | rotate | shake | static (rotation) | slide | forward (translation)
  double overlap = 0.65;       // fraction of the field shared by consecutive frames (pan, slide)
  double noise = 0.01;         // Gaussian sigma on the 8-bit [0, 1] scale
  double blur = 0.0;           // motion-blur length in pixels
  double exposure = 1.0;       // gain on the linear radiance (darkness < 1)
  double highlights = 1.0;     // specular strength
  double contrast = 1.0;       // texture contrast about the mean tissue colour
  int instruments = 0;         // grey tool shafts crossing the view (any motion)
  int width = 640, height = 480;
  int panorama_width = 512;    // equirect, height = width / 2
  uint32_t seed = 1;
  int threads = 0;             // 0 = all
};

struct Sequence {
  SequenceTruth truth;          // camera, per-frame R, t, homography_to_ref
  std::vector<Image> frames;    // linear RGB, noise and rim applied (written as sRGB PNG)
  Image panorama;               // linear RGB equirect as seen from the cavity centre
  nlohmann::json options;       // what it was made with, for poses.json
};

// Geometry: the cavity is a noisy ellipsoid about the origin (semi-axes 0.25, 0.09, 0.12 m),
// cut by a flat wall at z = -0.04 m. Rotating motions (pan, rotate, shake, static) keep the
// camera centre at the origin: every homography is exact (H = K R_0 R_i^T K^-1). Translating
// motions (slide, forward) see only the flat wall (checked per pixel, else an error): the
// homography of that plane is exact. Homographies act on undistorted pixels (distortion removed
// with the camera's own model, e.g. cv::undistortPoints with P = K).
Sequence make_sequence(const SequenceOptions& o);
// The cavity radiance seen from its centre, the same function the panorama samples.
Image make_cavity_panorama(const SequenceOptions& o, int width);
// The first cavity surface point along a world ray from `origin` (the renderer's own ray cast).
bool cavity_hit(const SequenceOptions& o, const cv::Vec3d& origin, const cv::Vec3d& dir, cv::Vec3d& hit);
// Writes frame_000.png ..., camera.json, poses.json and panorama.exr into dir.
void write_sequence(const std::string& dir, const Sequence& s);

// ---- chessboards -----------------------------------------------------------------------------
struct ChessboardOptions {
  int views = 14;
  int cols = 9, rows = 6;      // inner corners
  double square_m = 0.010;
  double noise = 0.01;
  int supersample = 4;         // per axis
  int width = 640, height = 480;
  uint32_t seed = 1;
  int threads = 0;
};

struct ChessboardSet {
  Intrinsics camera;
  std::vector<Image> photos;            // linear grey-ish RGB
  std::vector<cv::Vec3d> rvecs, tvecs;  // board -> camera (OpenCV), board corners at (i s, j s, 0)
};

ChessboardSet make_chessboards(const ChessboardOptions& o);
// The inner corners of the board in board coordinates (row-major, cols fastest).
std::vector<cv::Point3f> board_corners(const ChessboardOptions& o);
void write_chessboards(const std::string& dir, const ChessboardSet& s, const ChessboardOptions& o);

// Runs f(y) for every row y in [0, h), on several threads; f must write only its own row.
void parallel_rows(int h, int threads, const std::function<void(int)>& f);

}  // namespace envmap
