// rt-reference chart SCENE --out DIR: the speed-versus-accuracy chart. Renders a high-spp truth,
// path-tracer images at a list of spp, and every realtime mode (with its bench frame time), as
// subprocesses of the programs in this binary's folder; compares each with the truth (HDR-FLIP and
// RMSE, masked to the object) and draws error against time, log-log, with gnuplot.
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <sstream>

#include "cli.h"
#include "compare.h"
#include "error.h"
#include "json_reader.h"
#include "metrics.h"

namespace fs = std::filesystem;

namespace envmap {

namespace {

const char* kUsage =
    "SCENE.json --out DIR [--truth-spp N] [--spp-list 1,4,16,64,256] [--modes local,seed,ibl,ibl-noao,ibl-sampled]\n"
    "                          [--bench-frames N] [--threads T]\n"
    "  --truth-spp N     samples per pixel of the truth (default 512: about 4 minutes for the 512^2\n"
    "                    default scene on 2 idle cores. Measured there against a 1024-spp truth, a\n"
    "                    256-spp render scores mean FLIP 0.008, so the truth's own noise stays\n"
    "                    several times below the errors compared (ibl 0.033, seed 0.69); raise it for a study)\n"
    "  --spp-list L      the path tracer's curve (default 1,4,16,64,256; seed 2, the truth uses 1).\n"
    "                    The full study: --truth-spp 4096 --spp-list 1,4,16,64,256,1024\n"
    "  --modes L         realtime modes, each rendered and benched (default local,seed,ibl,ibl-noao,ibl-sampled)\n"
    "  --bench-frames N  frames per realtime bench (default 30)\n"
    "Writes DIR/truth.exr, pt_<spp>.exr, realtime_<mode>.exr, a tone-mapped PNG and a FLIP map PNG of\n"
    "each, chart.csv, chart.json, chart.svg and chart.png (FLIP), chart_rmse.svg and chart_rmse.png.";

fs::path bin_dir() {
  std::error_code ec;
  fs::path self = fs::read_symlink("/proc/self/exe", ec);
  if (ec) throw Error("chart", "cannot find this program's folder (/proc/self/exe)");
  return self.parent_path();
}

struct Child {
  int code = -1;
  std::string out;  // stdout; stderr goes straight through to ours
  double wall_seconds = 0;
};

// Runs argv[0] with the arguments, no shell involved.
Child run_child(const std::vector<std::string>& argv) {
  std::cerr << "chart: ";
  for (const auto& a : argv) std::cerr << a << " ";
  std::cerr << "\n";
  int pipe_fd[2];
  if (pipe(pipe_fd) != 0) throw Error("chart", "cannot create a pipe");
  auto start = std::chrono::steady_clock::now();
  pid_t pid = fork();
  if (pid < 0) throw Error("chart", "cannot fork");
  if (pid == 0) {
    dup2(pipe_fd[1], 1);
    close(pipe_fd[0]);
    close(pipe_fd[1]);
    std::vector<char*> args;
    for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    execv(args[0], args.data());
    _exit(127);
  }
  close(pipe_fd[1]);
  Child c;
  char buf[4096];
  ssize_t n;
  while ((n = read(pipe_fd[0], buf, sizeof buf)) > 0) c.out.append(buf, size_t(n));
  close(pipe_fd[0]);
  int status = 0;
  waitpid(pid, &status, 0);
  c.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  c.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return c;
}

std::vector<std::string> split_list(const std::string& text, const std::string& option) {
  std::vector<std::string> items;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ','))
    if (!item.empty()) items.push_back(item);
  if (items.empty()) throw Error(option, "expected a comma-separated list, got '" + text + "'");
  return items;
}

struct Row {
  std::string name, kind;  // kind: "path tracer" or "realtime"
  long long spp = 0;
  double seconds = 0;      // render time per image (realtime: bench mean frame time)
  double wall_seconds = 0; // the whole subprocess, scene loading included
  bool ok = false;
  std::string problem;     // why a row has no figures
  CompareResult result;
};

// A display picture of a linear render: the ACES curve that HDR-FLIP also uses, sRGB-encoded.
void write_display_png(const Image& linear_rgb, const fs::path& file) {
  Image png = linear_rgb;
  for (float& v : png.pixels) v = flip_tone_map(v);
  write_image(file, png);
}

std::string csv_number(double v) {
  if (!std::isfinite(v)) return "";
  char b[64];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}

