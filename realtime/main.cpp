// Argument dispatch only: each subcommand registers itself from its own source file.
#include "cli.h"

int main(int argc, char** argv) {
  return envmap::run_program("realtime", "OpenGL renderer: local, seed (thesis) and physically based environment lighting", argc, argv);
}
