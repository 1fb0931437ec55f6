#pragma once
// The GGX prefiltered mip chain computed by a fragment shader (shaders/prefilter.frag): the estimator
// of core prefilter_ggx (the same Hammersley GGX samples and lod rule, from prefilter_samples, read
// from the same box mip chain, uploaded as full floats with seamless filtering off so each face is
// clamped at its edges as on the CPU). One draw per level covers its six faces; the result is read
// back, so it is IblData like the CPU's and goes through the same cache and upload.
#include <iosfwd>
#include <string>
#include <vector>

#include "cubemap.h"
#include "ibl_bake.h"
#include "ibl_cache.h"

namespace envmap {

// Level 0 is `cube`; level i has face size cube.size >> i (prefilter_level_count levels). Uses the
// current GL context, or a headless one for the call when none is current. Throws Error("OpenGL"
// or "EGL", ...) when there is no context or a GL step fails. options.threads is unused.
std::vector<CubeMap> gpu_prefilter_ggx(const CubeMap& cube, const PrefilterOptions& options);

// Which prefilter the realtime renderer runs when it computes IBL on load. The GPU by default: even
// on llvmpipe, this machine's software GL, the shader does a fifth to a quarter less work than core's
// loop (process CPU seconds, realtime bench-prefilter on 2 shared cores: 256 px faces 4.0-4.4
// against 5.5-6.8, 128 px 1.04-1.14 against 1.21-1.46), which pays for the 0.1-0.2 s headless
// context it makes when none is current; both spread over the free cores. On a hardware GL it is a
// few draws.
enum class PrefilterDevice { kCpu, kGpu };
PrefilterDevice parse_prefilter_device(const std::string& name);  // cpu | gpu, else Error("--prefilter", ...)
const char* to_string(PrefilterDevice d);
constexpr PrefilterDevice kDefaultPrefilter = PrefilterDevice::kGpu;
// For scene_ibl: nullptr for the CPU (its cache entries are bake ibl's data), else the GPU path.
const PrefilterPath* prefilter_path(PrefilterDevice d);
// scene_ibl with that prefilter; the GPU path falls back to the CPU (and says so on `log`) where no
// GL context can be made or a GL step fails.
IblData scene_ibl_on(const Scene& scene, const CubeMap& environment, PrefilterDevice device, std::ostream& log);

}  // namespace envmap
