#pragma once
// The command-line conventions every program follows: `prog SUBCOMMAND [options] [inputs]`,
// `--help` everywhere, `--name value` options, declared flags without values, unknown options
// rejected, and every Error printed as one line with its exit code.
//
// Subcommands register themselves from their own source file:
//   static envmap::CommandRegistration reg{{"synth", "one-line summary", "usage text", {"--chessboard"}, run_synth}};
#include <functional>
#include <map>
#include <set>
#include <string>
#include <vector>

namespace envmap {

class Args {
 public:
  Args(std::string command, const std::vector<std::string>& argv, const std::set<std::string>& flags);

  const std::vector<std::string>& positional() const { return positional_; }
  bool flag(const std::string& name) const;  // a declared valueless flag
  bool has(const std::string& name) const;
  std::string get(const std::string& name, const std::string& fallback) const;
  std::string require(const std::string& name) const;
  double get_double(const std::string& name, double fallback, double lo, double hi) const;
  long long get_int(const std::string& name, long long fallback, long long lo, long long hi) const;
  // An on|off switch; anything else throws an Error naming the option.
  bool get_on_off(const std::string& name, bool fallback) const;
  // Throws on options nobody asked for: call after reading every option.
  void finish() const;
  const std::string& command() const { return command_; }

 private:
  std::string command_;
  std::vector<std::string> positional_;
  std::map<std::string, std::string> options_;
  std::set<std::string> flags_set_;
  mutable std::set<std::string> used_;
};

struct Command {
  std::string name;
  std::string summary;
  std::string usage;               // printed by --help
  std::set<std::string> flags;     // valueless options
  std::function<int(Args&)> run;
};

struct CommandRegistration {
  explicit CommandRegistration(Command c);
};

// Dispatches argv[1] to a registered subcommand. Returns the exit code.
int run_program(const std::string& program, const std::string& description, int argc, char** argv);

// Worker threads: --threads T, 0 or absent = all hardware threads.
int thread_count(const Args& args);

}  // namespace envmap
