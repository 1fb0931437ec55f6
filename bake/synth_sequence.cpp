// The synthetic laparoscope sequence: a procedural tissue cavity ray-cast per pixel from a camera
// with known intrinsics and path (see synth.h for the geometry and why the homographies are exact).
#include <algorithm>
#include <cmath>
#include <filesystem>

#include <glm/geometric.hpp>

#include "color.h"
#include "cubemap.h"
#include "error.h"
#include "json_reader.h"
#include "synth.h"
#include "synth_noise.h"
#include "synth_tissue.h"

namespace fs = std::filesystem;

namespace envmap {
namespace {

using glm::vec3;
using cv::Matx33d;
using cv::Vec3d;

constexpr double kPi = 3.14159265358979323846;
// The cavity: a noisy ellipsoid about the origin, cut by a flat wall z = -kWall (the surface the
// translating motions look at). Wide in x, so a sideways pan stays on the flat wall.
const Vec3d kSemiAxes(0.25, 0.09, 0.12);
constexpr double kWall = 0.04;
constexpr double kLightIntensity = 0.0055;  // W/sr of the scope light: about 0.5 on the wall centre
constexpr double kRimFraction = 0.46;       // field-stop radius as a fraction of the image width

Matx33d rot_x(double a) { double c = std::cos(a), s = std::sin(a); return {1, 0, 0, 0, c, -s, 0, s, c}; }
Matx33d rot_y(double a) { double c = std::cos(a), s = std::sin(a); return {c, 0, s, 0, 1, 0, -s, 0, c}; }
Matx33d rot_z(double a) { double c = std::cos(a), s = std::sin(a); return {c, -s, 0, s, c, 0, 0, 0, 1}; }
double deg(double d) { return d * kPi / 180.0; }

// Camera axes (x right, y down, z forward) in the world (y up) when looking down -z.
const Matx33d kBase(1, 0, 0, 0, -1, 0, 0, 0, -1);

struct Pose {
  Matx33d M;  // camera -> world rotation (R = M^T)
  Vec3d C;    // centre in the world
};

vec3 to_f(const Vec3d& v) { return {float(v[0]), float(v[1]), float(v[2])}; }

double cavity_radius(const SequenceOptions& o, const Vec3d& d) {
  Vec3d q(d[0] / kSemiAxes[0], d[1] / kSemiAxes[1], d[2] / kSemiAxes[2]);
  double r = 1.0 / cv::norm(q);
  return r * (1.0 + 0.1 * synth::fbm(to_f(d) * 1.7f, o.seed * 7U + 3U, 3));
}

Vec3d star_point(const SequenceOptions& o, const Vec3d& d) { return d * cavity_radius(o, d); }

bool inside_cavity(const SequenceOptions& o, const Vec3d& p) {
  double n = cv::norm(p);
  return n < 1e-12 || (n < cavity_radius(o, p / n) && p[2] > -kWall - 1e-12);
}

// Inward normal of the curved wall at direction d, by finite differences of the surface function.
Vec3d star_normal(const SequenceOptions& o, const Vec3d& d) {
  Vec3d a = std::abs(d[1]) < 0.9 ? Vec3d(0, 1, 0) : Vec3d(1, 0, 0);
  Vec3d t1 = cv::normalize(d.cross(a)), t2 = d.cross(t1);
  const double e = 1e-3;
  Vec3d du = star_point(o, cv::normalize(d + e * t1)) - star_point(o, cv::normalize(d - e * t1));
  Vec3d dv = star_point(o, cv::normalize(d + e * t2)) - star_point(o, cv::normalize(d - e * t2));
  Vec3d n = cv::normalize(du.cross(dv));
  return n.dot(d) > 0 ? -n : n;
}

// Radiance towards a camera at `eye` from the surface point p with geometric normal n, lit by the
// scope light at the eye (1/d^2, no cone: the beam is applied by the caller).
vec3 surface_radiance(const SequenceOptions& o, const Vec3d& eye, const Vec3d& p, const Vec3d& n_geo) {
  vec3 pf = to_f(p);
  vec3 n = synth::bumped_normal(o.seed, pf, to_f(n_geo));
  Vec3d to_eye = eye - p;
  double d2 = to_eye.dot(to_eye);
  Vec3d vd = to_eye / std::sqrt(d2);
  vec3 v = to_f(vd);
  float cos_n = std::max(0.0f, glm::dot(n, v));
  // Blinn-Phong with the light at the eye: the half vector is the view vector.
  const float exponent = 600.0f, ks = 0.04f;
  float spec = float(o.highlights) * ks * (exponent + 2.0f) / (2.0f * float(kPi)) * std::pow(cos_n, exponent);
  vec3 albedo = synth::cavity_albedo(o.seed, float(o.contrast), pf);
  return (albedo / float(kPi) + vec3(spec)) * cos_n * float(kLightIntensity / d2);
}

// Undistorted normalised radius of the field stop (its edge ray).
double rim_radius_px(const Intrinsics& k) { return kRimFraction * k.width; }
double rim_tan(const Intrinsics& k) {
  cv::Vec3d r = pixel_to_ray(k, k.cx + rim_radius_px(k), k.cy);
  return r[0] / r[2];
}

std::vector<Pose> camera_path(const SequenceOptions& o, const Intrinsics& k) {
  const int n = o.frames;
  const double u = rim_tan(k), footprint = 2.0 * u * kWall, field = 2.0 * std::atan(u);
  std::vector<Pose> path;
  auto jitter = [&](int i, int c) { return 2.0 * synth::to_unit(synth::hash4(i, c, 99, o.seed)) - 1.0; };
  for (int i = 0; i < n; ++i) {
    Pose p{kBase, Vec3d(0, 0, 0)};
    double c = i - 0.5 * (n - 1);
    if (o.motion == "pan" || o.motion == "shake") {
      // Pure rotation about the cavity centre: a yaw sweep with a slight pitch drift, steps from
      // the overlap but the whole sweep at most 36 degrees (a frame-0-referenced planar mosaic
      // stays within a few times the reference's scale). Shake: half the speed plus hand tremor.
      double step = std::min((1.0 - o.overlap) * field, deg(36.0) / std::max(1, n - 1)) * (o.motion == "shake" ? 0.5 : 1.0);
      double yaw = c * step, pitch = deg(3.0) * std::sin(0.7 * i), roll = deg(2.0) * std::sin(0.5 * i + 1.0);
      if (o.motion == "shake") {
        yaw += deg(1.5) * jitter(i, 0);
        pitch += deg(1.5) * jitter(i, 1);
        roll += deg(2.0) * jitter(i, 2);
      }
      p.M = rot_y(-yaw) * rot_x(pitch) * kBase * rot_z(roll);
    } else if (o.motion == "slide") {
      // Sideways over the flat wall with a slow yaw/roll drift: translation, plane homography.
      double step = (1.0 - o.overlap) * footprint;
      p.C = Vec3d(c * step, 0.0, 0.0);
      double yaw = deg(2.0) * std::sin(0.9 * i), roll = deg(3.0) * std::sin(0.6 * i + 1.0);
      p.M = rot_y(yaw) * kBase * rot_z(roll);
    } else if (o.motion == "forward") {
      // Along the optical axis towards the wall: the distance shrinks by sqrt(overlap) per frame
      // (the area overlap of consecutive views), but at most to half of it over the sequence.
      double ratio = std::max(std::sqrt(o.overlap), std::pow(0.5, 1.0 / std::max(1, n - 1)));
      p.C = Vec3d(0.0, 0.0, -kWall * (1.0 - std::pow(ratio, i)));
    } else if (o.motion == "rotate") {
      // Pure rotation about the cavity centre: the axis circles a cone around -z while rolling.
      // The cone is at most 20 degrees, so every frame stays within 40 degrees of frame 0.
      double sep = (1.0 - o.overlap) * field;
      double beta = std::min(deg(20.0), sep / (2.0 * std::sin(kPi / std::max(n, 2))));
      double az = 2.0 * kPi * i / std::max(n, 1);
      p.M = rot_y(beta * std::cos(az)) * rot_x(beta * std::sin(az)) * kBase * rot_z(deg(6.0) * i);
    }  // static: every frame at the centre, looking down -z
    path.push_back(p);
  }
  return path;
}

bool planar_motion(const std::string& m) { return m == "slide" || m == "forward"; }

// Homography from undistorted pixels of frame i to those of frame 0 via the wall plane z = -kWall
// (for a common centre it reduces to K R_0 R_i^T K^-1, exact whatever the geometry).
std::array<double, 9> homography(const Intrinsics& k, const Pose& ref, const Pose& cur) {
  Matx33d K(k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1);
  Matx33d R0 = ref.M.t(), Ri = cur.M.t();
  Vec3d t0 = -(R0 * ref.C), n(0, 0, 1);
  Matx33d Cn = cur.C * n.t();  // outer product
  Matx33d inner = Cn - (kWall + n.dot(cur.C)) * Matx33d::eye();
  Matx33d H = K * (R0 * inner + Matx33d(t0 * n.t())) * Ri.t() * K.inv();
  std::array<double, 9> out;
  for (int i = 0; i < 9; ++i) out[i] = H.val[i] / H.val[8];
  return out;
}

// Capsule (tool shaft with a round tip) from a to b, radius r: ray parameter of the first hit or -1.
double capsule_hit(const Vec3d& d, const Vec3d& a, const Vec3d& b, double r) {
  Vec3d ba = b - a, oa = -a;
  double baba = ba.dot(ba), bard = ba.dot(d), baoa = ba.dot(oa), rdoa = d.dot(oa), oaoa = oa.dot(oa);
  double qa = baba - bard * bard, qb = baba * rdoa - baoa * bard, qc = baba * oaoa - baoa * baoa - r * r * baba;
  double h = qb * qb - qa * qc;
  if (h < 0) return -1;
  double t = (-qb - std::sqrt(h)) / qa, y = baoa + t * bard;
  if (y > 0 && y < baba) return t;
  Vec3d oc = y <= 0 ? oa : -b;  // the end caps
  double cb = d.dot(oc), cc = oc.dot(oc) - r * r, h2 = cb * cb - cc;
  return h2 > 0 ? -cb - std::sqrt(h2) : -1;
}

struct Tool { Vec3d a, b; };

// Grey instruments in camera coordinates: each enters from a trocar beside the view and its tip
// sweeps across the field over the sequence.
std::vector<Tool> tools_at(const SequenceOptions& o, int frame) {
  std::vector<Tool> tools;
  for (int k = 0; k < o.instruments; ++k) {
    auto u = [&](int c) { return synth::to_unit(synth::hash4(k, c, 77, o.seed)); };
    double side = (k % 2 == 0) ? 1.0 : -1.0;
    double s = o.frames > 1 ? double(frame) / (o.frames - 1) : 0.0;
    Vec3d trocar(side * (0.05 + 0.02 * u(0)), (u(1) - 0.5) * 0.05, 0.0);
    Vec3d tip(side * (0.012 - 0.024 * s) + 0.004 * (u(2) - 0.5), (u(3) - 0.5) * 0.02 + 0.006 * std::sin(3 * s + k), 0.026 + 0.006 * u(4));
    tools.push_back({trocar, tip});
  }
  return tools;
}

// Linear radiance of one pixel sample of a frame (before exposure, noise and the rim).
vec3 frame_sample(const SequenceOptions& o, const Intrinsics& k, const Pose& pose, const std::vector<Tool>& tools,
                  double px, double py, bool planar, bool& off_wall) {
  Vec3d rc = pixel_to_ray(k, px, py);
  Vec3d dir = pose.M * rc;
  Vec3d hit;
  double t_wall = 1e9;
  vec3 L(0.0f);
  if (cavity_hit(o, pose.C, dir, hit)) {
    t_wall = cv::norm(hit - pose.C);
    bool on_plane = std::abs(hit[2] + kWall) < 1e-9;
    if (planar && !on_plane) off_wall = true;
    Vec3d n = on_plane ? Vec3d(0, 0, 1) : star_normal(o, cv::normalize(hit));
    L = surface_radiance(o, pose.C, hit, n);
  } else {
    off_wall = true;
  }
  for (const Tool& tool : tools) {
    double t = capsule_hit(rc, tool.a, tool.b, 0.0025);
    if (t > 0 && t < t_wall) {
      Vec3d p = rc * t, ba = tool.b - tool.a;
      double h = std::clamp((p - tool.a).dot(ba) / ba.dot(ba), 0.0, 1.0);
      Vec3d n = cv::normalize(p - tool.a - h * ba);
      float c = float(std::max(0.0, -n.dot(rc)));
      float lit = float(kLightIntensity / (t * t));
      L = (vec3(0.30f, 0.31f, 0.33f) / float(kPi) * c + vec3(0.25f * std::pow(c, 40.0f))) * c * lit;
      t_wall = t;
    }
  }
  float beam = float(rc[2] * rc[2]);  // the scope light's cone: cos^2 of the off-axis angle
  return L * beam;
}

void check_options(const SequenceOptions& o) {
  static const char* motions[] = {"pan", "rotate", "slide", "forward", "shake", "static"};
  if (std::find_if(std::begin(motions), std::end(motions), [&](const char* m) { return o.motion == m; }) == std::end(motions))
    throw Error("--motion", "expected pan, rotate, slide, forward, shake or static, got \"" + o.motion + "\"");
  if (o.frames < 1 || o.frames > 1000) throw Error("--frames", "expected 1 to 1000");
  if (o.width < 64 || o.height < 48 || o.width > 4096 || o.height > 4096) throw Error("--width", "expected a size from 64x48 to 4096x4096");
}

}  // namespace

bool cavity_hit(const SequenceOptions& o, const Vec3d& origin, const Vec3d& dir_in, Vec3d& hit) {
  Vec3d dir = cv::normalize(dir_in);
  if (cv::norm(origin) < 1e-12) {
    // From the centre: the star-shaped wall or the flat wall, whichever comes first.
    double t = cavity_radius(o, dir);
    if (dir[2] < 0) t = std::min(t, kWall / -dir[2]);
    hit = dir * t;
    if (dir[2] < 0 && std::abs(hit[2] + kWall) < 1e-9) hit[2] = -kWall;
    return true;
  }
  // Elsewhere only the flat wall is traced (the translating motions): valid where the wall point
  // lies inside the cavity.
  if (!inside_cavity(o, origin) || dir[2] >= 0) return false;
  double t = (-kWall - origin[2]) / dir[2];
  hit = origin + t * dir;
  hit[2] = -kWall;
  // (The cavity is near-convex about the wall, so the wall point's inside test stands for the path.)
  return inside_cavity(o, hit + Vec3d(0, 0, 1e-7));
}

Image make_cavity_panorama(const SequenceOptions& o, int width) {
  Image pano(width, width / 2, 3);
  const Vec3d eye(0, 0, 0);
  parallel_rows(pano.height, o.threads, [&](int y) {
    for (int x = 0; x < pano.width; ++x) {
      vec3 sum(0.0f);
      for (int s = 0; s < 4; ++s) {  // 2x2 samples: the glints are finer than a texel
        vec3 d = equirect_direction((x + 0.25f + 0.5f * (s & 1)) / pano.width, (y + 0.25f + 0.5f * (s >> 1)) / pano.height);
        Vec3d hit;
        cavity_hit(o, eye, Vec3d(d.x, d.y, d.z), hit);
        bool on_plane = std::abs(hit[2] + kWall) < 1e-9;
        sum += surface_radiance(o, eye, hit, on_plane ? Vec3d(0, 0, 1) : star_normal(o, cv::normalize(hit)));
      }
      pano.set_rgb(x, y, 0.25f * sum);
    }
  });
  return pano;
}

Sequence make_sequence(const SequenceOptions& o) {
  check_options(o);
  Sequence s;
  const Intrinsics k = default_laparoscope(o.width, o.height);
  s.truth.camera = k;
  const std::vector<Pose> path = camera_path(o, k);
  const bool planar = planar_motion(o.motion);
  const double rim = rim_radius_px(k);
  // One sample per pixel: the texture's finest detail spans several pixels; the rim is
  // anti-aliased analytically.
  const int ss = 1;
  for (int i = 0; i < o.frames; ++i) {
    const Pose& pose = path[i];
    std::vector<Tool> tools = tools_at(o, i);
    Image img(o.width, o.height, 3);
    std::vector<char> off(size_t(o.height), 0);
    parallel_rows(o.height, o.threads, [&](int y) {
      for (int x = 0; x < o.width; ++x) {
        double r = std::hypot(x - k.cx, y - k.cy);
        double cover = std::clamp(rim - r + 0.5, 0.0, 1.0);  // anti-aliased field stop
        if (cover <= 0) continue;
        vec3 sum(0.0f);
        bool off_wall = false;
        for (int sy = 0; sy < ss; ++sy)
          for (int sx = 0; sx < ss; ++sx)
            sum += frame_sample(o, k, pose, tools, x + (sx + 0.5) / ss - 0.5, y + (sy + 0.5) / ss - 0.5, planar, off_wall);
        if (off_wall && cover >= 1.0) off[size_t(y)] = 1;
        img.set_rgb(x, y, sum * float(cover / (ss * ss)));
      }
    });
    if (std::find(off.begin(), off.end(), 1) != off.end())
      throw Error("--motion " + o.motion, "frame " + std::to_string(i) + " sees beyond the flat wall, where the homography would not be exact: use fewer --frames or a larger --overlap");
    if (o.blur > 0) {
      // Along the image motion at the principal point (towards the next frame, or from the last).
      int j = i + 1 < o.frames ? i + 1 : std::max(0, i - 1);
      Vec3d hit;
      cv::Vec2d dxy(1, 0);
      if (j != i && cavity_hit(o, pose.C, pose.M * pixel_to_ray(k, k.cx, k.cy), hit)) {
        Vec3d pc = path[j].M.t() * (hit - path[j].C);
        if (pc[2] > 0) {
          cv::Vec2d m = project_point(k, pc) - cv::Vec2d(k.cx, k.cy);
          if (cv::norm(m) > 0.5) dxy = m / cv::norm(m);
        }
      }
      img = synth::blur_along(img, o.blur, dxy[0], dxy[1]);
    }
    synth::apply_sensor(img, k, rim, o.exposure, o.noise, o.seed, i);
    s.frames.push_back(std::move(img));
    FramePose fp;
    char name[32];
    std::snprintf(name, sizeof name, "frame_%03d.png", i);
    fp.file = name;
    Matx33d R = pose.M.t();
    Vec3d t = -(R * pose.C);
    for (int q = 0; q < 9; ++q) fp.R[q] = R.val[q];
    for (int q = 0; q < 3; ++q) fp.t[q] = t[q];
    fp.homography_to_ref = homography(k, path[0], pose);
    s.truth.frames.push_back(fp);
  }
  s.panorama = make_cavity_panorama(o, o.panorama_width);
  s.truth.panorama = "panorama.exr";
  s.options = {{"motion", o.motion}, {"frames", o.frames}, {"overlap", o.overlap}, {"noise", o.noise},
               {"blur", o.blur}, {"exposure", o.exposure}, {"highlights", o.highlights}, {"contrast", o.contrast},
               {"instruments", o.instruments}, {"seed", o.seed}, {"rim_radius_px", rim},
               {"rim_center", {k.cx, k.cy}},
               {"homography_space", "undistorted pixels: remove the camera's distortion first (cv::undistortPoints with P = K)"},
               {"scene", planar ? "flat wall z = -0.04 m (world, y up), camera translating: plane homography"
                                : "camera centre fixed at the cavity centre: rotation homography"}};
  return s;
}

void write_sequence(const std::string& dir_name, const Sequence& s) {
  fs::path dir(dir_name);
  for (size_t i = 0; i < s.frames.size(); ++i) write_image(dir / s.truth.frames[i].file, s.frames[i]);
  write_json_file(dir / "camera.json", s.truth.camera.to_json());
  write_image(dir / "panorama.exr", s.panorama, WriteOptions{true});
  write_poses(dir / "poses.json", s.truth, s.options);
}

}  // namespace envmap
