// The report's section on the real footage (report_page.h): for each mosaic the demo baked from
// real frames, the frames kept and dropped with their reasons (its summary.json) and its seams
// (mosaic_seams.png: each kept frame's footprint outlined); then `bake bench --real`'s
// overlap consistency (median NCC of the warped frames' overlaps) for ours, OpenCV's Stitcher
// (SCANS, PANORAMA) and Hugin, on all each kept and on the pairs both kept.
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "report_page.h"

namespace envmap::report {

namespace {

struct Source {
  const char* folder;
  const char* title;
};

// The demo's mosaics of real footage (./envmap demo, when ../shared is present).
const Source kMosaics[] = {{"mosaic_video", "endo.mp4 (8 frames picked by bake frames), global method"},
                           {"mosaic_stills", "the lapchole stills, global method"},
                           {"mosaic_seed", "the lapchole stills, seed method (the thesis)"}};
const Source kBenches[] = {{"bench_real/video", "endo.mp4 (the frames of mosaic_video)"},
                           {"bench_real/stills", "the lapchole stills"}};
const std::pair<const char*, const char*> kMethods[] = {{"global", "ours (global)"},
                                                        {"stitcher_scans", "OpenCV Stitcher, SCANS"},
                                                        {"stitcher_panorama", "OpenCV Stitcher, PANORAMA"},
                                                        {"hugin", "Hugin"}};

std::string swatch(const nlohmann::json& rgb) {
  if (!rgb.is_array() || rgb.size() != 3) return "";
  return "<span class=\"swatch\" style=\"background:rgb(" + std::to_string(rgb[0].get<int>()) + "," +
         std::to_string(rgb[1].get<int>()) + "," + std::to_string(rgb[2].get<int>()) + ")\"></span>";
}

// One row per frame: its outline's colour in the seams picture, kept or dropped, and why.
void frames_table(Page& p, const nlohmann::json& j) {
  std::map<std::string, nlohmann::json> colour;
  if (j.contains("seams"))
    for (const auto& f : j["seams"].value("frames", nlohmann::json::array())) colour[f.value("file", "")] = f.value("colour_rgb", nlohmann::json());
  p.html << "<table><tr><th>frame</th><th></th><th>kept</th><th>why dropped</th></tr>\n";
  for (const auto& f : j.value("frames_used", nlohmann::json::array())) {
    const std::string file = f.value("file", "");
    p.html << "<tr><td>" << esc(file) << "</td><td>" << swatch(colour[file]) << "</td><td>yes</td><td></td></tr>\n";
  }
  for (const auto& f : j.value("frames_rejected", nlohmann::json::array()))
    if (f.contains("file"))
      p.html << "<tr><td>" << esc(f.value("file", "")) << "</td><td></td><td class=\"missing\">no</td><td class=\"why\">"
             << esc(f.value("reason", "")) << "</td></tr>\n";
  p.html << "</table>\n";
}

// Video frames `bake frames` rejected before choosing the ones the mosaic got (frames.json's
// "rejected", carried into frames_rejected with a source_index instead of a file).
nlohmann::json upstream_rejected(const nlohmann::json& j) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& f : j.value("frames_rejected", nlohmann::json::array()))
    if (!f.contains("file")) out.push_back(f);
  return out;
}

void mosaic_part(Page& p, const Source& s) {
  p.html << "<h3>" << esc(s.title) << " <code>" << s.folder << "/</code></h3>\n";
  const fs::path summary = p.demo() / s.folder / "summary.json";
  if (!present(summary)) {
    p.missing(std::string(s.folder) + "/summary.json (the stage that bakes it did not run)");
    return;
  }
  try {
    const nlohmann::json j = read_json_file(summary);
    const nlohmann::json upstream = upstream_rejected(j);
    const size_t kept = j.value("frames_used", nlohmann::json::array()).size();
    const size_t all = kept + j.value("frames_rejected", nlohmann::json::array()).size() - upstream.size();
    if (j.value("status", "") == "ok")
      p.html << "<p><b>" << kept << " of " << all << " frames kept</b>, " << esc(j.value("model", "")) << " model, residual "
             << fmt(j.value("residual_px", NAN), "%.2f") << " px RMS, " << fmt(j["times_s"].value("total", NAN), "%.1f") << " s.</p>\n";
    else
      p.html << "<p class=\"missing\">Registration failed: " << esc(j.value("failure", "no reason given")) << "</p>\n";
    if (!upstream.empty()) {
      p.html << "<details><summary>" << upstream.size() << " video frames rejected by bake frames before the choice</summary><p class=\"why\">";
      for (const auto& f : upstream)
        p.html << "source frame " << f.value("source_index", -1) << ": " << esc(f.value("reason", "")) << "<br>";
      p.html << "</p></details>\n";
    }
    p.html << "<div class=\"row\" style=\"align-items:flex-start\">\n";
    p.figure(p.demo() / s.folder / "mosaic_seams.png", "seams: each kept frame's footprint, outlined in its colour and labelled with its index", "wide");
    frames_table(p, j);
    p.html << "</div>\n";
  } catch (const std::exception& e) {
    p.missing(summary.string() + ": " + e.what());
  }
}

