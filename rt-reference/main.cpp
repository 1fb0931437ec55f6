// Argument dispatch only: each subcommand registers itself from its own source file.
#include "cli.h"

int main(int argc, char** argv) {
  return envmap::run_program("rt-reference", "Embree path tracer: the global-illumination ground truth, and image comparison", argc, argv);
}
