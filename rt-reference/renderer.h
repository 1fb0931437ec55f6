#pragma once
// Drives the integrator over a film: passes of sample indices over all pixels, tiles shared by
// worker threads, periodic checkpoints. The result depends only on the scene, the seed and the
// sample indices, never on threads, pass sizes or interruptions.
#include <cstdint>
#include <functional>

#include "film.h"
#include "integrator.h"

namespace envmap {

struct RenderJob {
  uint64_t seed = 1;
  int threads = 1;
  int x0 = 0, y0 = 0;            // the film's top-left pixel in the camera image (crops)
  bool progress = false;         // a progress bar (or sparse lines) on stderr
  double checkpoint_seconds = 0; // > 0: call on_checkpoint at most this often, between passes
  std::function<void(const Film&)> on_checkpoint;
  double time_budget = 0;        // > 0: stop after the first pass that ends past it (bench)
};

struct RenderStats {
  double seconds = 0;
  uint64_t rays = 0;         // every intersect and occlusion query, the AOV rays included
  uint64_t camera_rays = 0;  // of which camera rays (AOV rays included)
  uint64_t shadow_rays = 0;  // and occlusion rays; the rest are bounce rays
  uint64_t samples = 0;  // pixel samples taken in this call
};

// A fingerprint of what determines the samples: scene file, mesh, texture, settings.
uint64_t render_hash(const Scene& scene, const RenderSettings& settings);
// Renders film.first + film.done ... film.end - 1 for every pixel (AOVs first if none yet).
RenderStats render_film(const RenderScene& rs, Film& film, const RenderJob& job);
// Sample indices of shard i of n out of spp: [first, end).
void shard_range(uint64_t spp, uint64_t i, uint64_t n, uint64_t& first, uint64_t& end);

}  // namespace envmap
