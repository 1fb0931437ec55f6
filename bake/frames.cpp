#include "frames.h"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>

#include <fcntl.h>
#include <unistd.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "cli.h"
#include "error.h"
#include "frame_io.h"
#include "image.h"
#include "json_reader.h"
#include "masks.h"

namespace envmap {

namespace fs = std::filesystem;

static bool has_image_extension(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".tif" || ext == ".tiff" || ext == ".bmp";
}

std::vector<fs::path> list_images(const fs::path& folder) {
  std::vector<fs::path> out;
  std::error_code ec;
  for (fs::directory_iterator it(folder, ec), end; !ec && it != end; it.increment(ec))
    if (it->is_regular_file(ec) && has_image_extension(it->path())) out.push_back(it->path());
  if (ec) throw Error(folder.string(), "cannot list folder: " + ec.message());
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<fs::path> expand_image_inputs(const std::vector<std::string>& inputs) {
  std::vector<fs::path> out;
  for (const auto& in : inputs) {
    std::error_code ec;
    if (fs::is_directory(in, ec)) {
      auto files = list_images(in);
      if (files.empty()) throw Error(in, "folder holds no images (.png .jpg .jpeg .tif .tiff .bmp)");
      out.insert(out.end(), files.begin(), files.end());
    } else if (fs::exists(in, ec)) {
      out.emplace_back(in);
    } else {
      throw Error(in, "no such file or folder");
    }
  }
  return out;
}

// ---- `bake frames` ----------------------------------------------------------------------------

namespace {

// Rejection thresholds, on 8-bit levels and fractions of the field of view.
constexpr double kMinBrightness = 30;    // mean grey inside the field stop
constexpr double kMaxGlare = 0.25;       // fraction of the field lost to specular highlights
constexpr double kMinValid = 0.10;       // fraction of the frame that is usable
constexpr double kBlurFraction = 0.35;   // sharpness below this share of the clip's median
constexpr long long kMaxSourceFrames = 1000000;  // a hard bound on reading a stream
constexpr int kMaxAnalysed = 1500;       // longer clips are analysed every k-th frame

struct Analysed {
  int index = 0;
  cv::Mat1b gray;        // analysis scale
  cv::Mat1b glare_ok;    // highlight mask, analysis scale
  FieldStop stop;        // this frame's field stop, full resolution (see frame_stop)
  double sharpness = 0, brightness = 0, glare = 0, valid = 0;
  cv::Point2d shift;     // motion from the previous analysed frame, analysis pixels
  double response = 0;   // phase-correlation peak (0 = no motion estimate)
  double progress = 0;
  std::string reject;
};


// Either a video (read sequentially) or a sorted folder of images.
class Source {
 public:
  explicit Source(const fs::path& input) : input_(input) {
    std::error_code ec;
    if (fs::is_directory(input, ec)) {
      for (auto& p : list_images(input)) {
        std::string name = p.filename().string();
        if (name.rfind("mask_", 0) != 0) files_.push_back(p);  // masks of an earlier run are not frames
      }
      if (files_.empty()) throw Error(input.string(), "folder holds no images (.png .jpg .jpeg .tif .tiff .bmp)");
      return;
    }
    if (!fs::is_regular_file(input, ec)) throw Error(input.string(), "no such video file or folder");
    open_video();
  }
  bool is_video() const { return files_.empty(); }
  // Frames the source announces (a video's header may be wrong; 0 = unknown).
  long long announced() const { return is_video() ? announced_ : (long long)files_.size(); }

  // Next frame in order; false at the end. `decode` false skips the pixel conversion (video).
  bool next(cv::Mat3b& frame, bool decode = true) {
    if (!is_video()) {
      if (pos_ >= (long long)files_.size()) return false;
      const fs::path& p = files_[size_t(pos_++)];
      frame = read_frame(p);  // one decoder for every stage: a truncated file is an error
      return true;
    }
    QuietStderr quiet;
    if (pos_ >= kMaxSourceFrames || !cap_.grab()) return false;
    ++pos_;
    if (!decode) return true;
    cv::Mat m;
    if (!cap_.retrieve(m) || m.empty()) throw Error(input_.string(), "cannot decode frame " + std::to_string(pos_ - 1));
    if (m.type() != CV_8UC3) throw Error(input_.string(), "unsupported pixel format (expected 8-bit colour frames)");
    frame = m;
    return true;
  }
  long long position() const { return pos_; }  // index of the next frame
  std::string name_of(long long index) const { return is_video() ? input_.string() + " frame " + std::to_string(index) : files_[size_t(index)].string(); }
  void rewind() {
    pos_ = 0;
    if (is_video()) open_video();
  }

 private:
  void open_video() {
    QuietStderr quiet;
    cap_.release();
    if (!cap_.open(input_.string(), cv::CAP_FFMPEG) && !cap_.open(input_.string(), cv::CAP_ANY))
      throw Error(input_.string(), "cannot open as a video (corrupt, or a format OpenCV's FFmpeg cannot read)");
    double n = cap_.get(cv::CAP_PROP_FRAME_COUNT);
    announced_ = std::isfinite(n) && n > 0 && n < 1e9 ? (long long)n : 0;
  }
  fs::path input_;
  std::vector<fs::path> files_;
  cv::VideoCapture cap_;
  long long announced_ = 0, pos_ = 0;
};

double median_of(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// The clip's typical field stop: a median over frames is robust to frames where the rim is hidden
// (dark, glare, instruments). Zooming laparoscopes change the circle, so frames keep their own.
FieldStop clip_field_stop(const std::vector<Analysed>& frames) {
  std::vector<double> xs, ys, rs;
  for (const auto& a : frames)
    if (a.stop.found) {
      xs.push_back(a.stop.centre.x);
      ys.push_back(a.stop.centre.y);
      rs.push_back(a.stop.radius);
    }
  FieldStop s;
  if (xs.size() * 3 < frames.size() || xs.empty()) return s;  // found in under a third: no rim
  s.found = true;
  s.centre = cv::Point2f(float(median_of(xs)), float(median_of(ys)));
  s.radius = float(median_of(rs));
  return s;
}

// A frame's own circle when it agrees with the clip's (centre within 15% of the radius, radius
// within 20%), else the clip's: a frame whose rim is hidden must not get a wild circle.
FieldStop frame_stop(const FieldStop& own, const FieldStop& clip) {
  if (!clip.found) return clip;
  if (own.found && cv::norm(own.centre - clip.centre) < 0.15 * clip.radius && std::abs(own.radius - clip.radius) < 0.2 * clip.radius) return own;
  return clip;
}

FieldStop scale_stop(const FieldStop& s, double scale) {
  FieldStop o = s;
  o.centre = cv::Point2f(float((s.centre.x + 0.5) * scale - 0.5), float((s.centre.y + 0.5) * scale - 0.5));
  o.radius = float(s.radius * scale);
  return o;
}

// The region used for motion: inside the field stop, away from its static edge (which would pin
// the phase correlation at zero shift).
cv::Rect motion_roi(cv::Size size, const FieldStop& stop) {
  cv::Rect full(0, 0, size.width, size.height);
  cv::Rect r;
  if (stop.found) {
    int h = int(stop.radius * 0.68);  // a little inside the inscribed square (r / sqrt 2)
    r = cv::Rect(int(stop.centre.x) - h, int(stop.centre.y) - h, 2 * h, 2 * h) & full;
  } else {
    int mx = size.width / 20, my = size.height / 20;
    r = cv::Rect(mx, my, size.width - 2 * mx, size.height - 2 * my);
  }
  if (r.width < 16 || r.height < 16) r = full;
  return r;
}

std::string numbered(const std::string& stem, int i) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%s_%03d.png", stem.c_str(), i);
  return buf;
}

}  // namespace

nlohmann::json FramesResult::to_json() const {
  nlohmann::json j;
  j["frames"] = nlohmann::json::array();
  for (const auto& f : frames)
    j["frames"].push_back({{"file", f.file}, {"mask", f.mask}, {"source_index", f.source_index}, {"sharpness", f.sharpness}});
  j["rejected"] = nlohmann::json::array();
  for (const auto& r : rejected) j["rejected"].push_back({{"source_index", r.source_index}, {"reason", r.reason}});
  j["source_frames"] = source_frames;
  j["image_size"] = {width, height};
  j["field_stop"] = rim_found;
  j["field_stop_frames"] = rim_frames;
  j["analysed_frames"] = analysed;
  j["travel_px"] = travel_px;
  if (!note.empty()) j["note"] = note;
  return j;
}

FramesResult extract_frames(const fs::path& input, const fs::path& out_dir, const FramesOptions& opt) {
  Source src(input);
  std::error_code ec;
  if (fs::exists(out_dir, ec) && !fs::is_directory(out_dir, ec)) throw Error(out_dir.string(), "--out exists and is not a folder");
  if (!src.is_video() && fs::equivalent(input, out_dir, ec)) throw Error(out_dir.string(), "--out is the input folder: frames would overwrite inputs");

  // Pass 1: analyse every k-th frame at low resolution.
  const long long announced = src.announced();
  int step = announced > kMaxAnalysed ? int((announced + kMaxAnalysed - 1) / kMaxAnalysed) : 1;
  std::vector<Analysed> an;
  FramesResult res;
  cv::Mat3b frame;
  double scale = 1;
  cv::Mat1f prev_win, prev_roi;
  while (true) {
    long long idx = src.position();
    bool want = idx % step == 0;
    if (!src.next(frame, want)) break;
    if (!want) continue;
    if (res.width == 0) {
      res.width = frame.cols;
      res.height = frame.rows;
      scale = std::min(1.0, double(opt.analysis_width) / frame.cols);
    } else if (frame.cols != res.width || frame.rows != res.height) {
      throw Error(src.name_of(idx), "frame is " + std::to_string(frame.cols) + "x" + std::to_string(frame.rows) + " but the first is " +
                                        std::to_string(res.width) + "x" + std::to_string(res.height) + ": all frames must have one size");
    }
    Analysed a;
    a.index = int(idx);
    cv::Mat3b small;
    cv::resize(frame, small, cv::Size(), scale, scale, cv::INTER_AREA);
    cv::cvtColor(small, a.gray, cv::COLOR_BGR2GRAY);
    a.stop = detect_field_stop(frame);
    a.glare_ok = highlight_mask(small);
    an.push_back(std::move(a));
    // A header that under-announces its length must not grow the analysis without bound: thin
    // to every other analysed frame and double the step.
    if (an.size() >= size_t(2 * kMaxAnalysed)) {
      step *= 2;
      std::vector<Analysed> kept;
      for (auto& x : an)
        if (x.index % step == 0) kept.push_back(std::move(x));
      an = std::move(kept);
    }
  }
  res.source_frames = int(src.position());
  if (an.empty()) throw Error(input.string(), src.is_video() ? "video holds no frames" : "no frames");

  // Per-frame measures inside each frame's field stop.
  const FieldStop clip_stop = clip_field_stop(an);
  res.analysed = int(an.size());
  for (const auto& a : an) res.rim_frames += a.stop.found;
  res.rim_found = clip_stop.found;
  const cv::Size asize = an[0].gray.size();
  const double to_analysis = double(asize.width) / res.width;
  // Motion needs one window for all frames: a square well inside the clip's circle.
  const cv::Rect roi = motion_roi(asize, scale_stop(clip_stop, to_analysis));
  cv::Mat window;
  cv::createHanningWindow(window, roi.size(), CV_32F);
  const cv::Mat erode_k = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(7, 7));
  for (size_t i = 0; i < an.size(); ++i) {
    Analysed& a = an[i];
    a.stop = frame_stop(a.stop, clip_stop);
    const cv::Mat1b fs_mask = field_stop_mask(asize, scale_stop(a.stop, to_analysis));
    const int fs_area = std::max(1, cv::countNonZero(fs_mask));
    cv::Mat1b valid;
    cv::bitwise_and(fs_mask, a.glare_ok, valid);
    a.valid = double(cv::countNonZero(valid)) / valid.total();
    a.glare = 1.0 - double(cv::countNonZero(valid)) / fs_area;
    a.brightness = cv::mean(a.gray, fs_mask)[0];
    // Sharpness away from the rim edge and the highlight borders, which are sharp in every frame.
    cv::Mat1b inner;
    cv::erode(valid, inner, erode_k);
    cv::Mat lap;
    cv::Laplacian(a.gray, lap, CV_32F, 3);
    cv::Scalar mu, sd;
    if (cv::countNonZero(inner) > 0) cv::meanStdDev(lap, mu, sd, inner);
    a.sharpness = sd[0] * sd[0];
    if (a.glare > kMaxGlare) a.reject = "too saturated (" + std::to_string(int(100 * a.glare)) + "% of the field is glare)";
    else if (a.brightness < kMinBrightness) a.reject = "too dark (mean level " + std::to_string(int(a.brightness)) + " < " + std::to_string(int(kMinBrightness)) + ")";
    else if (a.valid < kMinValid) a.reject = "no usable pixels (" + std::to_string(int(100 * a.valid)) + "% valid)";
  }
  // Motion between consecutive usable frames (a dark or blown-out frame has no texture to match).
  long prev = -1;
  for (size_t i = 0; i < an.size(); ++i) {
    if (!an[i].reject.empty()) continue;
    if (prev >= 0) {
      cv::Mat1f a0, a1;
      an[size_t(prev)].gray(roi).convertTo(a0, CV_32F);
      an[i].gray(roi).convertTo(a1, CV_32F);
      double response = 0;
      cv::Point2d d = cv::phaseCorrelate(a0, a1, window, &response);
      // A weak peak means no reliable translation (zoom, blur, occlusion): count no motion.
      if (response > 0.1 && std::isfinite(d.x) && std::isfinite(d.y) && std::abs(d.x) < roi.width / 2.0 && std::abs(d.y) < roi.height / 2.0) {
        an[i].shift = d;
        an[i].response = response;
      }
    }
    prev = long(i);
  }
  std::vector<double> sharp;
  for (const auto& a : an)
    if (a.reject.empty()) sharp.push_back(a.sharpness);
  const double med_sharp = median_of(sharp);
  for (auto& a : an)
    if (a.reject.empty() && a.sharpness < kBlurFraction * med_sharp) {
      char buf[128];
      std::snprintf(buf, sizeof buf, "blurred (sharpness %.1f < %.0f%% of the median %.1f)", a.sharpness, 100 * kBlurFraction, med_sharp);
      a.reject = buf;
    }

  // Progress along the clip: half elapsed time, half camera travel (summed phase-correlation
  // shifts, sub-pixel jitter ignored). Equal progress bins then spread frames over the clip even
  // when the camera rests, and place more of them where it moves, so neighbours keep overlapping.
  double travel = 0;
  std::vector<double> cum(an.size(), 0);
  for (size_t i = 1; i < an.size(); ++i) {
    double m = cv::norm(an[i].shift);
    travel += m > 0.3 ? m : 0;
    cum[i] = travel;
  }
  res.travel_px = travel / scale;
  const double t0 = an.front().index, t1 = std::max(t0 + 1, double(an.back().index));
  for (size_t i = 0; i < an.size(); ++i) {
    double pt = (an[i].index - t0) / (t1 - t0);
    an[i].progress = travel > 1 ? 0.5 * pt + 0.5 * cum[i] / travel : pt;
  }

  std::vector<size_t> eligible;
  for (size_t i = 0; i < an.size(); ++i)
    if (an[i].reject.empty()) eligible.push_back(i);
  if (eligible.size() < 2)
    throw Error(input.string(), "only " + std::to_string(eligible.size()) + " usable frame(s) of " + std::to_string(an.size()) +
                                    " analysed (dark, saturated or blurred): a mosaic needs at least 2");
  const int want = opt.count;
  std::vector<size_t> chosen;
  if (int(eligible.size()) <= want) {
    chosen = eligible;
    if (int(eligible.size()) < want)
      res.note = "--count " + std::to_string(want) + " but only " + std::to_string(eligible.size()) + " usable frames: using all of them";
  } else {
    // The sharpest frame in the middle 60% of each progress bin (never at a bin edge, where it
    // could sit next to its neighbour's pick); then, for empty bins, the frame farthest in
    // progress from those already chosen.
    std::vector<bool> taken(an.size(), false);
    for (int b = 0; b < want; ++b) {
      double lo = double(b) / want, hi = double(b + 1) / want, c = 0.5 * (lo + hi), half = 0.3 * (hi - lo);
      long best = -1;
      for (int pass = 0; pass < 2 && best < 0; ++pass)
        for (size_t i : eligible) {
          double p = an[i].progress;
          bool in = pass == 0 ? std::abs(p - c) <= half : (p >= lo && (p < hi || (b == want - 1 && p <= hi)));
          if (in && !taken[i] && (best < 0 || an[i].sharpness > an[size_t(best)].sharpness)) best = long(i);
        }
      if (best >= 0) {
        taken[size_t(best)] = true;
        chosen.push_back(size_t(best));
      }
    }
    while (int(chosen.size()) < want) {
      long best = -1;
      double best_d = -1;
      for (size_t i : eligible) {
        if (taken[i]) continue;
        double d = 1e9;
        for (size_t c : chosen) d = std::min(d, std::abs(an[i].progress - an[c].progress));
        if (d > best_d) {
          best_d = d;
          best = long(i);
        }
      }
      if (best < 0) break;
      taken[size_t(best)] = true;
      chosen.push_back(size_t(best));
    }
    std::sort(chosen.begin(), chosen.end());
  }
  for (const auto& a : an)
    if (!a.reject.empty()) res.rejected.push_back({a.index, a.reject});

  // Pass 2: the chosen frames at full resolution, and their masks.
  fs::create_directories(out_dir, ec);
  if (!fs::is_directory(out_dir, ec)) throw Error(out_dir.string(), "cannot create the output folder");
  if (access(out_dir.c_str(), W_OK) != 0) throw Error(out_dir.string(), "output folder is not writable");
  src.rewind();
  size_t next = 0;
  while (next < chosen.size()) {
    long long idx = src.position();
    bool want_this = idx == an[chosen[next]].index;
    if (!src.next(frame, want_this)) throw Error(input.string(), "ended early on the second read (frame " + std::to_string(idx) + ")");
    if (!want_this) continue;
    int k = int(next);
    FrameChoice f;
    f.source_index = int(idx);
    f.sharpness = an[chosen[next]].sharpness;
    f.file = numbered("frame", k);
    f.mask = numbered("mask", k);
    cv::Mat1b mask;
    cv::bitwise_and(field_stop_mask(frame.size(), an[chosen[next]].stop), highlight_mask(frame), mask);
    cv::bitwise_and(mask, border_band_mask(frame), mask);
    write_png_atomic(out_dir / f.file, frame);
    write_png_atomic(out_dir / f.mask, mask);
    res.frames.push_back(f);
    ++next;
  }
  // Frames and masks of an earlier, longer run would be mistaken for this one's.
  for (int k = int(res.frames.size()); k < 100000; ++k) {
    bool any = false;
    for (const auto& stem : {"frame", "mask"}) {
      fs::path p = out_dir / numbered(stem, k);
      if (fs::exists(p, ec)) {
        fs::remove(p, ec);
        any = true;
      }
    }
    if (!any) break;
  }
  write_json_file(out_dir / "frames.json", res.to_json());
  return res;
}

namespace {

int run_frames(Args& args) {
  auto t0 = std::chrono::steady_clock::now();
  if (args.positional().size() != 1) throw Error("", "expected one INPUT (a video or a folder of images), got " + std::to_string(args.positional().size()));
  fs::path input = args.positional()[0];
  fs::path out = args.require("--out");
  FramesOptions opt;
  opt.count = int(args.get_int("--count", opt.count, 2, 1000));
  std::string summary = args.get("--json", "");
  args.finish();
  if (!summary.empty()) require_writable_parent(summary);

  FramesResult r = extract_frames(input, out, opt);
  double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!summary.empty()) {
    nlohmann::json j = r.to_json();
    j["input"] = input.string();
    j["out"] = out.string();
    j["count_requested"] = opt.count;
    j["seconds"] = seconds;
    write_json_file(summary, j);
  }
  std::cout << "read " << r.source_frames << " frames (" << r.width << "x" << r.height << ") from " << input.string() << "; field stop "
            << (r.rim_found ? "found" : "not found (whole frame valid)") << " in " << r.rim_frames << " of " << r.analysed << " analysed frames\n";
  std::cout << "kept " << r.frames.size() << ":";
  for (const auto& f : r.frames) std::cout << " " << f.source_index;
  std::cout << "\n";
  if (!r.note.empty()) std::cout << r.note << "\n";
  std::cout << "rejected " << r.rejected.size() << (r.rejected.empty() ? "\n" : ":\n");
  for (const auto& x : r.rejected) std::cout << "  " << x.source_index << ": " << x.reason << "\n";
  char buf[64];
  std::snprintf(buf, sizeof buf, " (%.2f s)\n", seconds);
  std::cout << "wrote " << (out / "frames.json").string() << buf;
  return 0;
}

const CommandRegistration reg{{
    "frames",
    "video or image folder -> sharp, overlapping frames with validity masks",
    "INPUT --out DIR [--count N] [--json summary.json]\n"
    "\n"
    "INPUT is a video (anything OpenCV's FFmpeg reads) or a folder of images (sorted by name). Each\n"
    "frame is analysed at 320 px width: the circular field stop of the laparoscope (a circle fitted\n"
    "to the dark rim of each frame, checked against the clip's median circle; none when there is no\n"
    "rim), the specular highlights (near-white pixels, dilated), the sharpness (variance of the\n"
    "Laplacian inside the valid area) and the motion (phase correlation). Frames that are too dark,\n"
    "too saturated or blurred are rejected, with the reason. N frames are then chosen, the sharpest\n"
    "in each of N equal steps of progress (half time, half camera travel), so that they span the\n"
    "clip and neighbours overlap. Fewer than 2 usable frames is an error.\n"
    "\n"
    "  --out DIR      writes DIR/frame_000.png ..., DIR/mask_000.png ... (255 = valid, 0 = rim or\n"
    "                 glare) and DIR/frames.json {frames: [{file, mask, source_index, sharpness}],\n"
    "                 rejected: [{source_index, reason}], ...}\n"
    "  --count N      frames to keep (default 10, 2..1000); fewer usable frames: all are kept\n"
    "  --json FILE    summary (frames.json plus input, timing)",
    {},
    run_frames}};

}  // namespace


}  // namespace envmap
