// `bake mosaic`: input loading, the checks both methods share, summary.json, and the subcommand.
#include "mosaic.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iostream>

#include <fcntl.h>
#include <unistd.h>

#include <opencv2/calib3d.hpp>
#include <opencv2/core/hal/hal.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/stitching/detail/autocalib.hpp>
#include <opencv2/videoio.hpp>

#include "cli.h"
#include "color.h"
#include "error.h"
#include "frame_io.h"
#include "image.h"
#include "json_reader.h"
#include "masks.h"
#include "mosaic_global.h"
#include "mosaic_seams.h"
#include "mosaic_seed.h"
#include "postprocess.h"

namespace fs = std::filesystem;

namespace envmap {

static std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), ::tolower);
  return s;
}

static bool is_video(const fs::path& p) {
  const std::string e = lower(p.extension().string());
  return e == ".mp4" || e == ".avi" || e == ".mov" || e == ".mkv" || e == ".webm" || e == ".m4v" || e == ".mpg";
}

static bool is_image(const fs::path& p) {
  const std::string e = lower(p.extension().string());
  return e == ".png" || e == ".jpg" || e == ".jpeg" || e == ".tif" || e == ".tiff" || e == ".bmp" || e == ".exr";
}

static cv::Mat1b read_mask(const fs::path& path, cv::Size size) {
  ReadOptions ro;
  ro.decode_srgb = false;
  ro.channels = 1;
  const Image img = [&] {
    QuietStderr quiet;
    return read_image(path, ro);
  }();
  if (img.width != size.width || img.height != size.height)
    throw Error(path.string(), "mask is " + std::to_string(img.width) + "x" + std::to_string(img.height) +
                                   ", its frame is " + std::to_string(size.width) + "x" + std::to_string(size.height));
  cv::Mat1b m(size);
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x) m(y, x) = img.at(x, y) >= 0.5f ? 255 : 0;
  return m;
}

static void add_frame(MosaicInput& in, MosaicFrame f, const std::string& where) {
  if (!in.frames.empty() && f.image.size() != in.frames[0].image.size())
    throw Error(where, "frame is " + std::to_string(f.image.cols) + "x" + std::to_string(f.image.rows) + " but " +
                           in.frames[0].name + " is " + std::to_string(in.frames[0].image.cols) + "x" +
                           std::to_string(in.frames[0].image.rows) + " (mixed frame sizes)");
  in.frames.push_back(std::move(f));
}

static void load_frames_folder(MosaicInput& in, const fs::path& dir) {
  const fs::path json_path = dir / "frames.json";
  const nlohmann::json j = read_json_file(json_path);
  JsonObject o(j, json_path.string(), "");
  const auto& frames = o.array("frames");
  for (size_t i = 0; i < frames.size(); ++i) {
    JsonObject f(frames[i], json_path.string(), "frames[" + std::to_string(i) + "]");
    MosaicFrame mf;
    mf.name = f.string("file");
    const fs::path file = dir / mf.name;
    mf.image = read_frame(file);
    if (f.has("mask")) mf.mask = read_mask(dir / f.string("mask"), mf.image.size());
    else mf.mask = validity_mask(mf.image);
    add_frame(in, std::move(mf), file.string());
  }
  if (o.has("rejected")) in.upstream_rejected = o.raw("rejected");
}

static void load_video(MosaicInput& in, const fs::path& path, int count) {
  if (!fs::is_regular_file(path)) throw Error(path.string(), "no such video file");
  QuietStderr quiet;
  cv::VideoCapture cap(path.string(), cv::CAP_FFMPEG);
  if (!cap.isOpened()) throw Error(path.string(), "cannot open video (unknown format or corrupt)");
  std::vector<cv::Mat3b> all;
  cv::Mat frame;
  // Bounded: at most 20000 frames are read; sampled evenly afterwards.
  const long long total_hint = (long long)cap.get(cv::CAP_PROP_FRAME_COUNT);
  const int step = total_hint > count * 8 ? int(total_hint / (count * 8)) : 1;
  int index = 0;
  std::vector<int> indices;
  while (index < 20000 && cap.read(frame)) {
    if (index % step == 0 && frame.type() == CV_8UC3) {
      all.push_back(frame.clone());
      indices.push_back(index);
    }
    ++index;
  }
  if (all.empty()) throw Error(path.string(), "video has no readable frames");
  const int n = std::min<int>(count, int(all.size()));
  for (int k = 0; k < n; ++k) {
    const size_t s = n == 1 ? 0 : size_t(std::llround(double(k) * (all.size() - 1) / (n - 1)));
    MosaicFrame mf;
    mf.name = path.filename().string() + "#" + std::to_string(indices[s]);
    mf.image = all[s];
    mf.mask = validity_mask(mf.image);
    add_frame(in, std::move(mf), path.string());
  }
}

