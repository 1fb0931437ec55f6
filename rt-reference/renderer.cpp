#include "renderer.h"

#include <algorithm>
#include <cmath>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <exception>
#include <cstdio>
#include <fstream>
#include <mutex>
#include <sstream>
#include <thread>
#include <utility>

#include <unistd.h>

#include <glm/trigonometric.hpp>

namespace envmap {

namespace {

using Clock = std::chrono::steady_clock;

double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

uint64_t hash_bytes(const std::string& s, uint64_t h) {
  for (unsigned char c : s) h = (h ^ c) * 0x100000001b3ull;
  return h;
}

uint64_t hash_file(const std::filesystem::path& p, uint64_t h) {
  if (p.empty()) return h;
  std::ifstream f(p, std::ios::binary);
  std::ostringstream ss;
  ss << f.rdbuf();
  return hash_bytes(ss.str(), hash_bytes(p.filename().string(), h));
}

constexpr int kTile = 16;

// Camera::ray_direction with its basis computed once: the same operations, so the same bits.
struct CameraRays {
  explicit CameraRays(const Camera& c)
      : f(c.forward()), r(c.right()), u(c.true_up()), t(std::tan(glm::radians(c.fov_y_deg) * 0.5f)), aspect(c.aspect()),
        w(float(c.width)), h(float(c.height)) {}
  glm::vec3 operator()(float px, float py) const {
    float sx = (2.0f * px / w - 1.0f) * t * aspect;
    float sy = (1.0f - 2.0f * py / h) * t;
    return glm::normalize(f + sx * r + sy * u);
  }
  glm::vec3 f, r, u;
  float t, aspect, w, h;
};

// One set of worker threads for a whole render (the AOV pass and every sample pass), so that short
// passes do not pay thread start-up. run() hands tiles out through one atomic counter and returns
// when every tile is done; the calling thread is worker 0.
class WorkerPool {
 public:
  explicit WorkerPool(int threads) {
    for (int i = 1; i < threads; ++i) workers_.emplace_back([this, i] { loop(i); });
  }
  ~WorkerPool() {
    {
      std::lock_guard<std::mutex> lock(m_);
      quit_ = true;
    }
    wake_.notify_all();
    for (auto& th : workers_) th.join();
  }
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  void run(int tiles, const std::function<void(int, int)>& fn) {
    {
      std::lock_guard<std::mutex> lock(m_);
      fn_ = &fn;
      tiles_ = tiles;
      next_.store(0, std::memory_order_relaxed);
      busy_ = int(workers_.size());
      ++generation_;
    }
    wake_.notify_all();
    work(0);
    std::unique_lock<std::mutex> lock(m_);
    done_.wait(lock, [this] { return busy_ == 0; });
    fn_ = nullptr;
    if (error_) std::rethrow_exception(std::exchange(error_, nullptr));
  }

 private:
  void work(int worker) {
    try {
      for (int t; (t = next_.fetch_add(1, std::memory_order_relaxed)) < tiles_;) (*fn_)(t, worker);
    } catch (...) {
      next_.store(tiles_, std::memory_order_relaxed);  // the others stop at their next tile
      std::lock_guard<std::mutex> lock(m_);
      if (!error_) error_ = std::current_exception();
    }
  }
  void loop(int worker) {
    uint64_t seen = 0;
    for (;;) {
      {
        std::unique_lock<std::mutex> lock(m_);
        wake_.wait(lock, [&] { return quit_ || generation_ != seen; });
        if (quit_) return;
        seen = generation_;
      }
      work(worker);
      std::lock_guard<std::mutex> lock(m_);
      if (--busy_ == 0) done_.notify_one();
    }
  }