std::string ncc(const nlohmann::json& v) { return v.is_number() ? fmt(v.get<double>(), "%.3f") : "-"; }

void bench_part(Page& p, const Source& s) {
  const fs::path summary = p.demo() / s.folder / "summary.json";
  p.html << "<h4>" << esc(s.title) << "</h4>\n";
  if (!present(summary)) {
    p.missing("the overlap-consistency bench (" + std::string(s.folder) + "/summary.json: bake bench --real did not run)");
    return;
  }
  try {
    const nlohmann::json j = read_json_file(summary);
    const nlohmann::json& methods = j.at("methods");
    const nlohmann::json shared = j.value("shared_pairs", nlohmann::json::object());
    const size_t frames = j.value("frames", nlohmann::json::array()).size();
    p.html << "<table><tr><th>method</th><th>status</th><th>frames kept</th><th>median NCC</th><th>pairs</th>"
              "<th>pairs shared with ours</th><th>ours there</th><th>theirs there</th><th>seconds</th><th>frames dropped</th></tr>\n";
    for (const auto& [key, name] : kMethods) {
      p.html << "<tr><td>" << name << "</td>";
      if (!methods.contains(key)) {
        p.html << "<td colspan=\"9\" class=\"missing\">not run</td></tr>\n";
        continue;
      }
      const nlohmann::json& m = methods[key];
      const std::string status = m.value("status", "");
      p.html << "<td" << (status == "ok" ? "" : " class=\"missing\"") << ">" << esc(status) << "</td>";
      if (!m.contains("frames_kept")) {
        p.html << "<td colspan=\"8\"></td></tr>\n";
        continue;
      }
      p.html << "<td>" << m["frames_kept"].get<int>() << " / " << frames << "</td>";
      const nlohmann::json overlap = m.value("overlap", nlohmann::json::object());
      p.html << "<td>" << ncc(overlap.value("median_ncc", nlohmann::json())) << "</td><td>"
             << overlap.value("pairs", nlohmann::json::array()).size() << "</td>";
      if (shared.contains(key))
        p.html << "<td>" << shared[key].value("pairs", 0) << "</td><td>" << ncc(shared[key].value("median_ncc_global", nlohmann::json()))
               << "</td><td>" << ncc(shared[key].value("median_ncc_" + std::string(key), nlohmann::json())) << "</td>";
      else
        p.html << "<td></td><td></td><td></td>";
      p.html << "<td>" << fmt(m.value("seconds", NAN), "%.1f") << "</td><td class=\"why\">";
      const nlohmann::json dropped = m.value("dropped", nlohmann::json::object());  // items() must not outlive it
      for (const auto& [frame, why] : dropped.items())
        p.html << esc(frame) << ": " << esc(why.is_string() ? why.get<std::string>() : why.dump()) << "<br>";
      p.html << "</td></tr>\n";
    }
    p.html << "</table>\n";
  } catch (const std::exception& e) {
    p.missing(summary.string() + ": " + e.what());
  }
}

}  // namespace

void section_real_footage(Page& p) {
  p.html << "<section><h2>Real footage: frames kept and dropped, seams, overlap consistency</h2>\n"
            "<p>A dropped frame is a failure too: every frame the baker was given is listed with what became of it.</p>\n";
  for (const Source& s : kMosaics) mosaic_part(p, s);
  p.html << "<h3>Overlap consistency: ours against OpenCV's Stitcher and Hugin (<code>bake bench --real</code>)</h3>\n"
            "<p>Each method's own warps; NCC of every pair of warped frames over their overlap (invariant to gain), "
            "as the median over the pairs it kept, and over the pairs it shares with ours: a method that drops the hard "
            "frames drops their pairs too. Hugin runs only where it is installed (Debian hugin-tools, enblend).</p>\n";
  for (const Source& s : kBenches) bench_part(p, s);
  p.html << "</section>\n";
}

}  // namespace envmap::report
