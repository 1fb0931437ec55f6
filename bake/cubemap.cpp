// `bake cubemap`: mosaic -> cube faces, equirect, cross preview (see cubemap_mapping.h).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "cli.h"
#include "complete.h"
#include "cubemap_mapping.h"
#include "error.h"
#include "intrinsics.h"
#include "json_reader.h"

namespace fs = std::filesystem;

namespace envmap {

int next_power_of_two(double y) {
  return 1 << int(std::ceil(std::log2(std::max(1.0, y)) - 1e-9));
}

SeedCropLayout seed_crop_layout(int w, int h, int face_override) {
  SeedCropLayout best;
  // The grid whose squares cover the mosaic with the least overlap; a square never exceeds the
  // mosaic's short side.
  double best_waste = 1e18;
  for (const auto& g : {std::pair<int, int>{3, 2}, {2, 3}, {6, 1}, {1, 6}}) {
    const double side = std::min<double>(std::max(double(w) / g.first, double(h) / g.second), std::min(w, h));
    const double covered = std::min(1.0, g.first * side / w) * std::min(1.0, g.second * side / h);
    const double waste = 6 * side * side / (double(w) * h) - covered + (1 - covered) * 10;  // gaps cost most
    if (waste < best_waste) {
      best_waste = waste;
      best.cols = g.first;
      best.rows = g.second;
      best.cut = std::min(int(std::ceil(side - 1e-9)), std::min(w, h));
    }
  }
  best.cut = std::max(1, best.cut);
  best.face = face_override > 0 ? face_override : next_power_of_two(best.cut);
  for (int k = 0; k < 6; ++k) {
    const int cx = k % best.cols, cy = k / best.cols;
    // Evenly spread: the first square at the left/top edge, the last at the right/bottom edge.
    const int x = best.cols == 1 ? (w - best.cut) / 2 : int(std::lround(double(w - best.cut) * cx / (best.cols - 1)));
    const int y = best.rows == 1 ? (h - best.cut) / 2 : int(std::lround(double(h - best.cut) * cy / (best.rows - 1)));
    best.squares[k] = cv::Rect(x, y, best.cut, best.cut);
  }
  return best;
}

static cv::Mat3f to_mat(const Image& img) {
  cv::Mat3f m(img.height, img.width);
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      const glm::vec3 c = img.rgb(x, y);
      m(y, x) = cv::Vec3f(c.r, c.g, c.b);
    }
  return m;
}

static Image to_image(const cv::Mat3f& m) {
  Image img(m.cols, m.rows, 3);
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x) img.set_rgb(x, y, {m(y, x)[0], m(y, x)[1], m(y, x)[2]});
  return img;
}

CubeMap seed_crop_cubemap(const Image& mosaic, const SeedCropLayout& layout) {
  const cv::Mat3f m = to_mat(mosaic);
  CubeMap cube;
  cube.size = layout.face;
  for (int f = 0; f < 6; ++f) {
    cv::Mat3f face;
    cv::resize(m(layout.squares[f]), face, cv::Size(layout.face, layout.face), 0, 0,
               layout.face < layout.cut ? cv::INTER_AREA : cv::INTER_LINEAR);
    cube.faces[f] = to_image(face);
  }
  return cube;
}

int sphere_face_size(const MosaicCamera& cam) {
  const int n = next_power_of_two(cam.K(0, 0) * CV_PI / 2);
  return std::clamp(n, 64, 512);
}

namespace {

// The mosaic and its blurred, halved levels down to 1 x 1, sampled with mirroring at the borders.
struct MirrorPyramid {
  std::vector<cv::Mat3f> levels;

  explicit MirrorPyramid(const cv::Mat3f& base) {
    levels.push_back(base);
    while (levels.back().cols > 1 || levels.back().rows > 1) {
      const cv::Mat3f& prev = levels.back();
      cv::Mat3f blurred, next;
      cv::GaussianBlur(prev, blurred, cv::Size(5, 5), 0, 0, cv::BORDER_REFLECT);
      cv::resize(blurred, next, cv::Size(std::max(1, prev.cols / 2), std::max(1, prev.rows / 2)), 0, 0, cv::INTER_AREA);
      levels.push_back(next);
    }
  }
  int top() const { return int(levels.size()) - 1; }

