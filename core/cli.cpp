#include "cli.h"

#include <cmath>
#include <cstdlib>
#include <iostream>
#include <thread>

#include "error.h"

namespace envmap {

static std::vector<Command>& registry() {
  static std::vector<Command> commands;
  return commands;
}

CommandRegistration::CommandRegistration(Command c) { registry().push_back(std::move(c)); }

Args::Args(std::string command, const std::vector<std::string>& argv, const std::set<std::string>& flags)
    : command_(std::move(command)), flags_set_(flags) {
  for (size_t i = 0; i < argv.size(); ++i) {
    const std::string& a = argv[i];
    if (a.size() > 2 && a.compare(0, 2, "--") == 0) {
      std::string name = a, value;
      size_t eq = a.find('=');
      if (eq != std::string::npos) {
        name = a.substr(0, eq);
        value = a.substr(eq + 1);
      } else if (flags.count(a)) {
        value = "1";
      } else {
        if (i + 1 >= argv.size()) throw Error(a, "option needs a value");
        value = argv[++i];
      }
      if (options_.count(name)) throw Error(name, "option given twice");
      options_[name] = value;
    } else {
      positional_.push_back(a);
    }
  }
}

bool Args::flag(const std::string& name) const {
  used_.insert(name);
  return options_.count(name) && options_.at(name) != "0";
}

bool Args::has(const std::string& name) const {
  used_.insert(name);
  return options_.count(name) > 0;
}

std::string Args::get(const std::string& name, const std::string& fallback) const {
  used_.insert(name);
  auto it = options_.find(name);
  return it == options_.end() ? fallback : it->second;
}

bool Args::get_on_off(const std::string& name, bool fallback) const {
  const std::string v = get(name, fallback ? "on" : "off");
  if (v != "on" && v != "off") throw Error(name, "expected on or off, got '" + v + "'");
  return v == "on";
}

std::string Args::require(const std::string& name) const {
  used_.insert(name);
  auto it = options_.find(name);
  if (it == options_.end() || it->second.empty()) throw Error(name, "required option is missing");
  return it->second;
}

double Args::get_double(const std::string& name, double fallback, double lo, double hi) const {
  std::string v = get(name, "");
  if (v.empty()) return fallback;
  char* end = nullptr;
  double d = std::strtod(v.c_str(), &end);
  if (end == v.c_str() || *end || !std::isfinite(d) || d < lo || d > hi)
    throw Error(name, "expected a number in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got '" + v + "'");
  return d;
}

long long Args::get_int(const std::string& name, long long fallback, long long lo, long long hi) const {
  std::string v = get(name, "");
  if (v.empty()) return fallback;
  char* end = nullptr;
  errno = 0;
  long long d = std::strtoll(v.c_str(), &end, 10);
  if (end == v.c_str() || *end || errno || d < lo || d > hi)
    throw Error(name, "expected an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got '" + v + "'");
  return d;
}

void Args::finish() const {
  for (const auto& [name, value] : options_)
    if (!used_.count(name)) throw Error(name, "unknown option for '" + command_ + "' (see --help)");
}

int thread_count(const Args& args) {
  long long t = args.get_int("--threads", 0, 0, 1024);
  if (t == 0) t = std::max(1u, std::thread::hardware_concurrency());
  return int(t);
}

static void print_overview(const std::string& program, const std::string& description) {
  std::cout << program << ": " << description << "\n\nUsage: " << program << " COMMAND [options]\n\nCommands:\n";
  for (const auto& c : registry()) std::cout << "  " << c.name << std::string(c.name.size() < 12 ? 12 - c.name.size() : 1, ' ') << c.summary << "\n";
  std::cout << "\nRun '" << program << " COMMAND --help' for the options of one command.\n";
}

int run_program(const std::string& program, const std::string& description, int argc, char** argv) {
  if (argc < 2 || std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h" || std::string(argv[1]) == "help") {
    print_overview(program, description);
    return argc < 2 ? 1 : 0;
  }
  const std::string name = argv[1];
  const Command* cmd = nullptr;
  for (const auto& c : registry())
    if (c.name == name) cmd = &c;
  if (!cmd) {
    std::cerr << program << ": error: unknown command '" << name << "' (run '" << program << " --help')\n";
    return 1;
  }
  std::vector<std::string> rest(argv + 2, argv + argc);
  for (const auto& a : rest)
    if (a == "--help" || a == "-h") {
      std::cout << "Usage: " << program << " " << cmd->name << " " << cmd->usage << "\n";
      return 0;
    }
  try {
    Args args(cmd->name, rest, cmd->flags);
    return cmd->run(args);
  } catch (const Error& e) {
    std::cerr << program << " " << name << ": error: " << e.what() << "\n";
    return e.exit_code();
  } catch (const std::bad_alloc&) {
    std::cerr << program << " " << name << ": error: out of memory\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << program << " " << name << ": error: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace envmap
