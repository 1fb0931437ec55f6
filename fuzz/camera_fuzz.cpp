// Fuzzes the camera-file reader: core read_intrinsics on the input written to camera.json.
#include <cmath>
#include <cstdint>

#include "error.h"
#include "fuzz_util.h"
#include "intrinsics.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  auto path = envmap_fuzz::write_file("camera.json", data, size);
  try {
    envmap::Intrinsics k = envmap::read_intrinsics(path);
    // What the reader promises (core/intrinsics.h).
    if (!(k.width > 0 && k.height > 0 && k.fx > 0 && k.fy > 0 && std::isfinite(k.fx) && std::isfinite(k.fy)))
      __builtin_trap();
    if (!(k.cx >= 0 && k.cx <= k.width && k.cy >= 0 && k.cy <= k.height)) __builtin_trap();
    for (double d : k.distortion)
      if (!std::isfinite(d)) __builtin_trap();
  } catch (const envmap::Error&) {
  }
  return 0;
}