  // Mirror-periodic coordinate in [0, n): the mosaic reflected about each border, again and again.
  static double mirror(double x, int n) {
    const double p = 2.0 * n;
    double t = std::fmod(x, p);
    if (t < 0) t += p;
    return t < n ? t : p - t;
  }
  // (x, y) in base pixels (continuous, centres at +0.5).
  cv::Vec3f sample_level(int l, double x, double y) const {
    const cv::Mat3f& m = levels[l];
    const double sx = double(m.cols) / levels[0].cols, sy = double(m.rows) / levels[0].rows;
    const double u = mirror(x * sx, m.cols) - 0.5, v = mirror(y * sy, m.rows) - 0.5;
    const int x0 = int(std::floor(u)), y0 = int(std::floor(v));
    const double fx = u - x0, fy = v - y0;
    auto at = [&](int xx, int yy) { return m(std::clamp(yy, 0, m.rows - 1), std::clamp(xx, 0, m.cols - 1)); };
    const cv::Vec3f a = at(x0, y0) * float(1 - fx) + at(x0 + 1, y0) * float(fx);
    const cv::Vec3f b = at(x0, y0 + 1) * float(1 - fx) + at(x0 + 1, y0 + 1) * float(fx);
    return a * float(1 - fy) + b * float(fy);
  }
  cv::Vec3f sample(double x, double y, double level) const {
    level = std::clamp(level, 0.0, double(top()));
    const int l0 = int(std::floor(level)), l1 = std::min(l0 + 1, top());
    const float f = float(level - l0);
    return sample_level(l0, x, y) * (1 - f) + sample_level(l1, x, y) * f;
  }
};

}  // namespace

SphereFrame sphere_frame(const MosaicCamera& cam, int w, int h) {
  // Turn the mosaic's centre to the environment's -z (the equirect centre), keeping the camera's
  // "up" (-y) as close to world up as it goes.
  SphereFrame s;
  s.c = cv::normalize(cam.K.inv() * (cam.mosaic_to_ref * cv::Vec3d(w / 2.0, h / 2.0, 1)));
  s.right = cv::normalize(cv::Vec3d(0, 1, 0).cross(s.c));  // camera y is down
  if (!std::isfinite(s.right[0])) s.right = {1, 0, 0};
  s.down = s.c.cross(s.right);
  return s;
}

cv::Matx33d sphere_camera_from_cube(const MosaicCamera& cam, int w, int h) {
  const auto [right, down, c] = sphere_frame(cam, w, h);
  // Cube (x right, y up, -z forward) -> camera: x_cam = right * x - down * y - c * z.
  return cv::Matx33d(right[0], -down[0], -c[0], right[1], -down[1], -c[1], right[2], -down[2], -c[2]);
}

CubeMap sphere_cubemap(const Image& mosaic, const MosaicCamera& cam, int n) {
  const MirrorPyramid pyr(to_mat(mosaic));
  const int w = mosaic.width, h = mosaic.height;
  const cv::Matx33d ref_to_mosaic = cam.mosaic_to_ref.inv();
  const auto [right, down, c] = sphere_frame(cam, w, h);
  // World (x right, y up, -z forward) -> camera: x_cam = right * x - down * y - c * z.
  const double shallow = 8.0;  // mosaic pixels of distance per blur doubling
  const double back_offset = 4.0 * std::max(w, h);
  CubeMap cube;
  cube.size = n;
  for (int f = 0; f < 6; ++f) {
    cube.faces[f] = Image(n, n, 3);
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        const glm::vec3 d = cube_texel_direction(f, x, y, n);
        cv::Vec3d cd = right * d.x - down * d.y - c * d.z;
        // Camera-frame z along the mosaic's centre direction: the back hemisphere is mirrored
        // onto the front one and blurred further.
        const cv::Vec3d cc(cd.dot(right), cd.dot(down), cd.dot(c));
        const bool back = cc[2] <= 0;
        const cv::Vec3d front = right * cc[0] + down * cc[1] + c * std::abs(cc[2]);
        cv::Vec3f value;
        if (std::abs(cc[2]) < 1e-6) {
          value = pyr.levels.back()(0, 0);
        } else {
          const cv::Vec3d q = ref_to_mosaic * (cam.K * front);
          if (q[2] <= 0) {
            value = pyr.levels.back()(0, 0);
          } else {
            const double mx = q[0] / q[2], my = q[1] / q[2];
            const double dx = std::max({0.0, -mx, mx - w}), dy = std::max({0.0, -my, my - h});
            double dist = std::hypot(dx, dy) + (back ? back_offset : 0.0);
            if (!std::isfinite(dist)) dist = 1e30;
            value = pyr.sample(mx, my, std::log2(1 + dist / shallow));
          }
        }
        cube.faces[f].set_rgb(x, y, {value[0], value[1], value[2]});
      }
  }
  return cube;
}

