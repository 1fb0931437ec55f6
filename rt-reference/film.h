#pragma once
// The film: exact per-pixel sums of the samples. Each sample's radiance is rounded once to a
// fixed-point integer (2^-40 for the value, 2^-60 for its square) and summed in 128-bit integers.
// Integer addition is associative, so any split of the sample indices (threads, passes, shards,
// checkpoints) yields bit-identical sums, and merging shards is exact.
//
// The state file (OUT.exr.accum beside the image) holds those sums for --shard/merge and
// --checkpoint/--resume.
#include <cstdint>
#include <filesystem>
#include <new>
#include <string>
#include <vector>

#include <glm/vec3.hpp>

#include "image.h"

namespace envmap {

using Sum = __int128;

// Radiance above this, negative or non-finite is a broken sample: it is counted and adds zero.
constexpr float kMaxSampleRadiance = 1e6f;

struct PixelSums {
  Sum value[3] = {0, 0, 0};
  Sum square[3] = {0, 0, 0};
};

// Storage on 64-byte (cache line) boundaries. The film's: a row of an even width and a 16-pixel
// tile's span in it (16 x 96 bytes) then start on a line, so two workers on neighbouring tiles,
// which the pool hands out together, never write to one line.
template <class T>
struct CacheLineAllocator {
  using value_type = T;
  CacheLineAllocator() = default;
  template <class U>
  CacheLineAllocator(const CacheLineAllocator<U>&) {}
  T* allocate(size_t n) { return static_cast<T*>(::operator new(n * sizeof(T), std::align_val_t(64))); }
  void deallocate(T* p, size_t) { ::operator delete(p, std::align_val_t(64)); }
  template <class U>
  bool operator==(const CacheLineAllocator<U>&) const { return true; }
  template <class U>
  bool operator!=(const CacheLineAllocator<U>&) const { return false; }
};

// What a render is: two renders with equal keys draw the same samples.
struct RenderKey {
  int width = 0, height = 0;
  uint64_t seed = 0;
  uint64_t scene_hash = 0;  // scene file, mesh, texture and settings
  uint64_t spp = 0;         // the whole render's samples per pixel
};

struct Film {
  RenderKey key;
  uint64_t first = 0, end = 0;  // this film's sample indices: [first, end)
  uint64_t done = 0;            // samples taken per pixel, from `first`
  uint64_t rejected = 0;
  std::vector<PixelSums, CacheLineAllocator<PixelSums>> sums;
  // First-hit AOVs through the pixel centres: albedo RGB, normal XYZ, depth.
  std::vector<float> aov;

  Film() = default;
  Film(const RenderKey& k, uint64_t first_sample, uint64_t end_sample);
  PixelSums& at(int x, int y) { return sums[size_t(y) * key.width + x]; }
  // Adds one sample; false (and counted) when it was rejected.
  bool add(PixelSums& p, const glm::vec3& radiance, uint64_t& rejected_count) const;
};

// The 13-channel EXR of the contract: R G B, albedo.*, normal.*, depth.Z, variance.*.
Image film_image(const Film& film);
// Mean and max over pixels of the per-channel variance of the pixel mean.
void film_variance_stats(const Film& film, double& mean, double& max);

std::filesystem::path state_path(const std::filesystem::path& image_path);
void save_film(const std::filesystem::path& path, const Film& film);  // atomic
Film load_film(const std::filesystem::path& path);
// Sums disjoint films of one render. Errors name the offending file.
Film merge_films(const std::vector<Film>& films, const std::vector<std::string>& names);

}  // namespace envmap
