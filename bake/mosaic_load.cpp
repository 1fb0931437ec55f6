// Mosaic stage 1, load: files, a video or a `bake frames` folder -> MosaicInput.
#include "mosaic_load.h"

#include <algorithm>
#include <cmath>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "color.h"
#include "error.h"
#include "frame_io.h"
#include "json_reader.h"
#include "masks.h"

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
  const Image img = read_image_quietly(path, 1);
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

}  // namespace envmap
