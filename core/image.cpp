#include "image.h"

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <system_error>

#include <fcntl.h>
#include <unistd.h>

#include <OpenEXR/openexr.h>
#include <OpenImageIO/imageio.h>

#include "color.h"
#include "error.h"

namespace fs = std::filesystem;

namespace envmap {

void Image::set_rgb(int x, int y, const glm::vec3& v) {
  float* p = &pixels[index(x, y)];
  for (int c = 0; c < std::min(channels, 3); ++c) p[c] = v[c];
}

glm::vec3 Image::bilinear_rgb(float fx, float fy) const {
  if (!std::isfinite(fx) || !std::isfinite(fy)) fx = fy = 0.5f;  // a NaN would index out of bounds
  fx = std::clamp(fx - 0.5f, 0.0f, float(width - 1));
  fy = std::clamp(fy - 0.5f, 0.0f, float(height - 1));
  int x0 = int(fx), y0 = int(fy);
  int x1 = std::min(x0 + 1, width - 1), y1 = std::min(y0 + 1, height - 1);
  float tx = fx - x0, ty = fy - y0;
  glm::vec3 a = rgb(x0, y0) * (1 - tx) + rgb(x1, y0) * tx;
  glm::vec3 b = rgb(x0, y1) * (1 - tx) + rgb(x1, y1) * tx;
  return a * (1 - ty) + b * ty;
}

static bool is_integer_format(const OIIO::TypeDesc& t) {
  return t.basetype != OIIO::TypeDesc::FLOAT && t.basetype != OIIO::TypeDesc::HALF &&
         t.basetype != OIIO::TypeDesc::DOUBLE;
}

// OpenEXR's C++ header reader (used by OIIO) allocates each attribute at whatever size the file
// claims, and misparses on from a malformed channel list: a 400-byte file can make it clear
// gigabytes. OpenEXRCore's reader validates the headers against the file first (fuzzed upstream),
// so an EXR must pass it before OIIO opens it.
static thread_local std::string exr_core_message;
static void check_exr_header(const fs::path& path, uintmax_t file_size) {
  unsigned char magic[4] = {0, 0, 0, 0};
  std::ifstream(path, std::ios::binary).read(reinterpret_cast<char*>(magic), 4);
  if (!(magic[0] == 0x76 && magic[1] == 0x2f && magic[2] == 0x31 && magic[3] == 0x01)) return;
  exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
  init.max_image_width = int(kMaxImageSide);
  init.max_image_height = int(kMaxImageSide);
  init.error_handler_fn = [](exr_const_context_t, exr_result_t, const char* msg) { exr_core_message = msg ? msg : ""; };
  exr_core_message.clear();
  exr_context_t ctx = nullptr;
  exr_result_t rv = exr_start_read(&ctx, path.c_str(), &init);
  if (ctx) exr_finish(&ctx);
  if (rv != EXR_ERR_SUCCESS) {
    std::string msg = exr_core_message.empty() ? exr_get_default_error_message(rv) : exr_core_message;
    std::replace(msg.begin(), msg.end(), '\n', ' ');
    throw Error(path.string(), "corrupt EXR header: " + msg);
  }
  // OpenEXRCore does not stop everything the C++ reader trips on: every attribute must lie inside
  // the file, and a channel list must end where its size says (the C++ reader reads it up to its
  // terminating empty name, whatever the size, and then misreads the rest of the header).
  std::ifstream f(path, std::ios::binary);
  f.seekg(8);
  auto read_string = [&](std::string& out) {
    out.clear();
    for (int c; (c = f.get()) != EOF;) {
      if (c == 0) return true;
      if (out.size() >= 255) return false;
      out += char(c);
    }
    return false;
  };
  std::string name, type;
  while (read_string(name) && !name.empty() && read_string(type)) {
    unsigned char b[4];
    if (!f.read(reinterpret_cast<char*>(b), 4)) break;
    const uint32_t size = uint32_t(b[0]) | uint32_t(b[1]) << 8 | uint32_t(b[2]) << 16 | uint32_t(b[3]) << 24;
    if (type.empty() || uintmax_t(f.tellg()) + size > file_size)
      throw Error(path.string(), "corrupt EXR header: attribute '" + name + "' runs past the end of the file");
    if (type != "chlist") {
      f.seekg(size, std::ios::cur);
      continue;
    }
    const std::streamoff end = f.tellg() + std::streamoff(size);
    std::string channel;
    while (read_string(channel) && !channel.empty()) f.seekg(16, std::ios::cur);
    if (!f || f.tellg() != end)
      throw Error(path.string(), "corrupt EXR header: the channel list does not end where its size says");
  }  // the first header only: further parts of a multi-part file are left to OpenEXRCore
}

// A truncated PNG makes libpng print its own line to stderr before OIIO reports it: walk the chunks
// first (lengths only, no CRC) and refuse a file that ends before its IEND chunk.
static void check_png_structure(const fs::path& path, uintmax_t file_size) {
  std::ifstream f(path, std::ios::binary);
  unsigned char b[8];
  if (!f.read(reinterpret_cast<char*>(b), 8) || std::string(reinterpret_cast<char*>(b), 8) != "\x89PNG\r\n\x1a\n") return;
  for (uintmax_t pos = 8;;) {
    if (!f.read(reinterpret_cast<char*>(b), 8)) throw Error(path.string(), "truncated PNG (it ends before its IEND chunk)");
    const uintmax_t length = uintmax_t(b[0]) << 24 | uintmax_t(b[1]) << 16 | uintmax_t(b[2]) << 8 | b[3];
    const std::string type(reinterpret_cast<char*>(b) + 4, 4);
    if (pos + 12 + length > file_size)
      throw Error(path.string(), "truncated PNG (chunk " + type + " runs past the end of the file)");
    if (type == "IEND") return;
    pos += 12 + length;
    f.seekg(std::streamoff(pos));
  }
}

Image read_image(const fs::path& path, const ReadOptions& options) {
  const std::string name = path.string();
  std::error_code ec;
  if (!fs::exists(path, ec)) throw Error(name, "no such file");
  if (fs::is_directory(path, ec)) throw Error(name, "is a directory, expected an image file");
  if (!fs::is_regular_file(path, ec)) throw Error(name, "not a regular file (a device or a pipe)");
  const uintmax_t file_size = fs::file_size(path, ec);
  if (file_size == 0) throw Error(name, "empty file (0 bytes)");
  check_exr_header(path, file_size);
  check_png_structure(path, file_size);

  // Only the reader the extension names: ImageInput::open would otherwise hand a file it cannot
  // read to every format OIIO knows (video, camera raw, DICOM...), slow and a wide attack surface.
  auto in = OIIO::ImageInput::create(name);
  if (!in) {
    std::string msg = OIIO::geterror();
    std::replace(msg.begin(), msg.end(), '\n', ' ');
    throw Error(name, "cannot open image: " + (msg.empty() ? "unsupported format '" + path.extension().string() + "'" : msg));
  }
  OIIO::ImageSpec opened;
  if (!in->open(name, opened)) {
    std::string msg = in->geterror();
    if (msg.empty()) msg = OIIO::geterror();
    if (msg.empty()) msg = "not a readable image";
    std::replace(msg.begin(), msg.end(), '\n', ' ');
    throw Error(name, "cannot open image: " + msg);
  }
  const OIIO::ImageSpec& spec = in->spec();
  if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0)
    throw Error(name, "image has no pixels");
  if (spec.width > kMaxImageSide || spec.height > kMaxImageSide ||
      (long long)spec.width * spec.height > kMaxImagePixels)
    throw Error(name, "image is " + std::to_string(spec.width) + "x" + std::to_string(spec.height) +
                          ", larger than the supported " + std::to_string(kMaxImageSide) + " per side");
  if (spec.depth > 1) throw Error(name, "volume images are not supported");
  // The pixel limit alone would let a header with thousands of channels ask for terabytes.
  if ((long long)spec.width * spec.height * spec.nchannels > 4 * kMaxImagePixels)
    throw Error(name, "image has " + std::to_string(spec.nchannels) + " channels of " + std::to_string(spec.width) + "x" +
                          std::to_string(spec.height) + ", more data than the supported " + std::to_string(4 * kMaxImagePixels) + " values");