void write_gnuplot(const fs::path& dir, const std::string& metric, const std::string& label, const std::string& base,
                   bool with_curve, bool with_points) {
  if (!with_curve && !with_points) return;  // nothing to draw
  // Data file: the path tracer's curve, then one block per realtime mode.
  std::ostringstream gp;
  gp << "set datafile separator ','\n"
        "set logscale xy\n"
        "set grid\n"
        "set key top right box opaque\n"
        "set xlabel 'time per image (s)'\n"
        "set ylabel '" << label << " against the truth (object pixels)'\n"
        "set title 'Speed against accuracy'\n";
  // Rows with no figures have empty cells, which gnuplot skips.
  const std::string pt_x = "(strcol(2) eq 'path tracer' ? $4 : 1/0)", pt_y = "(strcol(2) eq 'path tracer' ? $" + metric + " : 1/0)";
  const std::string rt_x = "(strcol(2) eq 'realtime' ? $4 : 1/0)", rt_y = "(strcol(2) eq 'realtime' ? $" + metric + " : 1/0)";
  std::string plot = "plot ";
  if (with_curve) plot += "'chart.csv' using " + pt_x + ":" + pt_y + " with linespoints lw 2 pt 7 title 'path tracer (labels: spp)', \\\n"
            "     '' using " + pt_x + ":" + pt_y + ":3 with labels offset 0,-1 notitle";
  if (with_curve && with_points) plot += ", \\\n     ";
  if (with_points)
    plot += "'chart.csv' using " + rt_x + ":" + rt_y + " with points pt 5 ps 1.5 title 'realtime modes', \\\n"
            "     '' using " + rt_x + ":" + rt_y + ":1 with labels offset 1,0.7 left notitle";
  plot += "\n";
  std::string script = gp.str() + "set terminal svg size 900,560 dynamic\nset output '" + base + ".svg'\n" + plot +
                       "set terminal pngcairo size 900,560\nset output '" + base + ".png'\n" + plot;
  write_text_file(dir / (base + ".gp"), script);
  Child c;
  // gnuplot resolves 'chart.csv' relative to its working folder: run it there.
  std::string cmd = "cd '" + dir.string() + "' && gnuplot '" + base + ".gp' 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) throw Error("gnuplot", "cannot run gnuplot");
  char buf[1024];
  while (fgets(buf, sizeof buf, p)) c.out += buf;
  int status = pclose(p);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
    throw Error((dir / (base + ".gp")).string(), "gnuplot failed (is gnuplot installed?): " + c.out);
}

