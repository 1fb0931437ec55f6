// Argument dispatch only: each subcommand registers itself from its own source file.
#include <malloc.h>

#include "cli.h"

int main(int argc, char** argv) {
  // The mosaic allocates and frees many frame- and canvas-sized images. glibc would map each one
  // afresh and unmap it on free, and this VM takes about 11 us per 4 KiB page on first touch: on
  // an 8-frame 1280x720 pan, post-processing took 0.15-0.23 s that way and 0.09-0.10 s with freed
  // memory kept for reuse. Peak resident memory was unchanged by it (30 frames at 1080p: then
  // 729 MB; now about 900 MB, see bake/README.md). (glibc 2.36 takes both settings: a 35 MB
  // block then comes from the heap. A glibc that refuses them only loses the speed.)
  mallopt(M_MMAP_THRESHOLD, 1 << 30);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  return envmap::run_program("bake", "turns laparoscope footage into calibrated environment maps and lighting data", argc, argv);
}
