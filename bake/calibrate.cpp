#include "calibrate.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iomanip>
#include <iostream>
#include <sstream>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "cli.h"
#include "error.h"
#include "frame_io.h"
#include "frames.h"
#include "image.h"
#include "json_reader.h"

namespace envmap {

namespace fs = std::filesystem;

cv::Size parse_board(const std::string& text) {
  int c = 0, r = 0;
  char x = 0, extra = 0;
  std::istringstream in(text);
  if (!(in >> c >> x >> r) || (x != 'x' && x != 'X') || (in >> extra) || c < 2 || r < 2 || c > 100 || r > 100)
    throw Error("--board", "expected COLSxROWS inner corners, e.g. 9x6 (each 2..100), got '" + text + "'");
  return {c, r};
}

namespace {

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// Smallest distance between neighbouring corners: the size of the sub-pixel search window.
double min_corner_spacing(const std::vector<cv::Point2f>& c, cv::Size board) {
  double best = 1e9;
  for (int r = 0; r < board.height; ++r)
    for (int col = 0; col < board.width; ++col) {
      const cv::Point2f& p = c[r * board.width + col];
      if (col + 1 < board.width) best = std::min(best, double(cv::norm(p - c[r * board.width + col + 1])));
      if (r + 1 < board.height) best = std::min(best, double(cv::norm(p - c[(r + 1) * board.width + col])));
    }
  return best;
}

}  // namespace

std::vector<cv::Point2f> find_board(const cv::Mat1b& gray, cv::Size board) {
  std::vector<cv::Point2f> corners;
  // The sector-based detector copes with strong barrel distortion and vignetting (endoscopes) far
  // better than the quad detector, and already returns sub-pixel corners.
  if (cv::findChessboardCornersSB(gray, board, corners, cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_EXHAUSTIVE | cv::CALIB_CB_ACCURACY))
    return corners;
  corners.clear();
  // Fallback: the classic quad detector, refined with cornerSubPix in a window that stays inside
  // one square.
  if (!cv::findChessboardCorners(gray, board, corners, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE))
    return {};
  int win = std::clamp(int(min_corner_spacing(corners, board) * 0.4), 2, 11);
  cv::cornerSubPix(gray, corners, cv::Size(win, win), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 50, 1e-3));
  return corners;
}

namespace {

struct Detected {
  size_t view = 0;  // index into Calibration::views
  std::vector<cv::Point2f> corners;
};

}  // namespace

std::vector<size_t> outlier_views(const std::vector<double>& errors) {
  if (errors.size() <= 3) return {};
  double m = median(errors);
  std::vector<double> dev;
  for (double e : errors) dev.push_back(std::abs(e - m));
  double limit = std::max(3 * m, m + 3 * 1.4826 * median(dev));
  std::vector<size_t> out;
  for (size_t i = 0; i < errors.size(); ++i)
    if (errors[i] > limit) out.push_back(i);
  // Keep at least 3 views: drop only the worst ones if too many are flagged.
  std::sort(out.begin(), out.end(), [&](size_t a, size_t b) { return errors[a] > errors[b]; });
  while (!out.empty() && errors.size() - out.size() < 3) out.pop_back();
  return out;
}

namespace {

struct Solve {
  cv::Mat K, D;
  double rms = 0;
  std::vector<double> per_view;
};

Solve run_calibration(const std::vector<const Detected*>& views, const CalibrationOptions& opt, cv::Size size) {
  std::vector<cv::Point3f> board;
  for (int r = 0; r < opt.board.height; ++r)
    for (int c = 0; c < opt.board.width; ++c) board.emplace_back(float(c * opt.square_mm), float(r * opt.square_mm), 0.f);
  std::vector<std::vector<cv::Point3f>> obj(views.size(), board);
  std::vector<std::vector<cv::Point2f>> img;
  for (const auto* v : views) img.push_back(v->corners);
  Solve s;
  std::vector<cv::Mat> rvecs, tvecs;
  cv::Mat std_in, std_ex, per_view;
  // Default model: k1, k2 only (as Zhang and MATLAB's default). With a handful of planar views, k3
  // trades off against k1/k2 and the focal length, and p1/p2 against the principal point (on the
  // mirocam set cy moves 6 px off centre with them free); centred endoscope optics need neither.
  int flags = (opt.k3 ? 0 : cv::CALIB_FIX_K3) | (opt.tangential ? 0 : cv::CALIB_ZERO_TANGENT_DIST);
  s.rms = cv::calibrateCamera(obj, img, size, s.K, s.D, rvecs, tvecs, std_in, std_ex, per_view, flags,
                              cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, 1e-9));
  for (int i = 0; i < per_view.rows; ++i) s.per_view.push_back(per_view.at<double>(i));
  return s;
}

}  // namespace

