#include "footage_frame.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <glm/geometric.hpp>
#include <glm/matrix.hpp>

#include "error.h"
#include "image.h"
#include "json_reader.h"
#include "poses.h"
#include "scene.h"
#include "synth.h"

namespace fs = std::filesystem;

namespace envmap {
namespace {

// orientation.json's camera_from_cube (a rotation) and reference_frame.
glm::mat3 read_camera_from_cube(const fs::path& file, std::string& frame) {
  const nlohmann::json j = read_json_file(file);
  JsonObject o(j, file.string(), "");
  const glm::mat3 a = read_rotation(o, "camera_from_cube");
  frame = o.string("reference_frame");
  if (frame.empty()) o.fail("reference_frame", "empty: the mosaic's summary.json named no reference frame");
  return a;
}

glm::mat3 to_glm(const std::array<double, 9>& m) {
  glm::mat3 g;
  for (int i = 0; i < 9; ++i) g[i % 3][i / 3] = float(m[i]);  // row-major in, glm is m[column][row]
  return g;
}

// The world points a frame's depth map sees (z > 0), every `step`-th pixel of every step-th row,
// along the rays bake synth traced for them (its distortion model).
void add_seen_points(const fs::path& depth_file, const Intrinsics& k, const FramePose& pose, int step, std::vector<glm::vec3>& out) {
  const Image depth = read_image(depth_file, {true, 1});
  const glm::mat3 Rt = glm::transpose(to_glm(pose.R));
  const glm::vec3 t(float(pose.t[0]), float(pose.t[1]), float(pose.t[2]));
  for (int y = step / 2; y < depth.height; y += step)
    for (int x = step / 2; x < depth.width; x += step) {
      const float z = depth.at(x, y);
      if (!(z > 0.0f)) continue;
      const cv::Vec3d r = pixel_to_ray(k, x, y);  // the ray synth traced for this pixel (z = 1)
      const glm::vec3 ray(float(r[0] / r[2]), float(r[1] / r[2]), 1.0f);
      out.push_back(Rt * (z * ray - t));  // x_cam = R x_world + t
    }
}

// depth_NNN.exr for frame_NNN.png.
fs::path depth_file_of(const fs::path& dir, const std::string& frame, const fs::path& poses_file) {
  std::string name = frame;
  const size_t at = name.rfind("frame_");
  if (at == std::string::npos) throw Error(poses_file.string(), "frame '" + frame + "' is not named frame_NNN: no depth map goes with it");
  name.replace(at, 6, "depth_");
  return dir / fs::path(name).replace_extension(".exr");
}

}  // namespace

FootageFrame footage_frame(const fs::path& cube_dir, const fs::path& cavity_dir) {
  std::string frame;
  const glm::mat3 camera_from_cube = read_camera_from_cube(cube_dir / "orientation.json", frame);
  const fs::path poses_file = cavity_dir / "poses.json";
  const SequenceTruth truth = read_poses(poses_file);
  const auto it = std::find_if(truth.frames.begin(), truth.frames.end(), [&](const FramePose& f) { return f.file == frame; });
  if (it == truth.frames.end())
    throw Error(poses_file.string(), "has no frame '" + frame + "' (the reference frame of " + (cube_dir / "orientation.json").string() + ")");
  const glm::mat3 R = to_glm(it->R);  // world -> camera
  const glm::vec3 t(float(it->t[0]), float(it->t[1]), float(it->t[2]));
  FootageFrame out;
  out.orientation = glm::transpose(R) * camera_from_cube;
  out.capture = -(glm::transpose(R) * t);
  for (const FramePose& f : truth.frames) add_seen_points(depth_file_of(cavity_dir, f.file, poses_file), truth.camera, f, 4, out.seen);
  if (out.seen.empty()) throw Error(poses_file.string(), "no frame's depth map sees any tissue");
  return out;
}

float median_distance(const std::vector<glm::vec3>& points, const glm::vec3& p) {
  std::vector<float> d(points.size());
  for (size_t i = 0; i < points.size(); ++i) d[i] = glm::length(points[i] - p);
  std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
  return d.empty() ? 0.0f : d[d.size() / 2];
}

}  // namespace envmap
