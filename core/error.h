#pragma once
// One error type for every user-facing failure: it names the file (or option, or JSON key) and the
// problem, and carries the exit code the program returns. Programs print it as one line.
#include <stdexcept>
#include <string>

namespace envmap {

class Error : public std::runtime_error {
 public:
  Error(const std::string& where, const std::string& problem, int exit_code = 1)
      : std::runtime_error(where.empty() ? problem : where + ": " + problem),
        where_(where), problem_(problem), exit_code_(exit_code) {}
  const std::string& where() const { return where_; }
  const std::string& problem() const { return problem_; }
  int exit_code() const { return exit_code_; }

 private:
  std::string where_, problem_;
  int exit_code_;
};

}  // namespace envmap