Calibration calibrate_photos(const std::vector<fs::path>& photos, const CalibrationOptions& opt) {
  if (photos.empty()) throw Error("PHOTOS", "no chessboard photos given");
  // Errors about the set as a whole name its folder (or the first photo when they are scattered).
  std::string set_name = photos[0].string();
  if (std::all_of(photos.begin(), photos.end(), [&](const fs::path& p) { return p.parent_path() == photos[0].parent_path(); }))
    set_name = photos[0].parent_path().empty() ? "." : photos[0].parent_path().string();
  // Read everything first: a bad photo fails before any long computation.
  std::vector<cv::Mat1b> grays;
  cv::Size size;
  std::string first;
  for (const auto& p : photos) {
    std::error_code ec;
    if (!fs::is_regular_file(p, ec)) throw Error(p.string(), "not a readable file");
    cv::Mat1b img;
    cv::cvtColor(read_frame(p), img, cv::COLOR_BGR2GRAY);  // core's decoder: truncated files are errors
    if (size.area() == 0) {
      size = img.size();
      first = p.string();
    } else if (img.size() != size) {
      throw Error(p.string(), "image is " + std::to_string(img.cols) + "x" + std::to_string(img.rows) + " but " + first +
                                  " is " + std::to_string(size.width) + "x" + std::to_string(size.height) +
                                  ": all chessboard photos must come from one camera mode");
    }
    grays.push_back(img);
  }

  Calibration cal;
  std::vector<Detected> found;
  for (size_t i = 0; i < photos.size(); ++i) {
    CalibrationView v;
    v.file = photos[i].string();
    auto corners = find_board(grays[i], opt.board);
    v.found = !corners.empty();
    if (v.found) found.push_back({i, std::move(corners)});
    cal.views.push_back(v);
  }
  const std::string board = std::to_string(opt.board.width) + "x" + std::to_string(opt.board.height);
  if (found.empty())
    throw Error(photos.size() == 1 ? photos[0].string() : set_name,
                "a " + board + " board (inner corners) was found in none of the " + std::to_string(photos.size()) +
                    " photos: check --board");
  if (found.size() < 3) {
    std::string names;
    for (const auto& d : found) names += (names.empty() ? "" : ", ") + cal.views[d.view].file;
    throw Error(set_name, "the " + board + " board was found in only " + std::to_string(found.size()) +
                                                      " photo(s) (" + names + "); calibration needs at least 3 views");
  }

  std::vector<const Detected*> used;
  for (const auto& d : found) used.push_back(&d);
  Solve s = run_calibration(used, opt, size);
  cal.iterations = 1;
  // Reject and recalibrate until no view stands out (bounded: each round removes at least one).
  for (int round = 0; round < 5; ++round) {
    auto out = outlier_views(s.per_view);
    if (out.empty()) break;
    std::vector<const Detected*> keep;
    for (size_t i = 0; i < used.size(); ++i) {
      if (std::find(out.begin(), out.end(), i) != out.end()) {
        auto& v = cal.views[used[i]->view];
        v.rejected = true;
        v.error_px = s.per_view[i];
      } else {
        keep.push_back(used[i]);
      }
    }
    used = keep;
    s = run_calibration(used, opt, size);
    ++cal.iterations;
  }
  for (size_t i = 0; i < used.size(); ++i) cal.views[used[i]->view].error_px = s.per_view[i];

  Intrinsics& k = cal.camera;
  k.width = size.width;
  k.height = size.height;
  k.fx = s.K.at<double>(0, 0);
  k.fy = s.K.at<double>(1, 1);
  k.cx = s.K.at<double>(0, 2);
  k.cy = s.K.at<double>(1, 2);
  for (int i = 0; i < 5 && i < int(s.D.total()); ++i) k.distortion[i] = s.D.at<double>(i);
  k.rms_px = s.rms;
  bool finite = std::isfinite(k.fx) && std::isfinite(k.fy) && std::isfinite(k.cx) && std::isfinite(k.cy) && std::isfinite(s.rms);
  for (double d : k.distortion) finite = finite && std::isfinite(d);
  if (!finite || k.fx <= 0 || k.fy <= 0 || k.cx < 0 || k.cx > k.width || k.cy < 0 || k.cy > k.height)
    throw Error(set_name, "calibration did not converge to a plausible camera (fx " + std::to_string(k.fx) +
                                                      ", cx " + std::to_string(k.cx) + "): the views may be too similar");
  return cal;
}