MosaicInput load_mosaic_input(const std::vector<std::string>& inputs, const fs::path* camera_file, int video_count) {
  MosaicInput in;
  if (inputs.empty()) throw Error("INPUTS", "no input frames given (images, a video, or a `bake frames` folder)");
  std::vector<fs::path> images;
  std::string where = inputs[0];
  if (inputs.size() == 1 && fs::is_directory(inputs[0])) {
    const fs::path dir = inputs[0];
    if (fs::exists(dir / "frames.json")) {
      load_frames_folder(in, dir);
    } else {
      for (const auto& e : fs::directory_iterator(dir))
        if (e.is_regular_file() && is_image(e.path())) images.push_back(e.path());
      std::sort(images.begin(), images.end());
      if (images.empty()) throw Error(dir.string(), "folder holds no images (png, jpg, tif, bmp, exr) and no frames.json");
    }
  } else if (inputs.size() == 1 && is_video(inputs[0])) {
    load_video(in, inputs[0], video_count);
  } else {
    for (const auto& s : inputs) {
      if (fs::is_directory(s)) throw Error(s, "is a folder: give either one folder or image files");
      images.push_back(s);
    }
  }
  for (const auto& p : images) {
    MosaicFrame mf;
    mf.name = p.filename().string();
    mf.image = read_frame(p);
    mf.mask = validity_mask(mf.image);
    add_frame(in, std::move(mf), p.string());
  }
  if (in.frames.size() < 2)
    throw Error(where, "a mosaic needs at least 2 frames, got " + std::to_string(in.frames.size()));
  const cv::Size size = in.frames[0].image.size();
  if (size.width < 32 || size.height < 32)
    throw Error(where, "frames are " + std::to_string(size.width) + "x" + std::to_string(size.height) + ", too small for features (at least 32x32)");
  in.camera.width = size.width;
  in.camera.height = size.height;
  if (camera_file) {
    Intrinsics k = read_intrinsics(*camera_file);
    if (k.width != size.width || k.height != size.height)
      throw Error(camera_file->string(), "image_size " + std::to_string(k.width) + "x" + std::to_string(k.height) +
                                             " does not match the frames (" + std::to_string(size.width) + "x" +
                                             std::to_string(size.height) + ")");
    in.camera = k;
    in.camera_known = true;
  }
  return in;
}

cv::Mat3b linear_to_bgr8(const Image& img) {
  cv::Mat3b out(img.height, img.width);
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      const glm::vec3 c = img.rgb(x, y);
      for (int k = 0; k < 3; ++k) out(y, x)[2 - k] = cv::saturate_cast<uchar>(linear_to_srgb(c[k]) * 255.0f + 0.5f);
    }
  return out;
}

MosaicInput input_from_images(const std::vector<Image>& frames, const Intrinsics* camera) {
  std::vector<cv::Mat3b> bgr;
  for (const Image& f : frames) bgr.push_back(linear_to_bgr8(f));
  return input_from_bgr(bgr, camera);
}

MosaicInput input_from_bgr(const std::vector<cv::Mat3b>& frames, const Intrinsics* camera) {
  MosaicInput in;
  for (size_t i = 0; i < frames.size(); ++i) {
    MosaicFrame f;
    f.name = "frame_" + std::to_string(i);
    f.image = frames[i];
    f.mask = validity_mask(f.image);
    add_frame(in, std::move(f), f.name);
  }
  if (!in.frames.empty()) {
    in.camera.width = in.frames[0].image.cols;
    in.camera.height = in.frames[0].image.rows;
  }
  if (camera) {
    in.camera = *camera;
    in.camera_known = true;
  }
  return in;
}

