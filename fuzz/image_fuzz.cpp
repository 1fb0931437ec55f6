// Fuzzes core read_image (OpenImageIO behind the project's checks). The first byte picks the file
// extension and the decode options; the rest is the file.
#include <cmath>
#include <cstdint>

#include "error.h"
#include "fuzz_util.h"
#include "image.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  static const char* kExt[] = {".png", ".exr", ".jpg"};
  const uint8_t sel = data[0];
  auto path = envmap_fuzz::write_file(std::string("input") + kExt[sel % 3], data + 1, size - 1);
  envmap::ReadOptions opt;
  opt.decode_srgb = (sel / 3) % 2 == 0;
  opt.channels = (sel / 6) % 5;  // 0 = as stored, else 1..4
  try {
    envmap::Image img = envmap::read_image(path, opt);
    if (img.width <= 0 || img.height <= 0 || img.pixels.size() != size_t(img.width) * img.height * img.channels)
      __builtin_trap();
    if (opt.channels && img.channels != opt.channels) __builtin_trap();
    for (float v : img.pixels)
      if (!std::isfinite(v)) __builtin_trap();
  } catch (const envmap::Error&) {
  }
  return 0;
}
