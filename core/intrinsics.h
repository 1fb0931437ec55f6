#pragma once
// camera.json: the calibrated laparoscope (pinhole K plus OpenCV distortion k1 k2 p1 p2 k3),
// written by `bake calibrate` and `bake synth`, read by `bake mosaic` and `bake cubemap`.
// {
//   "image_size": [w, h], "fx": .., "fy": .., "cx": .., "cy": ..,
//   "distortion": [k1, k2, p1, p2, k3],
//   "rms_px": ..,             // optional: calibration RMS reprojection error
//   ...                       // other keys (per-view errors, rejected photos) are kept by the writer
// }
#include <array>
#include <filesystem>

#include <nlohmann/json.hpp>

namespace envmap {

struct Intrinsics {
  int width = 0, height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  std::array<double, 5> distortion{0, 0, 0, 0, 0};
  double rms_px = -1;  // < 0: unknown

  nlohmann::json to_json() const;
};

// Validates: positive size, fx, fy > 0, principal point inside the image, finite distortion.
// Errors name the file and the key. Keys other than the documented ones are allowed (reports).
Intrinsics read_intrinsics(const std::filesystem::path& path);
Intrinsics intrinsics_from_json(const nlohmann::json& j, const std::string& file);

}  // namespace envmap
