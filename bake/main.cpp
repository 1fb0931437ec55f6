// Argument dispatch only: each subcommand registers itself from its own source file.
#include "cli.h"

int main(int argc, char** argv) {
  return envmap::run_program("bake", "turns laparoscope footage into calibrated environment maps and lighting data", argc, argv);
}
