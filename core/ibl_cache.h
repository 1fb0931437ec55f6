#pragma once
// IBL data for a scene that has none baked: when a scene's environment has no `ibl` folder (or its
// mesh no `ao` file), the renderers compute the data as the scene loads, with the maths and the
// defaults of `bake ibl` (core/ibl_bake.h), and keep it beside the scene in
// <scene folder>/.envmap-cache/ (a folder that tells git to ignore it), so only the first load pays.
//
// An entry is named by a hash of everything its data depends on: the environment's texels as loaded
// at intensity 1 (so a changed file, or a changed kind or face size, is another entry) and the bake
// settings (and the prefilter path when it is not the CPU's), plus a format version. Intensity and rotation are not in it: the data is kept in the
// environment's frame at intensity 1 and the renderers apply both when they draw. Each entry also
// records a hash of its own data; an entry whose files are missing, unreadable, inconsistent or do
// not hash to that value is ignored and rebuilt, never served. Entries are written into a temporary
// folder that is renamed into place, so a reader sees a whole entry or none. Where the folder cannot
// be written the data is computed in memory and the log says so once per process.
#include <cstdint>
#include <filesystem>
#include <iosfwd>
#include <string>
#include <vector>

#include "cubemap.h"
#include "ibl_bake.h"
#include "mesh.h"
#include "scene.h"

namespace envmap {

// The on-load settings for an environment cube of this face size: bake ibl's defaults (face: the
// input's, at most 256; faces below 16 px, such as a constant environment's, are raised to 16).
IblSettings on_load_ibl_settings(int cube_face_size);
std::filesystem::path ibl_cache_dir(const Scene& scene);
// 16 hex digits naming the entry for this cube (intensity 1) and settings (threads excluded: the
// result does not depend on them).
std::string ibl_cache_key(const CubeMap& cube, const IblSettings& settings, const std::string& prefilter_path = "");

// Another prefilter than prefilter_ggx (the realtime GPU path). Its results differ from the CPU's in
// the last bits (and by driver), so its name enters the cache key: an entry holds what one path
// computed, and `bake ibl`, rt-reference and the CPU path never read another path's data.
struct PrefilterPath {
  std::string name;  // "gpu"
  PrefilterFn run;
};
// The scene's IBL data from the cache, or computed (and cached). `environment` is the scene's
// environment at intensity 1. Messages (computed, cache unusable) go to `log`, one line each.
// `path` (when given) computes the prefiltered chain; the SH9 and DFG are the CPU's either way.
IblData scene_ibl(const Scene& scene, const CubeMap& environment, std::ostream& log, const PrefilterPath* path = nullptr);

// Per-vertex AO of the scene's OBJ (untransformed, in load_obj order) with bake ibl's defaults
// (128 rays, seed 0, any hit), cached the same way, keyed by the OBJ file's bytes.
std::vector<float> scene_vertex_ao(const Scene& scene, const Mesh& obj_mesh, std::ostream& log);

// FNV-1a, 64 bit.
uint64_t hash_bytes(const void* data, size_t size, uint64_t h = 0xcbf29ce484222325ull);
uint64_t hash_ibl_data(const IblData& ibl);

}  // namespace envmap
