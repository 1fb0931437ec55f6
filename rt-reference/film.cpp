#include "film.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>

#include "error.h"

namespace fs = std::filesystem;

namespace envmap {

namespace {

constexpr long double kValueScale = 0x1p40L, kSquareScale = 0x1p60L;
constexpr char kMagic[8] = {'R', 'T', 'A', 'C', 'C', '0', '0', '1'};
constexpr int kAovChannels = 7;

uint64_t fnv1a(const char* data, size_t n, uint64_t h = 0xcbf29ce484222325ull) {
  for (size_t i = 0; i < n; ++i) h = (h ^ uint8_t(data[i])) * 0x100000001b3ull;
  return h;
}

void put_u64(std::string& s, uint64_t v) { s.append(reinterpret_cast<const char*>(&v), 8); }

}  // namespace

Film::Film(const RenderKey& k, uint64_t first_sample, uint64_t end_sample)
    : key(k), first(first_sample), end(end_sample),
      sums(size_t(k.width) * k.height), aov(size_t(k.width) * k.height * kAovChannels, 0.0f) {}

bool Film::add(PixelSums& p, const glm::vec3& L, uint64_t& rejected_count) const {
  for (int c = 0; c < 3; ++c)
    if (!(L[c] >= 0.0f && L[c] <= kMaxSampleRadiance)) {  // also false for NaN
      ++rejected_count;
      return false;
    }
  // In double both products are exact (a float times a power of two; a float squared has at most
  // 48 significant bits), so the only rounding is the one to an integer.
  for (int c = 0; c < 3; ++c) {
    double v = L[c];
    p.value[c] += std::llrint(v * 0x1p40);  // < 2^60 for v <= kMaxSampleRadiance
    double q = v * v * 0x1p60;
    p.square[c] += q < 0x1p62 ? Sum(std::llrint(q)) : Sum(std::nearbyint(q));  // same rounding, int64 fast path
  }
  return true;
}

Image film_image(const Film& film) {
  const int w = film.key.width, h = film.key.height;
  Image img(w, h, 13);
  img.channel_names = {"R", "G", "B", "albedo.R", "albedo.G", "albedo.B", "normal.X", "normal.Y", "normal.Z",
                       "depth.Z", "variance.R", "variance.G", "variance.B"};
  const long double n = film.done;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      size_t i = size_t(y) * w + x;
      const PixelSums& p = film.sums[i];
      for (int c = 0; c < 3; ++c) {
        long double mean = n > 0 ? (long double)p.value[c] / kValueScale / n : 0.0L;
        long double var = 0.0L;
        if (n > 1) {
          long double sq = (long double)p.square[c] / kSquareScale;
          var = std::max(0.0L, (sq - n * mean * mean) / (n - 1)) / n;
        }
        img.at(x, y, c) = float(mean);
        img.at(x, y, 10 + c) = float(var);
      }
      for (int k = 0; k < kAovChannels; ++k) img.at(x, y, 3 + k) = film.aov[i * kAovChannels + k];
    }
  return img;
}

void film_variance_stats(const Film& film, double& mean, double& max) {
  Image img = film_image(film);
  double sum = 0.0;
  max = 0.0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x)
      for (int c = 10; c < 13; ++c) {
        sum += img.at(x, y, c);
        max = std::max(max, double(img.at(x, y, c)));
      }
  mean = sum / (3.0 * img.width * img.height);
}

fs::path state_path(const fs::path& image_path) { return image_path.string() + ".accum"; }

void save_film(const fs::path& path, const Film& f) {
  std::string s(kMagic, 8);
  for (uint64_t v : {uint64_t(f.key.width), uint64_t(f.key.height), f.key.seed, f.key.scene_hash, f.key.spp, f.first,
                     f.end, f.done, f.rejected})
    put_u64(s, v);
  s.append(reinterpret_cast<const char*>(f.sums.data()), f.sums.size() * sizeof(PixelSums));
  s.append(reinterpret_cast<const char*>(f.aov.data()), f.aov.size() * sizeof(float));
  put_u64(s, fnv1a(s.data(), s.size()));
  write_text_file(path, s);
}

Film load_film(const fs::path& path) {
  const std::string name = path.string();
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(name, "cannot open render state (sample sums)");
  std::ostringstream ss;
  ss << in.rdbuf();
  const std::string s = ss.str();
  const size_t header = 8 + 9 * 8;
  if (s.size() < header + 8 || std::memcmp(s.data(), kMagic, 8) != 0) throw Error(name, "not an rt-reference render state");
  uint64_t v[9];
  std::memcpy(v, s.data() + 8, sizeof v);
  if (v[0] < 1 || v[0] > 16384 || v[1] < 1 || v[1] > 16384) throw Error(name, "corrupt render state: bad size");
  size_t pixels = size_t(v[0]) * v[1];
  size_t expect = header + pixels * (sizeof(PixelSums) + kAovChannels * sizeof(float)) + 8;
  if (s.size() != expect) throw Error(name, "corrupt or truncated render state");
  uint64_t sum;
  std::memcpy(&sum, s.data() + s.size() - 8, 8);
  if (sum != fnv1a(s.data(), s.size() - 8)) throw Error(name, "corrupt render state: checksum mismatch");
  RenderKey k{int(v[0]), int(v[1]), v[2], v[3], v[4]};
  Film f(k, v[5], v[6]);
  f.done = v[7];
  f.rejected = v[8];
  std::memcpy(reinterpret_cast<char*>(f.sums.data()), s.data() + header, pixels * sizeof(PixelSums));
  std::memcpy(reinterpret_cast<char*>(f.aov.data()), s.data() + header + pixels * sizeof(PixelSums),
              pixels * kAovChannels * sizeof(float));
  return f;
}

Film merge_films(const std::vector<Film>& films, const std::vector<std::string>& names) {
  if (films.empty()) throw Error("merge", "no shards given");
  const RenderKey& k = films[0].key;
  std::vector<std::pair<uint64_t, size_t>> ranges;
  for (size_t i = 0; i < films.size(); ++i) {
    const Film& f = films[i];
    if (f.key.width != k.width || f.key.height != k.height)
      throw Error(names[i], "image size differs from " + names[0]);
    if (f.key.seed != k.seed || f.key.scene_hash != k.scene_hash || f.key.spp != k.spp)
      throw Error(names[i], "is a shard of a different render (scene, seed, spp or settings) than " + names[0]);
    if (f.done == 0) throw Error(names[i], "shard holds no samples");
    ranges.push_back({f.first, i});
  }
  std::sort(ranges.begin(), ranges.end());
  for (size_t j = 1; j < ranges.size(); ++j) {
    const Film& a = films[ranges[j - 1].second];
    if (a.first + a.done > films[ranges[j].second].first)
      throw Error(names[ranges[j].second], "overlaps the sample indices of " + names[ranges[j - 1].second]);
  }
  Film out(k, films[ranges.front().second].first, 0);
  out.aov = films[0].aov;
  for (const Film& f : films) {
    out.done += f.done;
    out.rejected += f.rejected;
    out.end = std::max(out.end, f.first + f.done);
    for (size_t p = 0; p < out.sums.size(); ++p)
      for (int c = 0; c < 3; ++c) {
        out.sums[p].value[c] += f.sums[p].value[c];
        out.sums[p].square[c] += f.sums[p].square[c];
      }
  }
  return out;
}

}  // namespace envmap
