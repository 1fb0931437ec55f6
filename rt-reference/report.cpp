// rt-reference report DEMO_DIR --out report.html: one self-contained HTML page over the demo's
// outputs (the folder layout of ./envmap demo). Images are linked relatively; the PNGs the page
// needs that no stage wrote (tone-mapped renders, error maps, the equirect) go to <out>_files/.
// A section whose inputs are missing says so.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <vector>

#include "cli.h"
#include "compare.h"
#include "error.h"
#include "json_reader.h"
#include "metrics.h"
#include "report_page.h"

namespace fs = std::filesystem;

namespace envmap {

namespace {

using namespace report;

const char* kUsage =
    "DEMO_DIR --out REPORT.html\n"
    "  DEMO_DIR   the demo's output folder (out/demo): camera.json, frames/, mosaic/, mosaic_video/, mosaic_stills/,\n"
    "             mosaic_seed/, bench_real/, fidelity/, cube/, reference.exr, realtime_<mode>.exr, chart/ ...; missing parts\n"
    "             are reported\n"
    "  --out F    the page; its images are linked relative to it, new ones are written to F_files/";

const char* kModes[] = {"local", "seed", "ibl", "ibl-noao", "ibl-sampled"};

void section_calibration(Page& p) {
  p.html << "<section><h2>Calibration</h2>\n";
  const fs::path cam = p.demo() / "camera.json";
  p.json_block(cam, "bake calibrate result");
  const fs::path truth = p.demo() / "sequence" / "camera.json";
  if (present(truth)) p.json_block(truth, "the synthetic camera's true intrinsics");
  std::vector<fs::path> boards;
  std::error_code ec;
  if (fs::is_directory(p.demo() / "chessboard", ec))
    for (const auto& e : fs::directory_iterator(p.demo() / "chessboard", ec))
      if (e.path().extension() == ".png") boards.push_back(e.path());
  std::sort(boards.begin(), boards.end());
  if (boards.empty()) p.missing("chessboard photos (chessboard/*.png)");
  p.html << "<div class=\"row\">\n";
  for (size_t i = 0; i < std::min<size_t>(boards.size(), 4); ++i) p.figure(boards[i], boards[i].filename().string());
  p.html << "</div></section>\n";
}

void section_bake(Page& p) {
  p.html << "<section><h2>Bake: frames, mosaic, cube map</h2>\n<h3>Selected frames and their validity masks</h3>\n";
  const fs::path frames_json = p.demo() / "frames" / "frames.json";
  if (!present(frames_json)) {
    p.missing("bake frames output (frames/frames.json)");
  } else {
    try {
      nlohmann::json j = read_json_file(frames_json);
      const auto& list = j.at("frames");
      p.html << "<p>" << list.size() << " frames selected, " << (j.contains("rejected") ? j["rejected"].size() : 0)
             << " rejected.</p><div class=\"row\">\n";
      // Up to 4 frames, spread over the sequence.
      size_t n = list.size(), shown = std::min<size_t>(n, 4);
      for (size_t k = 0; k < shown; ++k) {
        const auto& f = list[shown > 1 ? k * (n - 1) / (shown - 1) : 0];
        p.figure(p.demo() / "frames" / f.at("file").get<std::string>(), f.at("file").get<std::string>());
        p.figure(p.demo() / "frames" / f.at("mask").get<std::string>(), f.at("mask").get<std::string>());
      }
      p.html << "</div>\n";
    } catch (const std::exception& e) {
      p.missing(frames_json.string() + ": " + e.what());
    }
  }
  for (const auto& [folder, title] : {std::pair<std::string, std::string>{"mosaic", "Mosaic (global method)"},
                                      {"mosaic_video", "Mosaic of the real endo.mp4 (global method)"},
                                      {"mosaic_stills", "Mosaic of the real lapchole stills (global method)"},
                                      {"mosaic_seed", "Mosaic of the real lapchole stills (seed method, the thesis)"}}) {
    p.html << "<h3>" << esc(title) << "</h3><div class=\"row\">\n";
    for (const char* stage : {"mosaic_raw", "mosaic_cropped", "mosaic_inpainted"})
      p.figure(p.demo() / folder / (std::string(stage) + ".png"), stage);
    p.html << "</div>\n";
    p.json_block(p.demo() / folder / "summary.json", folder + "/summary.json");
  }
  p.html << "<h3>Cube map and skydome</h3><div class=\"row\">\n";
  for (const char* folder : {"cube", "cube_video", "cube_seed"}) {
    p.figure(p.demo() / folder / "cross.png", std::string(folder) + ": cube cross");
    const fs::path eq = p.demo() / folder / "equirect.exr";
    if (present(eq)) {
      try {
        fs::path png = p.new_png(std::string(folder) + "_equirect.png");
        write_tone_mapped(rgb_channels(read_compare_input(eq), eq.string()), png);
        p.figure(png, std::string(folder) + ": equirect (skydome), tone mapped");
      } catch (const Error& e) {
        p.missing(e.what());
      }
    } else {
      p.figure(eq, std::string(folder) + ": equirect");
    }
  }
  const fs::path pano = p.demo() / "sequence" / "panorama.exr";
  if (present(pano)) {
    fs::path png = p.new_png("true_panorama.png");
    write_tone_mapped(rgb_channels(read_compare_input(pano), pano.string()), png);
    p.figure(png, "the synthetic sequence's true environment (equirect)");
  }
  p.html << "</div></section>\n";
}

// The reference and every realtime mode rendered from the scene in `dir` (the demo folder, or its
// real/ folder); page images are named with `prefix`.
void section_renders(Page& p, const fs::path& dir, const std::string& title, const std::string& prefix) {
  p.html << "<section><h2>" << esc(title) << "</h2>\n";
  const fs::path ref_file = dir / "reference.exr";
  if (!present(ref_file)) {
    p.missing("the path-traced reference (reference.exr)");
    p.html << "</section>\n";
    return;
  }
  Image ref;
  try {
    ref = read_compare_input(ref_file);
  } catch (const Error& e) {
    p.missing(e.what());
    p.html << "</section>\n";
    return;
  }
  fs::path ref_png = p.new_png(prefix + "reference.png");
  write_tone_mapped(rgb_channels(ref, ref_file.string()), ref_png);
  std::string spp;
  if (present(dir / "reference.json")) {
    try {
      spp = " (" + std::to_string(read_json_file(dir / "reference.json").value("spp", 0)) + " spp)";
    } catch (const Error&) {
    }
  }
  p.html << "<p>All images tone mapped with the ACES curve HDR-FLIP uses. Error maps: HDR-FLIP against the reference; "
            "figures over the object's pixels (reference depth &gt; 0), background dimmed.</p>\n"
            "<div class=\"row\">\n";
  p.figure(ref_png, "path-traced reference" + spp);
  p.html << "</div>\n<table><tr><th>mode</th><th>reference</th><th>image</th><th>HDR-FLIP map</th><th>mean FLIP</th><th>median</th>"
            "<th>RMSE</th><th>PSNR dB</th><th>SSIM</th></tr>\n";
  CompareOptions options;
  options.mask = true;
  for (const char* mode : kModes) {
    const fs::path exr = dir / ("realtime_" + std::string(mode) + ".exr");
    if (!present(exr)) {
      p.html << "<tr><td>" << mode << "</td><td colspan=\"8\" class=\"missing\">not rendered (" << esc(exr.filename().string())
             << " missing)</td></tr>\n";
      continue;
    }
    try {
      Image img = read_compare_input(exr);
      CompareResult r = compare_images(ref, img, ref_file.string(), exr.string(), options);
      fs::path png = p.new_png(prefix + "realtime_" + mode + ".png"), map = p.new_png(prefix + "flip_" + mode + ".png");
      write_tone_mapped(rgb_channels(img, exr.string()), png);
      write_image(map, flip_picture(r));
      p.html << "<tr><td>" << mode << "</td><td>";
      p.figure(ref_png, "reference");
      p.html << "</td><td>";
      p.figure(png, mode);
      p.html << "</td><td>";
      p.figure(map, std::string("FLIP ") + mode);
      p.html << "</td><td>" << fmt(r.flip.mean) << "</td><td>" << fmt(r.flip.median) << "</td><td>" << fmt(r.rmse, "%.5f")
             << "</td><td>" << fmt(r.psnr, "%.2f") << "</td><td>" << fmt(r.ssim) << "</td></tr>\n";
    } catch (const Error& e) {
      p.html << "<tr><td>" << mode << "</td><td colspan=\"8\" class=\"missing\">" << esc(e.what()) << "</td></tr>\n";
    }
  }
  p.html << "</table></section>\n";
}

void section_chart(Page& p) {
  p.html << "<section><h2>Speed against accuracy</h2>\n";
  const fs::path dir = p.demo() / "chart", json = dir / "chart.json";
  if (!present(json)) {
    p.missing("the chart (chart/chart.json: rt-reference chart did not run)");
    p.html << "</section>\n";
    return;
  }
  p.html << "<div class=\"row\">\n";
  p.figure(dir / "chart.svg", "mean HDR-FLIP against time per image (log-log)", "wide");
  p.figure(dir / "chart_rmse.svg", "RMSE against time per image (log-log)", "wide");
  p.html << "</div>\n";
  try {
    nlohmann::json j = read_json_file(json);
    if (j.contains("truth"))
      p.html << "<p>Truth: " << j["truth"].value("spp", 0) << " spp path-traced, "
             << fmt(j["truth"].value("wall_seconds", 0.0), "%.1f") << " s. Figures over the object's pixels.</p>\n";
    p.html << "<table><tr><th>row</th><th>kind</th><th>spp</th><th>time per image (s)</th><th>mean FLIP</th><th>median FLIP</th>"
              "<th>RMSE</th><th>PSNR dB</th><th>SSIM</th><th>error map</th></tr>\n";
    for (const auto& r : j.at("rows")) {
      p.html << "<tr><td>" << esc(r.value("name", "")) << "</td><td>" << esc(r.value("kind", "")) << "</td><td>"
             << (r.contains("spp") ? std::to_string(r["spp"].get<long long>()) : "") << "</td>";
      if (!r.contains("compare")) {
        p.html << "<td colspan=\"7\" class=\"missing\">" << esc(r.value("problem", "no figures")) << "</td></tr>\n";
        continue;
      }
      const auto& c = r["compare"];
      double psnr = c["psnr_db"].is_number() ? c["psnr_db"].get<double>() : INFINITY;
      p.html << "<td>" << fmt(r.value("seconds", 0.0), "%.4g") << "</td><td>" << fmt(c["flip"]["mean"].get<double>()) << "</td><td>"
             << fmt(c["flip"]["median"].get<double>()) << "</td><td>" << fmt(c["rmse"].get<double>(), "%.5f") << "</td><td>"
             << fmt(psnr, "%.2f") << "</td><td>" << fmt(c["ssim"].get<double>()) << "</td><td>";
      const fs::path map = dir / r.value("flip_map", "");
      if (present(map)) p.html << "<img class=\"thumb\" src=\"" << esc(p.link(map)) << "\" alt=\"FLIP map\">";
      p.html << "</td></tr>\n";
    }
    p.html << "</table>\n";
    const auto& g = j.value("goal", nlohmann::json::object());
    if (g.contains("met") && g["met"].is_boolean())
      p.html << "<p class=\"goal\">Goal (ibl &le; 0.05 mean FLIP, &le; 1/3 of seed's, at &le; 1.5&times; seed's frame time): <b>"
             << (g["met"].get<bool>() ? "met" : "missed") << "</b> &mdash; ibl FLIP " << fmt(g.value("ibl_flip", 0.0))
             << ", ratio to seed " << fmt(g.value("flip_ratio_to_seed", 0.0), "%.3f") << ", time ratio "
             << fmt(g.value("time_ratio_to_seed", 0.0), "%.3f") << ".</p>\n";
  } catch (const std::exception& e) {
    p.missing(json.string() + ": " + e.what());
  }
  p.html << "</section>\n";
}

// The bake degradation study (`bake study`): one chart per factor and, per method, how often it
// registered, failed by name, or reported a wrong success.
void section_study(Page& p) {
  p.html << "<section><h2>Where the bake methods fail: the degradation study</h2>\n";
  const fs::path dir = p.demo() / "study", csv = dir / "study.csv";
  if (!present(csv)) {
    p.missing("the study (study/study.csv: bake study did not run)");
    p.html << "</section>\n";
    return;
  }
  struct Tally { int runs = 0, ok = 0, named = 0, wrong = 0; };
  std::map<std::string, Tally> tally;
  std::vector<std::string> factors;
  std::ifstream in(csv);
  std::string line;
  std::getline(in, line);  // header: factor,level,seed,method,success,failure,...,wrong_success,seconds
  while (std::getline(in, line)) {
    auto f = csv_fields(line);
    if (f.size() < 11) continue;
    if (std::find(factors.begin(), factors.end(), f[0]) == factors.end()) factors.push_back(f[0]);
    Tally& t = tally[f[3]];
    ++t.runs;
    if (f[4] == "1") ++t.ok;
    else if (!f[5].empty()) ++t.named;
    if (f[9] == "1") ++t.wrong;
  }
  p.html << "<p>Each factor swept one at a time on synthetic sequences with known poses; a success whose mean "
            "corner error exceeds 5 px counts as wrong. <a href=\"" << esc(p.link(csv)) << "\">study.csv</a></p>\n"
         << "<table><tr><th>method</th><th>runs</th><th>registered</th><th>failed by name</th><th>wrong successes</th></tr>\n";
  for (const auto& [method, t] : tally)
    p.html << "<tr><td>" << esc(method) << "</td><td>" << t.runs << "</td><td>" << t.ok << "</td><td>" << t.named
           << "</td><td>" << t.wrong << "</td></tr>\n";
  p.html << "</table>\n<div class=\"row\">\n";
  for (const auto& f : factors) p.figure(dir / (f + ".svg"), f, "wide");
  p.html << "</div></section>\n";
}

void section_timings(Page& p) {
  p.html << "<section><h2>Timings and summaries</h2>\n";
  p.json_block(p.demo() / "reference.json", "path-traced reference");
  p.json_block(p.demo() / "mosaic" / "summary.json", "mosaic (global)");
  p.json_block(p.demo() / "mosaic_seed" / "summary.json", "mosaic (seed)");
  p.json_block(p.demo() / "ibl" / "ibl.json", "IBL bake");
  p.json_block(p.demo() / "chart" / "truth.json", "chart truth render");
  p.html << "</section>\n";
}

int run_report(Args& args) {
  if (args.positional().size() != 1) throw Error("report", "expected one DEMO_DIR (see --help)");
  const fs::path demo = fs::absolute(args.positional()[0]);
  const fs::path out = fs::absolute(args.require("--out"));
  args.finish();
  std::error_code ec;
  if (!fs::is_directory(demo, ec)) throw Error(demo.string(), "no such folder (run ./envmap demo first)");
  if (out.extension() != ".html") throw Error(out.string(), "the report must be an .html file");
  require_writable_parent(out);

  Page p(demo, out);
  p.html << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>envmap demo report</title>\n<style>\n"
            "body{font-family:sans-serif;margin:1.5em;max-width:1500px;color:#222}\n"
            "section{border-top:1px solid #ccc;margin-top:1.5em}\n"
            ".row{display:flex;flex-wrap:wrap;gap:10px}\n"
            "figure{margin:0;text-align:center}\nfigure img{max-width:300px;max-height:300px;display:block}\n"
            "figcaption{font-size:80%;color:#555;max-width:300px}\n"
            "figure.wide img{max-width:720px;max-height:none;width:720px}\nfigure.wide figcaption{max-width:720px}\n"
            "figure.missing div{width:200px;height:120px;background:#eee;display:flex;align-items:center;justify-content:center;color:#999}\n"
            ".missing{color:#a33}\ntable{border-collapse:collapse}\ntd,th{border:1px solid #ccc;padding:4px 8px;text-align:right}\n"
            "img.thumb{width:96px}\npre{background:#f6f6f6;padding:8px;font-size:80%;max-height:320px;overflow:auto}\n"
            "#broken{background:#fdd;padding:6px;display:none}\n"
            ".swatch{display:inline-block;width:14px;height:14px;border:1px solid #444}\ntd.why{text-align:left;font-size:85%}\n"
            "</style></head><body>\n<h1>envmap demo report</h1>\n<p>Folder: <code>" << esc(demo.string()) << "</code></p>\n"
            "<p id=\"broken\"></p>\n";
  // The headline first: the liver inside the environment baked from real footage (the demo's
  // real/ folder, made when ../shared is present).
  if (present(demo / "real" / "reference.exr"))
    section_renders(p, demo / "real",
                    present(demo / "mosaic_video")
                        ? "The liver inside the environment baked from real footage (endo.mp4, completed sphere)"
                        : "The liver inside the environment baked from the synthetic cavity's footage (no real footage here; relit on the frames' depth)",
                    "real_");
  if (present(demo / "real_stills" / "reference.exr"))
    section_renders(p, demo / "real_stills", "The liver inside the environment baked from real footage (the lapchole stills, completed sphere)",
                    "real_stills_");
  section_calibration(p);
  section_bake(p);
  section_real_footage(p);
  section_fidelity(p);
  section_renders(p, demo, "Reference and realtime modes (the synthetic sequence's environment)", "");
  section_chart(p);
  section_study(p);
  section_timings(p);
  // After loading, count the images that failed to decode: the report test reads data-broken-images.
  p.html << "<script>window.addEventListener('load',function(){var n=0;for(const i of document.images)"
            "if(!i.complete||i.naturalWidth===0)n++;document.body.setAttribute('data-broken-images',n);"
            "if(n){var b=document.getElementById('broken');b.style.display='block';b.textContent=n+' image(s) failed to load';}});"
            "</script>\n</body></html>\n";
  write_text_file(out, p.html.str());
  std::cout << out.string() << "\n";
  return 0;
}

CommandRegistration reg{{"report", "one HTML page over the demo's outputs (bake stages, renders, errors, chart, timings)",
                         kUsage, {}, run_report}};

}  // namespace

}  // namespace envmap
