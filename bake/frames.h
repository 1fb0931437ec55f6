#pragma once
// `bake frames`: a laparoscope video (or a folder of images) -> a few sharp, overlapping, clean
// frames with validity masks, DIR/frame_000.png, DIR/mask_000.png, DIR/frames.json.
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace envmap {

// Image files (.png .jpg .jpeg .tif .tiff .bmp, case-insensitive; not .exr) directly in `folder`, sorted by name.
std::vector<std::filesystem::path> list_images(const std::filesystem::path& folder);

// Expands files and folders into image files, in order. Throws Error naming the input when a path
// does not exist or a folder holds no image.
std::vector<std::filesystem::path> expand_image_inputs(const std::vector<std::string>& inputs);

struct FramesOptions {
  int count = 10;          // frames to keep
  int analysis_width = 320;  // frames are analysed downscaled to this width
};

struct FrameChoice {
  int source_index = -1;   // frame number in the video, or index in the sorted folder
  double sharpness = 0;    // variance of the Laplacian inside the valid mask (analysis scale)
  std::string file, mask;  // names written in DIR
};

struct FrameRejection {
  int source_index = -1;
  std::string reason;
};

struct FramesResult {
  std::vector<FrameChoice> frames;
  std::vector<FrameRejection> rejected;
  int source_frames = 0;   // frames read from the input
  int width = 0, height = 0;
  bool rim_found = false;  // a field stop was detected (one circle for the whole input)
  int rim_frames = 0;      // analysed frames where the rim was detected on its own
  int analysed = 0;        // frames analysed (every k-th of a long video)
  double travel_px = 0;    // summed frame-to-frame camera shift (full-resolution pixels)
  std::string note;        // e.g. "--count 12 > 8 usable frames: using all 8"
  nlohmann::json to_json() const;
};

// Runs the selection and writes DIR/frame_XXX.png, mask_XXX.png, frames.json.
FramesResult extract_frames(const std::filesystem::path& input, const std::filesystem::path& out_dir, const FramesOptions& options);

}  // namespace envmap