  Image img(spec.width, spec.height, spec.nchannels);
  for (int c = 0; c < spec.nchannels; ++c) img.channel_names.push_back(spec.channel_name(c));
  if (!in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, img.pixels.data())) {
    std::string msg = in->geterror();
    std::replace(msg.begin(), msg.end(), '\n', ' ');
    throw Error(name, "corrupt or truncated image: " + (msg.empty() ? std::string("read failed") : msg));
  }
  if (in->has_error()) {  // e.g. libjpeg's "Premature end of JPEG file": grey-filled, yet read_image succeeded
    std::string msg = in->geterror();
    std::replace(msg.begin(), msg.end(), '\n', ' ');
    throw Error(name, "corrupt or truncated image: " + msg);
  }
  in->close();
  // OIIO fills truncated files with zeros on some formats and only warns; reject non-finite data.
  for (float v : img.pixels)
    if (!std::isfinite(v)) throw Error(name, "image contains NaN or infinite values");

  if (options.decode_srgb && is_integer_format(spec.format)) {
    int colour = std::min(img.channels, 3);
    if (img.channels == 2) colour = 1;  // grey + alpha
    for (size_t i = 0; i < img.pixels.size(); ++i)
      if (int(i % img.channels) < colour) img.pixels[i] = srgb_to_linear(img.pixels[i]);
  }
  if (options.channels > 0 && options.channels != img.channels) {
    Image out(img.width, img.height, options.channels);
    for (int y = 0; y < img.height; ++y)
      for (int x = 0; x < img.width; ++x)
        for (int c = 0; c < options.channels; ++c) {
          float v;
          const bool grey = img.channels <= 2;  // grey or grey + alpha
          if (c == 3) v = img.channels == 2 ? img.at(x, y, 1) : img.channels >= 4 ? img.at(x, y, 3) : 1.0f;
          else if (grey) v = img.at(x, y, 0);    // grey replicated to RGB
          else if (c < img.channels) v = img.at(x, y, c);
          else v = 0.0f;
          out.at(x, y, c) = v;
        }
    return out;
  }
  return img;
}

