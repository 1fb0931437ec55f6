#pragma once
// Helpers for the end-to-end tests: run a program of ENVMAP_BIN_DIR, see whether a subcommand is
// built, and a scratch folder per test.
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

namespace e2e {

namespace fs = std::filesystem;

inline const fs::path kBin = ENVMAP_BIN_DIR;
inline const fs::path kSource = ENVMAP_SOURCE_DIR;

inline std::string quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

struct Result {
  int code = -1;       // exit status; -1 when killed by a signal
  std::string output;  // stdout and stderr together
};

// Runs `command` (a shell line) under a timeout; stderr is folded into the output.
inline Result run(const std::string& command, int timeout_s = 300) {
  Result r;
  std::string line = "timeout " + std::to_string(timeout_s) + " " + command + " 2>&1";
  FILE* p = popen(line.c_str(), "r");
  if (!p) return r;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) r.output.append(buf, n);
  int status = pclose(p);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

inline std::string bin(const std::string& program) { return quote((kBin / program).string()); }

// Whether `program --help` lists `command` (the same check as ./envmap's has()).
inline bool has_command(const std::string& program, const std::string& command) {
  Result r = run(bin(program) + " --help", 30);
  return r.output.find("\n  " + command + " ") != std::string::npos;
}

// A fresh scratch folder named after the running test.
inline fs::path scratch() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  fs::path d = fs::temp_directory_path() / ("envmap_e2e_" + std::to_string(::getpid())) /
               (std::string(info->test_suite_name()) + "." + info->name());
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

}  // namespace e2e

#define E2E_REQUIRE(program, command)                                                         \
  do {                                                                                        \
    if (!e2e::has_command(program, command))                                                  \
      GTEST_SKIP() << program " " command " is not built yet (not in " program " --help)";    \
  } while (0)