CubeMask sphere_seen(const cv::Mat1b& valid, const MosaicCamera& cam, int n) {
  const int w = valid.cols, h = valid.rows;
  const cv::Matx33d ref_to_mosaic = cam.mosaic_to_ref.inv();
  const auto [right, down, c] = sphere_frame(cam, w, h);
  CubeMask seen;
  for (int f = 0; f < 6; ++f) {
    seen[f] = cv::Mat1b(n, n, uchar(0));
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        const glm::vec3 d = cube_texel_direction(f, x, y, n);
        const cv::Vec3d cd = right * d.x - down * d.y - c * d.z;
        if (cd.dot(c) <= 1e-6) continue;  // behind the reference camera: never seen
        const cv::Vec3d q = ref_to_mosaic * (cam.K * cd);
        if (!(q[2] > 0)) continue;
        const double mx = q[0] / q[2], my = q[1] / q[2];
        if (!(mx >= 0 && my >= 0 && mx < w && my < h)) continue;
        seen[f](y, x) = valid(int(my), int(mx)) ? 255 : 0;
      }
  }
  return seen;
}

// ---- the subcommand ----

static MosaicCamera mosaic_camera(const fs::path& mosaic_file, const Image& mosaic, const fs::path* camera_file) {
  MosaicCamera cam;
  const fs::path summary = mosaic_file.parent_path() / "summary.json";
  bool have_summary = fs::exists(summary);
  Intrinsics k;
  if (camera_file) k = read_intrinsics(*camera_file);
  if (have_summary) {
    const nlohmann::json j = read_json_file(summary);
    if (!j.is_object() || !j.contains("reference")) throw Error(summary.string(), "no \"reference\" (not a successful `bake mosaic` summary)");
    JsonObject ref(j["reference"], summary.string(), "reference");
    const auto& m = ref.array("mosaic_to_reference");
    if (m.size() != 9) ref.fail("mosaic_to_reference", "expected 9 numbers");
    for (int i = 0; i < 9; ++i) {
      if (!m[i].is_number() || !std::isfinite(m[i].get<double>())) ref.fail("mosaic_to_reference", "expected 9 finite numbers");
      cam.mosaic_to_ref.val[i] = m[i].get<double>();
    }
    if (std::abs(cv::determinant(cam.mosaic_to_ref)) < 1e-12) ref.fail("mosaic_to_reference", "singular");
    const double fx = ref.number("fx", 0, 1e7, true), fy = ref.number("fy", 0, 1e7, true);
    const double cx = ref.number("cx", -1e7, 1e7), cy = ref.number("cy", -1e7, 1e7);
    cam.K = cv::Matx33d(fx, 0, cx, 0, fy, cy, 0, 0, 1);
    if (ref.has("frame")) cam.frame = ref.string("frame");
    const auto& size = ref.raw("image_size");
    if (camera_file) {
      if (!size.is_array() || size.size() != 2 || size[0] != k.width || size[1] != k.height)
        throw Error(camera_file->string(), "image_size does not match the mosaic's frames (" + summary.string() + ")");
      cam.K = cv::Matx33d(k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1);
    }
    const auto& ms = j.contains("mosaic_size") ? j["mosaic_size"] : nlohmann::json();
    if (ms.is_array() && ms.size() == 2 && (ms[0] != mosaic.width || ms[1] != mosaic.height))
      throw Error(mosaic_file.string(), "is " + std::to_string(mosaic.width) + "x" + std::to_string(mosaic.height) +
                                            " but " + summary.string() + " describes a " + ms[0].dump() + "x" + ms[1].dump() + " mosaic");
    return cam;
  }
  if (!camera_file)
    throw Error(mosaic_file.string(), "sphere mapping needs the mosaic's summary.json beside it or --camera");
  // No summary: the mosaic is taken as centred on the camera's principal point.
  std::cerr << "bake cubemap: note: no " << summary.string() << "; the mosaic is taken as centred on the camera axis\n";
  cam.K = cv::Matx33d(k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1);
  cam.mosaic_to_ref = cv::Matx33d(1, 0, k.cx - mosaic.width / 2.0, 0, 1, k.cy - mosaic.height / 2.0, 0, 0, 1);
  return cam;
}