  std::vector<std::thread> workers_;
  std::mutex m_;
  std::condition_variable wake_, done_;
  const std::function<void(int, int)>* fn_ = nullptr;
  int tiles_ = 0, busy_ = 0;
  uint64_t generation_ = 0;
  bool quit_ = false;
  std::exception_ptr error_;
  alignas(64) std::atomic<int> next_{0};
};

// What one worker counts, alone on its cache line: the workers add to these once per tile, never per
// ray (adjacent per-worker counters bumped on every ray made two threads fight over one line).
struct alignas(64) WorkerTally {
  uint64_t rays = 0, camera = 0, shadow = 0;
  uint64_t rejected = 0;
};

class Progress {
 public:
  Progress(bool on, uint64_t total) : on_(on), tty_(isatty(2)), total_(total), start_(Clock::now()), last_(start_) {}
  void update(uint64_t done, uint64_t rays, bool final) {
    if (!on_) return;
    double t = since(start_);
    if (!tty_ && !final && since(last_) < 30.0) return;  // logs get a line every 30 s
    last_ = Clock::now();
    double rate = t > 0 ? rays / t : 0.0;
    double eta = done > 0 ? t * double(total_ - done) / done : 0.0;
    int bar = total_ ? int(30 * done / total_) : 30;
    std::fprintf(stderr, "%s[%s%s] %llu/%llu spp  %.2f Mrays/s  %s %.0f s%s", tty_ ? "\r" : "",
                 std::string(bar, '#').c_str(), std::string(30 - bar, ' ').c_str(), (unsigned long long)done,
                 (unsigned long long)total_, rate * 1e-6, final ? "took" : "ETA", final ? t : eta,
                 tty_ && !final ? "   " : "\n");
    std::fflush(stderr);
  }

