// The report's section on the environment from footage (report_page.h), over what
// rt-reference/fidelity.sh wrote into the demo's fidelity/ folder: the in-cavity truth, the chart
// of error against time, the table of every environment way and renderer/mode, and what each
// modelling step buys against the step before it.
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "compare.h"
#include "report_page.h"

namespace envmap::report {

namespace {

struct Row {
  std::string environment, renderer, mode;
  double flip = 0, rmse = 0, seconds = 0;
};

// fidelity.csv's rows; a malformed line throws, naming the file.
std::vector<Row> read_rows(const fs::path& csv) {
  std::ifstream in(csv);
  std::string line;
  std::getline(in, line);
  if (line != "environment,renderer,mode,flip_mean,rmse,seconds") throw Error(csv.string(), "not a fidelity.csv (header)");
  std::vector<Row> rows;
  while (std::getline(in, line)) {
    const auto f = csv_fields(line);
    if (f.size() != 6) throw Error(csv.string(), "a line without 6 fields: " + line);
    try {
      rows.push_back({f[0], f[1], f[2], std::stod(f[3]), std::stod(f[4]), std::stod(f[5])});
    } catch (const std::exception&) {
      throw Error(csv.string(), "a line with a field that is not a number: " + line);
    }
  }
  return rows;
}

// Each way adds one modelling step to the one before it (fidelity.sh's order).
const char* const kSteps[][3] = {
    {"seed-crop", "sphere", "each pixel at its direction through the reference camera"},
    {"sphere", "sphere-complete", "the unseen sphere synthesised instead of mirrored and blurred"},
    {"sphere", "distance", "the map on a proxy sphere about the liver (parallax-corrected lookup)"},
    {"distance", "relit", "the proxy's texels relit for the scene's lights instead of the filming scope"},
    {"relit", "relit-complete", "the completed sphere, relit"},
    {"relit", "relit-depth", "relit on the frames' depth instead of a sphere"},
};

void steps_list(Page& p, const std::vector<Row>& rows) {
  std::map<std::string, double> flip;
  for (const Row& r : rows) flip[r.environment + "/" + r.mode] = r.flip;
  p.html << "<p>What each step buys (mean FLIP over the liver against the truth; reference / realtime ibl):</p><ul>\n";
  for (const auto& s : kSteps) {
    const std::string a = s[0], b = s[1];
    if (!flip.count(a + "/path-traced") || !flip.count(b + "/path-traced")) continue;
    p.html << "<li><b>" << esc(b) << "</b> from " << esc(a) << " (" << esc(s[2]) << "): " << fmt(flip[a + "/path-traced"]) << " &rarr; "
           << fmt(flip[b + "/path-traced"]);
    if (flip.count(a + "/ibl") && flip.count(b + "/ibl")) p.html << " / " << fmt(flip[a + "/ibl"]) << " &rarr; " << fmt(flip[b + "/ibl"]);
    p.html << "</li>\n";
  }
  p.html << "</ul>\n";
  if (flip.count("oracle/path-traced") && flip.count("oracle/ibl"))
    p.html << "<p>The ceiling: <b>oracle</b>, not from footage (the cavity's own light, all bounces, seen from the liver's centre "
              "without the liver, on its true distances), reads "
           << fmt(flip["oracle/path-traced"]) << " / " << fmt(flip["oracle/ibl"])
           << " (path traced / ibl): a reference ceiling for the physically based modes. What is left there is the liver's own "
              "shadow and interreflection with the wall, and the realtime approximation.</p>\n";
}

void rows_table(Page& p, const std::vector<Row>& rows) {
  p.html << "<table><tr><th>environment</th><th>renderer</th><th>mode</th><th>mean FLIP</th><th>RMSE</th>"
            "<th>seconds (reference: render; realtime: frame)</th></tr>\n";
  for (const Row& r : rows)
    p.html << "<tr><td>" << esc(r.environment) << "</td><td>" << esc(r.renderer) << "</td><td>" << esc(r.mode) << "</td><td>"
           << fmt(r.flip) << "</td><td>" << fmt(r.rmse, "%.5f") << "</td><td>" << fmt(r.seconds, "%.4g") << "</td></tr>\n";
  p.html << "</table>\n";
}

// The truth and, per way, the reference's image, tone mapped.
void pictures(Page& p, const fs::path& dir, const std::vector<Row>& rows) {
  p.html << "<div class=\"row\">\n";
  std::vector<std::string> ways;
  for (const Row& r : rows)
    if (r.renderer == "reference") ways.push_back(r.environment);
  auto show = [&](const fs::path& exr, const std::string& name, const std::string& caption) {
    try {
      const Image img = read_compare_input(exr);
      const fs::path png = p.new_png("fidelity_" + name + ".png");
      write_tone_mapped(rgb_channels(img, exr.string()), png);
      p.figure(png, caption);
    } catch (const Error& e) {
      p.missing(e.what());
    }
  };
  show(dir / "truth.exr", "truth", "truth: the liver inside the cavity (path traced, cavity as geometry)");
  for (const std::string& w : ways) show(dir / (w + ".reference.exr"), w, w + " (path traced)");
  p.html << "</div>\n";
}

// fidelity.json's verdict: the goal is met when any realtime row has FLIP <= 0.05 at <= 1.5x the
// seed shader's frame time; the best row (lowest FLIP) is named beside it.
void goal_line(Page& p, const nlohmann::json& j) {
  if (!j.contains("best_realtime")) return;
  const auto& best = j.at("best_realtime");
  const auto& goal = j.value("goal", nlohmann::json::object());
  const nlohmann::json met = goal.value("met", nlohmann::json());
  p.html << "<p class=\"goal\">Goal (a realtime mode at &le; 0.05 mean FLIP against the in-cavity truth, at &le; 1.5&times; the "
            "seed shader's frame time): <b>"
         << (met.is_boolean() ? (met.get<bool>() ? "met" : "missed") : "not judged (no seed row)") << "</b> &mdash; best: "
         << esc(best.value("environment", "")) << " / " << esc(best.value("mode", "")) << ", FLIP " << fmt(best.value("flip_mean", NAN));
  if (best.contains("frame_time_over_seed")) p.html << ", frame time " << fmt(best["frame_time_over_seed"].get<double>(), "%.2f") << "&times; seed's";
  p.html << ".</p>\n";
}

}  // namespace

void section_fidelity(Page& p) {
  p.html << "<section><h2>The environment from footage against the liver inside the cavity</h2>\n";
  const fs::path dir = p.demo() / "fidelity", csv = dir / "fidelity.csv";
  if (!present(csv)) {
    p.missing("fidelity/fidelity.csv (rt-reference/fidelity.sh did not run)");
    p.html << "</section>\n";
    return;
  }
  p.html << "<p>Synthetic footage of a cavity (<code>bake synth --cavity</code>) is baked into an environment each way; the liver is "
            "rendered in it and compared, over the liver's pixels only, with the liver path traced inside the cavity itself "
            "(<code>rt-reference compare --mask-from --object-only</code>).</p>\n";
  try {
    const std::vector<Row> rows = read_rows(csv);
    p.figure(dir / "fidelity.svg", "mean FLIP against time: reference render time, realtime frame time", "wide");
    steps_list(p, rows);
    if (present(dir / "fidelity.json")) goal_line(p, read_json_file(dir / "fidelity.json"));
    pictures(p, dir, rows);
    rows_table(p, rows);
  } catch (const std::exception& e) {
    p.missing(e.what());
  }
  p.html << "</section>\n";
}

}  // namespace envmap::report
