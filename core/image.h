#pragma once
// Image I/O through OpenImageIO. In memory every image is linear float, interleaved.
// 8/16-bit files (PNG, JPEG) are sRGB on disk and decoded on read; EXR stays as stored.
// Every write is atomic: a temporary file in the same folder, then a rename.
#include <filesystem>
#include <string>
#include <vector>

#include <glm/vec3.hpp>

namespace envmap {

struct Image {
  int width = 0, height = 0, channels = 0;
  std::vector<float> pixels;                // width * height * channels, row 0 at the top
  std::vector<std::string> channel_names;   // empty: R, G, B, A by count

  Image() = default;
  Image(int w, int h, int c, float fill = 0.0f)
      : width(w), height(h), channels(c), pixels(size_t(w) * h * c, fill) {}
  bool empty() const { return pixels.empty(); }
  size_t index(int x, int y, int c = 0) const { return (size_t(y) * width + x) * channels + c; }
  float& at(int x, int y, int c = 0) { return pixels[index(x, y, c)]; }
  float at(int x, int y, int c = 0) const { return pixels[index(x, y, c)]; }
  // Inline: the path tracer's map and texture lookups take four of these each.
  glm::vec3 rgb(int x, int y) const {
    const float* p = &pixels[index(x, y)];
    return channels >= 3 ? glm::vec3(p[0], p[1], p[2]) : glm::vec3(p[0]);
  }
  void set_rgb(int x, int y, const glm::vec3& v);
  // Bilinear lookup at continuous coordinates (pixel centres at +0.5), clamped at the borders.
  glm::vec3 bilinear_rgb(float x, float y) const;
};

// The largest image any tool accepts, checked against the header before allocating.
constexpr long long kMaxImageSide = 16384;
constexpr long long kMaxImagePixels = 1LL << 27;

struct ReadOptions {
  bool decode_srgb = true;  // integer files are sRGB: convert to linear
  int channels = 0;         // 0 = as stored; otherwise drop or replicate to this count
};

Image read_image(const std::filesystem::path& path, const ReadOptions& options = {});

struct WriteOptions {
  bool half = false;  // EXR: 16-bit float channels instead of 32-bit
};

// .exr: linear float. .png/.jpg: sRGB-encoded 8-bit, clamped to [0,1].
void write_image(const std::filesystem::path& path, const Image& image, const WriteOptions& options = {});

// Atomic text write (JSON summaries, CSV).
void write_text_file(const std::filesystem::path& path, const std::string& text);

// A temporary name next to `path`, keeping its extension so that writers pick the format.
std::filesystem::path temp_path_for(const std::filesystem::path& path);

// Checks that the folder of `path` exists and is writable, before any long computation.
void require_writable_parent(const std::filesystem::path& path);

}  // namespace envmap
