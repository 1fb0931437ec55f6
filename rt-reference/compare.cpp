// rt-reference compare REF TEST: RMSE, relative RMSE, PSNR, SSIM and FLIP of TEST against REF.
#include "compare.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>

#include "cli.h"
#include "error.h"
#include "json_reader.h"

namespace fs = std::filesystem;

namespace envmap {

namespace {

const char* kUsage =
    "REF TEST [--map OUT.png] [--json F] [--mask | --mask-from IMAGE] [--object-only] [--hdr|--ldr]\n"
    "                            [--ppd P] [--warn-flip X] [--fail-flip X]\n"
    "  REF, TEST        images of the same size with R, G, B channels (EXR: linear radiance)\n"
    "  --mask           statistics over the object only: REF's depth.Z > 0 (the rt-reference EXR)\n"
    "  --mask-from IMG  the same with IMAGE's depth.Z > 0: for a REF inside an enclosure, whose\n"
    "                   every pixel sees a surface (IMG: the liver rendered without it)\n"
    "  --object-only    with a mask: TEST takes REF's pixels outside it first, so that FLIP's and\n"
    "                   SSIM's filters measure the object's own error, not its background's\n"
    "  --hdr | --ldr    HDR-FLIP over an exposure range (default for .exr/.hdr REF) or LDR-FLIP\n"
    "                   on values clamped to [0, 1] (default for 8-bit files)\n"
    "  --ppd P          FLIP's pixels per degree (default 67)\n"
    "  --map OUT.png    the FLIP error map, colour-mapped (outside the mask: dimmed)\n"
    "  --json F         every figure as JSON\n"
    "  --warn-flip X    exit 1 when the mean FLIP exceeds X\n"
    "  --fail-flip X    exit 2 when the mean FLIP exceeds X\n"
    "Exit codes (as OIIO idiff): 0 OK, 1 warn, 2 fail, 3 size or channel mismatch, 4 file error.";

int channel_index(const Image& img, const std::string& name) {
  for (size_t i = 0; i < img.channel_names.size(); ++i)
    if (img.channel_names[i] == name) return int(i);
  return -1;
}

std::string size_text(const Image& img) { return std::to_string(img.width) + "x" + std::to_string(img.height); }

double finite_or(double v, double fallback) { return std::isfinite(v) ? v : fallback; }

int run_compare(Args& args) {
  if (args.positional().size() != 2) throw Error("compare", "expected REF and TEST images (see --help)");
  const fs::path ref = args.positional()[0], test = args.positional()[1];
  CompareOptions options;
  options.mask = args.flag("--mask");
  options.mask_from = args.get("--mask-from", "");
  if (options.mask && !options.mask_from.empty()) throw Error("--mask-from", "give --mask or --mask-from, not both");
  options.mask = options.mask || !options.mask_from.empty();
  options.object_only = args.flag("--object-only");
  const bool hdr = args.flag("--hdr"), ldr = args.flag("--ldr");
  if (hdr && ldr) throw Error("--hdr", "give --hdr or --ldr, not both");
  const std::string ext = ref.extension().string();
  options.hdr = hdr || (!ldr && (ext == ".exr" || ext == ".hdr" || ext == ".EXR" || ext == ".HDR"));
  options.pixels_per_degree = args.get_double("--ppd", kFlipPixelsPerDegree, 1, 1000);
  const std::string map_out = args.get("--map", ""), json_out = args.get("--json", "");
  const double warn = args.get_double("--warn-flip", -1, 0, 1), fail = args.get_double("--fail-flip", -1, 0, 1);
  args.finish();
  if (!map_out.empty()) {
    if (fs::path(map_out).extension() != ".png") throw Error(map_out, "the error map must be a .png file");
    require_writable_parent(map_out);
  }
  if (!json_out.empty()) require_writable_parent(json_out);
  for (const std::string& out : {map_out, json_out}) {
    std::error_code ec;
    if (!out.empty() && (fs::equivalent(out, ref, ec) || fs::equivalent(out, test, ec)))
      throw Error(out, "refusing to overwrite an input image");
  }

  CompareResult r = compare_files(ref, test, options);
  int code = 0;
  std::string verdict = "OK";
  if (fail >= 0 && r.flip.mean > fail) {
    code = kCompareFail;
    verdict = "FAIL";
  } else if (warn >= 0 && r.flip.mean > warn) {
    code = kCompareWarn;
    verdict = "WARN";
  }
  if (!map_out.empty()) write_image(map_out, flip_picture(r));
  if (!json_out.empty()) {
    nlohmann::json j = to_json(r);
    j["ref"] = ref.string();
    j["test"] = test.string();
    j["verdict"] = verdict;
    write_json_file(json_out, j);
  }
  char line[512];
  std::snprintf(line, sizeof line,
                "%s FLIP mean %.4f median %.4f q1 %.4f q3 %.4f max %.4f | RMSE %.5g relRMSE %.4g PSNR %.2f dB SSIM %.4f | %zu pixels%s",
                r.hdr ? "HDR" : "LDR", r.flip.mean, r.flip.median, r.flip.q1, r.flip.q3, r.flip.max, r.rmse, r.relative_rmse,
                finite_or(r.psnr, 999.0), r.ssim, r.pixels, r.masked ? " (masked to the object)" : "");
  std::cout << line << "\n" << verdict << "\n";
  if (code) std::cerr << "rt-reference compare: " << verdict << ": mean FLIP " << r.flip.mean << " exceeds "
                      << (code == kCompareFail ? fail : warn) << "\n";
  return code;
}

CommandRegistration reg{{"compare", "error of TEST against REF: RMSE, PSNR, SSIM, FLIP (exit codes as idiff)", kUsage,
                         {"--mask", "--object-only", "--hdr", "--ldr"}, run_compare}};

}  // namespace

Image read_compare_input(const fs::path& file) {
  try {
    return read_image(file, ReadOptions{});
  } catch (const Error& e) {
    throw Error(e.where(), e.problem(), kCompareFileError);
  }
}

Image rgb_channels(const Image& img, const std::string& file) {
  int r = channel_index(img, "R"), g = channel_index(img, "G"), b = channel_index(img, "B");
  if (r < 0 || g < 0 || b < 0) {
    if (img.channels < 3)
      throw Error(file, "has " + std::to_string(img.channels) + " channel(s); R, G, B are needed", kCompareMismatch);
    r = 0, g = 1, b = 2;
  }
  Image out(img.width, img.height, 3);
  for (size_t i = 0; i < size_t(img.width) * img.height; ++i) {
    out.pixels[3 * i] = img.pixels[i * img.channels + r];
    out.pixels[3 * i + 1] = img.pixels[i * img.channels + g];
    out.pixels[3 * i + 2] = img.pixels[i * img.channels + b];
  }
  return out;
}

Mask object_mask(const Image& img, const std::string& file) {
  int z = channel_index(img, "depth.Z");
  if (z < 0) throw Error(file, "--mask needs a depth.Z channel (an rt-reference render EXR)", kCompareFileError);
  Mask m(size_t(img.width) * img.height);
  size_t count = 0;
  for (size_t i = 0; i < m.size(); ++i) count += (m[i] = img.pixels[i * img.channels + z] > 0.0f);
  if (count == 0) throw Error(file, "--mask: depth.Z is 0 everywhere, the object covers no pixel", kCompareFileError);
  return m;
}

CompareResult compare_images(const Image& ref, const Image& test, const std::string& ref_file,
                             const std::string& test_file, const CompareOptions& options) {
  if (ref.width != test.width || ref.height != test.height)
    throw Error(test_file, "size " + size_text(test) + " differs from the reference's " + size_text(ref) + " (" + ref_file + ")",
                kCompareMismatch);
  // A grey image against a colour one, or colour against grey, is a channel mismatch.
  auto colour_channels = [](const Image& i) {
    bool named = !i.channel_names.empty() && std::count(i.channel_names.begin(), i.channel_names.end(), "R") > 0;
    return named || i.channels >= 3 ? 3 : i.channels;
  };
  if (colour_channels(ref) != colour_channels(test))
    throw Error(test_file, "has " + std::to_string(test.channels) + " channel(s), the reference " + ref_file + " has " +
                               std::to_string(ref.channels) + ": both need R, G, B", kCompareMismatch);
  Image a = rgb_channels(ref, ref_file), b = rgb_channels(test, test_file);
  CompareResult r;
  r.width = ref.width;
  r.height = ref.height;
  r.hdr = options.hdr;
  r.masked = options.mask;
  if (options.mask && options.mask_from.empty()) r.mask = object_mask(ref, ref_file);
  if (!options.mask_from.empty()) {
    const Image m = read_compare_input(options.mask_from);
    if (m.width != ref.width || m.height != ref.height)
      throw Error(options.mask_from.string(), "size " + size_text(m) + " differs from the reference's " + size_text(ref), kCompareMismatch);
    r.mask = object_mask(m, options.mask_from.string());
  }
  if (options.object_only) {
    if (r.mask.empty()) throw Error("--object-only", "needs --mask or --mask-from");
    for (size_t i = 0; i < r.mask.size(); ++i)
      if (!r.mask[i])
        for (int c = 0; c < 3; ++c) b.pixels[3 * i + c] = a.pixels[3 * i + c];
  }
  if (!options.hdr)
    for (Image* i : {&a, &b})
      for (float& v : i->pixels) v = std::clamp(v, 0.0f, 1.0f);
  r.rmse = rmse(a, b, r.mask);
  r.relative_rmse = relative_rmse(a, b, r.mask);
  r.psnr = psnr(mse(a, b, r.mask));
  r.ssim = summarize(ssim_map(a, b), r.mask).mean;
  if (options.hdr) {
    r.exposures = flip_exposure_range(a, r.mask);
    r.flip_map = flip_hdr(a, b, r.exposures, options.pixels_per_degree);
  } else {
    r.flip_map = flip_ldr(a, b, options.pixels_per_degree);
  }
  r.flip = summarize(r.flip_map, r.mask);
  r.pixels = r.flip.pixels;
  return r;
}

CompareResult compare_files(const fs::path& ref, const fs::path& test, const CompareOptions& options) {
  Image a = read_compare_input(ref), b = read_compare_input(test);
  return compare_images(a, b, ref.string(), test.string(), options);
}

nlohmann::json to_json(const CompareResult& r) {
  nlohmann::json j;
  j["width"] = r.width;
  j["height"] = r.height;
  j["pixels"] = r.pixels;
  j["masked"] = r.masked;
  j["flip_kind"] = r.hdr ? "hdr" : "ldr";
  j["flip"] = {{"mean", r.flip.mean}, {"median", r.flip.median}, {"q1", r.flip.q1},
               {"q3", r.flip.q3},     {"min", r.flip.min},       {"max", r.flip.max}};
  if (r.hdr) j["exposures"] = {{"start", r.exposures.start}, {"stop", r.exposures.stop}, {"count", r.exposures.count}};
  j["rmse"] = r.rmse;
  j["relative_rmse"] = r.relative_rmse;
  j["psnr_db"] = std::isfinite(r.psnr) ? nlohmann::json(r.psnr) : nlohmann::json(nullptr);  // null: identical
  j["ssim"] = r.ssim;
  return j;
}

Image flip_picture(const CompareResult& r) {
  Image pic = error_color_map(r.flip_map);
  if (!r.mask.empty())
    for (size_t i = 0; i < r.mask.size(); ++i)
      if (!r.mask[i])
        for (int c = 0; c < 3; ++c) pic.pixels[3 * i + c] *= 0.25f;
  return pic;
}

}  // namespace envmap
