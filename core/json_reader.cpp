#include "json_reader.h"

#include <cmath>
#include <fstream>
#include <sstream>
#include <system_error>

#include "error.h"
#include "image.h"

namespace fs = std::filesystem;

namespace envmap {

nlohmann::json parse_json_text(const std::string& text, const std::string& file) {
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    // Report the line and column rather than the byte offset.
    size_t line = 1, col = 1;
    for (size_t i = 0; i < std::min(e.byte > 0 ? e.byte - 1 : 0, text.size()); ++i) {
      if (text[i] == '\n') { ++line; col = 1; } else { ++col; }
    }
    throw Error(file, "invalid JSON at line " + std::to_string(line) + ", column " + std::to_string(col));
  } catch (const nlohmann::json::out_of_range&) {
    // The parser throws this (not parse_error) for numbers beyond double, e.g. 1e999.
    throw Error(file, "invalid JSON: a number is out of range");
  }
}

nlohmann::json read_json_file(const fs::path& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw Error(path.string(), "no such file");
  if (fs::is_directory(path, ec)) throw Error(path.string(), "is a directory, expected a JSON file");
  if (!fs::is_regular_file(path, ec)) throw Error(path.string(), "not a regular file (a device or a pipe)");
  auto size = fs::file_size(path, ec);
  if (size == 0) throw Error(path.string(), "empty file (0 bytes)");
  if (size > (64u << 20)) throw Error(path.string(), "JSON file larger than 64 MiB");
  std::ifstream f(path, std::ios::binary);
  if (!f) throw Error(path.string(), "cannot read file");
  std::ostringstream s;
  s << f.rdbuf();
  return parse_json_text(s.str(), path.string());
}

void write_json_file(const fs::path& path, const nlohmann::json& j) { write_text_file(path, j.dump(2) + "\n"); }

JsonObject::JsonObject(const nlohmann::json& j, std::string file, std::string path)
    : j_(j), file_(std::move(file)), path_(std::move(path)) {
  if (!j_.is_object()) throw Error(file_, (path_.empty() ? std::string("top level") : path_) + ": expected an object");
}

void JsonObject::fail(const std::string& key, const std::string& reason) const {
  throw Error(file_, key_path(key) + ": " + reason);
}

bool JsonObject::has(const std::string& key) const { return j_.contains(key); }

const nlohmann::json& JsonObject::get(const std::string& key) const {
  if (!j_.contains(key)) fail(key, "missing");
  used_.insert(key);
  return j_.at(key);
}

const nlohmann::json& JsonObject::raw(const std::string& key) const { return get(key); }

static std::string range_text(double lo, double hi, bool open_lo, bool open_hi) {
  auto fmt = [](double v) {
    if (std::isinf(v)) return std::string(v < 0 ? "-inf" : "inf");
    std::ostringstream s;
    s << v;
    return s.str();
  };
  return std::string(open_lo ? "(" : "[") + fmt(lo) + ", " + fmt(hi) + (open_hi ? ")" : "]");
}

double JsonObject::number(const std::string& key, double lo, double hi, bool open_lo, bool open_hi) const {
  const auto& v = get(key);
  std::string expect = "expected a number in " + range_text(lo, hi, open_lo, open_hi);
  if (!v.is_number()) fail(key, expect);
  double d = v.get<double>();
  if (!std::isfinite(d) || (open_lo ? d <= lo : d < lo) || (open_hi ? d >= hi : d > hi)) fail(key, expect);
  return d;
}

double JsonObject::number_or(const std::string& key, double fallback, double lo, double hi, bool open_lo, bool open_hi) const {
  return has(key) ? number(key, lo, hi, open_lo, open_hi) : fallback;
}

int JsonObject::integer(const std::string& key, int lo, int hi) const {
  const auto& v = get(key);
  if (!v.is_number_integer() || v.get<long long>() < lo || v.get<long long>() > hi)
    fail(key, "expected an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
  return v.get<int>();
}

std::string JsonObject::string(const std::string& key) const {
  const auto& v = get(key);
  if (!v.is_string() || v.get<std::string>().empty()) fail(key, "expected a non-empty string");
  return v.get<std::string>();
}

std::string JsonObject::string_or(const std::string& key, const std::string& fallback) const {
  return has(key) ? string(key) : fallback;
}

glm::vec3 JsonObject::vec3(const std::string& key) const {
  const auto& v = get(key);
  if (!v.is_array() || v.size() != 3) fail(key, "expected an array of 3 numbers");
  glm::vec3 r;
  for (int i = 0; i < 3; ++i) {
    if (!v[i].is_number() || !std::isfinite(v[i].get<double>())) fail(key, "expected an array of 3 numbers");
    r[i] = v[i].get<float>();
    if (!std::isfinite(r[i])) fail(key, "expected an array of 3 numbers within float range");  // 1e300 -> inf
  }
  return r;
}

glm::vec3 JsonObject::vec3_or(const std::string& key, const glm::vec3& fallback) const {
  return has(key) ? vec3(key) : fallback;
}

glm::vec3 JsonObject::nonnegative_vec3(const std::string& key) const {
  glm::vec3 v = vec3(key);
  if (v.x < 0 || v.y < 0 || v.z < 0) fail(key, "expected 3 non-negative numbers");
  return v;
}

JsonObject JsonObject::object(const std::string& key) const {
  const auto& v = get(key);
  if (!v.is_object()) fail(key, "expected an object");
  return JsonObject(v, file_, key_path(key));
}

const nlohmann::json& JsonObject::array(const std::string& key) const {
  const auto& v = get(key);
  if (!v.is_array()) fail(key, "expected an array");
  return v;
}

void JsonObject::finish() const {
  for (auto it = j_.begin(); it != j_.end(); ++it)
    if (!used_.count(it.key())) fail(it.key(), "unknown key");
}

}  // namespace envmap
