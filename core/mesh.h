#pragma once
// One triangle-mesh type for every stage: per-vertex positions, normals and UVs, indexed triangles.
#include <cstdint>
#include <filesystem>
#include <vector>

#include <glm/mat4x4.hpp>
#include <glm/vec2.hpp>
#include <glm/vec3.hpp>

namespace envmap {

struct Mesh {
  std::vector<glm::vec3> positions;
  std::vector<glm::vec3> normals;  // unit length, one per position
  std::vector<glm::vec2> uvs;      // empty when the OBJ has none
  std::vector<glm::uvec3> triangles;

  size_t vertex_count() const { return positions.size(); }
  size_t triangle_count() const { return triangles.size(); }
};

// Loads an OBJ with tinyobjloader. Faces are triangulated; vertices are split where position,
// normal and UV indices differ. Missing normals are computed (area-weighted, smooth). Rejects
// non-finite values, out-of-range indices and meshes without triangles.
Mesh load_obj(const std::filesystem::path& path);
void write_obj(const std::filesystem::path& path, const Mesh& mesh);

// Area-weighted smooth vertex normals; degenerate vertices get +y.
void compute_normals(Mesh& mesh);
// Applies a transform to positions and its inverse transpose to normals.
void transform_mesh(Mesh& mesh, const glm::mat4& m);

}  // namespace envmap