 private:
  bool on_, tty_;
  uint64_t total_;
  Clock::time_point start_, last_;
};

}  // namespace

// Whether a render can take coat samples at all (a sampled environment, a coated material): only
// then do they enter the key, so that a render they cannot change still resumes its checkpoints.
static bool takes_coat_samples(const Scene& scene, const RenderSettings& settings) {
  const bool coated = scene.material.ior != 1.0f || (scene.enclosure && scene.enclosure->material.ior != 1.0f);
  return settings.coat_samples > 0 && settings.env_sampling && coated;
}

uint64_t render_hash(const Scene& scene, const RenderSettings& settings) {
  uint64_t h = 0xcbf29ce484222325ull;
  h = hash_file(scene.file, h);
  h = hash_file(scene.mesh.obj, h);
  h = hash_file(scene.material.base_texture, h);
  if (scene.enclosure) {  // its placement and material are in the scene file, hashed above
    h = hash_file(scene.enclosure->mesh.obj, h);
    h = hash_file(scene.enclosure->material.base_texture, h);
  }
  if (scene.environment.kind != EnvironmentKind::kCube) h = hash_file(scene.environment.path, h);
  h = hash_bytes(std::to_string(settings.max_depth) + (settings.env_sampling ? "+env" : "-env") +
                     (settings.cosine_only ? "+cos" : "") +
                     (settings.sampler == SamplerKind::kSobol ? "+sobol" : "") +
                     (settings.mis == MisHeuristic::kBalance ? "+balance" : "") +  // power: as before
                     // "side": the coat samples' numbers come from the sampler's side stream (the
                     // first builds of coat samples drew them from the path's own dimensions).
                     (takes_coat_samples(scene, settings) ? "+coat" + std::to_string(settings.coat_samples) + "side" : "") +
                     "+stream2", h);  // stream2: the numbers a path draws (session 5); older checkpoints are another render
  return h;
}

void shard_range(uint64_t spp, uint64_t i, uint64_t n, uint64_t& first, uint64_t& end) {
  first = spp * i / n;
  end = spp * (i + 1) / n;
}

RenderStats render_film(const RenderScene& rs, Film& film, const RenderJob& job) {
  const Camera& cam = rs.scene.camera;
  const CameraRays ray_dir(cam);
  const int w = film.key.width, h = film.key.height;
  const int tiles_x = (w + kTile - 1) / kTile, tiles = tiles_x * ((h + kTile - 1) / kTile);
  const int threads = std::max(1, job.threads);
  std::vector<WorkerTally> tally(threads);
  WorkerPool pool(threads);
  const auto start = Clock::now();
  auto tile_bounds = [&](int t, int& x0, int& y0, int& x1, int& y1) {
    x0 = (t % tiles_x) * kTile;
    y0 = (t / tiles_x) * kTile;
    x1 = std::min(w, x0 + kTile);
    y1 = std::min(h, y0 + kTile);
  };

  if (film.done == 0) {
    pool.run(tiles, [&](int t, int worker) {
      int x0, y0, x1, y1;
      tile_bounds(t, x0, y0, x1, y1);
      for (int y = y0; y < y1; ++y)
        for (int x = x0; x < x1; ++x) {
          SurfaceAov a = first_hit_aov(rs, cam.position, cam.ray_direction(x + job.x0 + 0.5f, y + job.y0 + 0.5f));
          float* o = &film.aov[(size_t(y) * w + x) * 7];
          for (int k = 0; k < 3; ++k) {
            o[k] = a.albedo[k];
            o[3 + k] = a.normal[k];
          }
          o[6] = a.depth;
        }
      tally[worker].rays += uint64_t(x1 - x0) * (y1 - y0);
      tally[worker].camera += uint64_t(x1 - x0) * (y1 - y0);
    });
  }

  const uint64_t total = film.end - film.first;
  Progress progress(job.progress, total);
  RenderStats stats;
  uint64_t batch = 1;
  auto last_checkpoint = Clock::now();
  while (film.done < total) {
    const uint64_t s0 = film.first + film.done, s1 = std::min(film.first + total, s0 + batch);
    const auto pass_start = Clock::now();
    pool.run(tiles, [&](int t, int worker) {
      int x0, y0, x1, y1;
      tile_bounds(t, x0, y0, x1, y1);
      PathCounters counters;
      uint64_t rejected = 0;
      // Camera rays go to Embree 4 x 4 pixels at a time for one sample index (coherent: one packet);
      // each path then goes on alone. The sums are integers, so the visiting order does not matter.
      PathSampler sampler[16];
      glm::vec3 dir[16];
      PixelSums* sums[16];
      FirstHit first[16];
      for (uint64_t s = s0; s < s1; ++s)
        for (int by = y0; by < y1; by += 4)
          for (int bx = x0; bx < x1; bx += 4) {
            int n = 0;
            for (int y = by; y < std::min(by + 4, y1); ++y)
              for (int x = bx; x < std::min(bx + 4, x1); ++x, ++n) {
                const uint64_t pixel = uint64_t(y + job.y0) * cam.width + uint64_t(x + job.x0);
                sampler[n] = PathSampler(rs.settings.sampler, job.seed, pixel, s);
                float jx, jy;
                sampler[n].next2d(jx, jy);  // box filter over the pixel
                dir[n] = ray_dir(x + job.x0 + jx, y + job.y0 + jy);
                sums[n] = &film.at(x, y);
                // A pass visits every pixel once, and the film (96 bytes a pixel) is far larger
                // than the caches: fetch its sums now, while the block's paths are traced, not
                // when Film::add waits on them (a thirtieth of the time on the liver).
                const char* at = reinterpret_cast<const char*>(sums[n]);
                for (size_t b = 0; b < sizeof(PixelSums) + 63; b += 64)  // every line it touches
                  __builtin_prefetch(at + std::min(b, sizeof(PixelSums) - 1), 1);
              }
            intersect_packet(rs, cam.position, dir, n, first, counters);
            for (int i = 0; i < n; ++i)
              film.add(*sums[i], trace_path(rs, cam.position, dir[i], sampler[i], counters, &first[i]), rejected);
          }
      tally[worker].rays += counters.rays;
      tally[worker].camera += counters.camera;
      tally[worker].shadow += counters.shadow;
      tally[worker].rejected += rejected;
    });
    film.done += s1 - s0;
    stats.samples += (s1 - s0) * uint64_t(w) * h;
    uint64_t rays = 0;
    for (const auto& c : tally) rays += c.rays;
    progress.update(film.done, rays, false);
    double pass = since(pass_start);
    // Passes of about a quarter second keep checkpoints and the progress bar timely.
    double target = job.checkpoint_seconds > 0 ? std::min(0.25, job.checkpoint_seconds / 2) : 0.25;
    if (pass < target / 2) batch *= 2;
    else if (pass > 2 * target && batch > 1) batch /= 2;
    if (job.checkpoint_seconds > 0 && job.on_checkpoint && film.done < total && since(last_checkpoint) >= job.checkpoint_seconds) {
      for (WorkerTally& c : tally) film.rejected += c.rejected, c.rejected = 0;
      job.on_checkpoint(film);
      last_checkpoint = Clock::now();
    }
    if (job.time_budget > 0 && since(start) >= job.time_budget) break;
  }
  for (const WorkerTally& c : tally) {
    film.rejected += c.rejected;
    stats.rays += c.rays;
    stats.camera_rays += c.camera;
    stats.shadow_rays += c.shadow;
  }
  stats.seconds = since(start);
  progress.update(film.done, stats.rays, true);
  return stats;
}

}  // namespace envmap
