#include "intrinsics.h"

#include <cmath>

#include "error.h"
#include "json_reader.h"

namespace envmap {

nlohmann::json Intrinsics::to_json() const {
  nlohmann::json j;
  j["image_size"] = {width, height};
  j["fx"] = fx;
  j["fy"] = fy;
  j["cx"] = cx;
  j["cy"] = cy;
  j["distortion"] = distortion;
  if (rms_px >= 0) j["rms_px"] = rms_px;
  return j;
}

Intrinsics intrinsics_from_json(const nlohmann::json& j, const std::string& file) {
  JsonObject o(j, file, "");
  Intrinsics k;
  const auto& size = o.raw("image_size");
  if (!size.is_array() || size.size() != 2 || !size[0].is_number_integer() || !size[1].is_number_integer() ||
      size[0].get<long long>() < 1 || size[1].get<long long>() < 1 || size[0].get<long long>() > 65536 || size[1].get<long long>() > 65536)
    o.fail("image_size", "expected [width, height], positive integers");
  k.width = size[0].get<int>();
  k.height = size[1].get<int>();
  k.fx = o.number("fx", 0, 1e7, true, false);
  k.fy = o.number("fy", 0, 1e7, true, false);
  k.cx = o.number("cx", 0, k.width);
  k.cy = o.number("cy", 0, k.height);
  if (o.has("distortion")) {
    const auto& d = o.array("distortion");
    if (d.size() != 5) o.fail("distortion", "expected 5 numbers [k1, k2, p1, p2, k3]");
    for (int i = 0; i < 5; ++i) {
      if (!d[i].is_number() || !std::isfinite(d[i].get<double>()) || std::abs(d[i].get<double>()) > 1e3)
        o.fail("distortion", "expected 5 finite numbers [k1, k2, p1, p2, k3]");
      k.distortion[i] = d[i].get<double>();
    }
  }
  if (o.has("rms_px")) k.rms_px = o.number("rms_px", 0, 1e6);
  return k;  // other keys are report data: not checked
}

Intrinsics read_intrinsics(const std::filesystem::path& path) {
  return intrinsics_from_json(read_json_file(path), path.string());
}

}  // namespace envmap