void undistort_input(MosaicInput& input) {
  if (!input.camera_known) return;
  bool any = false;
  for (double d : input.camera.distortion) any |= d != 0;
  if (!any) return;
  const cv::Matx33d K(input.camera.fx, 0, input.camera.cx, 0, input.camera.fy, input.camera.cy, 0, 0, 1);
  const cv::Mat dist(1, 5, CV_64F, const_cast<double*>(input.camera.distortion.data()));
  cv::Mat map1, map2;
  const cv::Size size = input.frames[0].image.size();
  cv::initUndistortRectifyMap(K, dist, cv::noArray(), K, size, CV_16SC2, map1, map2);
  for (auto& f : input.frames) {
    cv::Mat3b img;
    cv::remap(f.image, img, map1, map2, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
    cv::Mat1b m;
    cv::remap(f.mask, m, map1, map2, cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
    f.image = img;
    f.mask = m;
  }
}

std::string implausible_transform(const cv::Matx33d& H, cv::Size size, const MosaicOptions& o) {
  const double w = size.width, h = size.height;
  const auto corners = frame_corners(size);
  cv::Point2d q[4];
  for (int k = 0; k < 4; ++k) {
    const cv::Vec3d p = H * corners[k];
    if (!(p[2] > 1e-9) || !std::isfinite(p[0]) || !std::isfinite(p[1])) return "folds_back: a frame corner maps behind the reference view";
    q[k] = {p[0] / p[2], p[1] / p[2]};
  }
  double area = 0;
  for (int k = 0; k < 4; ++k) {
    const cv::Point2d a = q[(k + 1) % 4] - q[k], b = q[(k + 2) % 4] - q[(k + 1) % 4];
    if (a.x * b.y - a.y * b.x <= 0) return "folds_back: the frame's outline folds over itself";
    area += q[k].x * q[(k + 1) % 4].y - q[(k + 1) % 4].x * q[k].y;
  }
  area *= 0.5;
  const double ratio = area / (w * h);
  const double s2 = o.max_scale_change * o.max_scale_change;
  if (ratio > s2 || ratio < 1.0 / s2) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "scale_blowup: frame area %.2fx the reference's (bound %.2f)", ratio, s2);
    return buf;
  }
  // Local linear map at the frame centre.
  const double cx = w / 2, cy = h / 2, e = 1.0;
  auto map = [&](double x, double y) {
    const cv::Vec3d p = H * cv::Vec3d(x, y, 1);
    return cv::Point2d(p[0] / p[2], p[1] / p[2]);
  };
  const cv::Point2d c0 = map(cx, cy), dx = (map(cx + e, cy) - c0) / e, dy = (map(cx, cy + e) - c0) / e;
  cv::Matx22d J(dx.x, dy.x, dx.y, dy.y);
  cv::Matx21d sv;
  cv::SVD::compute(J, sv);
  const double aniso = sv(0) / std::max(sv(1), 1e-12);
  if (aniso > o.max_anisotropy) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "shear_blowup: the frame is stretched %.2f:1 (bound %.2f)", aniso, o.max_anisotropy);
    return buf;
  }
  return "";
}

double corner_error(const std::vector<cv::Matx33d>& est, const std::vector<cv::Matx33d>& truth, cv::Size size,
                    const std::vector<std::string>& dropped) {
  const auto corners = frame_corners(size);
  double sum = 0;
  int n = 0;
  for (size_t i = 0; i < est.size() && i < truth.size(); ++i) {
    if (i < dropped.size() && !dropped[i].empty()) continue;
    for (const auto& c : corners) {
      const cv::Vec3d a = est[i] * c, b = truth[i] * c;
      sum += std::hypot(a[0] / a[2] - b[0] / b[2], a[1] / a[2] - b[1] / b[2]);
      ++n;
    }
  }
  return n ? sum / n : -1;
}

double estimate_focal(const std::vector<cv::Matx33d>& hs, cv::Size size, std::string& how) {
  std::vector<double> f;
  for (const auto& H : hs) {
    double f0 = 0, f1 = 0;
    bool ok0 = false, ok1 = false;
    cv::detail::focalsFromHomography(cv::Mat(H), f0, f1, ok0, ok1);
    if (ok0 && ok1 && f0 > 0 && f1 > 0) f.push_back(std::sqrt(f0 * f1));
  }
  const double w = size.width;
  if (!f.empty()) {
    std::nth_element(f.begin(), f.begin() + f.size() / 2, f.end());
    const double m = f[f.size() / 2];
    if (m > 0.3 * w && m < 5 * w) {
      how = "focal length estimated from " + std::to_string(f.size()) + " inter-frame homographies (no --camera): " +
            std::to_string(int(std::lround(m))) + " px";
      return m;
    }
  }
  const double assumed = 0.5 * w / std::tan(35.0 * CV_PI / 180.0);
  how = "focal length not determined by the homographies (too little rotation): assumed a 70 degree field of view, " +
        std::to_string(int(std::lround(assumed))) + " px (no --camera)";
  return assumed;
}

