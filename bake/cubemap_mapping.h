#pragma once
// `bake cubemap`: a mosaic -> six cube faces (core/cubemap.h orientation), an equirect image and a
// cross preview. Two mappings:
//  - seed-crop, the thesis's: six squares of one power-of-two size cut from the mosaic, overlapping
//    where it does not divide evenly, one per face (no geometry);
//  - sphere: each mosaic pixel gets its direction through the reference camera (K and the mosaic ->
//    reference-frame map that `bake mosaic` writes in summary.json). The unseen rest of the sphere
//    is the mosaic mirrored about its borders and blurred more the farther it lies, reaching its
//    mean towards 90 degrees, and mirrored again (blurred further) on the back hemisphere: a
//    continuous function of direction, so no face edge shows a seam. That is `--fill mirror`;
//    `--fill complete` synthesizes the unseen part from the seen texels instead (complete.h).
#include <array>
#include <string>

#include <opencv2/core.hpp>

#include "cubemap.h"
#include "image.h"

namespace envmap {

// 2^ceil(log2 y), the thesis's formula repaired (it squared the exponent). y >= 1.
int next_power_of_two(double y);

struct SeedCropLayout {
  int cols = 3, rows = 2;     // the grid of squares over the mosaic
  int cut = 0;                // side of each square in mosaic pixels
  int face = 0;               // face size: next_power_of_two(cut), or the override
  std::array<cv::Rect, 6> squares;  // px nx py ny pz nz, in reading order over the grid
};
SeedCropLayout seed_crop_layout(int width, int height, int face_override = 0);
CubeMap seed_crop_cubemap(const Image& mosaic, const SeedCropLayout& layout);

struct MosaicCamera {
  cv::Matx33d K;              // the reference frame's camera
  cv::Matx33d mosaic_to_ref;  // mosaic pixel (x, y, 1) -> reference-frame pixel
  std::string frame;          // the reference frame's file name (empty without a summary)
};
// The face size the sphere mapping picks: about the mosaic's angular resolution (f pi / 2 texels
// per 90 degrees), as a power of two in [64, 512].
int sphere_face_size(const MosaicCamera& cam);
CubeMap sphere_cubemap(const Image& mosaic, const MosaicCamera& cam, int face);
// The reference camera's axes in the environment (camera x right, y down, z along the mosaic's
// centre): world (x right, y up, -z forward) -> camera is right * x - down * y - c * z.
struct SphereFrame {
  cv::Vec3d right, down, c;
};
SphereFrame sphere_frame(const MosaicCamera& cam, int mosaic_width, int mosaic_height);

// One 8-bit mask per face (px nx py ny pz nz), 255 where a texel holds seen content.
using CubeMask = std::array<cv::Mat1b, 6>;
// The texels of sphere_cubemap(mosaic, cam, face) whose centre lands on a mosaic pixel that is
// non-zero in `valid` (the mosaic's size: what the frames covered, before any inpainting).
CubeMask sphere_seen(const cv::Mat1b& valid, const MosaicCamera& cam, int face);
// The sphere mapping's cube axes in the reference camera's frame (OpenCV axes): columns are the
// cube's +x, +y, +z. -z looks at the centre of the w x h mosaic, +y as near the camera's up (-y)
// as it goes. `bake cubemap` writes it as orientation.json, from which `bake scene --cavity` puts
// the cube in the world.
cv::Matx33d sphere_camera_from_cube(const MosaicCamera& cam, int w, int h);

}  // namespace envmap
