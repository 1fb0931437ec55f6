// `bake synth --cavity`: the scope's path about the trocar, the frames with their depth,
// direction and masks, the truth environment and the parallax statistics (see synth_cavity.h).
#include "synth_cavity.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <glm/geometric.hpp>
#include <opencv2/calib3d.hpp>

#include "error.h"
#include "json_reader.h"
#include "scene.h"
#include "synth.h"
#include "synth_cavity_scene.h"
#include "synth_mesh.h"
#include "synth_noise.h"
#include "synth_tissue.h"

namespace fs = std::filesystem;

namespace envmap {
namespace {

using cv::Matx33d;
using cv::Vec3d;
using glm::vec3;

constexpr double kPiD = 3.14159265358979323846;
constexpr double kRimFraction = 0.46;  // field-stop radius as a fraction of the width, as the other sequences
constexpr double kHazeStart = 0.01;    // m: the haze lit by the scope starts past its light exit

double deg(double d) { return d * kPiD / 180.0; }
vec3 to_f(const Vec3d& v) { return {float(v[0]), float(v[1]), float(v[2])}; }
Vec3d to_d(const vec3& v) { return {v.x, v.y, v.z}; }

// Rotation of v about unit axis a by angle t (Rodrigues).
Vec3d rotate(const Vec3d& v, const Vec3d& a, double t) {
  return v * std::cos(t) + a.cross(v) * std::sin(t) + a * a.dot(v) * (1.0 - std::cos(t));
}

struct ScopePose {
  double yaw = 0, pitch = 0, roll = 0, insertion = 0;
  Matx33d M;  // camera -> world (columns: x right, y down, z forward)
  Vec3d C;    // the tip (camera centre)
};

// Rows of a yaw sweep about the trocar (serpentine, at most 9 frames a row, rows a pitch step
// apart), insertion and roll varying every frame. The steps give consecutive frames about 70 %
// overlap: the view turns about twice the scope's yaw, since the tissue is about as far in front
// of the tip as the trocar is behind it.
std::vector<ScopePose> scope_path(const cavity::Scene& sc, int n) {
  const int rows = (n + 8) / 9, per_row = (n + rows - 1) / rows;
  const double yaw_step = deg(7.0), pitch_step = deg(8.0);
  const Vec3d up(0, 1, 0), aim = to_d(sc.aim), T = to_d(sc.trocar);
  const Vec3d side = cv::normalize(aim.cross(up));
  std::vector<ScopePose> path;
  for (int i = 0; i < n; ++i) {
    ScopePose p;
    int r = i / per_row, q = i % per_row;
    double c = q - 0.5 * (per_row - 1);
    if (r % 2 == 1) c = -c;
    p.yaw = c * yaw_step;
    p.pitch = (r - 0.5 * (rows - 1)) * pitch_step + deg(1.5) * std::sin(0.8 * i);
    p.roll = deg(3.0) * std::sin(0.6 * i + 0.4);
    p.insertion = 0.06 + 0.012 * std::sin(1.3 * i + 0.5);
    Vec3d z = rotate(rotate(aim, side, p.pitch), up, p.yaw);
    Vec3d x = cv::normalize(z.cross(up)), y = z.cross(x);
    Vec3d xr = std::cos(p.roll) * x + std::sin(p.roll) * y, yr = -std::sin(p.roll) * x + std::cos(p.roll) * y;
    p.M = Matx33d(xr[0], yr[0], z[0], xr[1], yr[1], z[1], xr[2], yr[2], z[2]);
    p.C = T + p.insertion * z;
    path.push_back(p);
  }
  return path;
}

// The scope tip must stay in free space: at least 1 cm from every surface.
void check_clearance(const cavity::Scene& sc, const std::vector<ScopePose>& path) {
  for (size_t i = 0; i < path.size(); ++i) {
    vec3 c = to_f(path[i].C);
    bool clear = true;
    for (int k = 0; k < cavity::kOrgans; ++k) clear = clear && !cavity::inside_organ(sc, k, c);
    for (int dx = -1; dx <= 1 && clear; ++dx)
      for (int dy = -1; dy <= 1 && clear; ++dy)
        for (int dz = -1; dz <= 1 && clear; ++dz) {
          if (!dx && !dy && !dz) continue;
          cavity::SurfacePoint h;
          clear = cavity::trace(sc, nullptr, c, glm::normalize(vec3(dx, dy, dz)), h) && h.t > 0.01f;
        }
    if (!clear) throw Error("--frames", "frame " + std::to_string(i) + ": the scope tip would come within 1 cm of tissue; use fewer frames");
  }
}

// Instrument tips: each enters the view from its side (k even from the right, odd from the left;
// k >= 2 from above) and crosses it over the sequence, held at 60 % of the tissue's distance.
std::vector<vec3> tool_tips(const cavity::Scene& sc, const CavityOptions& o, const ScopePose& p, int frame) {
  std::vector<vec3> tips;
  for (int k = 0; k < o.instruments; ++k) {
    auto u = [&](int c) { return double(synth::to_unit(synth::hash4(k, c, 313, o.seed))); };
    double side = k % 2 == 0 ? 1.0 : -1.0, s = o.frames > 1 ? double(frame) / (o.frames - 1) : 0.5;
    double xn = side * (0.75 - 0.85 * s) + 0.05 * (u(0) - 0.5);
    double yn = (k < 2 ? 1.0 : -1.0) * (0.15 + 0.1 * u(1)) + 0.05 * std::sin(3.0 * s + k);
    vec3 d = to_f(cv::normalize(p.M * Vec3d(xn, yn, 1.0)));
    cavity::SurfacePoint h;
    float t = cavity::trace(sc, nullptr, to_f(p.C), d, h) ? std::min(0.6f * h.t, 0.05f) : 0.05f;
    tips.push_back(to_f(p.C) + t * d);
  }
  return tips;
}

// Single scattering of the scope light by haze of extinction sigma (1/m) along a ray of length t
// from the light: sigma albedo / (4 pi) I int_{s0}^{t} exp(-2 sigma s) / s^2 ds, by the midpoint
// rule in u = 1 / s (where the integrand is smooth).
float haze_inscatter(double sigma, double t) {
  if (sigma <= 0 || t <= kHazeStart) return 0.0f;
  const int steps = 24;
  double u0 = 1.0 / t, u1 = 1.0 / kHazeStart, du = (u1 - u0) / steps, sum = 0;
  for (int i = 0; i < steps; ++i) sum += std::exp(-2.0 * sigma / (u0 + (i + 0.5) * du));
  return float(sigma * 0.9 / (4.0 * kPiD) * cavity::kLightIntensity * sum * du);
}

LightDesc scope_light() {
  LightDesc l;
  l.type = LightType::kScope;
  l.inner_deg = cavity::kConeInnerDeg;
  l.outer_deg = cavity::kConeOuterDeg;
  return l;
}

CavityFrame render_frame(const cavity::Scene& sc, const cavity::Tools& tools, const CavityOptions& o, const Intrinsics& k,
                         const ScopePose& p) {
  const int w = o.width, h = o.height;
  CavityFrame f{Image(w, h, 3), Image(w, h, 1), Image(w, h, 3), Image(w, h, 1), Image(w, h, 1)};
  f.depth.channel_names = {"Z"};
  const double rim = kRimFraction * w, sigma = 100.0 * o.smoke;
  const LightDesc light = scope_light();
  const vec3 eye = to_f(p.C), haze_colour(0.9f, 0.88f, 0.85f);
  parallel_rows(h, o.threads, [&](int y) {
    for (int x = 0; x < w; ++x) {
      double cover = std::clamp(rim - std::hypot(x - k.cx, y - k.cy) + 0.5, 0.0, 1.0);  // anti-aliased field stop
      if (cover <= 0) continue;
      Vec3d rc = pixel_to_ray(k, x, y);
      cavity::SurfacePoint hit;
      if (!cavity::trace(sc, &tools, eye, to_f(p.M * rc), hit)) continue;
      cavity::Shading s = cavity::shade(sc, hit, eye);
      float beam = cone_falloff(light, float(rc[2])) * float(rc[2] * rc[2]);  // the cone, then cos^2 vignetting
      float transmit = float(std::exp(-2.0 * sigma * hit.t));
      vec3 L = ((s.diffuse + s.specular) * transmit + haze_colour * haze_inscatter(sigma, hit.t)) * beam;
      f.rgb.set_rgb(x, y, L * float(cover));
      f.depth.at(x, y) = float(hit.t * rc[2]);
      f.direction.set_rgb(x, y, glm::normalize(hit.p - sc.trocar));
      const bool tool = hit.object >= cavity::kFirstInstrument;
      f.instruments.at(x, y) = tool ? 1.0f : 0.0f;
      auto sum = [](const vec3& v) { return v.x + v.y + v.z; };
      f.highlights.at(x, y) = !tool && sum(s.specular) > sum(s.diffuse) ? 1.0f : 0.0f;
    }
  });
  return f;
}

// Back-projects pixel (x, y) of a frame with its depth: the world point.
Vec3d back_project(const Intrinsics& k, const ScopePose& p, double x, double y, double depth) {
  Vec3d rc = pixel_to_ray(k, x, y);
  return p.C + p.M * (rc * (depth / rc[2]));
}

// The direction of the image motion at the principal point towards frame j (unit, px).
cv::Vec2d image_motion(const Intrinsics& k, const ScopePose& a, const ScopePose& b, const Image& depth) {
  int x = int(std::lround(k.cx)), y = int(std::lround(k.cy));
  Vec3d X = back_project(k, a, x, y, depth.at(x, y)), pc = b.M.t() * (X - b.C);
  if (pc[2] <= 0) return {1, 0};
  cv::Vec2d m = project_point(k, pc) - cv::Vec2d(x, y);
  return cv::norm(m) > 0.5 ? m / cv::norm(m) : cv::Vec2d(1, 0);
}

// The environment from the environment point: lit by an isotropic light there, and unlit
// (the albedo as radiance). 2 x 2 samples per texel.
void render_environment(const cavity::Scene& sc, const CavityOptions& o, CubeMap& lit, CubeMap& unlit) {
  const int n = o.cube_size;
  lit.size = unlit.size = n;
  for (int face = 0; face < 6; ++face) {
    lit.faces[face] = Image(n, n, 3);
    unlit.faces[face] = Image(n, n, 3);
    parallel_rows(n, o.threads, [&](int y) {
      for (int x = 0; x < n; ++x) {
        vec3 a(0.0f), b(0.0f);
        for (int s = 0; s < 4; ++s) {
          float u = 2.0f * (x + 0.25f + 0.5f * (s & 1)) / n - 1.0f, v = 2.0f * (y + 0.25f + 0.5f * (s >> 1)) / n - 1.0f;
          cavity::SurfacePoint hit;
          if (!cavity::trace(sc, nullptr, sc.env_point, glm::normalize(cube_direction(face, u, v)), hit)) continue;
          cavity::Shading sh = cavity::shade(sc, hit, sc.env_point);
          a += sh.diffuse + sh.specular;
          b += cavity::albedo(sc, hit);
        }
        lit.faces[face].set_rgb(x, y, 0.25f * a);
        unlit.faces[face].set_rgb(x, y, 0.25f * b);
      }
    });
  }
}

// The albedo atlas of cavity.obj: each tile painted from the solid texture on its own surface.
Image paint_atlas(const cavity::Scene& sc, int tile, int threads) {
  Image img(6 * tile, 4 * tile, 3);
  parallel_rows(img.height, threads, [&](int y) {
    const int object = y / tile;  // one row of six tiles per object: the wall, then the organs
    const synth::AtlasLayout layout{6, 4, 6 * object, 4.0f / 320.0f};
    for (int x = 0; x < img.width; ++x) {
      vec3 d;
      if (!synth::atlas_texel_direction(layout, tile, x, y, d)) continue;
      cavity::SurfacePoint at;
      at.object = object;
      at.p = object == cavity::kWall ? cavity::wall_surface(sc.seed, d)
                                     : cavity::organ_surface(sc.seed, sc.organs[size_t(object - 1)], object - 1, d);
      img.set_rgb(x, y, cavity::albedo(sc, at));
    }
  });
  return img;
}

void check_options(const CavityOptions& o) {
  if (o.frames < 1 || o.frames > 40) throw Error("--frames", "expected 1 to 40 for --cavity (the scope's reach)");
  if (o.instruments < 0 || o.instruments > cavity::kMaxInstruments) throw Error("--instruments", "expected 0 to 4");
  if (!(o.noise >= 0 && o.noise <= 0.5)) throw Error("--noise", "expected 0 to 0.5");
  if (!(o.blur >= 0 && o.blur <= 200)) throw Error("--blur", "expected 0 to 200 px");
  if (!(o.smoke >= 0 && o.smoke <= 1)) throw Error("--smoke", "expected 0 to 1 (extinction per cm)");
  if (o.width < 64 || o.height < 48 || o.width > 4096 || o.height > 4096) throw Error("--width", "expected a size from 64x48 to 4096x4096");
  if (o.cube_size < 8 || o.cube_size > 4096) throw Error("--cube-size", "expected 8 to 4096");
  if (o.grid < 8 || o.grid > 512) throw Error("--grid", "expected 8 to 512");
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  size_t i = std::min(v.size() - 1, size_t(q * double(v.size())));
  std::nth_element(v.begin(), v.begin() + long(i), v.end());
  return v[i];
}

nlohmann::json vec_json(const vec3& v) { return {v.x, v.y, v.z}; }

}  // namespace

Correspondences cavity_correspondences(const CavitySequence& s, int i, int j, int step) {
  const Intrinsics& k = s.truth.camera;
  const CavityFrame &a = s.frames[size_t(i)], &b = s.frames[size_t(j)];
  const double rim = kRimFraction * k.width;
  auto pose = [&](int f) {
    const FramePose& fp = s.truth.frames[size_t(f)];
    ScopePose p;
    p.M = Matx33d(fp.R.data()).t();
    p.C = -(p.M * Vec3d(fp.t.data()));
    return p;
  };
  const ScopePose pa = pose(i), pb = pose(j);
  Correspondences c;
  for (int y = step / 2; y < k.height; y += step)
    for (int x = step / 2; x < k.width; x += step) {
      if (std::hypot(x - k.cx, y - k.cy) > rim - 1.0) continue;
      ++c.field;
      if (a.instruments.at(x, y) > 0) continue;  // the instruments move: no static correspondence
      Vec3d X = back_project(k, pa, x, y, a.depth.at(x, y)), pc = pb.M.t() * (X - pb.C);
      if (pc[2] <= 0) continue;
      cv::Vec2d q = project_point(k, pc);
      if (std::hypot(q[0] - k.cx, q[1] - k.cy) > rim - 1.0) continue;
      // Unoccluded in j: one of the four pixels around q sees the point's depth within 1 %.
      int x0 = int(std::floor(q[0])), y0 = int(std::floor(q[1]));
      bool seen = false;
      for (int dy = 0; dy <= 1; ++dy)
        for (int dx = 0; dx <= 1; ++dx) {
          int xx = std::clamp(x0 + dx, 0, k.width - 1), yy = std::clamp(y0 + dy, 0, k.height - 1);
          seen = seen || (b.instruments.at(xx, yy) == 0 && std::abs(b.depth.at(xx, yy) - pc[2]) < 0.01 * pc[2]);
        }
      if (!seen) continue;
      Vec3d ra = pixel_to_ray(k, x, y);
      c.from.emplace_back(k.fx * ra[0] / ra[2] + k.cx, k.fy * ra[1] / ra[2] + k.cy);
      c.to.emplace_back(k.fx * pc[0] / pc[2] + k.cx, k.fy * pc[1] / pc[2] + k.cy);
    }
  return c;
}

PairStats cavity_parallax(const Correspondences& c, const Intrinsics& k) {
  PairStats st;
  st.points = int(c.from.size());
  st.overlap = c.field > 0 ? double(c.from.size()) / c.field : 0.0;
  if (c.from.size() < 8) return st;
  const Matx33d K(k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1), Ki = K.inv();
  std::vector<Vec3d> ba, bb;
  for (size_t n = 0; n < c.from.size(); ++n) {
    ba.push_back(cv::normalize(Ki * Vec3d(c.from[n].x, c.from[n].y, 1)));
    bb.push_back(cv::normalize(Ki * Vec3d(c.to[n].x, c.to[n].y, 1)));
  }
  // Wahba: the rotation taking frame i's bearings onto frame j's, then Gauss-Newton on the px error.
  Matx33d B = Matx33d::zeros();
  for (size_t n = 0; n < ba.size(); ++n) B += Matx33d(bb[n] * ba[n].t());
  cv::Mat U, S, Vt;
  cv::SVD::compute(cv::Mat(B), S, U, Vt);
  Matx33d Um(U), Vm(Vt);
  double det = cv::determinant(Um * Vm);
  Matx33d R = Um * Matx33d(1, 0, 0, 0, 1, 0, 0, 0, det) * Vm;
  auto residuals = [&](const Matx33d& Rm, std::vector<double>& r) {
    r.resize(2 * ba.size());
    for (size_t n = 0; n < ba.size(); ++n) {
      Vec3d m = K * (Rm * ba[n]);
      r[2 * n] = m[0] / m[2] - c.to[n].x;
      r[2 * n + 1] = m[1] / m[2] - c.to[n].y;
    }
  };
  auto perturbed = [&](const Matx33d& Rm, int axis, double e) {
    Vec3d w(0, 0, 0);
    w[axis] = e;
    Matx33d dR;
    cv::Rodrigues(w, dR);
    return dR * Rm;
  };
  std::vector<double> r0, rp, rm;
  for (int it = 0; it < 10; ++it) {
    residuals(R, r0);
    std::vector<std::vector<double>> J(3);
    for (int a = 0; a < 3; ++a) {
      residuals(perturbed(R, a, 1e-6), rp);
      residuals(perturbed(R, a, -1e-6), rm);
      J[a].resize(r0.size());
      for (size_t q = 0; q < r0.size(); ++q) J[a][q] = (rp[q] - rm[q]) / 2e-6;
    }
    cv::Matx33d JtJ = cv::Matx33d::zeros();
    cv::Vec3d Jtr(0, 0, 0);
    for (int a = 0; a < 3; ++a) {
      for (int b = 0; b < 3; ++b)
        for (size_t q = 0; q < r0.size(); ++q) JtJ(a, b) += J[a][q] * J[b][q];
      for (size_t q = 0; q < r0.size(); ++q) Jtr[a] += J[a][q] * r0[q];
    }
    Vec3d step = -(JtJ.inv(cv::DECOMP_SVD) * Jtr);
    Matx33d dR;
    cv::Rodrigues(step, dR);
    R = dR * R;
    if (cv::norm(step) < 1e-12) break;
  }
  residuals(R, r0);
  std::vector<double> err;
  for (size_t n = 0; n < ba.size(); ++n) err.push_back(std::hypot(r0[2 * n], r0[2 * n + 1]));
  st.rotation_median = percentile(err, 0.5);
  st.rotation_p95 = percentile(err, 0.95);
  cv::Mat H = cv::findHomography(c.from, c.to, 0);
  err.clear();
  if (!H.empty()) {
    Matx33d Hm(H);
    for (size_t n = 0; n < c.from.size(); ++n) {
      Vec3d m = Hm * Vec3d(c.from[n].x, c.from[n].y, 1);
      err.push_back(std::hypot(m[0] / m[2] - c.to[n].x, m[1] / m[2] - c.to[n].y));
    }
  }
  st.homography_median = percentile(err, 0.5);
  st.homography_p95 = percentile(err, 0.95);
  return st;
}

CavitySequence make_cavity_sequence(const CavityOptions& o) {
  check_options(o);
  CavitySequence s;
  const Intrinsics k = default_laparoscope(o.width, o.height);
  s.truth.camera = k;
  cavity::Scene sc = cavity::make_scene(o.seed, o.grid);
  for (int q = 0; q < cavity::kOrgans; ++q)
    if (cavity::inside_organ(sc, q, sc.env_point)) throw Error("--seed", "the environment point falls inside an organ");
  const std::vector<ScopePose> path = scope_path(sc, o.frames);
  check_clearance(sc, path);
  const Matx33d K(k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1);
  const double rim = kRimFraction * o.width;
  nlohmann::json scope = nlohmann::json::array();
  for (int i = 0; i < o.frames; ++i) {
    const ScopePose& p = path[size_t(i)];
    cavity::Tools tools = cavity::make_tools(sc.ports, tool_tips(sc, o, p, i));
    s.frames.push_back(render_frame(sc, tools, o, k, p));
    FramePose fp;
    char name[32];
    std::snprintf(name, sizeof name, "frame_%03d.png", i);
    fp.file = name;
    Matx33d R = p.M.t(), R0 = path[0].M.t();
    Vec3d t = -(R * p.C);
    for (int q = 0; q < 9; ++q) fp.R[size_t(q)] = R.val[q];
    for (int q = 0; q < 3; ++q) fp.t[size_t(q)] = t[q];
    Matx33d H = K * R0 * R.t() * K.inv();
    for (int q = 0; q < 9; ++q) fp.homography_to_ref[size_t(q)] = H.val[q] / H.val[8];
    s.truth.frames.push_back(fp);
    scope.push_back({{"yaw_deg", p.yaw * 180 / kPiD}, {"pitch_deg", p.pitch * 180 / kPiD}, {"roll_deg", p.roll * 180 / kPiD},
                     {"insertion_m", p.insertion}, {"centre", {p.C[0], p.C[1], p.C[2]}}});
  }
  // Blur along each frame's image motion, then the sensor (after the depth-derived blur direction).
  for (int i = 0; i < o.frames; ++i) {
    Image& img = s.frames[size_t(i)].rgb;
    if (o.blur > 0 && o.frames > 1) {
      int j = i + 1 < o.frames ? i + 1 : i - 1;
      cv::Vec2d m = image_motion(k, path[size_t(i)], path[size_t(j)], s.frames[size_t(i)].depth);
      img = synth::blur_along(img, o.blur, m[0], m[1]);
    }
    synth::apply_sensor(img, k, rim, 1.0, o.noise, o.seed, i);
  }
  render_environment(sc, o, s.env_lit, s.env_unlit);
  s.panorama = equirect_from_cubemap(s.env_lit, 512);
  s.truth.panorama = "panorama.exr";
  s.cavity = sc.mesh;
  s.atlas = paint_atlas(sc, o.atlas_tile, o.threads);
  // The consecutive pairs' overlap and parallax, from the depth maps.
  double tool_px = 0, highlight_px = 0, field_px = 0;
  for (const CavityFrame& f : s.frames)
    for (int y = 0; y < o.height; ++y)
      for (int x = 0; x < o.width; ++x)
        if (std::hypot(x - k.cx, y - k.cy) <= rim) {
          field_px += 1;
          tool_px += f.instruments.at(x, y);
          highlight_px += f.highlights.at(x, y);
        }
  nlohmann::json pairs = nlohmann::json::array();
  for (int i = 0; i + 1 < o.frames; ++i) {
    PairStats st = cavity_parallax(cavity_correspondences(s, i, i + 1, std::max(2, o.width / 160)), k);
    st.i = i;
    st.j = i + 1;
    s.consecutive.push_back(st);
    pairs.push_back({{"i", i}, {"j", i + 1}, {"overlap", st.overlap}, {"points", st.points},
                     {"rotation_misfit_px", {{"median", st.rotation_median}, {"p95", st.rotation_p95}}},
                     {"homography_misfit_px", {{"median", st.homography_median}, {"p95", st.homography_p95}}}});
  }
  size_t wall_triangles = size_t(std::count(sc.object.begin(), sc.object.end(), uint8_t(cavity::kWall)));
  nlohmann::json organs = nlohmann::json::array();
  for (const cavity::Organ& g : sc.organs) organs.push_back({{"centre", vec_json(g.centre)}, {"semi_axes", vec_json(g.semi_axes)}});
  s.info = {
      {"family", "cavity"},
      {"frame_count", o.frames}, {"instruments", o.instruments}, {"noise", o.noise}, {"blur", o.blur},
      {"smoke", o.smoke}, {"seed", o.seed}, {"rim_radius_px", rim}, {"rim_center", {k.cx, k.cy}},
      {"homography_to_ref", "K R_0 R_i^T K^-1: the rotation between frame i and frame 0 (exact for points at infinity only; "
                            "the scope translates, so no homography is exact: see consecutive[].*_misfit_px)"},
      {"homography_space", "undistorted pixels: remove the camera's distortion first (cv::undistortPoints with P = K)"},
      {"trocar", vec_json(sc.trocar)},
      {"scope", scope},
      {"per_frame", {{"depth", "depth_NNN.exr: the seen point's z in the camera (m), 1 channel Z, 0 outside the field stop"},
                     {"direction", "direction_NNN.exr: unit direction from the trocar to the seen point, world axes (RGB = xyz)"},
                     {"instruments", "instruments_NNN.png: 255 where an instrument is seen"},
                     {"highlights", "highlights_NNN.png: 255 where the tissue's coat specular exceeds its diffuse (before haze, blur, noise)"},
                     {"sampling", "one ray per pixel centre; rgb, depth, direction and masks from the same ray"}}},
      {"environment", {{"point", vec_json(sc.env_point)}, {"chosen_as", "the centre of the organs' ring (where a liver would sit)"},
                       {"size", o.cube_size}, {"faces", "px nx py ny pz nz (core/cubemap.h), linear EXR, no instruments, no haze"},
                       {"lit", {{"folder", "truth_lit"}, {"light", "an isotropic point light of the scope's intensity at the point, inverse-square, "
                                                                  "with the coat's highlights as seen from the point"}}},
                       {"unlit", {{"folder", "truth_unlit"}, {"light", "none: radiance = the diffuse albedo (uniform emission)"}}}}},
      {"scene", {{"units", "metres, world y up"}, {"wall_semi_axes", {0.10, 0.065, 0.085}}, {"organs", organs},
                 {"obj", "cavity.obj: the wall (first " + std::to_string(wall_triangles) + " triangles, normals inwards) then the organs; "
                         "UVs into cavity_albedo.png (6 x 4 tiles: the wall's row, then one row per organ)"},
                 {"coat_alpha", cavity::kCoatAlpha}, {"coat_ior", cavity::kCoatIor},
                 {"light_intensity_w_sr", cavity::kLightIntensity},
                 {"light_cone_deg", {cavity::kConeInnerDeg, cavity::kConeOuterDeg}},
                 {"vignetting", "cos^2 of the off-axis angle"},
                 {"haze", "extinction smoke per cm, albedo 0.9, isotropic, single scattering of the scope light past 1 cm"}}},
      {"consecutive", pairs},
      {"instrument_fraction", field_px > 0 ? tool_px / field_px : 0.0},
      {"highlight_fraction", field_px > 0 ? highlight_px / field_px : 0.0}};
  return s;
}

void write_cavity_sequence(const std::string& dir_name, const CavitySequence& s) {
  fs::path dir(dir_name);
  for (size_t i = 0; i < s.frames.size(); ++i) {
    char num[32];
    std::snprintf(num, sizeof num, "%03d", int(i));
    const CavityFrame& f = s.frames[i];
    write_image(dir / s.truth.frames[i].file, f.rgb);
    write_image(dir / ("depth_" + std::string(num) + ".exr"), f.depth);
    write_image(dir / ("direction_" + std::string(num) + ".exr"), f.direction);
    write_image(dir / ("instruments_" + std::string(num) + ".png"), f.instruments);
    write_image(dir / ("highlights_" + std::string(num) + ".png"), f.highlights);
  }
  write_json_file(dir / "camera.json", s.truth.camera.to_json());
  save_cubemap(dir / "truth_lit", s.env_lit, false);
  save_cubemap(dir / "truth_unlit", s.env_unlit, false);
  write_image(dir / "panorama.exr", s.panorama, WriteOptions{true});
  write_obj(dir / "cavity.obj", s.cavity);
  write_image(dir / "cavity_albedo.png", s.atlas);
  write_poses(dir / "poses.json", s.truth, s.info);
}

}  // namespace envmap
