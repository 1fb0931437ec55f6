#include "frames.h"

#include <algorithm>
#include <cctype>

#include "error.h"

namespace envmap {

namespace fs = std::filesystem;

static bool has_image_extension(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".tif" || ext == ".tiff" || ext == ".bmp" || ext == ".exr";
}

std::vector<fs::path> list_images(const fs::path& folder) {
  std::vector<fs::path> out;
  std::error_code ec;
  for (fs::directory_iterator it(folder, ec), end; !ec && it != end; it.increment(ec))
    if (it->is_regular_file(ec) && has_image_extension(it->path())) out.push_back(it->path());
  if (ec) throw Error(folder.string(), "cannot list folder: " + ec.message());
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<fs::path> expand_image_inputs(const std::vector<std::string>& inputs) {
  std::vector<fs::path> out;
  for (const auto& in : inputs) {
    std::error_code ec;
    if (fs::is_directory(in, ec)) {
      auto files = list_images(in);
      if (files.empty()) throw Error(in, "folder holds no images (.png .jpg .jpeg .tif .tiff .bmp .exr)");
      out.insert(out.end(), files.begin(), files.end());
    } else if (fs::exists(in, ec)) {
      out.emplace_back(in);
    } else {
      throw Error(in, "no such file or folder");
    }
  }
  return out;
}

}  // namespace envmap