int run_chart(Args& args) {
  if (args.positional().size() != 1) throw Error("chart", "expected one SCENE.json (see --help)");
  const fs::path scene = fs::absolute(args.positional()[0]);
  const fs::path dir = fs::absolute(args.require("--out"));
  const long long truth_spp = args.get_int("--truth-spp", 512, 1, 1LL << 24);
  const auto spp_text = split_list(args.get("--spp-list", "1,4,16,64,256"), "--spp-list");
  const auto modes = split_list(args.get("--modes", "local,seed,ibl,ibl-noao,ibl-sampled"), "--modes");
  const long long frames = args.get_int("--bench-frames", 30, 1, 100000);
  const std::string threads = std::to_string(thread_count(args));
  args.finish();
  std::vector<long long> spps;
  for (const auto& s : spp_text) {
    char* end = nullptr;
    long long v = std::strtoll(s.c_str(), &end, 10);
    if (*end || v < 1 || v > (1LL << 24)) throw Error("--spp-list", "expected positive integers, got '" + s + "'");
    spps.push_back(v);
  }
  std::error_code ec;
  if (!fs::exists(scene, ec)) throw Error(scene.string(), "no such file");
  fs::create_directories(dir, ec);
  if (!fs::is_directory(dir)) throw Error(dir.string(), "cannot create the output folder");
  const fs::path bin = bin_dir();
  const std::string pt = (bin / "rt-reference").string(), rt = (bin / "realtime").string();

  // The truth.
  const fs::path truth_file = dir / "truth.exr";
  Child t = run_child({pt, "render", scene.string(), "--out", truth_file.string(), "--spp", std::to_string(truth_spp),
                       "--seed", "1", "--threads", threads, "--json", (dir / "truth.json").string()});
  if (t.code != 0) throw Error(scene.string(), "the truth render failed (rt-reference render exit " + std::to_string(t.code) + ")");
  const Image truth = read_compare_input(truth_file);
  write_display_png(rgb_channels(truth, truth_file.string()), dir / "truth.png");
  CompareOptions options;
  options.mask = true;
  options.hdr = true;

  std::vector<Row> rows;
  auto measure = [&](Row& row, const fs::path& image) {
    Image img = read_compare_input(image);
    row.result = compare_images(truth, img, truth_file.string(), image.string(), options);
    write_display_png(rgb_channels(img, image.string()), dir / (row.name + ".png"));
    write_image(dir / ("flip_" + row.name + ".png"), flip_picture(row.result));
    row.ok = true;
  };
  for (long long spp : spps) {
    Row row;
    row.name = "pt_" + std::to_string(spp);
    row.kind = "path tracer";
    row.spp = spp;
    const fs::path out = dir / (row.name + ".exr"), js = dir / (row.name + ".json");
    Child c = run_child({pt, "render", scene.string(), "--out", out.string(), "--spp", std::to_string(spp), "--seed", "2",
                         "--threads", threads, "--json", js.string()});
    row.wall_seconds = c.wall_seconds;
    if (c.code != 0) {
      row.problem = "rt-reference render exit " + std::to_string(c.code);
    } else {
      row.seconds = read_json_file(js).value("seconds", c.wall_seconds);
      measure(row, out);
    }
    rows.push_back(row);
  }
  for (const auto& mode : modes) {
    Row row;
    row.name = mode;
    row.kind = "realtime";
    const fs::path out = dir / ("realtime_" + mode + ".exr");
    Child c = run_child({rt, "render", scene.string(), "--mode", mode, "--out", out.string()});
    row.wall_seconds = c.wall_seconds;
    if (c.code != 0) {
      row.problem = "realtime render exit " + std::to_string(c.code);
      rows.push_back(row);
      continue;
    }
    Child b = run_child({rt, "bench", scene.string(), "--mode", mode, "--frames", std::to_string(frames)});
    try {
      if (b.code != 0) throw std::runtime_error("exit " + std::to_string(b.code));
      nlohmann::json j = nlohmann::json::parse(b.out.substr(b.out.find('{')));
      row.seconds = j.at("mean_ms").get<double>() / 1000.0;
    } catch (const std::exception& e) {
      row.problem = std::string("realtime bench failed: ") + e.what();
      rows.push_back(row);
      continue;
    }
    measure(row, out);
    rows.push_back(row);
  }

  // Table, JSON, charts.
  std::ostringstream csv;
  csv << "name,kind,spp,seconds,flip_mean,flip_median,flip_q1,flip_q3,flip_max,rmse,relative_rmse,psnr_db,ssim,wall_seconds,problem\n";
  nlohmann::json jrows = nlohmann::json::array();
  for (const Row& r : rows) {
    csv << r.name << "," << r.kind << "," << (r.spp ? std::to_string(r.spp) : "") << ",";
    if (r.ok) {
      const auto& f = r.result.flip;
      csv << csv_number(r.seconds) << "," << csv_number(f.mean) << "," << csv_number(f.median) << "," << csv_number(f.q1) << ","
          << csv_number(f.q3) << "," << csv_number(f.max) << "," << csv_number(r.result.rmse) << ","
          << csv_number(r.result.relative_rmse) << "," << csv_number(r.result.psnr) << "," << csv_number(r.result.ssim);
    } else {
      csv << ",,,,,,,,,";
    }
    csv << "," << csv_number(r.wall_seconds) << "," << r.problem << "\n";
    nlohmann::json j = {{"name", r.name}, {"kind", r.kind}, {"wall_seconds", r.wall_seconds}};
    if (r.spp) j["spp"] = r.spp;
    if (r.ok) {
      j["seconds"] = r.seconds;
      j["compare"] = to_json(r.result);
      j["image"] = r.name + ".png";
      j["flip_map"] = "flip_" + r.name + ".png";
    } else {
      j["problem"] = r.problem;
    }
    jrows.push_back(j);
  }
  write_text_file(dir / "chart.csv", csv.str());

  // The goal: ibl <= 0.05 mean FLIP, <= 1/3 of seed's, at <= 1.5x seed's frame time.
  nlohmann::json goal = {{"flip_max", 0.05}, {"flip_ratio_to_seed_max", 1.0 / 3.0}, {"time_ratio_to_seed_max", 1.5}};
  const Row *ibl = nullptr, *seed = nullptr;
  for (const Row& r : rows) {
    if (r.ok && r.kind == "realtime" && r.name == "ibl") ibl = &r;
    if (r.ok && r.kind == "realtime" && r.name == "seed") seed = &r;
  }
  if (ibl && seed) {
    double fr = ibl->result.flip.mean / seed->result.flip.mean, tr = ibl->seconds / seed->seconds;
    goal["ibl_flip"] = ibl->result.flip.mean;
    goal["flip_ratio_to_seed"] = fr;
    goal["time_ratio_to_seed"] = tr;
    goal["met"] = ibl->result.flip.mean <= 0.05 && fr <= 1.0 / 3.0 && tr <= 1.5;
  } else {
    goal["met"] = nullptr;
    goal["problem"] = "needs both the ibl and the seed rows";
  }
  nlohmann::json j = {{"scene", scene.string()},
                      {"truth", {{"file", "truth.exr"}, {"spp", truth_spp}, {"seed", 1}, {"wall_seconds", t.wall_seconds}}},
                      {"metric", "HDR-FLIP and RMSE against the truth over the object's pixels (truth depth.Z > 0)"},
                      {"rows", jrows},
                      {"goal", goal}};
  write_json_file(dir / "chart.json", j);
  bool curve = false, points = false;
  for (const Row& r : rows) (r.kind == "realtime" ? points : curve) |= r.ok;
  write_gnuplot(dir, "5", "mean HDR-FLIP", "chart", curve, points);
  write_gnuplot(dir, "10", "RMSE (linear)", "chart_rmse", curve, points);

  std::cout << csv.str();
  if (goal["met"].is_boolean())
    std::cout << "goal (ibl <= 0.05 FLIP, <= 1/3 of seed, <= 1.5x seed time): " << (goal["met"].get<bool>() ? "met" : "missed")
              << "\n";
  return 0;
}

CommandRegistration reg{{"chart", "speed-versus-accuracy chart: truth, path tracer at several spp, realtime modes", kUsage,
                         {}, run_chart}};

}  // namespace

}  // namespace envmap