cv::Matx33d camera_matrix(const MosaicInput& input, double focal_px) {
  if (input.camera_known) return {input.camera.fx, 0, input.camera.cx, 0, input.camera.fy, input.camera.cy, 0, 0, 1};
  return {focal_px, 0, input.camera.width / 2.0, 0, focal_px, input.camera.height / 2.0, 0, 0, 1};
}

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

bool parse_refine(const std::string& name, const std::string& option) {
  if (name == "lk") return true;
  if (name == "none") return false;
  throw Error(option, "expected lk or none, got '" + name + "'");
}

DetectedFeatures detect_frame_features(const MosaicInput& input, const MosaicOptions& options) {
  DetectedFeatures d;
  std::vector<Features>& out = d.frames;
  out.resize(input.frames.size());
  d.work_gray.resize(input.frames.size());
  d.refine_mask.resize(input.frames.size());
  d.corners.resize(input.frames.size());
  const cv::Size size = input.frames[0].image.size();
  const double scale = std::min(1.0, std::sqrt(options.work_megapixels * 1e6 / (double(size.width) * size.height)));
  // The work size is a multiple of 32 px on each side, and the way back uses each axis's own
  // factor. Detectors with an image pyramid (AKAZE's octaves, ORB's levels) scale their keypoints
  // by the level factor, which is exact only when the level sizes divide evenly: a 789 px wide work
  // image made every octave-1 keypoint 0.13% too far from the origin, and mixed-octave matches
  // drifted a 25-frame AKAZE pan by 9 px.
  const cv::Size work = scale < 1 ? cv::Size(std::max(32, int(std::lround(size.width * scale / 32)) * 32),
                                             std::max(32, int(std::lround(size.height * scale / 32)) * 32))
                                  : size;
  const double sx = double(work.width) / size.width, sy = double(work.height) / size.height;
  d.sx = sx;
  d.sy = sy;
  d.size = size;
  // Descriptors straddling the rim or a highlight would describe the mask's edge, not tissue.
  const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(7, 7));
  // Frames are independent: one per worker (each result depends on its frame only).
  cv::parallel_for_(cv::Range(0, int(input.frames.size())), [&](const cv::Range& range) {
    for (int i = range.start; i < range.end; ++i) {
      cv::Mat gray, mask;
      cv::cvtColor(input.frames[i].image, gray, cv::COLOR_BGR2GRAY);
      cv::erode(input.frames[i].mask, mask, kernel, cv::Point(-1, -1), 1, cv::BORDER_CONSTANT, 0);
      if (work != size) {
        cv::resize(gray, gray, work, 0, 0, cv::INTER_AREA);
        cv::resize(mask, mask, work, 0, 0, cv::INTER_NEAREST);
      }
      out[i] = detect_features(gray, mask, options.features);
      if (work != size)
        for (auto& k : out[i].keypoints) k.pt = cv::Point2f(float((k.pt.x + 0.5) / sx - 0.5), float((k.pt.y + 0.5) / sy - 0.5));
      if (options.method != MosaicMethod::kGlobal) continue;
      d.work_gray[i] = gray;
      cv::Mat1b full_mask = input.frames[i].mask, work_mask;
      if (work != size) cv::resize(full_mask, work_mask, work, 0, 0, cv::INTER_NEAREST);
      else work_mask = full_mask;
      const int r = DetectedFeatures::kRefineRadius + 1;
      cv::erode(work_mask, d.refine_mask[i], cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * r + 1, 2 * r + 1)),
                cv::Point(-1, -1), 1, cv::BORDER_CONSTANT, 0);
      if (options.track_corners)
        cv::goodFeaturesToTrack(gray, d.corners[i], DetectedFeatures::kMaxCorners, 0.005, 7, d.refine_mask[i], 5);
    }
  });
  return d;
}

cv::Matx33d translation(double dx, double dy) { return cv::Matx33d(1, 0, dx, 0, 1, dy, 0, 0, 1); }

std::array<cv::Vec3d, 4> frame_corners(cv::Size size) {
  const double w = size.width, h = size.height;
  return {cv::Vec3d(0, 0, 1), cv::Vec3d(w, 0, 1), cv::Vec3d(w, h, 1), cv::Vec3d(0, h, 1)};
}