// What the frames covered of MOSAIC: `bake mosaic`'s mosaic_coverage.png beside it; for a mosaic
// made before that file existed, the non-black pixels of mosaic_cropped.png (black is where no frame
// landed); else every pixel, with a note.
static cv::Mat1b mosaic_validity(const fs::path& mosaic_file, const Image& mosaic) {
  const fs::path dir = mosaic_file.parent_path();
  ReadOptions ro;
  ro.decode_srgb = false;
  for (const char* name : {"mosaic_coverage.png", "mosaic_cropped.png"}) {
    const fs::path p = dir / name;
    if (!fs::exists(p)) continue;
    const Image m = read_image(p, ro);
    if (m.width != mosaic.width || m.height != mosaic.height)
      throw Error(p.string(), "is " + std::to_string(m.width) + "x" + std::to_string(m.height) + ", not the mosaic's " +
                                  std::to_string(mosaic.width) + "x" + std::to_string(mosaic.height));
    cv::Mat1b valid(m.height, m.width, uchar(0));
    for (int y = 0; y < m.height; ++y)
      for (int x = 0; x < m.width; ++x)
        for (int c = 0; c < m.channels; ++c)
          if (m.at(x, y, c) > 0) valid(y, x) = 255;
    return valid;
  }
  std::cerr << "bake cubemap: note: no mosaic_coverage.png or mosaic_cropped.png beside " << mosaic_file.string()
            << "; every mosaic pixel counts as seen\n";
  return cv::Mat1b(mosaic.height, mosaic.width, uchar(255));
}