nlohmann::json Calibration::to_json(const CalibrationOptions& opt) const {
  nlohmann::json j = camera.to_json();
  nlohmann::json per_view = nlohmann::json::object(), not_found = nlohmann::json::array(), rejected = nlohmann::json::array();
  for (const auto& v : views) {
    if (!v.found) not_found.push_back(v.file);
    else per_view[v.file] = v.error_px;
    if (v.rejected) rejected.push_back(v.file);
  }
  j["per_view_error_px"] = per_view;
  j["not_found"] = not_found;
  j["rejected_outliers"] = rejected;
  j["board"] = {opt.board.width, opt.board.height};
  j["square_mm"] = opt.square_mm;
  return j;
}

namespace {

int run_calibrate(Args& args) {
  auto t0 = std::chrono::steady_clock::now();
  CalibrationOptions opt;
  opt.board = parse_board(args.require("--board"));
  opt.square_mm = args.get_double("--square", 0, 1e-6, 1e6);
  if (opt.square_mm <= 0) throw Error("--square", "required option is missing (square side in mm)");
  opt.tangential = args.flag("--tangential");
  opt.k3 = args.flag("--k3");
  fs::path out = args.get("--out", "camera.json");
  std::string summary = args.get("--json", "");
  args.finish();
  if (args.positional().empty()) throw Error("", "no chessboard photos given (IMAGES: files or a folder)");
  auto photos = expand_image_inputs(args.positional());
  std::error_code ec;
  for (const auto& p : photos) {
    if (fs::equivalent(p, out, ec)) throw Error(out.string(), "--out would overwrite an input photo");
    if (!summary.empty() && fs::equivalent(p, summary, ec)) throw Error(summary, "--json would overwrite an input photo");
  }
  require_writable_parent(out);
  if (!summary.empty()) require_writable_parent(summary);

  Calibration cal = calibrate_photos(photos, opt);
  nlohmann::json j = cal.to_json(opt);
  write_json_file(out, j);
  double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!summary.empty()) {
    nlohmann::json s = j;
    s["camera_file"] = out.string();
    s["photos"] = photos.size();
    int used = 0;
    for (const auto& v : cal.views) used += v.found && !v.rejected;
    s["views_used"] = used;
    s["calibrations"] = cal.iterations;
    s["seconds"] = seconds;
    write_json_file(summary, s);
  }

  const Intrinsics& k = cal.camera;
  std::cout << std::fixed << std::setprecision(2);
  std::cout << "calibrated " << k.width << "x" << k.height << " from " << photos.size() << " photos: fx " << k.fx << " fy " << k.fy
            << " cx " << k.cx << " cy " << k.cy << " k1 " << std::setprecision(4) << k.distortion[0] << " k2 " << k.distortion[1]
            << std::setprecision(3) << ", RMS " << k.rms_px << " px\n";
  for (const auto& v : cal.views) {
    std::cout << "  " << v.file << ": ";
    if (!v.found) std::cout << "board not found\n";
    else if (v.rejected) std::cout << "rejected outlier (" << v.error_px << " px)\n";
    else std::cout << v.error_px << " px\n";
  }
  std::cout << "wrote " << out.string() << std::setprecision(2) << " (" << seconds << " s)\n";
  return 0;
}

const CommandRegistration reg{{
    "calibrate",
    "chessboard photos -> camera.json (K, distortion, per-view errors)",
    "--board COLSxROWS --square MM [--out camera.json] [--json summary.json] [--tangential] [--k3] IMAGES...\n"
    "\n"
    "Calibrates the laparoscope from photos of a printed chessboard (OpenCV: sector-based corner\n"
    "detection with a classic fallback, sub-pixel corners, calibrateCamera). Distortion model: k1 k2\n"
    "radial by default (p1 = p2 = k3 = 0: with few planar views they trade off against the principal\n"
    "point and the focal length).\n"
    "IMAGES are files or folders (their .png/.jpg/.tif/.bmp files, sorted by name).\n"
    "\n"
    "  --board COLSxROWS  inner corners of the board, e.g. 9x6 (required)\n"
    "  --square MM        side of one square in mm (required)\n"
    "  --out FILE         camera.json to write (default camera.json): the core/intrinsics.h format plus\n"
    "                     per_view_error_px, not_found, rejected_outliers, board, square_mm\n"
    "  --json FILE        summary (the same, plus counts and time)\n"
    "  --tangential       also estimate the tangential terms p1 p2\n"
    "  --k3               also estimate the radial term k3\n"
    "\n"
    "Photos where the board is not found are named and skipped. Views whose reprojection error is far\n"
    "above the rest (> max(3 x median, median + 3 robust sigma)) are rejected and the camera is\n"
    "recalibrated without them. Fails with fewer than 3 usable views, photos of different sizes,\n"
    "unreadable photos, or a board found in no photo; nothing is written then.",
    {"--tangential", "--k3"},
    run_calibrate}};

}  // namespace

}  // namespace envmap