fs::path temp_path_for(const fs::path& path) {
  static std::atomic<int> counter{0};
  fs::path dir = path.parent_path();
  std::string tmp = "." + path.stem().string() + ".tmp" + std::to_string(getpid()) + "_" +
                    std::to_string(counter++) + path.extension().string();
  return dir.empty() ? fs::path(tmp) : dir / tmp;
}

void require_writable_parent(const fs::path& path) {
  fs::path dir = path.parent_path();
  if (dir.empty()) dir = ".";
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw Error(path.string(), "output folder " + dir.string() + " does not exist");
  // access() says yes to root everywhere (even /proc, read-only bind mounts aside): create a file.
  const fs::path probe = temp_path_for(dir / ".write_probe");
  const int fd = ::open(probe.c_str(), O_WRONLY | O_CREAT | O_EXCL, 0600);
  if (fd < 0) throw Error(path.string(), "output folder " + dir.string() + " is not writable: " + std::strerror(errno));
  ::close(fd);
  ::unlink(probe.c_str());
  if (fs::is_directory(path, ec)) throw Error(path.string(), "is a directory, expected a file name");
}

static void commit_temp(const fs::path& tmp, const fs::path& path) {
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw Error(path.string(), "cannot write: " + ec.message());
  }
}

void write_image(const fs::path& path, const Image& image, const WriteOptions& options) {
  const std::string name = path.string();
  if (image.empty()) throw Error(name, "refusing to write an empty image");
  require_writable_parent(path);
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  const bool hdr = ext == ".exr" || ext == ".hdr";
  if (!hdr && ext != ".png" && ext != ".jpg" && ext != ".jpeg")
    throw Error(name, "unsupported image extension '" + ext + "' (use .exr or .png)");

  fs::path tmp = temp_path_for(path);
  auto out = OIIO::ImageOutput::create(tmp.string());
  if (!out) throw Error(name, "no image writer for this extension");

  OIIO::TypeDesc type = hdr ? (options.half ? OIIO::TypeDesc::HALF : OIIO::TypeDesc::FLOAT) : OIIO::TypeDesc::UINT8;
  OIIO::ImageSpec spec(image.width, image.height, image.channels, type);
  if (!image.channel_names.empty()) spec.channelnames = image.channel_names;
  if (hdr) spec.attribute("compression", "zip");
  if (hdr) spec.attribute("DateTime", "");  // no capture time: the same pixels give the same bytes

  std::vector<float> encoded;
  const float* data = image.pixels.data();
  if (!hdr) {
    encoded = image.pixels;
    int colour = image.channels == 2 ? 1 : std::min(image.channels, 3);
    for (size_t i = 0; i < encoded.size(); ++i) {
      float v = encoded[i];
      if (!std::isfinite(v)) v = 0.0f;
      encoded[i] = int(i % image.channels) < colour ? linear_to_srgb(v) : std::clamp(v, 0.0f, 1.0f);
    }
    data = encoded.data();
  }
  bool ok = out->open(tmp.string(), spec) && out->write_image(OIIO::TypeDesc::FLOAT, data) && out->close();
  if (!ok) {
    std::string msg = out->geterror();
    std::error_code ec;
    fs::remove(tmp, ec);
    throw Error(name, "cannot write image: " + msg);
  }
  commit_temp(tmp, path);
}

void write_text_file(const fs::path& path, const std::string& text) {
  require_writable_parent(path);
  fs::path tmp = temp_path_for(path);
  {
    std::ofstream f(tmp, std::ios::binary);
    f << text;
    f.flush();
    if (!f) {
      std::error_code ec;
      fs::remove(tmp, ec);
      throw Error(path.string(), "cannot write file");
    }
  }
  commit_temp(tmp, path);
}

}  // namespace envmap
