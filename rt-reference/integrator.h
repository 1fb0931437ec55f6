#pragma once
// Unidirectional path tracing with next-event estimation: every delta light and one environment
// sample per vertex, the environment sample combined with BSDF sampling by MIS (balance or power),
// and at the first hit of a coated material extra coat-lobe samples for the environment
// (multi-sample MIS of the three); Russian roulette after three bounces.
#include <cstdint>
#include <memory>
#include <string>

#include <glm/vec3.hpp>

#include "image.h"
#include "lights.h"
#include "mesh.h"
#include "raytrace.h"
#include "sampling.h"
#include "scene.h"

namespace envmap {

struct RenderSettings {
  int max_depth = 8;          // scattering events per path
  bool env_sampling = true;   // false: the environment is reached by BSDF sampling only
  bool cosine_only = false;   // true: paths go on by the cosine lobe alone, never by the coat's
                              // GGX lobe (the bench's "cosine-only" baseline)
  // See PathSampler. `rt-reference render` defaults to kSobol (issue 17); the library keeps
  // kIndependent, because the tests and the bench read variance.RGB as the error of the pixel mean,
  // which only independent samples make true.
  SamplerKind sampler = SamplerKind::kIndependent;
  // How the environment sample and the BSDF sample share a direction. Balance: 1.2-1.5x lower
  // RMSE at equal time than power on the real maps (demo cube, liver cavity; README).
  MisHeuristic mis = MisHeuristic::kBalance;
  // Extra samples of the coat lobe for the environment's direct light at the first hit (each a
  // shadow ray; the path still goes on by its one BSDF sample), weighted with the environment
  // sample and the BSDF sample by multi-sample MIS: this many at a grazing view, fewer where the
  // coat's share of the reflectance is smaller (first_hit_coat_samples). 0: the estimator of
  // before, bit for bit.
  int coat_samples = 8;
};

// "sobol" or "independent"; anything else throws naming the option. to_string gives the name back.
SamplerKind parse_sampler(const std::string& name);
const char* to_string(SamplerKind kind);
// "balance" or "power", the same way (--mis).
MisHeuristic parse_mis(const std::string& name);
const char* to_string(MisHeuristic h);

// One surface's coat and albedo, prepared for shading.
struct SurfaceMaterial {
  Image texture;  // linear RGB; empty (or a mesh without UVs): base_color
  glm::vec3 base_color{0.5f};
  bool has_uvs = false;
  float alpha = 0.15f, eta = 1.38f;
};

// Everything the integrator reads, built once from a scene.
struct RenderScene {
  Scene scene;
  // World space: the liver's triangles, then the enclosure's (if any), in one Embree geometry, so
  // a bounce between them is an ordinary hit. Triangle index >= liver_triangles: the enclosure.
  Mesh mesh;
  uint32_t liver_triangles = 0;
  std::unique_ptr<RayTracer> tracer;
  SurfaceMaterial materials[2];  // the liver's, the enclosure's
  std::unique_ptr<EnvironmentLight> env;
  std::vector<DeltaLight> lights;  // scene.lights, prepared once
  float epsilon = 1e-5f;  // ray offset, scaled to the scene
  RenderSettings settings;
};

// Loads the mesh and the enclosure's (with their scene transforms), textures and environment.
// Errors name the file.
std::unique_ptr<RenderScene> load_render_scene(const Scene& scene, const RenderSettings& settings = {});
// The same from in-memory meshes (tests, bench): world_enclosure is required when the scene has an
// enclosure and refused when it has none.
std::unique_ptr<RenderScene> make_render_scene(const Scene& scene, Mesh world_mesh, const RenderSettings& settings = {},
                                               const Mesh* world_enclosure = nullptr);

struct PathCounters {
  uint64_t rays = 0;    // intersect + occluded queries, all of them
  uint64_t camera = 0;  // of which camera rays (intersect)
  uint64_t shadow = 0;  // and shadow rays (occluded); the rest are bounce rays (intersect)
};

// A camera ray's nearest hit when the caller traced it (in a packet of camera rays).
struct FirstHit {
  bool found = false;
  Hit hit;
};

// Radiance along a camera ray (unguarded: the film rejects non-finite values). With `first`, the
// ray's nearest hit is that one (already traced and counted) instead of being traced here.
glm::vec3 trace_path(const RenderScene& rs, const glm::vec3& origin, const glm::vec3& dir, PathSampler& sampler, PathCounters& counters,
                     const FirstHit* first = nullptr);

// Nearest hits of n <= 16 rays from one origin (a block of camera rays) as one rtcIntersect16
// packet; counted in counters.
void intersect_packet(const RenderScene& rs, const glm::vec3& origin, const glm::vec3* dirs, int n, FirstHit* out,
                      PathCounters& counters);

// First-hit data for the AOVs.
struct SurfaceAov {
  glm::vec3 albedo{0.0f}, normal{0.0f};
  float depth = 0.0f;  // 0: the ray escaped
};
SurfaceAov first_hit_aov(const RenderScene& rs, const glm::vec3& origin, const glm::vec3& dir);

}  // namespace envmap
