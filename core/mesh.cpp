#include "mesh.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>
#include <system_error>
#include <tuple>

#include <glm/geometric.hpp>
#include <glm/matrix.hpp>
#include <tiny_obj_loader.h>

#include "error.h"
#include "image.h"

namespace fs = std::filesystem;

namespace envmap {

// tinyobjloader reads an unparsable or "nan" coordinate as 0 without a word, which would turn a
// broken file into a wrong mesh: check every v/vn/vt number first.
static void check_vertex_numbers(const fs::path& path) {
  std::ifstream f(path, std::ios::binary);
  std::string line;
  for (size_t n = 1; std::getline(f, line); ++n) {
    if (line.size() < 2 || line[0] != 'v' || !(line[1] == ' ' || line[1] == '\t' || line[1] == 'n' || line[1] == 't')) continue;
    std::istringstream tokens(line);
    std::string tok;
    tokens >> tok;  // v, vn or vt
    if (tok != "v" && tok != "vn" && tok != "vt") continue;
    while (tokens >> tok) {
      if (tok[0] == '#') break;
      char* end = nullptr;
      double d = std::strtod(tok.c_str(), &end);
      if (*end != '\0' || !std::isfinite(d))
        throw Error(path.string(), "line " + std::to_string(n) + ": '" + tok + "' is not a finite number");
    }
  }
}

static bool finite(const glm::vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

Mesh load_obj(const fs::path& path) {
  const std::string name = path.string();
  std::error_code ec;
  if (!fs::exists(path, ec)) throw Error(name, "no such file");
  if (fs::is_directory(path, ec)) throw Error(name, "is a directory, expected an OBJ file");
  if (!fs::is_regular_file(path, ec)) throw Error(name, "not a regular file (a device or a pipe)");
  if (fs::file_size(path, ec) == 0) throw Error(name, "empty file (0 bytes)");

  check_vertex_numbers(path);
  // Streamed (a string copy would hold a 1M-triangle OBJ three times over) with no material
  // reader: materials come from the scene, and an `mtllib` line could otherwise name /dev/zero
  // or a pipe and never return. Triangulated, no vertex colours.
  std::ifstream file(path, std::ios::binary);
  tinyobj::attrib_t attrib;
  std::vector<tinyobj::shape_t> shapes;
  std::vector<tinyobj::material_t> materials;
  std::string warn, error;
  if (!tinyobj::LoadObj(&attrib, &shapes, &materials, &warn, &error, &file, nullptr, true, false)) {
    std::string msg = error;
    while (!msg.empty() && msg.back() == '\n') msg.pop_back();
    std::replace(msg.begin(), msg.end(), '\n', ' ');
    throw Error(name, "cannot parse OBJ: " + (msg.empty() ? std::string("unknown error") : msg));
  }
  const size_t np = attrib.vertices.size() / 3, nn = attrib.normals.size() / 3, nt = attrib.texcoords.size() / 2;
  for (float v : attrib.vertices)
    if (!std::isfinite(v)) throw Error(name, "vertex position is NaN or infinite");
  for (float v : attrib.normals)
    if (!std::isfinite(v)) throw Error(name, "vertex normal is NaN or infinite");
  for (float v : attrib.texcoords)
    if (!std::isfinite(v)) throw Error(name, "texture coordinate is NaN or infinite");

  Mesh mesh;
  bool all_normals = true, any_uv = false;
  std::map<std::tuple<int, int, int>, uint32_t> remap;
  for (const auto& shape : shapes) {
    const auto& idx = shape.mesh.indices;
    size_t offset = 0;
    for (size_t f = 0; f < shape.mesh.num_face_vertices.size(); ++f) {
      size_t fv = shape.mesh.num_face_vertices[f];
      if (fv != 3) throw Error(name, "face " + std::to_string(f) + " has " + std::to_string(fv) + " vertices after triangulation");
      uint32_t tri[3];
      for (size_t k = 0; k < 3; ++k) {
        const tinyobj::index_t& i = idx[offset + k];
        if (i.vertex_index < 0 || size_t(i.vertex_index) >= np)
          throw Error(name, "face " + std::to_string(f) + " refers to vertex " + std::to_string(i.vertex_index + 1) + " of " + std::to_string(np));
        if (i.normal_index >= 0 && size_t(i.normal_index) >= nn) throw Error(name, "face " + std::to_string(f) + " refers to a missing normal");
        if (i.texcoord_index >= 0 && size_t(i.texcoord_index) >= nt) throw Error(name, "face " + std::to_string(f) + " refers to a missing texture coordinate");
        if (i.normal_index < 0) all_normals = false;
        if (i.texcoord_index >= 0) any_uv = true;
        auto key = std::make_tuple(i.vertex_index, i.normal_index, i.texcoord_index);
        auto it = remap.find(key);
        if (it == remap.end()) {
          uint32_t id = uint32_t(mesh.positions.size());
          const float* p = &attrib.vertices[3 * i.vertex_index];
          mesh.positions.emplace_back(p[0], p[1], p[2]);
          if (i.normal_index >= 0) {
            const float* n = &attrib.normals[3 * i.normal_index];
            mesh.normals.emplace_back(n[0], n[1], n[2]);
          } else {
            mesh.normals.emplace_back(0.0f);
          }
          if (i.texcoord_index >= 0) {
            const float* t = &attrib.texcoords[2 * i.texcoord_index];
            mesh.uvs.emplace_back(t[0], t[1]);
          } else {
            mesh.uvs.emplace_back(0.0f);
          }
          it = remap.emplace(key, id).first;
        }
        tri[k] = it->second;
      }
      mesh.triangles.emplace_back(tri[0], tri[1], tri[2]);
      offset += 3;
    }
  }
  if (mesh.triangles.empty()) throw Error(name, "mesh has no triangles");
  if (!any_uv) mesh.uvs.clear();
  // Missing or zero-length normals are recomputed for the whole mesh, so they stay consistent.
  bool bad_normal = false;
  for (auto& n : mesh.normals) {
    float len = glm::length(n);
    if (!(len > 1e-12f)) bad_normal = true;
    else n /= len;
  }
  if (!all_normals || bad_normal) compute_normals(mesh);
  return mesh;
}

void compute_normals(Mesh& mesh) {
  std::vector<glm::vec3> acc(mesh.positions.size(), glm::vec3(0.0f));
  for (const auto& t : mesh.triangles) {
    glm::vec3 a = mesh.positions[t.x], b = mesh.positions[t.y], c = mesh.positions[t.z];
    glm::vec3 n = glm::cross(b - a, c - a);  // length = 2 * area: area weighting
    if (!finite(n)) continue;
    acc[t.x] += n;
    acc[t.y] += n;
    acc[t.z] += n;
  }
  mesh.normals.resize(mesh.positions.size());
  for (size_t i = 0; i < acc.size(); ++i) {
    float len = glm::length(acc[i]);
    mesh.normals[i] = len > 1e-20f ? acc[i] / len : glm::vec3(0, 1, 0);
  }
}

void transform_mesh(Mesh& mesh, const glm::mat4& m) {
  glm::mat3 nm = glm::transpose(glm::inverse(glm::mat3(m)));
  for (auto& p : mesh.positions) p = glm::vec3(m * glm::vec4(p, 1.0f));
  for (auto& n : mesh.normals) {
    glm::vec3 t = nm * n;
    float len = glm::length(t);
    n = len > 0 ? t / len : glm::vec3(0, 1, 0);
  }
}

void write_obj(const fs::path& path, const Mesh& mesh) {
  std::ostringstream s;
  s.precision(7);
  s << "# written by envmap\n";
  for (const auto& p : mesh.positions) s << "v " << p.x << ' ' << p.y << ' ' << p.z << '\n';
  for (const auto& n : mesh.normals) s << "vn " << n.x << ' ' << n.y << ' ' << n.z << '\n';
  for (const auto& t : mesh.uvs) s << "vt " << t.x << ' ' << t.y << '\n';
  const bool uv = !mesh.uvs.empty();
  for (const auto& t : mesh.triangles) {
    s << 'f';
    for (int k = 0; k < 3; ++k) {
      uint32_t i = t[k] + 1;
      s << ' ' << i << '/';
      if (uv) s << i;
      s << '/' << i;
    }
    s << '\n';
  }
  write_text_file(path, s.str());
}

}  // namespace envmap
