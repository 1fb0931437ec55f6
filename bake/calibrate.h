#pragma once
// `bake calibrate`: chessboard photos -> camera.json (core/intrinsics.h format plus a report).
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "intrinsics.h"

namespace envmap {

struct CalibrationOptions {
  cv::Size board;          // inner corners: columns x rows
  double square_mm = 0;    // square side, sets the unit of the board poses only
  bool tangential = false; // estimate p1, p2 (default: zero)
  bool k3 = false;         // estimate k3 (default: zero)
};

struct CalibrationView {
  std::string file;
  bool found = false;      // board detected
  bool rejected = false;   // outlier, left out of the final calibration
  double error_px = -1;    // RMS reprojection error of this view (final calibration, or the one it was rejected from)
};

struct Calibration {
  Intrinsics camera;       // camera.rms_px = RMS over the views used
  std::vector<CalibrationView> views;  // in input order
  int iterations = 0;      // calibrations run (1 + rounds of outlier rejection)

  // camera.json: Intrinsics::to_json plus per_view_error_px, not_found, rejected_outliers, board, square_mm.
  nlohmann::json to_json(const CalibrationOptions& options) const;
};

// "9x6" -> (9, 6). Throws Error naming --board.
cv::Size parse_board(const std::string& text);

// Detects the board in each photo (all of one size), calibrates, drops outlier views, recalibrates.
// Throws Error naming the file for unreadable photos, mixed sizes, a board found nowhere, and fewer
// than 3 usable views.
Calibration calibrate_photos(const std::vector<std::filesystem::path>& photos, const CalibrationOptions& options);

// Indices of outlier views: e > max(3 * median, median + 3 * 1.4826 * MAD). A view must exceed both:
// the ratio keeps a tight set from shedding its natural tail, the robust sigma keeps a widely
// spread set from losing good views; a mis-ordered or blurred detection sits well beyond both.
// Never leaves fewer than 3 views (then only the worst are named).
std::vector<size_t> outlier_views(const std::vector<double>& errors);

// Inner chessboard corners in one 8-bit gray photo, sub-pixel refined. Empty when not found.
std::vector<cv::Point2f> find_board(const cv::Mat1b& gray, cv::Size board);

}  // namespace envmap