cv::Rect warped_bounds(const cv::Matx33d& H, cv::Size size, cv::Size canvas) {
  double x0 = 1e18, y0 = 1e18, x1 = -1e18, y1 = -1e18;
  for (const cv::Vec3d& c : frame_corners(size)) {
    const cv::Vec3d p = H * c;
    x0 = std::min(x0, p[0] / p[2]); x1 = std::max(x1, p[0] / p[2]);
    y0 = std::min(y0, p[1] / p[2]); y1 = std::max(y1, p[1] / p[2]);
  }
  return clipped_rect(x0 - 1, y0 - 1, x1 + 2, y1 + 2, canvas);
}

cv::Rect clipped_rect(double x0, double y0, double x1, double y1, cv::Size canvas) {
  // Clamped as doubles first: a frame whose edge nears the horizon line maps tens of thousands of
  // pixels out, and int arithmetic on such a box overflowed into a rectangle outside the canvas.
  auto clamp = [](double v, int hi) { return std::isfinite(v) ? int(std::clamp(v, 0.0, double(hi))) : (v > 0 ? hi : 0); };
  const int a = clamp(std::floor(x0), canvas.width), b = clamp(std::floor(y0), canvas.height);
  const int c = clamp(std::ceil(x1), canvas.width), d = clamp(std::ceil(y1), canvas.height);
  return c > a && d > b ? cv::Rect(a, b, c - a, d - b) : cv::Rect();
}

PointPairs match_frames(const Features& fi, const Features& fj, const FeatureOptions& options) {
  PointPairs p;
  for (const auto& m : match_features(fi, fj, options)) {
    p.a.push_back(fi.keypoints[m.queryIdx].pt);
    p.b.push_back(fj.keypoints[m.trainIdx].pt);
  }
  return p;
}

// The distance cv::norm gives for two descriptor rows (Hamming exactly; L2 up to the last bit of
// its summation order), without its per-call setup, which cost 15x the comparison itself for ORB's
// 32 bytes: guided matching spent most of a pan's registration there.
static double descriptor_distance(const cv::Mat& da, int a, const cv::Mat& db, int b, int norm) {
  if (norm == cv::NORM_HAMMING) return cv::hal::normHamming(da.ptr<uchar>(a), db.ptr<uchar>(b), da.cols);
  const float* x = da.ptr<float>(a);
  const float* y = db.ptr<float>(b);
  double s = 0;
  for (int k = 0; k < da.cols; ++k) s += double(x[k] - y[k]) * double(x[k] - y[k]);
  return std::sqrt(s);
}

// For each keypoint of `from`, the index of its match among `to`'s keypoints within `radius_px`
// of where `from_to` carries it (Lowe's ratio among those candidates), or -1.
static std::vector<int> guided_best(const Features& from, const Features& to, const cv::Matx33d& from_to, double radius_px,
                                    const FeatureOptions& options) {
  std::vector<int> best_of(from.keypoints.size(), -1);
  if (from.keypoints.empty() || to.keypoints.empty()) return best_of;
  // descriptor_distance reads rows as bytes (binary detectors) or floats (SIFT).
  CV_Assert(from.descriptors.type() == to.descriptors.type() && from.descriptors.cols == to.descriptors.cols &&
            from.descriptors.type() == (options.type == FeatureType::kSift ? CV_32F : CV_8U));
  // `to`'s keypoints in a grid of radius-sized cells: each `from` keypoint is compared with the
  // few within the radius instead of all of them.
  const double cell = std::max(radius_px, 1.0);
  float max_x = 0, max_y = 0;
  for (const auto& k : to.keypoints) { max_x = std::max(max_x, k.pt.x); max_y = std::max(max_y, k.pt.y); }
  const int gw = int(max_x / cell) + 1, gh = int(max_y / cell) + 1;
  std::vector<std::vector<int>> grid(size_t(gw) * gh);
  for (int a = 0; a < int(to.keypoints.size()); ++a) {
    const cv::Point2f& q = to.keypoints[a].pt;
    grid[size_t(std::clamp(int(q.y / cell), 0, gh - 1)) * gw + std::clamp(int(q.x / cell), 0, gw - 1)].push_back(a);
  }
  const int norm = options.type == FeatureType::kSift ? cv::NORM_L2 : cv::NORM_HAMMING;
  const double floor = norm == cv::NORM_L2 ? options.band_floor_sift : options.band_floor_binary;
  for (int b = 0; b < int(from.keypoints.size()); ++b) {
    const cv::Point2f& x = from.keypoints[b].pt;
    const cv::Vec3d h = from_to * cv::Vec3d(x.x, x.y, 1);
    if (!(h[2] > 0)) continue;
    const double px = h[0] / h[2], py = h[1] / h[2];
    if (!std::isfinite(px) || !std::isfinite(py) || px < -cell || py < -cell || px > max_x + cell || py > max_y + cell) continue;
    const int cx = int(std::floor(px / cell)), cy = int(std::floor(py / cell));
    double best = 1e300, second = 1e300;
    int best_a = -1;
    for (int gy = std::max(cy - 1, 0); gy <= std::min(cy + 1, gh - 1); ++gy)
      for (int gx = std::max(cx - 1, 0); gx <= std::min(cx + 1, gw - 1); ++gx)
        for (int a : grid[size_t(gy) * gw + gx]) {
          const cv::Point2f& q = to.keypoints[a].pt;
          if ((q.x - px) * (q.x - px) + (q.y - py) * (q.y - py) > radius_px * radius_px) continue;
          const double d = descriptor_distance(to.descriptors, a, from.descriptors, b, norm);
          if (d < best) { second = best; best = d; best_a = a; }
          else if (d < second) second = d;
        }
    // A lone candidate is no evidence: near the prediction, wrong ones pull the adjustment
    // towards the prediction's own drift. The band rule's floor keeps only close descriptors, as
    // the unguided matching does: the distant ones are the poorly located keypoints (with them,
    // a 25-frame pan's mean corner error was 1.5 px instead of 0.1).
    if (best_a >= 0 && second < 1e300 && best < options.ratio * second && best <= floor) best_of[b] = best_a;
  }
  return best_of;
}

