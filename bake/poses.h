#pragma once
// poses.json: the ground truth of a `bake synth` sequence, read by the mosaic tests and the
// degradation study.
// {
//   "camera": { Intrinsics (core/intrinsics.h) },
//   "frames": [ {"file": "frame_000.png", "R": [9 numbers, row-major, world->camera],
//                "t": [3 numbers], "homography_to_ref": [9 numbers, row-major]} , ... ],
//   "panorama": "panorama.exr",      // the cavity's own environment (equirect, linear)
//   "motion": "pan", ...              // the options it was made with
// }
// Camera convention: x_cam = R x_world + t, OpenCV axes (x right, y down, z forward).
// homography_to_ref maps pixel (x, y, 1) of this frame to the pixel of frame 0 that sees the same
// scene point: exact for pure rotation or a planar scene, which is what the synth sequences use
// for registration ground truth.
#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "intrinsics.h"

namespace envmap {

struct FramePose {
  std::string file;
  std::array<double, 9> R{1, 0, 0, 0, 1, 0, 0, 0, 1};
  std::array<double, 3> t{0, 0, 0};
  std::array<double, 9> homography_to_ref{1, 0, 0, 0, 1, 0, 0, 0, 1};
};

struct SequenceTruth {
  Intrinsics camera;
  std::vector<FramePose> frames;
  std::filesystem::path panorama;  // resolved
};

// Strict: errors name the file and the key ("frames[2].R: expected 9 numbers"); R must be a
// rotation. Other top-level keys (the options) are allowed.
SequenceTruth read_poses(const std::filesystem::path& path);
// Writes poses.json atomically; `extra` holds further top-level keys ("motion", options).
// truth.panorama is written relative to the file's folder.
void write_poses(const std::filesystem::path& path, const SequenceTruth& truth, const nlohmann::json& extra);

}  // namespace envmap
