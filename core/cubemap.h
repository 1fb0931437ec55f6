#pragma once
// Cube-map and equirect direction maths, shared by the baker and both renderers.
//
// Convention (OpenGL / the usual cube-map layout): y is up. Faces are px nx py ny pz nz. Within a
// face, image row 0 is at the top; u = 2(x+0.5)/N - 1 grows to the right, v = 2(y+0.5)/N - 1 grows
// downwards, and a face samples direction:
//   px ( 1,-v,-u)  nx (-1,-v, u)  py ( u, 1, v)  ny ( u,-1,-v)  pz ( u,-v, 1)  nz (-u,-v,-1)
// Equirect: u in [0,1] is the azimuth phi = 2 pi (u - 0.5) measured from -z towards +x, v in [0,1]
// is the polar angle theta = pi v from +y. So the image centre looks down -z.
#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <limits>
#include <filesystem>
#include <string>

#include <glm/vec2.hpp>
#include <glm/vec3.hpp>

#include "image.h"

namespace envmap {

enum CubeFace { kPX = 0, kNX, kPY, kNY, kPZ, kNZ };
constexpr std::array<const char*, 6> kFaceNames = {"px", "nx", "py", "ny", "pz", "nz"};

// u, v in [-1, 1] on `face` -> unnormalised direction.
glm::vec3 cube_direction(int face, float u, float v);
// Direction (any length > 0) -> face and u, v in [-1, 1]. Inline: the path tracer's environment
// pdf takes one for every light sample.
inline void cube_face_uv(const glm::vec3& d, int& face, float& u, float& v) {
  float ax = std::abs(d.x), ay = std::abs(d.y), az = std::abs(d.z);
  if (ax >= ay && ax >= az) {
    face = d.x > 0 ? kPX : kNX;
    u = (d.x > 0 ? -d.z : d.z) / ax;
    v = -d.y / ax;
  } else if (ay >= az) {
    face = d.y > 0 ? kPY : kNY;
    u = d.x / ay;
    v = (d.y > 0 ? d.z : -d.z) / ay;
  } else {
    face = d.z > 0 ? kPZ : kNZ;
    u = (d.z > 0 ? d.x : -d.x) / az;
    v = -d.y / az;
  }
}
// Direction of the centre of texel (x, y) on a face of size n, normalised.
glm::vec3 cube_texel_direction(int face, int x, int y, int n);
// Exact solid angle subtended by texel (x, y) of an n x n face.
double cube_texel_solid_angle(int x, int y, int n);

glm::vec3 equirect_direction(float u, float v);
glm::vec2 equirect_uv(const glm::vec3& dir);
// atan2(y, x) in [-pi, pi] by an odd polynomial on [0, 1] (a least-squares fit of degree 15,
// weighted to even out its error: at most 1.2e-7 rad there) and the octant's symmetries; zeros
// and NaNs go to std::atan2.
inline float atan2_fast(float y, float x) {
  const float ax = std::fabs(x), ay = std::fabs(y), hi = std::max(ax, ay), lo = std::min(ax, ay);
  const float sum = ax + ay;  // NaN for a NaN input (max and min would drop it)
  if (!(sum > 0.0f) || !(sum < std::numeric_limits<float>::infinity())) return std::atan2(y, x);
  const float t = lo / hi, s = t * t;
  float r = -0.00405456405133009f * s + 0.021862953901290894f;
  r = r * s - 0.05591233819723129f;
  r = r * s + 0.0964219942688942f;
  r = r * s - 0.1390863060951233f;
  r = r * s + 0.19946566224098206f;
  r = r * s - 0.33329862356185913f;
  r = (r * s + 0.9999993443489075f) * t;
  if (ay > ax) r = 1.5707963267948966f - r;
  if (x < 0.0f) r = 3.14159265358979323846f - r;
  return std::copysign(r, y);
}
// equirect_uv without libm's atan2 and acos (the path tracer's environment lookups, where they
// took a twentieth of its time): both angles from atan2_fast, for any direction whose squared
// components neither underflow nor overflow a float (lengths of about 1e-18 to 1e18; no
// normalisation needed), within 1.5e-7 of the exact u and v, poles included (a float u or v holds
// no more than 6e-8 near 1; equirect_uv's acos is up to 1e-4 off near the poles: it takes the
// angle from y, which rounding has already moved).
inline glm::vec2 equirect_uv_fast(const glm::vec3& d) {
  const float phi = atan2_fast(d.x, -d.z), theta = atan2_fast(std::sqrt(d.x * d.x + d.z * d.z), d.y);
  return {phi / (2.0f * float(M_PI)) + 0.5f, theta / float(M_PI)};
}
// Solid angle of a pixel in row y of a w x h equirect image.
double equirect_pixel_solid_angle(int y, int w, int h);

// Six square faces of one size, linear RGB.
struct CubeMap {
  int size = 0;
  std::array<Image, 6> faces;

  // Bilinear within the face the direction lands on.
  glm::vec3 sample(const glm::vec3& dir) const;
  glm::vec3 texel(int face, int x, int y) const { return faces[face].rgb(x, y); }
};

// Loads px.exr ... nz.exr (or .png) from a folder. Errors name the missing or mismatched face.
CubeMap load_cubemap(const std::filesystem::path& dir);
void save_cubemap(const std::filesystem::path& dir, const CubeMap& cube, bool half = true);
// Resamples an equirect image into a cube (bilinear; supersampled 2x2 per texel).
CubeMap cubemap_from_equirect(const Image& equirect, int size);
Image equirect_from_cubemap(const CubeMap& cube, int width);
CubeMap constant_cubemap(const glm::vec3& radiance, int size);
// A size x size cube whose texel (f, x, y) holds value(cube_texel_direction(f, x, y, size)).
CubeMap cubemap_from_directions(int size, const std::function<glm::vec3(const glm::vec3&)>& value);
// The horizontal cross layout (4n x 3n) for previews.
Image cube_cross(const CubeMap& cube);

}  // namespace envmap
