#pragma once
// Strict reading of JSON objects: every error names the file and the JSON path of the bad key
// ("camera.fov_y_deg: expected a number in (0, 180)"), and keys nobody read are errors.
#include <filesystem>
#include <set>
#include <string>

#include <glm/vec2.hpp>
#include <glm/vec3.hpp>
#include <nlohmann/json.hpp>

namespace envmap {

// Parses text; a syntax error names the file, line and column.
nlohmann::json parse_json_text(const std::string& text, const std::string& file);
nlohmann::json read_json_file(const std::filesystem::path& path);
void write_json_file(const std::filesystem::path& path, const nlohmann::json& j);

class JsonObject {
 public:
  JsonObject(const nlohmann::json& j, std::string file, std::string path);

  bool has(const std::string& key) const;
  // Range checks: lo/hi are inclusive unless the open flags are set.
  double number(const std::string& key, double lo, double hi, bool open_lo = false, bool open_hi = false) const;
  double number_or(const std::string& key, double fallback, double lo, double hi, bool open_lo = false, bool open_hi = false) const;
  int integer(const std::string& key, int lo, int hi) const;
  std::string string(const std::string& key) const;
  std::string string_or(const std::string& key, const std::string& fallback) const;
  glm::vec3 vec3(const std::string& key) const;
  glm::vec3 vec3_or(const std::string& key, const glm::vec3& fallback) const;
  glm::vec3 nonnegative_vec3(const std::string& key) const;
  JsonObject object(const std::string& key) const;
  const nlohmann::json& array(const std::string& key) const;
  const nlohmann::json& raw(const std::string& key) const;

  std::string key_path(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }
  [[noreturn]] void fail(const std::string& key, const std::string& reason) const;
  // Throws on any key not read through this object.
  void finish() const;
  const std::string& file() const { return file_; }

 private:
  const nlohmann::json& get(const std::string& key) const;
  const nlohmann::json& j_;
  std::string file_, path_;
  mutable std::set<std::string> used_;
};

}  // namespace envmap
