#pragma once
// The page `rt-reference report` writes (report.cpp) and the helpers its sections share; the
// sections live in report.cpp, report_real.cpp (the real footage's mosaics and bench) and
// report_fidelity.cpp (the environment ways against the in-cavity truth).
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "error.h"
#include "image.h"
#include "json_reader.h"
#include "metrics.h"

namespace envmap::report {

namespace fs = std::filesystem;

inline std::string esc(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '&': o += "&amp;"; break;
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '"': o += "&quot;"; break;
      default: o += c;
    }
  }
  return o;
}

inline std::string fmt(double v, const char* f = "%.4f") {
  if (!std::isfinite(v)) return "-";
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

inline bool present(const fs::path& p) {
  std::error_code ec;
  return fs::exists(p, ec);
}

// Arrays longer than a dozen entries are shortened so that summaries stay readable.
inline nlohmann::json shorten(const nlohmann::json& j) {
  if (j.is_array() && j.size() > 12) {
    nlohmann::json a = nlohmann::json::array();
    for (size_t i = 0; i < 6; ++i) a.push_back(shorten(j[i]));
    a.push_back("... " + std::to_string(j.size() - 6) + " more");
    return a;
  }
  if (j.is_object()) {
    nlohmann::json o = nlohmann::json::object();
    for (auto it = j.begin(); it != j.end(); ++it) o[it.key()] = shorten(it.value());
    return o;
  }
  if (j.is_array()) {
    nlohmann::json a = nlohmann::json::array();
    for (const auto& v : j) a.push_back(shorten(v));
    return a;
  }
  return j;
}

inline void write_tone_mapped(const Image& rgb, const fs::path& file) {
  Image png = rgb;
  for (float& v : png.pixels) v = flip_tone_map(v);
  write_image(file, png);
}

// Splits one CSV line (fields may be double-quoted, with "" for a quote).
inline std::vector<std::string> csv_fields(const std::string& line) {
  std::vector<std::string> out(1);
  bool quoted = false;
  for (size_t i = 0; i < line.size(); ++i) {
    char c = line[i];
    if (quoted && c == '"' && i + 1 < line.size() && line[i + 1] == '"') { out.back() += '"'; ++i; }
    else if (c == '"') quoted = !quoted;
    else if (c == ',' && !quoted) out.emplace_back();
    else out.back() += c;
  }
  return out;
}

class Page {
 public:
  Page(fs::path demo, fs::path out) : demo_(std::move(demo)), out_(std::move(out)) {
    files_ = out_.parent_path() / (out_.stem().string() + "_files");
  }

  std::ostringstream html;

  std::string link(const fs::path& file) const { return fs::relative(file, out_.parent_path()).generic_string(); }

  void missing(const std::string& what) { html << "<p class=\"missing\">Not available: " << esc(what) << "</p>\n"; }

  // A figure of an existing image, or a note that it is missing.
  void figure(const fs::path& file, const std::string& caption, const std::string& css_class = "") {
    if (!present(file)) {
      html << "<figure class=\"missing\"><div>missing</div><figcaption>" << esc(caption) << "<br><code>"
           << esc(fs::relative(file, demo_).generic_string()) << "</code></figcaption></figure>\n";
      return;
    }
    html << "<figure" << (css_class.empty() ? "" : " class=\"" + css_class + "\"") << "><a href=\"" << esc(link(file)) << "\"><img src=\"" << esc(link(file)) << "\" alt=\"" << esc(caption)
         << "\"></a><figcaption>" << esc(caption) << "</figcaption></figure>\n";
  }

  void json_block(const fs::path& file, const std::string& title) {
    if (!present(file)) {
      missing(title + " (" + fs::relative(file, demo_).generic_string() + ")");
      return;
    }
    try {
      html << "<details open><summary>" << esc(title) << " <code>" << esc(fs::relative(file, demo_).generic_string())
           << "</code></summary><pre>" << esc(shorten(read_json_file(file)).dump(2)) << "</pre></details>\n";
    } catch (const Error& e) {
      missing(title + ": " + e.what());
    }
  }

  // A PNG written for the page (never into the demo's own stage folders).
  fs::path new_png(const std::string& name) {
    fs::create_directories(files_);
    return files_ / name;
  }

  const fs::path& demo() const { return demo_; }

 private:
  fs::path demo_, out_, files_;
};

// The real footage's section (report_real.cpp): each real mosaic's frames kept and dropped with
// their reasons and its seams, and the overlap-consistency bench against OpenCV's Stitcher and Hugin.
void section_real_footage(Page& p);
// The environment from footage, each way, against the liver inside the cavity (report_fidelity.cpp,
// over rt-reference/fidelity.sh's fidelity/ folder).
void section_fidelity(Page& p);

}  // namespace envmap::report