// --fill complete: the unseen sphere synthesized from the seen texels (complete.h), with the
// measures of the fill it replaces and of its own.
static std::string complete_sphere(CubeMap& cube, const fs::path& mosaic_file, const Image& mosaic, const MosaicCamera& cam) {
  const CubeMask seen = sphere_seen(mosaic_validity(mosaic_file, mosaic), cam, cube.size);
  const auto t0 = std::chrono::steady_clock::now();
  CubeMap done;
  try {
    done = complete_cubemap(cube, seen);
  } catch (const Error& e) {
    throw Error(mosaic_file.string(), e.problem());  // e.g. nothing seen: name the mosaic
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const FlatReport flat_before = flat_report(cube, seen), flat_after = flat_report(done, seen);
  const double seam_before = seam_report(cube).worst, seam_after = seam_report(done).worst;
  char line[320];
  std::snprintf(line, sizeof line,
                "; %.1f %% of the sphere seen, completed in %.1f s: flat %.3f -> %.3f of the sphere (largest flat region "
                "%.3f -> %.3f), worst seam ratio %.2f -> %.2f",
                100 * seen_fraction(seen), seconds, flat_before.fraction, flat_after.fraction, flat_before.largest,
                flat_after.largest, seam_before, seam_after);
  cube = done;
  return line;
}

static int run_cubemap(Args& args) {
  if (args.positional().size() != 1) throw Error("MOSAIC", "expected exactly one mosaic image");
  const fs::path mosaic_file = args.positional()[0];
  const fs::path out = args.require("--out");
  const std::string mapping = args.get("--mapping", "sphere");
  if (mapping != "sphere" && mapping != "seed-crop") throw Error("--mapping", "expected seed-crop or sphere, got '" + mapping + "'");
  const int face = int(args.get_int("--face", 0, 0, 4096));
  if (face != 0 && face < 8) throw Error("--face", "face size must be at least 8");
  const bool has_camera = args.has("--camera");
  const fs::path camera = args.get("--camera", "");
  // complete is the default: on the synthetic cavity it brings the liver closer to the in-cavity
  // truth than mirror does (rt-reference/fidelity.sh, 256 px: FLIP 0.309 -> 0.281 in the ibl mode).
  const bool fill_given = args.has("--fill");
  const std::string fill = args.get("--fill", "complete");
  if (fill != "mirror" && fill != "complete") throw Error("--fill", "expected mirror or complete, got '" + fill + "'");
  if (fill_given && mapping != "sphere") throw Error("--fill", "only the sphere mapping has an unseen part to fill");
  args.finish();

  ReadOptions ro;
  ro.channels = 3;
  const Image mosaic = read_image(mosaic_file, ro);
  if (mosaic.width < 8 || mosaic.height < 8) throw Error(mosaic_file.string(), "mosaic too small (at least 8x8)");
  CubeMap cube;
  std::string how;
  nlohmann::json orientation;  // the sphere mapping's only: seed-crop has no geometry
  if (mapping == "seed-crop") {
    if (has_camera) read_intrinsics(camera);  // validated, not needed: the crop has no geometry
    const SeedCropLayout layout = seed_crop_layout(mosaic.width, mosaic.height, face);
    cube = seed_crop_cubemap(mosaic, layout);
    how = "seed-crop: " + std::to_string(layout.cols) + "x" + std::to_string(layout.rows) + " squares of " +
          std::to_string(layout.cut) + " px -> faces of " + std::to_string(layout.face);
  } else {
    const MosaicCamera cam = mosaic_camera(mosaic_file, mosaic, has_camera ? &camera : nullptr);
    const int n = face ? face : sphere_face_size(cam);
    cube = sphere_cubemap(mosaic, cam, n);
    const cv::Matx33d axes = sphere_camera_from_cube(cam, mosaic.width, mosaic.height);
    orientation = {{"camera_from_cube", std::vector<double>(axes.val, axes.val + 9)}, {"reference_frame", cam.frame},
                   {"what", "the cube's axes (columns) in the reference frame's camera (OpenCV axes), row-major"}};
    how = "sphere: faces of " + std::to_string(n) + " (f = " + std::to_string(int(std::lround(cam.K(0, 0)))) + " px)";
    if (fill == "complete") how += complete_sphere(cube, mosaic_file, mosaic, cam);
  }
  std::error_code ec;
  fs::create_directories(out, ec);
  if (!fs::is_directory(out)) throw Error(out.string(), "cannot create the output folder");
  const Image equirect = equirect_from_cubemap(cube, std::min(4 * cube.size, 4096));
  const Image cross = cube_cross(cube);
  save_cubemap(out, cube, true);
  write_image(out / "equirect.exr", equirect);
  write_image(out / "cross.png", cross);
  if (orientation.is_null()) fs::remove(out / "orientation.json", ec);  // a stale one would mislead
  else write_json_file(out / "orientation.json", orientation);
  std::cout << "bake cubemap: " << how << " -> " << out.string() << "\n";
  return 0;
}

static CommandRegistration reg{{"cubemap", "mosaic -> cube faces, equirect and cross preview",
    "MOSAIC --out DIR [--mapping seed-crop|sphere] [--fill mirror|complete] [--camera camera.json] [--face N]\n"
    "  --mapping sphere     (default) each mosaic pixel at its true direction through the reference\n"
    "                       camera (K and the mosaic->reference map from the summary.json beside MOSAIC,\n"
    "                       K from --camera if given).\n"
    "  --fill complete      (sphere, the default) the unseen sphere synthesized from the texels the frames\n"
    "                       saw (mosaic_coverage.png beside MOSAIC): patch-based texture across face edges,\n"
    "                       the mirror fill only as its coarsest start; the seen texels unchanged.\n"
    "  --fill mirror        (sphere) the unseen sphere mirrored and blurred from the mosaic, continuous\n"
    "                       across face edges (the earlier default; faster).\n"
    "  --mapping seed-crop  the thesis's: six squares of one size cut from the mosaic (overlapping\n"
    "                       where it does not divide evenly), faces of 2^ceil(log2 side).\n"
    "  --face N             face size (default: sphere: about the mosaic's resolution, 64..512;\n"
    "                       seed-crop: the power of two above the square's side)\n"
    "Writes DIR/px.exr nx py ny pz nz (linear, half float), DIR/equirect.exr, DIR/cross.png, and for\n"
    "the sphere mapping DIR/orientation.json (the cube's axes in the reference camera).",
    {}, run_cubemap}};

}  // namespace envmap