PointPairs match_frames_guided(const Features& fi, const Features& fj, const cv::Matx33d& j_to_i, double radius_px,
                              const FeatureOptions& options) {
  // Mutual: b's best in i is a, and a's best in j is b.
  const std::vector<int> j_best = guided_best(fj, fi, j_to_i, radius_px, options);
  const std::vector<int> i_best = guided_best(fi, fj, j_to_i.inv(), radius_px, options);
  PointPairs p;
  for (int b = 0; b < int(j_best.size()); ++b)
    if (j_best[b] >= 0 && i_best[j_best[b]] == b) {
      p.a.push_back(fi.keypoints[j_best[b]].pt);
      p.b.push_back(fj.keypoints[b].pt);
    }
  return p;
}

MosaicResult build_mosaic(const MosaicInput& input, const MosaicOptions& options) {
  MosaicResult r = options.method == MosaicMethod::kSeed ? register_seed(input, options) : register_global(input, options);
  if (!r.ok) return r;
  const auto t0 = std::chrono::steady_clock::now();
  r.crop = reduce_margins(r.coverage);
  if (r.crop.empty()) {
    r.ok = false;
    r.failure = "empty_mosaic: no frame drew any pixel";
    return r;
  }
  r.cropped = r.raw(r.crop).clone();
  r.inpainted = inpaint_holes(r.cropped, r.coverage(r.crop), options.inpaint_radius);
  r.times["postprocess"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

// ---- the subcommand ----

static Image to_image(const cv::Mat3b& m) {
  Image img(m.cols, m.rows, 3);
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x)
      for (int c = 0; c < 3; ++c) img.at(x, y, c) = srgb_to_linear(m(y, x)[2 - c] / 255.0f);
  return img;
}

static int run_mosaic(Args& args) {
  const auto t_start = std::chrono::steady_clock::now();
  const std::string method = args.get("--method", "global");
  if (method != "seed" && method != "global") throw Error("--method", "expected seed or global, got '" + method + "'");
  MosaicOptions o;
  o.method = method == "seed" ? MosaicMethod::kSeed : MosaicMethod::kGlobal;
  o.features.type = parse_feature_type(args.get("--features", "sift"), "--features");
  o.features.match = parse_match_rule(args.get("--match", "band"), "--match");
  const std::string model = args.get("--model", "auto");
  if (model == "auto") o.model = MotionModel::kAuto;
  else if (model == "rotation") o.model = MotionModel::kRotation;
  else if (model == "rotation-zoom") o.model = MotionModel::kRotationZoom;
  else if (model == "homography") o.model = MotionModel::kHomography;
  else if (model == "affine") o.model = MotionModel::kAffine;
  else throw Error("--model", "expected auto, rotation, rotation-zoom, homography or affine, got '" + model + "'");
  const std::string blend = args.get("--blend", "feather");
  if (blend == "feather") o.blend = BlendMode::kFeather;
  else if (blend == "multiband") o.blend = BlendMode::kMultiband;
  else throw Error("--blend", "expected feather or multiband, got '" + blend + "'");
  o.min_inliers = int(args.get_int("--min-inliers", o.min_inliers, 8, 100000));
  o.max_residual_px = args.get_double("--max-residual", o.max_residual_px, 0.01, 1000);
  o.work_megapixels = args.get_double("--work-mp", o.work_megapixels, 0.01, 100);
  o.refine_matches = parse_refine(args.get("--refine", "none"), "--refine");
  o.track_corners = args.get_on_off("--track", true);
  const std::string fusion = args.get("--fusion", "robust");
  if (fusion != "robust" && fusion != "mean") throw Error("--fusion", "expected robust or mean, got '" + fusion + "'");
  o.robust_fusion = fusion == "robust";
  o.local_refine = args.get_on_off("--local", true);
  o.max_placement_px = args.get_double("--max-placement", o.max_placement_px, 0.01, 1000);
  const int count = int(args.get_int("--count", 10, 2, 200));
  const fs::path out = args.require("--out");
  const bool has_camera = args.has("--camera");
  const fs::path camera = args.get("--camera", "");
  args.finish();

  for (const auto& p : args.positional())
    if (fs::exists(p) && fs::exists(out) && fs::equivalent(p, out)) throw Error(out.string(), "output folder is an input");
  MosaicInput input = load_mosaic_input(args.positional(), has_camera ? &camera : nullptr, count);
  const double t_load = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  undistort_input(input);
  std::error_code ec;
  fs::create_directories(out, ec);
  if (!fs::is_directory(out)) throw Error(out.string(), "cannot create the output folder");
  require_writable_parent(out / "summary.json");

  MosaicResult r = build_mosaic(input, o);
  r.times["load"] = t_load;
  if (!r.ok) {
    // A mosaic left from an earlier run must not pass for this run's result.
    for (const char* name : {"mosaic_raw.png", "mosaic_cropped.png", "mosaic_inpainted.png", "mosaic_coverage.png", "mosaic_seams.png"})
      fs::remove(out / name, ec);
    write_text_file(out / "summary.json", r.summary(input, o).dump(2) + "\n");
    throw Error(out.string(), "registration failed: " + r.failure + " (nothing but summary.json written)", 3);
  }
  write_image(out / "mosaic_raw.png", to_image(r.raw));
  write_image(out / "mosaic_cropped.png", to_image(r.cropped));
  write_image(out / "mosaic_inpainted.png", to_image(r.inpainted));
  // What the frames covered, on the inpainted mosaic's pixels: `bake cubemap --fill complete`
  // synthesizes from these pixels only, not from the inpainting.
  const cv::Mat1b covered = r.coverage(r.crop);
  Image coverage(covered.cols, covered.rows, 1);
  for (int y = 0; y < covered.rows; ++y)
    for (int x = 0; x < covered.cols; ++x) coverage.at(x, y) = covered(y, x) ? 1.0f : 0.0f;
  write_image(out / "mosaic_coverage.png", coverage);
  const auto t_seams = std::chrono::steady_clock::now();
  const SeamsPicture seams = seams_picture(input, r);
  write_image(out / "mosaic_seams.png", to_image(seams.image));
  r.times["seams"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_seams).count();
  r.times["total"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  nlohmann::json summary = r.summary(input, o);
  summary["seams"] = {{"picture", "mosaic_seams.png"}, {"frames", seams.frames},
                      {"what", "the raw mosaic, scaled down, with each kept frame's footprint outlined and labelled by its index"}};
  write_text_file(out / "summary.json", summary.dump(2) + "\n");
  for (const auto& n : r.notes) std::cerr << "bake mosaic: note: " << n.get<std::string>() << "\n";
  std::cout << "bake mosaic: ok, " << method << " (" << r.model << "), " << r.used_count() << " of " << input.frames.size()
            << " frames, " << r.inpainted.cols << "x" << r.inpainted.rows << " px, residual " << r.residual_px
            << " px -> " << out.string() << "\n";
  return 0;
}

static CommandRegistration reg{{"mosaic", "frames -> mosaic (global = bundle-adjusted + local refinement, seed = the thesis's method)",
    "--out DIR [--camera camera.json] [--method global|seed] [options] INPUTS...\n"
    "INPUTS: image files, one video, or one `bake frames` folder (its masks are honoured; other\n"
    "inputs get rim/highlight masks computed here).\n"
    "  --camera FILE     camera.json (K, distortion). Without it the focal length is estimated, and\n"
    "                    summary.json says so.\n"
    "  --method M        global (default): homographies/rotations between overlapping frames,\n"
    "                    bundle-adjusted over all frames, then a smooth per-frame field for the\n"
    "                    parallax no global model fits (--local), gain-compensated, feathered seams.\n"
    "                    seed: the thesis's method: F by RANSAC, E = K^T F K, SVD, cheirality-chosen\n"
    "                    (R, t), frames placed by scaled translation, alpha-blended.\n"
    "  --track on|off    global: corners tracked by pyramidal Lucas-Kanade join each pair's\n"
    "                    feature matches (on): smooth, glossy tissue gives SIFT few matches\n"
    "  --local on|off    global: the per-frame local refinement (on). A frame is placed when its\n"
    "                    global fit is within --max-placement and, with its field, within\n"
    "                    --max-residual; a field that moves pixels by more than 5% of the width or\n"
    "                    would fold the frame is implausible and the frame is dropped, by name.\n"
    "  --max-placement PX  global fit bound with --local on, px at 640 px width (6)\n"
    "  --features F      sift (default) | akaze | orb. SURF is not available: Debian's OpenCV has no\n"
    "                    non-free module. On bake bench's 1280x720 pans (8 / 25 frames) the global\n"
    "                    method's mean corner error is 0.04 / 0.30 px with sift, 0.69 px (25) with\n"
    "                    akaze and 1.5 / 3.6 px with orb (its keypoints sit on whole pixels of its\n"
    "                    pyramid levels); orb detects 5-10x faster.\n"
    "  --refine R        global: none (default) | lk. Lucas-Kanade moves each inlier of a pair onto\n"
    "                    the other frame's patch, warped by the pair's homography, inside the masks; a\n"
    "                    point it cannot confirm both ways is dropped, and a pair left with fewer than\n"
    "                    --min-inliers points is not used. Where a homography fits exactly (the bench's\n"
    "                    pans) orb then reaches 0.03 / 0.26 px. Where it does not (parallax: bake\n"
    "                    study's cavity, endo.mp4), the exact points expose the misfit and frames are\n"
    "                    dropped: hence not the default.\n"
    "  --match R         band (default: distance <= max(3 x min, floor), as the thesis) | ratio (Lowe 0.75).\n"
    "                    The global method uses it for its coarse match of the 500 strongest features;\n"
    "                    its guided matching then takes Lowe's ratio among the candidates near the\n"
    "                    prediction, mutual, within the band's floor.\n"
    "  --model M         global: auto (default: with --camera a rotation per frame, then, where\n"
    "                    it misses --max-residual, rotation + zoom (the scope sliding along its axis;\n"
    "                    only with --local on)\n"
    "                    and a homography, each only for a clearly better fit; without --camera a\n"
    "                    homography) | rotation | rotation-zoom | homography | affine\n"
    "  --blend B         global: feather (default) | multiband\n"
    "  --fusion F        global, feather: robust (default: each frame's pixels re-weighted by their\n"
    "                    agreement with the fused colour, so a moving instrument or highlight that\n"
    "                    other frames see past fades out) | mean (plain feathered mean)\n"
    "  --min-inliers N   fewer inliers between two frames: no registration between them (20)\n"
    "  --max-residual PX residual bound, px at 640 px width (1): global with --local on, each frame's\n"
    "                    RMS with its field over its matches within 3x the bound (at most 30% beyond);\n"
    "                    with --local off, the RMS under the global maps; seed: 90th pct <= 2x\n"
    "  --work-mp MP      features are detected at this many megapixels at most (0.35)\n"
    "  --count N         frames sampled from a video (10)\n"
    "Writes DIR/mosaic_raw.png, mosaic_cropped.png, mosaic_inpainted.png, mosaic_coverage.png (255\n"
    "where the frames covered the inpainted mosaic), mosaic_seams.png (the raw mosaic at most 800 px,\n"
    "each kept frame's footprint outlined and labelled) and summary.json. An\n"
    "implausible registration exits with status 3, a named reason, and only summary.json.",
    {}, run_mosaic}};

}  // namespace envmap
