#include "ibl_cache.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <optional>
#include <ostream>
#include <sstream>
#include <system_error>
#include <thread>

#include <unistd.h>

#include "error.h"
#include "json_reader.h"

namespace fs = std::filesystem;

namespace envmap {

namespace {

// Bump when the maths or the stored format change: older entries then simply stop matching.
constexpr const char* kIblFormat = "envmap-ibl-cache-2";  // 2: fewer samples on the first levels
constexpr const char* kAoFormat = "envmap-ao-cache-1";

std::string hex(uint64_t h) {
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

uint64_t hash_string(const std::string& s, uint64_t h) { return hash_bytes(s.data(), s.size(), h); }

uint64_t hash_image(const Image& img, uint64_t h) {
  const int dims[3] = {img.width, img.height, img.channels};
  h = hash_bytes(dims, sizeof dims, h);
  return hash_bytes(img.pixels.data(), img.pixels.size() * sizeof(float), h);
}

int hardware_threads() { return std::max(1, int(std::thread::hardware_concurrency())); }

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// "Cannot cache here" is said once per process, whichever of the IBL and the AO meets it first.
void note_not_cached(std::ostream& log, const fs::path& dir, const std::string& why) {
  static bool said = false;
  if (said) return;
  said = true;
  log << "ibl cache: " << dir.string() << " is not writable (" << why << "): IBL data computed in memory, not cached\n";
}

// Creates the cache folder with its own .gitignore, so a render in a clone leaves `git status` clean.
void make_cache_dir(const fs::path& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (!fs::is_directory(dir)) throw Error(dir.string(), "cannot create the cache folder" + (ec ? ": " + ec.message() : std::string()));
  if (!fs::exists(dir / ".gitignore", ec)) write_text_file(dir / ".gitignore", "# IBL data computed on load (core/ibl_cache.h)\n*\n");
}

// A whole entry or nothing: the folder is written under a temporary name and renamed into place.
void store_ibl(const fs::path& entry, const IblData& ibl, const nlohmann::json& meta) {
  const fs::path tmp = entry.parent_path() / (entry.filename().string() + ".tmp" + std::to_string(::getpid()));
  std::error_code ec;
  fs::remove_all(tmp, ec);
  fs::create_directories(tmp, ec);
  if (!fs::is_directory(tmp)) throw Error(tmp.string(), "cannot create" + (ec ? ": " + ec.message() : std::string()));
  try {
    // Full floats: what is read back is bit-identical to what was computed, so the data hash holds
    // (the GPU rounds to half on upload either way).
    write_ibl_folder(tmp, ibl, meta, true);
  } catch (...) {
    fs::remove_all(tmp, ec);
    throw;
  }
  fs::remove_all(entry, ec);  // a broken entry of the same key
  fs::rename(tmp, entry, ec);
  if (ec) {
    fs::remove_all(tmp, ec);  // another process won the race: its entry is as good
    if (!fs::exists(entry / "ibl.json")) throw Error(entry.string(), "cannot rename the new cache entry into place");
  }
}

}  // namespace

uint64_t hash_bytes(const void* data, size_t size, uint64_t h) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (size_t i = 0; i < size; ++i) h = (h ^ p[i]) * 0x100000001b3ull;
  return h;
}

uint64_t hash_ibl_data(const IblData& ibl) {
  uint64_t h = hash_bytes(ibl.sh9.data(), sizeof ibl.sh9);
  for (const CubeMap& level : ibl.prefiltered)
    for (const Image& face : level.faces) h = hash_image(face, h);
  return hash_image(ibl.dfg, h);
}

IblSettings on_load_ibl_settings(int cube_face_size) {
  IblSettings s;  // bake ibl's defaults
  s.face = std::clamp(cube_face_size, 16, 256);
  s.threads = hardware_threads();
  return s;
}

fs::path ibl_cache_dir(const Scene& scene) {
  return (scene.file.empty() ? fs::current_path() : scene.file.parent_path()) / ".envmap-cache";
}

std::string ibl_cache_key(const CubeMap& cube, const IblSettings& s, const std::string& prefilter_path) {
  uint64_t h = hash_string(kIblFormat, 0xcbf29ce484222325ull);
  // The CPU path hashes as before this option existed, so its entries stay valid.
  if (!prefilter_path.empty()) h = hash_string("prefilter=" + prefilter_path, h);
  const int settings[5] = {cube.size, s.face, s.samples, s.dfg_size, s.dfg_samples};
  h = hash_bytes(settings, sizeof settings, h);
  for (const Image& face : cube.faces) h = hash_image(face, h);
  return hex(h);
}

// The cache half of scene_ibl: the entry for this path, or nothing (a broken entry is logged).
static std::optional<IblData> cached_scene_ibl(const Scene& scene, const CubeMap& environment, std::ostream& log, const PrefilterPath* path) {
  const std::string key = ibl_cache_key(environment, on_load_ibl_settings(environment.size), path ? path->name : "");
  const fs::path entry = ibl_cache_dir(scene) / ("ibl-" + key);
  std::error_code ec;
  if (!fs::exists(entry / "ibl.json", ec)) return std::nullopt;
  try {
    nlohmann::json meta;
    IblData cached = load_ibl(entry, &meta);
    if (meta.value("cache_key", "") != key) throw Error(entry.string(), "was written for another key");
    if (meta.value("data_hash", "") != hex(hash_ibl_data(cached))) throw Error(entry.string(), "its files do not hash to the recorded value");
    return cached;
  } catch (const std::exception& e) {
    log << "ibl cache: ignoring a broken entry (" << e.what() << "); computing it again\n";
  }
  return std::nullopt;
}

IblData scene_ibl(const Scene& scene, const CubeMap& environment, std::ostream& log, const PrefilterPath* path) {
  if (auto cached = cached_scene_ibl(scene, environment, log, path)) return std::move(*cached);
  const IblSettings settings = on_load_ibl_settings(environment.size);
  const std::string key = ibl_cache_key(environment, settings, path ? path->name : "");
  const fs::path dir = ibl_cache_dir(scene), entry = dir / ("ibl-" + key);
  const auto t0 = std::chrono::steady_clock::now();
  IblTimings t;
  IblData ibl = compute_ibl(environment, settings, &t, path ? path->run : PrefilterFn());
  const double seconds = seconds_since(t0);
  std::ostringstream what;
  what << "computed SH9, " << ibl.prefiltered.size() << " prefiltered levels (" << settings.face << " px, " << (path ? path->name : "cpu") << ") and the DFG table in "
       << seconds << " s (prefilter " << t.prefilter << " s, DFG " << t.dfg << " s)";
  try {
    make_cache_dir(dir);
    nlohmann::json meta = {{"cache_key", key}, {"data_hash", hex(hash_ibl_data(ibl))}, {"format", kIblFormat},
                           {"samples", settings.samples}, {"prefilter", path ? path->name : "cpu"}, {"dfg_size", settings.dfg_size}, {"dfg_samples", settings.dfg_samples}};
    store_ibl(entry, ibl, meta);
    log << "ibl cache: environment has no ibl: " << what.str() << " -> " << entry.string() << "\n";
  } catch (const std::exception& e) {
    note_not_cached(log, dir, e.what());
  }
  return ibl;
}

std::vector<float> scene_vertex_ao(const Scene& scene, const Mesh& obj_mesh, std::ostream& log) {
  const AoOptions options{128, 0, hardware_threads(), 1.0};  // bake ibl's defaults
  std::ifstream in(scene.mesh.obj, std::ios::binary);
  std::ostringstream bytes;
  bytes << in.rdbuf();
  uint64_t h = hash_string(kAoFormat, 0xcbf29ce484222325ull);
  h = hash_string(bytes.str(), h);
  const int settings[2] = {options.rays, int(options.seed)};
  h = hash_bytes(settings, sizeof settings, hash_bytes(&options.max_distance, sizeof options.max_distance, h));
  const std::string key = hex(h);
  const fs::path dir = ibl_cache_dir(scene), file = dir / ("ao-" + key + ".json");
  std::error_code ec;
  if (fs::exists(file, ec)) {
    try {
      if (read_json_file(file).value("cache_key", "") != key) throw Error(file.string(), "was written for another key");
      return load_vertex_ao(file, scene.mesh.obj, obj_mesh.vertex_count());
    } catch (const std::exception& e) {
      log << "ibl cache: ignoring a broken entry (" << e.what() << "); computing it again\n";
    }
  }
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<float> ao = vertex_ao(obj_mesh, options);
  const double seconds = seconds_since(t0);
  try {
    make_cache_dir(dir);
    nlohmann::json j = vertex_ao_json(ao, scene.mesh.obj, options.rays);
    j["cache_key"] = key;
    write_json_file(file, j);  // atomic (core/json_reader.h)
    log << "ibl cache: mesh has no ao: computed " << ao.size() << " vertices x " << options.rays << " rays in " << seconds
        << " s -> " << file.string() << "\n";
  } catch (const std::exception& e) {
    note_not_cached(log, dir, e.what());
  }
  return ao;
}

}  // namespace envmap
