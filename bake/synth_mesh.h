#pragma once
// Closed cube-sphere meshes of star-shaped surfaces, shared by the liver and the cavity: six cube
// faces of n x n quads, each face one tile of a UV atlas (vertices duplicated along the face
// seams with identical positions, so the surface still closes).
#include <functional>

#include <glm/vec3.hpp>

#include "mesh.h"

namespace envmap::synth {

// The surface point along unit direction d from the star centre.
using StarSurface = std::function<glm::vec3(const glm::vec3& d)>;

// Where the six faces go in the atlas: face f is tile first + f of a cols x rows grid (row-major,
// row 0 at the top of the image), each tile inset by `gutter` (a fraction of a tile) so that
// bilinear filtering never reads a neighbouring tile.
struct AtlasLayout {
  int cols = 3, rows = 2, first = 0;
  float gutter = 4.0f / 320.0f;
};

// Outward unit normal of the surface at direction d (central differences of step e over the
// sphere of directions), oriented along d.
glm::vec3 star_normal(const StarSurface& surface, const glm::vec3& d, float e);

// n x n quads per face (12 n^2 triangles), triangles wound outwards (away from `centre`), normals
// from star_normal (step 2e-3), UVs in `layout`.
Mesh cube_sphere_mesh(int n, const StarSurface& surface, const glm::vec3& centre, const AtlasLayout& layout);

// The unit direction that atlas texel (x, y) of an image of layout.cols x layout.rows tiles of
// `tile` px samples, linear in the UVs exactly as the mesh interpolates them; false when the texel
// is in none of the layout's six tiles.
bool atlas_texel_direction(const AtlasLayout& layout, int tile, int x, int y, glm::vec3& d);

}  // namespace envmap::synth
