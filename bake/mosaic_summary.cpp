// summary.json of a mosaic: what was used, dropped and why, the pairs, and the reference camera.
#include "mosaic_types.h"

namespace envmap {

int MosaicResult::used_count() const {
  int n = 0;
  for (const auto& d : dropped) n += d.empty();
  return n;
}

static nlohmann::json matx(const cv::Matx33d& m) {
  nlohmann::json a = nlohmann::json::array();
  for (int i = 0; i < 9; ++i) a.push_back(m.val[i]);
  return a;
}

nlohmann::json MosaicResult::summary(const MosaicInput& input, const MosaicOptions& options) const {
  nlohmann::json j;
  j["status"] = ok ? "ok" : "failed";
  if (!ok) j["failure"] = failure;
  j["method"] = options.method == MosaicMethod::kSeed ? "seed" : "global";
  j["model"] = model;
  j["features"] = feature_type_name(options.features.type);
  j["match"] = options.features.match == MatchRule::kBand ? "band" : "ratio";
  nlohmann::json used = nlohmann::json::array(), rejected = input.upstream_rejected;
  for (size_t i = 0; i < input.frames.size(); ++i) {
    if (i < dropped.size() && !dropped[i].empty()) rejected.push_back({{"file", input.frames[i].name}, {"reason", dropped[i]}});
    else {
      nlohmann::json u = {{"file", input.frames[i].name}};
      if (i < to_ref.size()) u["to_reference"] = matx(to_ref[i]);
      if (i < gains.size()) u["gain"] = gains[i];
      if (i < local.size() && !local[i].empty()) u["local_max_px"] = local[i].max_displacement();
      used.push_back(u);
    }
  }
  j["frames_used"] = used;
  j["frames_rejected"] = rejected;
  nlohmann::json pj = nlohmann::json::array();
  for (const auto& p : pairs) {
    nlohmann::json q = {{"i", p.i}, {"j", p.j}, {"matches", p.matches}, {"inliers", p.inliers}};
    if (p.observations >= 0) q["observations"] = p.observations;
    if (p.residual_px >= 0) q["residual_px"] = p.residual_px;
    if (!p.note.empty()) q["note"] = p.note;
    pj.push_back(q);
  }
  j["pairs"] = pj;
  j["residual_px"] = residual_px;
  if (residual_global_px >= 0) j["residual_global_px"] = residual_global_px;
  if (options.method == MosaicMethod::kGlobal) j["local_refine"] = options.local_refine;
  if (!depth_note.empty()) {
    j["depth"] = {{"used", depth_used}, {"note", depth_note}};
    if (!depth_insertion.empty()) {
      j["depth"]["insertion"] = depth_insertion;
      j["depth"]["insertion_from"] = "each frame's centre is the trocar plus this along the shaft, in units of the reference frame's";
      j["depth"]["shaft"] = {depth_shaft[0], depth_shaft[1], depth_shaft[2]};
    }
  }
  if (instrument_pixels >= 0) j["instruments_removed"] = {{"frame_pixels", instrument_pixels}, {"regions", instrument_regions}};
  j["notes"] = notes;
  j["times_s"] = times;
  j["camera"] = {{"known", input.camera_known}, {"focal_px", focal_px}, {"focal_estimated", focal_estimated}};
  if (ok) {
    j["mosaic_size"] = {inpainted.cols, inpainted.rows};
    j["raw_size"] = {raw.cols, raw.rows};
    j["crop"] = {crop.x, crop.y, crop.width, crop.height};
    // What `bake cubemap --mapping sphere` needs: the reference camera and the map from the
    // inpainted mosaic's pixels to the reference frame's pixels.
    const cv::Matx33d mosaic_to_canvas(1, 0, crop.x, 0, 1, crop.y, 0, 0, 1);
    const cv::Matx33d mosaic_to_ref = canvas_from_ref.inv() * mosaic_to_canvas;
    const cv::Matx33d K = camera_matrix(input, focal_px);
    j["reference"] = {{"frame", input.frames[reference].name}, {"fx", K(0, 0)}, {"fy", K(1, 1)}, {"cx", K(0, 2)}, {"cy", K(1, 2)},
                      {"image_size", {input.camera.width, input.camera.height}},
                      {"mosaic_to_reference", matx(mosaic_to_ref)}};
  }
  return j;
}

}  // namespace envmap
