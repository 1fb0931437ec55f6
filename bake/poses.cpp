// poses.json reading and writing (see poses.h).
#include "poses.h"

#include <cmath>

#include "error.h"
#include "image.h"
#include "json_reader.h"

namespace fs = std::filesystem;

namespace envmap {
namespace {

template <size_t N>
std::array<double, N> numbers(const JsonObject& o, const std::string& key) {
  const auto& a = o.array(key);
  std::array<double, N> out{};
  if (a.size() != N) o.fail(key, "expected " + std::to_string(N) + " numbers");
  for (size_t i = 0; i < N; ++i) {
    if (!a[i].is_number() || !std::isfinite(a[i].get<double>())) o.fail(key, "expected " + std::to_string(N) + " finite numbers");
    out[i] = a[i].get<double>();
  }
  return out;
}

}  // namespace

SequenceTruth read_poses(const fs::path& path) {
  const std::string name = path.string();
  nlohmann::json j = read_json_file(path);
  if (!j.is_object()) throw Error(name, "expected a JSON object");
  JsonObject root(j, name, "");
  SequenceTruth t;
  t.camera = intrinsics_from_json(root.raw("camera"), name);
  const auto& frames = root.array("frames");
  if (frames.empty()) root.fail("frames", "expected at least one frame");
  for (size_t i = 0; i < frames.size(); ++i) {
    std::string p = "frames[" + std::to_string(i) + "]";
    if (!frames[i].is_object()) throw Error(name, p + ": expected an object");
    JsonObject f(frames[i], name, p);
    FramePose fp;
    fp.file = f.string("file");
    fp.R = numbers<9>(f, "R");
    fp.t = numbers<3>(f, "t");
    fp.homography_to_ref = numbers<9>(f, "homography_to_ref");
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) {
        double d = 0;
        for (int k = 0; k < 3; ++k) d += fp.R[r * 3 + k] * fp.R[c * 3 + k];
        if (std::abs(d - (r == c)) > 1e-6) f.fail("R", "not a rotation (R R^T differs from I)");
      }
    double det = fp.R[0] * (fp.R[4] * fp.R[8] - fp.R[5] * fp.R[7]) - fp.R[1] * (fp.R[3] * fp.R[8] - fp.R[5] * fp.R[6]) +
                 fp.R[2] * (fp.R[3] * fp.R[7] - fp.R[4] * fp.R[6]);
    if (det < 0) f.fail("R", "not a rotation (determinant -1)");
    f.finish();
    t.frames.push_back(fp);
  }
  fs::path pano = root.string("panorama");
  t.panorama = pano.is_relative() ? path.parent_path() / pano : pano;
  return t;  // other top-level keys are the generator's options
}

void write_poses(const fs::path& path, const SequenceTruth& truth, const nlohmann::json& extra) {
  nlohmann::json j = extra.is_object() ? extra : nlohmann::json::object();
  j["camera"] = truth.camera.to_json();
  j["frames"] = nlohmann::json::array();
  for (const auto& f : truth.frames)
    j["frames"].push_back({{"file", f.file}, {"R", f.R}, {"t", f.t}, {"homography_to_ref", f.homography_to_ref}});
  fs::path pano = truth.panorama;
  if (!pano.empty() && pano.is_absolute()) pano = pano.lexically_relative(path.parent_path().empty() ? fs::current_path() : fs::absolute(path.parent_path()));
  j["panorama"] = pano.string();
  write_json_file(path, j);
}

}  // namespace envmap
