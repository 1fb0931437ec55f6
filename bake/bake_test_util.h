#pragma once
// Test helpers for the bake tests that run the program: a scratch folder, and a run of
// ENVMAP_BIN_DIR/bake with stdout and stderr kept apart (bad-input tests count stderr lines).
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace bake_test {

namespace fs = std::filesystem;

inline fs::path fresh_dir(const std::string& name) {
  fs::path d = fs::temp_directory_path() / ("envmap_bake_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

inline std::string slurp(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

struct RunResult {
  int code = 0;
  std::string out, err;
};

// `args` is a shell fragment (quote paths with '...'); scratch receives the captured streams.
inline RunResult run_bake(const std::string& args, const fs::path& scratch) {
  fs::path o = scratch / "stdout.txt", e = scratch / "stderr.txt";
  std::string cmd = "timeout 300 '" + std::string(ENVMAP_BIN_DIR) + "/bake' " + args + " >'" + o.string() + "' 2>'" + e.string() + "'";
  int rc = std::system(cmd.c_str());
  RunResult r;
  r.code = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  r.out = slurp(o);
  r.err = slurp(e);
  fs::remove(o);
  fs::remove(e);
  return r;
}

inline int line_count(const std::string& s) {
  int n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

}  // namespace bake_test
