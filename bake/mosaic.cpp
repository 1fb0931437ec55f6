// `bake mosaic`: the pipeline of stages (mosaic.h) and the subcommand.
#include "mosaic.h"

#include <chrono>
#include <iostream>

#include "cli.h"
#include "error.h"
#include "frame_io.h"
#include "image.h"
#include "mosaic_crop.h"
#include "mosaic_global.h"
#include "mosaic_seams.h"
#include "mosaic_seed.h"

namespace fs = std::filesystem;

namespace envmap {

bool parse_refine(const std::string& name, const std::string& option) {
  if (name == "lk") return true;
  if (name == "none") return false;
  throw Error(option, "expected lk or none, got '" + name + "'");
}

MosaicResult build_mosaic(const MosaicInput& input, const MosaicOptions& options) {
  MosaicResult r = options.method == MosaicMethod::kSeed ? register_seed(input, options) : register_global(input, options);
  if (!r.ok) return r;
  const auto t0 = std::chrono::steady_clock::now();
  CroppedMosaic c = crop_and_inpaint(r.raw, r.coverage, options.inpaint_radius);
  r.crop = c.crop;
  if (!c.failure.empty()) {
    r.ok = false;
    r.failure = c.failure;
    return r;
  }
  r.cropped = c.cropped;
  r.inpainted = c.inpainted;
  r.times["postprocess"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

// ---- the subcommand ----

// The options of `bake mosaic` (all but --count, --out and --camera), in the order they are checked.
static MosaicOptions parse_mosaic_options(Args& args) {
  const std::string method = args.get("--method", "global");
  if (method != "seed" && method != "global") throw Error("--method", "expected seed or global, got '" + method + "'");
  MosaicOptions o;
  o.method = method == "seed" ? MosaicMethod::kSeed : MosaicMethod::kGlobal;
  o.features.type = parse_feature_type(args.get("--features", "sift"), "--features");
  o.features.match = parse_match_rule(args.get("--match", "band"), "--match");
  const std::string model = args.get("--model", "auto");
  if (model == "auto") o.model = MotionModel::kAuto;
  else if (model == "rotation") o.model = MotionModel::kRotation;
  else if (model == "rotation-zoom") o.model = MotionModel::kRotationZoom;
  else if (model == "homography") o.model = MotionModel::kHomography;
  else if (model == "affine") o.model = MotionModel::kAffine;
  else throw Error("--model", "expected auto, rotation, rotation-zoom, homography or affine, got '" + model + "'");
  const std::string blend = args.get("--blend", "feather");
  if (blend == "feather") o.blend = BlendMode::kFeather;
  else if (blend == "multiband") o.blend = BlendMode::kMultiband;
  else throw Error("--blend", "expected feather or multiband, got '" + blend + "'");
  o.min_inliers = int(args.get_int("--min-inliers", o.min_inliers, 8, 100000));
  o.max_residual_px = args.get_double("--max-residual", o.max_residual_px, 0.01, 1000);
  o.work_megapixels = args.get_double("--work-mp", o.work_megapixels, 0.01, 100);
  o.refine_matches = parse_refine(args.get("--refine", "none"), "--refine");
  o.track_corners = args.get_on_off("--track", true);
  const std::string fusion = args.get("--fusion", "robust");
  if (fusion != "robust" && fusion != "mean") throw Error("--fusion", "expected robust or mean, got '" + fusion + "'");
  o.robust_fusion = fusion == "robust";
  const std::string instruments = args.get("--instruments", "remove");
  if (instruments != "remove" && instruments != "keep")
    throw Error("--instruments", "expected remove or keep, got '" + instruments + "'");
  o.remove_instruments = instruments == "remove";
  o.local_refine = args.get_on_off("--local", true);
  o.depth = args.get_on_off("--depth", true);
  o.max_placement_px = args.get_double("--max-placement", o.max_placement_px, 0.01, 1000);
  return o;
}

// The mosaic's images into `out`: raw, cropped, inpainted, coverage and the seams picture (its
// description returned for summary.json).
static nlohmann::json write_mosaic_images(const fs::path& out, const MosaicInput& input, MosaicResult& r) {
  // The 8-bit mosaics as they are: through core's float Image (to linear and back per pixel) the
  // five PNGs took 1.2-1.5 s of endo.mp4's 8-frame bake, with the same pixels.
  write_png_atomic(out / "mosaic_raw.png", r.raw);
  write_png_atomic(out / "mosaic_cropped.png", r.cropped);
  write_png_atomic(out / "mosaic_inpainted.png", r.inpainted);
  // What the frames covered, on the inpainted mosaic's pixels: `bake cubemap --fill complete`
  // synthesizes from these pixels only, not from the inpainting.
  write_png_atomic(out / "mosaic_coverage.png", r.coverage(r.crop) != 0);
  const auto t_seams = std::chrono::steady_clock::now();
  const SeamsPicture seams = seams_picture(input, r);
  write_png_atomic(out / "mosaic_seams.png", seams.image);
  r.times["seams"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_seams).count();
  return {{"picture", "mosaic_seams.png"}, {"frames", seams.frames},
          {"what", "the raw mosaic, scaled down, with each kept frame's footprint outlined and labelled by its index"}};
}

static int run_mosaic(Args& args) {
  const auto t_start = std::chrono::steady_clock::now();
  const MosaicOptions o = parse_mosaic_options(args);
  const int count = int(args.get_int("--count", 10, 2, 200));
  const fs::path out = args.require("--out");
  const bool has_camera = args.has("--camera");
  const fs::path camera = args.get("--camera", "");
  args.finish();

  for (const auto& p : args.positional())
    if (fs::exists(p) && fs::exists(out) && fs::equivalent(p, out)) throw Error(out.string(), "output folder is an input");
  MosaicInput input = load_mosaic_input(args.positional(), has_camera ? &camera : nullptr, count);
  const double t_load = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  const auto t_undistort = std::chrono::steady_clock::now();
  undistort_input(input);
  const double undistort_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_undistort).count();
  std::error_code ec;
  fs::create_directories(out, ec);
  if (!fs::is_directory(out)) throw Error(out.string(), "cannot create the output folder");
  require_writable_parent(out / "summary.json");

  MosaicResult r = build_mosaic(input, o);
  r.times["load"] = t_load;
  r.times["undistort"] = undistort_s;
  if (!r.ok) {
    // A mosaic left from an earlier run must not pass for this run's result.
    for (const char* name : {"mosaic_raw.png", "mosaic_cropped.png", "mosaic_inpainted.png", "mosaic_coverage.png", "mosaic_seams.png"})
      fs::remove(out / name, ec);
    write_text_file(out / "summary.json", r.summary(input, o).dump(2) + "\n");
    throw Error(out.string(), "registration failed: " + r.failure + " (nothing but summary.json written)", 3);
  }
  const auto t_write = std::chrono::steady_clock::now();
  const nlohmann::json seams = write_mosaic_images(out, input, r);
  // The PNGs' encoding, without the seams picture (its own entry).
  r.times["write"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_write).count() - r.times["seams"].get<double>();
  r.times["total"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  nlohmann::json summary = r.summary(input, o);
  summary["seams"] = seams;
  write_text_file(out / "summary.json", summary.dump(2) + "\n");
  for (const auto& n : r.notes) std::cerr << "bake mosaic: note: " << n.get<std::string>() << "\n";
  std::cout << "bake mosaic: ok, " << (o.method == MosaicMethod::kSeed ? "seed" : "global") << " (" << r.model << "), "
            << r.used_count() << " of " << input.frames.size() << " frames, " << r.inpainted.cols << "x" << r.inpainted.rows
            << " px, residual " << r.residual_px << " px -> " << out.string() << "\n";
  return 0;
}

static CommandRegistration reg{{"mosaic", "frames -> mosaic (global = bundle-adjusted + local refinement, seed = the thesis's method)",
    "--out DIR [--camera camera.json] [--method global|seed] [options] INPUTS...\n"
    "INPUTS: image files, one video, or one `bake frames` folder (its masks are honoured; other\n"
    "inputs get rim/highlight masks computed here).\n"
    "  --camera FILE     camera.json (K, distortion). Without it the focal length is estimated, and\n"
    "                    summary.json says so.\n"
    "  --method M        global (default): homographies/rotations between overlapping frames,\n"
    "                    bundle-adjusted over all frames, then a smooth per-frame field for the\n"
    "                    parallax no global model fits (--local), gain-compensated, feathered seams.\n"
    "                    seed: the thesis's method: F by RANSAC, E = K^T F K, SVD, cheirality-chosen\n"
    "                    (R, t), frames placed by scaled translation, alpha-blended.\n"
    "  --track on|off    global: corners tracked by pyramidal Lucas-Kanade join each pair's\n"
    "                    feature matches (on): smooth, glossy tissue gives SIFT few matches\n"
    "  --local on|off    global: the per-frame local refinement (on). A frame is placed when its\n"
    "                    global fit is within --max-placement and, with its field, within\n"
    "                    --max-residual; a field that moves pixels by more than 5% of the width or\n"
    "                    would fold the frame is implausible and the frame is dropped, by name.\n"
    "  --depth on|off    global, with --camera and --local on: the scope's motion in 3D (on). Each\n"
    "                    frame's centre is the trocar plus its insertion along the shaft; rotations,\n"
    "                    insertions, the shaft and every match's depth are solved together, and the\n"
    "                    fields start from (and are held to) the parallax that depth gives, so that\n"
    "                    what the reference never saw lies where the reference camera would see it.\n"
    "                    On bake bench --cavity (8 / 25 frames) the direction error's median falls\n"
    "                    from 0.35 / 0.58 deg to 0.06 / 0.10 deg. Where it does not converge or fit\n"
    "                    the matches within the bounds, the fields alone are used, and summary.json\n"
    "                    says so (bake/README.md).\n"
    "  --max-placement PX  global fit bound with --local on, px at 640 px width (6)\n"
    "  --features F      sift (default) | akaze | orb. SURF is not available: Debian's OpenCV has no\n"
    "                    non-free module. On bake bench's 1280x720 pans (8 / 25 frames) the global\n"
    "                    method's mean corner error is 0.04 / 0.30 px with sift, 0.69 px (25) with\n"
    "                    akaze and 1.5 / 3.6 px with orb (its keypoints sit on whole pixels of its\n"
    "                    pyramid levels); orb detects 5-10x faster.\n"
    "  --refine R        global: none (default) | lk. Lucas-Kanade moves each inlier of a pair onto\n"
    "                    the other frame's patch, warped by the pair's homography, inside the masks; a\n"
    "                    point it cannot confirm both ways is dropped, and a pair left with fewer than\n"
    "                    --min-inliers points is not used. Where a homography fits exactly (the bench's\n"
    "                    pans) orb then reaches 0.03 / 0.26 px. Where it does not (parallax: bake\n"
    "                    study's cavity, endo.mp4), the exact points expose the misfit and frames are\n"
    "                    dropped: hence not the default.\n"
    "  --match R         band (default: distance <= max(3 x min, floor), as the thesis) | ratio (Lowe 0.75).\n"
    "                    The global method uses it for its coarse match of the 500 strongest features;\n"
    "                    its guided matching then takes Lowe's ratio among the candidates near the\n"
    "                    prediction, mutual, within the band's floor.\n"
    "  --model M         global: auto (default: with --camera a rotation per frame, then, where\n"
    "                    it misses --max-residual, rotation + zoom (the scope sliding along its axis;\n"
    "                    only with --local on)\n"
    "                    and a homography, each only for a clearly better fit; without --camera a\n"
    "                    homography) | rotation | rotation-zoom | homography | affine\n"
    "  --blend B         global: feather (default) | multiband\n"
    "  --fusion F        global, feather: robust (default: each frame's pixels re-weighted by their\n"
    "                    agreement with the fused colour, so a moving instrument or highlight that\n"
    "                    other frames see past fades out) | mean (plain feathered mean)\n"
    "  --instruments I   global, feather: remove (default: grey, unsaturated regions that other\n"
    "                    frames contradict with tissue colour at the same place, i.e. instruments\n"
    "                    moving against the camera's motion, are left out before the fusion; what\n"
    "                    no other frame sees is inpainted from the surrounding tissue) | keep\n"
    "  --min-inliers N   fewer inliers between two frames: no registration between them (20)\n"
    "  --max-residual PX residual bound, px at 640 px width (1): global with --local on, each frame's\n"
    "                    RMS with its field over its matches within 3x the bound (at most 30% beyond);\n"
    "                    with --local off, the RMS under the global maps; seed: 90th pct <= 2x\n"
    "  --work-mp MP      features are detected at this many megapixels at most (0.35)\n"
    "  --count N         frames sampled from a video (10)\n"
    "Writes DIR/mosaic_raw.png, mosaic_cropped.png, mosaic_inpainted.png, mosaic_coverage.png (255\n"
    "where the frames covered the inpainted mosaic), mosaic_seams.png (the raw mosaic at most 800 px,\n"
    "each kept frame's footprint outlined and labelled) and summary.json. An\n"
    "implausible registration exits with status 3, a named reason, and only summary.json.",
    {}, run_mosaic}};

}  // namespace envmap
