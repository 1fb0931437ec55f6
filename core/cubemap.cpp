#include "cubemap.h"

#include <algorithm>
#include <cmath>
#include <system_error>

#include <glm/geometric.hpp>

#include "error.h"

namespace fs = std::filesystem;

namespace envmap {

glm::vec3 cube_direction(int face, float u, float v) {
  switch (face) {
    case kPX: return {1.0f, -v, -u};
    case kNX: return {-1.0f, -v, u};
    case kPY: return {u, 1.0f, v};
    case kNY: return {u, -1.0f, -v};
    case kPZ: return {u, -v, 1.0f};
    default: return {-u, -v, -1.0f};
  }
}

glm::vec3 cube_texel_direction(int face, int x, int y, int n) {
  float u = 2.0f * (x + 0.5f) / n - 1.0f, v = 2.0f * (y + 0.5f) / n - 1.0f;
  return glm::normalize(cube_direction(face, u, v));
}

// Solid angle of the face region [0,x]x[0,y] seen from the cube centre at distance 1.
static double area_element(double x, double y) { return std::atan2(x * y, std::sqrt(x * x + y * y + 1.0)); }

double cube_texel_solid_angle(int x, int y, int n) {
  double x0 = 2.0 * x / n - 1.0, x1 = 2.0 * (x + 1) / n - 1.0;
  double y0 = 2.0 * y / n - 1.0, y1 = 2.0 * (y + 1) / n - 1.0;
  return area_element(x0, y0) - area_element(x0, y1) - area_element(x1, y0) + area_element(x1, y1);
}

glm::vec3 equirect_direction(float u, float v) {
  float phi = 2.0f * float(M_PI) * (u - 0.5f), theta = float(M_PI) * v;
  float s = std::sin(theta);
  return {s * std::sin(phi), std::cos(theta), -s * std::cos(phi)};
}

glm::vec2 equirect_uv(const glm::vec3& dir) {
  glm::vec3 d = glm::normalize(dir);
  float phi = std::atan2(d.x, -d.z);
  float theta = std::acos(std::clamp(d.y, -1.0f, 1.0f));
  return {phi / (2.0f * float(M_PI)) + 0.5f, theta / float(M_PI)};
}

double equirect_pixel_solid_angle(int y, int w, int h) {
  double t0 = M_PI * y / h, t1 = M_PI * (y + 1) / h;
  return (2.0 * M_PI / w) * (std::cos(t0) - std::cos(t1));
}

glm::vec3 CubeMap::sample(const glm::vec3& dir) const {
  int face;
  float u, v;
  cube_face_uv(dir, face, u, v);
  return faces[face].bilinear_rgb((u + 1.0f) * 0.5f * size, (v + 1.0f) * 0.5f * size);
}

static fs::path find_face(const fs::path& dir, const char* name) {
  for (const char* ext : {".exr", ".png", ".hdr", ".jpg"}) {
    fs::path p = dir / (std::string(name) + ext);
    std::error_code ec;
    if (fs::exists(p, ec)) return p;
  }
  return {};
}

CubeMap load_cubemap(const fs::path& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw Error(dir.string(), "cube map folder does not exist");
  CubeMap cube;
  for (int f = 0; f < 6; ++f) {
    fs::path p = find_face(dir, kFaceNames[f]);
    if (p.empty()) throw Error(dir.string(), std::string("cube face '") + kFaceNames[f] + "' is missing (expected " + kFaceNames[f] + ".exr or .png)");
    Image img = read_image(p, {true, 3});
    if (img.width != img.height) throw Error(p.string(), "cube face is not square (" + std::to_string(img.width) + "x" + std::to_string(img.height) + ")");
    if (f == 0) cube.size = img.width;
    else if (img.width != cube.size)
      throw Error(p.string(), "cube face is " + std::to_string(img.width) + " px but px is " + std::to_string(cube.size) + " px");
    cube.faces[f] = std::move(img);
  }
  return cube;
}

void save_cubemap(const fs::path& dir, const CubeMap& cube, bool half) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  for (int f = 0; f < 6; ++f) write_image(dir / (std::string(kFaceNames[f]) + ".exr"), cube.faces[f], {half});
}

CubeMap cubemap_from_equirect(const Image& eq, int size) {
  CubeMap cube;
  cube.size = size;
  for (int f = 0; f < 6; ++f) {
    cube.faces[f] = Image(size, size, 3);
    for (int y = 0; y < size; ++y)
      for (int x = 0; x < size; ++x) {
        glm::vec3 sum(0.0f);
        for (int s = 0; s < 4; ++s) {
          float u = 2.0f * (x + 0.25f + 0.5f * (s & 1)) / size - 1.0f;
          float v = 2.0f * (y + 0.25f + 0.5f * (s >> 1)) / size - 1.0f;
          glm::vec2 e = equirect_uv(cube_direction(f, u, v));
          // bilinear_rgb clamps at the azimuth seam: at most half a pixel of error there.
          sum += eq.bilinear_rgb(e.x * eq.width, e.y * eq.height);
        }
        cube.faces[f].set_rgb(x, y, sum * 0.25f);
      }
  }
  return cube;
}

Image equirect_from_cubemap(const CubeMap& cube, int width) {
  int height = width / 2;
  Image out(width, height, 3);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x)
      out.set_rgb(x, y, cube.sample(equirect_direction((x + 0.5f) / width, (y + 0.5f) / height)));
  return out;
}

CubeMap cubemap_from_directions(int size, const std::function<glm::vec3(const glm::vec3&)>& value) {
  CubeMap c;
  c.size = size;
  for (int f = 0; f < 6; ++f) {
    c.faces[f] = Image(size, size, 3);
    for (int y = 0; y < size; ++y)
      for (int x = 0; x < size; ++x) c.faces[f].set_rgb(x, y, value(cube_texel_direction(f, x, y, size)));
  }
  return c;
}

CubeMap constant_cubemap(const glm::vec3& radiance, int size) {
  CubeMap cube;
  cube.size = size;
  for (int f = 0; f < 6; ++f) {
    cube.faces[f] = Image(size, size, 3);
    for (int y = 0; y < size; ++y)
      for (int x = 0; x < size; ++x) cube.faces[f].set_rgb(x, y, radiance);
  }
  return cube;
}

Image cube_cross(const CubeMap& cube) {
  const int n = cube.size;
  Image out(4 * n, 3 * n, 3);
  // Horizontal cross:   . py . .  /  nx pz px nz  /  . ny . .
  const int cell[6][2] = {{2, 1}, {0, 1}, {1, 0}, {1, 2}, {1, 1}, {3, 1}};
  for (int f = 0; f < 6; ++f)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) out.set_rgb(cell[f][0] * n + x, cell[f][1] * n + y, cube.texel(f, x, y));
  return out;
}

}  // namespace envmap
