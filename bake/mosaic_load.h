#pragma once
// Mosaic stage 1, load: INPUTS (image files, one video, one `bake frames` folder, or frames in
// memory) -> MosaicInput, the frames with their validity masks and the camera if known.
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "image.h"
#include "intrinsics.h"

namespace envmap {

struct MosaicFrame {
  std::string name;   // file name, or "video.mp4#123"
  cv::Mat3b image;    // BGR, 8-bit sRGB, distortion removed when the camera is known
  cv::Mat1b mask;     // 255 = usable pixel
};

// The load stage's output, every later stage's input.
struct MosaicInput {
  std::vector<MosaicFrame> frames;
  Intrinsics camera;          // width/height always set; fx.. only meaningful if camera_known
  bool camera_known = false;
  nlohmann::json upstream_rejected = nlohmann::json::array();  // from frames.json
};

// Loads INPUTS: image files, one video, or one `bake frames` folder (frames.json: masks are read).
// Raw images and video frames get masks from masks.h. `video_count` frames are sampled from a video.
MosaicInput load_mosaic_input(const std::vector<std::string>& inputs, const std::filesystem::path* camera_file,
                              int video_count);

// In-memory frames (linear RGB, e.g. `bake synth`'s), masked with masks.h; with `camera` the
// intrinsics are known. Frames must share one size.
MosaicInput input_from_images(const std::vector<Image>& linear_frames, const Intrinsics* camera);
// The same from 8-bit sRGB BGR frames (shared, not copied).
MosaicInput input_from_bgr(const std::vector<cv::Mat3b>& frames, const Intrinsics* camera);
cv::Mat3b linear_to_bgr8(const Image& linear);

// Removes lens distortion from every frame and mask (no-op for zero distortion).
void undistort_input(MosaicInput& input);

}  // namespace envmap
