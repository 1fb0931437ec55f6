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

// Which prefilter the realtime renderer runs when it computes IBL on load. kAuto: the GPU where GL
// is hardware, the CPU on a software rasteriser: on llvmpipe the shader costs as much CPU time as
// core's loop (both about 1 s of work at 128 px faces, 4 s at 256 px on this 2-core machine), and
// the CPU path needs no context and shares its cache entries with bake ibl's data.
enum class PrefilterDevice { kCpu, kGpu, kAuto };
PrefilterDevice parse_prefilter_device(const std::string& name);  // cpu | gpu | auto, else Error("--prefilter", ...)
const char* to_string(PrefilterDevice d);
constexpr PrefilterDevice kDefaultPrefilter = PrefilterDevice::kAuto;
// Mesa's CPU rasterisers (llvmpipe, softpipe), by GL_RENDERER.
bool is_software_renderer(const std::string& gl_renderer);
// For scene_ibl: nullptr for the CPU (its cache entries are bake ibl's data), else the GPU path.
const PrefilterPath* prefilter_path(PrefilterDevice d);
// scene_ibl with that prefilter; the GPU path falls back to the CPU (and says so on `log`) where no
// GL context can be made or a GL step fails. kAuto first takes either path's cache entry, and only
// on a miss makes a context to see which GL it has.
IblData scene_ibl_on(const Scene& scene, const CubeMap& environment, PrefilterDevice device, std::ostream& log);

}  // namespace envmap
