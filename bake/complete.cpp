// Completion of the unseen sphere by patch-based synthesis on the cube (see complete.h).
#include "complete.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <limits>
#include <memory>
#include <vector>

#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include "error.h"

namespace envmap {
namespace {

// Synthesis and measures work on gamma-encoded values, so that a difference in the shadows counts
// as the eye counts it; not sRGB's curve, which clamps at 1.
constexpr float kGamma = 2.2f;
cv::Vec3f encode(const glm::vec3& c) {
  auto e = [](float v) { return std::pow(std::max(v, 0.0f), 1.0f / kGamma); };
  return {e(c.r), e(c.g), e(c.b)};
}
glm::vec3 decode(const cv::Vec3f& c) { return {std::pow(c[0], kGamma), std::pow(c[1], kGamma), std::pow(c[2], kGamma)}; }

// Every face of an n-texel cube read with a border of r texels: the cube texel (index
// f n^2 + y n + x) each padded texel shows. Across edges the border is the neighbouring face,
// reached through the direction of the texel centre extended beyond the edge on this face's plane;
// `across` false clamps it to the face's own edge texels instead.
struct Padded {
  int n = 0, r = 0, side = 0;
  std::vector<int> idx;  // 6 * side * side
  Padded(int n_, int r_, bool across) : n(n_), r(r_), side(n_ + 2 * r_), idx(size_t(6) * side * side) {
    for (int f = 0; f < 6; ++f)
      for (int j = 0; j < side; ++j)
        for (int i = 0; i < side; ++i) {
          int x = i - r, y = j - r, g = f;
          const bool inside = x >= 0 && y >= 0 && x < n && y < n;
          if (!inside && across) {
            float u, v;
            cube_face_uv(cube_direction(f, 2.0f * (x + 0.5f) / n - 1, 2.0f * (y + 0.5f) / n - 1), g, u, v);
            x = int(std::floor((u + 1) * 0.5f * n));
            y = int(std::floor((v + 1) * 0.5f * n));
          }
          idx[(size_t(f) * side + j) * side + i] = (g * n + std::clamp(y, 0, n - 1)) * n + std::clamp(x, 0, n - 1);
        }
  }
  // The padded index of texel (x, y) of face f: its patch's top left is at the same (x, y) padded.
  size_t at(int f, int x, int y) const { return (size_t(f) * side + y) * side + x; }
  template <class T>
  std::vector<T> gather(const std::vector<T>& texels) const {
    std::vector<T> out(idx.size());
    for (size_t k = 0; k < idx.size(); ++k) out[k] = texels[idx[k]];
    return out;
  }
};

// The side of the blocks the coarsest level starts as copies of (texels).
constexpr int kBlock = 8;

// One level of the pyramid: gamma-encoded texels and seen flags, as flat arrays.
struct Level {
  int n = 0;
  std::vector<cv::Vec3f> px;
  std::vector<uchar> seen;
};

Level halve(const Level& a) {
  Level b;
  b.n = a.n / 2;
  b.px.resize(size_t(6) * b.n * b.n);
  b.seen.resize(b.px.size());
  for (int f = 0; f < 6; ++f)
    for (int y = 0; y < b.n; ++y)
      for (int x = 0; x < b.n; ++x) {
        cv::Vec3f sum(0, 0, 0);
        uchar all = 1;
        for (int k = 0; k < 4; ++k) {
          const size_t i = (size_t(f) * a.n + 2 * y + k / 2) * a.n + 2 * x + k % 2;
          sum += a.px[i];
          all &= a.seen[i] ? 1 : 0;
        }
        const size_t o = (size_t(f) * b.n + y) * b.n + x;
        b.px[o] = sum * 0.25f;
        b.seen[o] = all;  // seen only where every child is: a coarse source never mixes in the fill
      }
  return b;
}

// A reproducible pseudo-random number from a few integers (splitmix64's finaliser), so that the
// search draws the same candidates whatever the order texels are visited in.
std::uint64_t mix(std::uint64_t a, std::uint64_t b) {
  std::uint64_t z = a * 0x9E3779B97F4A7C15ull + b + 0x632BE59BD9B4E019ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// A match: the cube index of the source patch's centre and a quarter-turn count k (the target's
// offset (a, b) reads the source at its centre + turn(k, a, b)), packed as 4 index + k. Quarter
// turns let a copy continue across a face edge, where the faces' frames differ by quarter turns,
// and give a small seen part four times the patches.
struct Offset {
  int x, y;
};
Offset turn(int k, int a, int b) {
  switch (k & 3) {
    case 0: return {a, b};
    case 1: return {-b, a};
    case 2: return {-a, -b};
    default: return {b, -a};
  }
}

// The synthesis of one level: the nearest-neighbour field of the unseen texels (a match as above,
// -1 for seen texels) and the padded texels it reads.
class Synthesis {
 public:
  Synthesis(Level& level, const CompleteOptions& o, int level_index)
      : L(level), o_(o), pad_(level.n, o.patch_radius, o.across_edges), salt_(mix(o.seed, level_index)) {
    const int n = L.n, w = 2 * o.patch_radius + 1;
    const std::vector<uchar> seen_pad = pad_.gather(L.seen);
    is_source_.assign(L.px.size(), 0);
    for (int f = 0; f < 6; ++f)
      for (int y = 0; y < n; ++y)
        for (int x = 0; x < n; ++x) {
          bool all = true;
          for (int b = 0; b < w && all; ++b)
            for (int a = 0; a < w && all; ++a) all = seen_pad[pad_.at(f, x + a, y + b)] != 0;
          if (all) {
            is_source_[at(f, x, y)] = 1;
            sources_.push_back(at(f, x, y));
          }
        }
    nnf_.assign(L.px.size(), -1);
    if (o.across_edges) {
      index_borders();
      edge_turns();
    }
  }
  size_t source_count() const { return sources_.size(); }

  // The coarser level's matches scaled up where they stay valid; at the coarsest level (or where
  // they do not), the texels of each block of B x B copy one random source region, shifted along.
  void init(const Synthesis* coarse) {
    const int n = L.n;
    for (size_t t = 0; t < nnf_.size(); ++t) {
      if (L.seen[t]) continue;
      const int f = int(t / (size_t(n) * n)), y = int(t / n % n), x = int(t % n);
      int m = -1;
      if (coarse) {
        const int cn = coarse->L.n, cm = coarse->nnf_[(size_t(f) * cn + y / 2) * cn + x / 2];
        if (cm >= 0) {
          // The fine texel's place in its coarse texel, (+-1, +-1) half texels, turned with the match.
          const int cs = cm >> 2, k = cm & 3;
          const Offset d = turn(k, 2 * (x % 2) - 1, 2 * (y % 2) - 1);
          m = moved(at(cs / (cn * cn), 2 * (cs % cn), 2 * (cs / cn % cn)) * 4 + k, (d.x + 1) / 2, (d.y + 1) / 2, false);
        }
      }
      nnf_[t] = m >= 0 ? m : block_source(f, x, y);
    }
    if (coarse) return;
    // The coarsest level starts from those copies as they are, not averaged: pieces of the seen
    // texture with its colours and contrast, which the rounds then join. A smooth start would stay
    // smooth (a flat patch is the nearest neighbour of a flat patch).
    for (size_t t = 0; t < nnf_.size(); ++t)
      if (!L.seen[t]) L.px[t] = L.px[nnf_[t] >> 2];
  }

  void iterate(int iteration) {
    const std::vector<cv::Vec3f> p = pad_.gather(L.px);
    std::vector<int> next = nnf_;
    // Rows are independent (each reads the previous field for the other rows and writes its own),
    // so the result is the same on any number of threads.
    cv::parallel_for_(cv::Range(0, 6 * L.n), [&](const cv::Range& rows) {
      for (int row = rows.start; row < rows.end; ++row) improve_row(p, next, row / L.n, row % L.n, iteration);
    });
    nnf_.swap(next);
    // Voting reads the padded copy and writes L.px: rows are again independent.
    cv::parallel_for_(cv::Range(0, 6 * L.n), [&](const cv::Range& rows) {
      for (int row = rows.start; row < rows.end; ++row) vote_row(p, row / L.n, row % L.n);
    });
  }

 private:
  int at(int f, int x, int y) const { return (f * L.n + y) * L.n + x; }

  // Match m with its source centre moved by (dx, dy) in the match's own (turned) frame when
  // `turned`, else in the source face's frame; -1 when that leaves the face or the sources.
  int moved(int m, int dx, int dy, bool turned) const {
    const int n = L.n, s = m >> 2, k = m & 3;
    const Offset d = turned ? turn(k, dx, dy) : Offset{dx, dy};
    const int sx = s % n + d.x, sy = s / n % n + d.y;
    if (sx < 0 || sy < 0 || sx >= n || sy >= n) return -1;
    const int moved_source = at(s / (n * n), sx, sy);
    return is_source_[moved_source] ? moved_source * 4 + k : -1;
  }

  // The source of texel (x, y) in its block's copy: the block's random origin and turn (the first
  // of a few draws under which the block's corners are all sources) moved by the texel's place.
  int block_source(int f, int x, int y) const {
    const int n = L.n, bx = x / kBlock, by = y / kBlock, h0 = kBlock / 2;
    std::uint64_t h = mix(salt_, (std::uint64_t(f) * n + by) * n + bx);
    int fallback = -1;
    for (int draw = 0; draw < 16; ++draw) {
      h = mix(h, draw);
      const int o = sources_[h % sources_.size()] * 4 + int((h >> 40) & 3);
      const int m = moved(o, x - bx * kBlock - h0, y - by * kBlock - h0, true);
      bool corners = true;
      for (const auto& [cx, cy] : {std::pair{-h0, -h0}, {kBlock - 1 - h0, -h0}, {-h0, kBlock - 1 - h0}, {kBlock - 1 - h0, kBlock - 1 - h0}})
        corners = corners && moved(o, cx, cy, true) >= 0;
      if (m >= 0 && corners) return m;
      if (m >= 0 && fallback < 0) fallback = m;
    }
    return fallback >= 0 ? fallback : sources_[h % sources_.size()] * 4;
  }

  // Squared distance between the patch centred on texel t and match m's, given up above `bound`.
  float distance(const std::vector<cv::Vec3f>& p, int t, int m, float bound) const {
    const int n = L.n, r = o_.patch_radius, w = 2 * r + 1, s = m >> 2, k = m & 3;
    const size_t pt = pad_.at(t / (n * n), t % n, t / n % n);
    const size_t ps = pad_.at(s / (n * n), s % n + r, s / n % n + r);  // the source's centre
    float d = 0;
    for (int b = 0; b < w; ++b) {
      const cv::Vec3f* row = &p[pt + size_t(b) * pad_.side];
      for (int a = 0; a < w; ++a) {
        const Offset o = turn(k, a - r, b - r);
        const cv::Vec3f e = row[a] - p[ps + std::ptrdiff_t(o.y) * pad_.side + o.x];
        d += e.dot(e);
      }
      if (d >= bound) return d;
    }
    return d;
  }

  // PatchMatch on one row: the neighbours' matches shifted by one (propagation; across a face
  // edge, turned by the edge's quarter turns), then samples around the best match in halving
  // windows and two anywhere among the sources, in any turn (random search).
  void improve_row(const std::vector<cv::Vec3f>& p, std::vector<int>& next, int f, int y, int iteration) const {
    const int n = L.n;
    const bool forward = iteration % 2 == 0;
    for (int step = 0; step < n; ++step) {
      const int x = forward ? step : n - 1 - step, t = at(f, x, y);
      if (L.seen[t]) continue;
      int best = nnf_[t];
      float bd = distance(p, t, best, std::numeric_limits<float>::max());
      auto consider = [&](int m) {
        if (m < 0 || m == best) return;
        const float d = distance(p, t, m, bd);
        if (d < bd) bd = d, best = m;
      };
      // The neighbour at (x + dx, y + dy): its match moved back to this texel.
      auto neighbour = [&](int dx, int dy, bool updated) {
        const int nx = x + dx, ny = y + dy;
        if (nx >= 0 && ny >= 0 && nx < n && ny < n) {
          const int m = (updated ? next : nnf_)[at(f, nx, ny)];
          if (m >= 0) consider(moved(m, -dx, -dy, true));
          return;
        }
        if (!o_.across_edges) return;
        const int side = nx < 0 ? 0 : nx >= n ? 1 : ny < 0 ? 2 : 3;
        const int u = pad_.idx[pad_.at(f, nx + o_.patch_radius, ny + o_.patch_radius)], m = nnf_[u];
        if (m < 0) return;
        // An offset o on this face is turn(q, o) on the neighbour's: the way back to this texel
        // in the neighbour's frame, and the match turned by q more.
        const int q = turns_[f * 4 + side];
        if (q < 0) return;
        const Offset way = turn(q, -dx, -dy);
        const int c = moved(m, way.x, way.y, true);
        if (c >= 0) consider((c & ~3) | ((m + q) & 3));
      };
      const int back = forward ? -1 : 1;
      neighbour(back, 0, true);
      neighbour(-back, 0, false);
      neighbour(0, -1, false);
      neighbour(0, 1, false);
      std::uint64_t h = mix(salt_ + iteration, std::uint64_t(t));
      for (int radius = n; radius >= 1; radius /= 2) {
        h = mix(h, radius);
        consider(moved(best, int(h % (2 * radius + 1)) - radius, int((h >> 32) % (2 * radius + 1)) - radius, false));
      }
      for (int j = 0; j < 2; ++j) {
        h = mix(h, j);
        consider(sources_[h % sources_.size()] * 4 + int((h >> 40) & 3));
      }
      next[t] = best;
    }
  }

  // Each unseen texel of the row: the mean of what the patches centred near it (on unseen texels,
  // of its face or, across an edge, of a neighbour) copy there from their matches.
  void vote_row(const std::vector<cv::Vec3f>& p, int f, int y) {
    const int n = L.n, r = o_.patch_radius;
    // The mean over the 3 x 3 nearest patches only: the mean of all (2r+1)^2 blurs the copied
    // texture towards flat, level after level (endo.mp4 at 256 px, before matches could turn:
    // 65 % of the sphere flat with it, 36 % so; the texel's own match alone, 9 %, left 1.4 x
    // seams at face edges).
    const int vr = 1;
    // What the patch centred on texel c of face g, matched by m, copies at its offset (a, b).
    auto copy = [&](int m, int a, int b) {
      const int s = m >> 2;
      const Offset o = turn(m & 3, a, b);
      return p[pad_.at(s / (n * n), s % n + r + o.x, s / n % n + r + o.y)];
    };
    for (int x = 0; x < n; ++x) {
      const int t = at(f, x, y);
      if (L.seen[t]) continue;
      cv::Vec3f sum(0, 0, 0);
      int count = 0;
      for (int b = -vr; b <= vr; ++b)
        for (int a = -vr; a <= vr; ++a) {
          const int cx = x - a, cy = y - b;
          if (cx < 0 || cy < 0 || cx >= n || cy >= n) continue;
          const int m = nnf_[at(f, cx, cy)];
          if (m < 0) continue;
          sum += copy(m, a, b);
          ++count;
        }
      // Patches of the neighbouring faces whose border covers this texel vote too, so an edge
      // texel is the consensus of both sides, as anywhere else.
      for (int e = border_start_[t]; e < border_start_[t + 1]; ++e) {
        const int g = border_[e] / (pad_.side * pad_.side), j = border_[e] / pad_.side % pad_.side, i = border_[e] % pad_.side;
        // Padded (i, j) is texel (i - r, j - r) of face g's plane: centres within vr of it.
        for (int cy = std::max(0, j - r - vr); cy <= std::min(n - 1, j - r + vr); ++cy)
          for (int cx = std::max(0, i - r - vr); cx <= std::min(n - 1, i - r + vr); ++cx) {
            const int m = nnf_[at(g, cx, cy)];
            if (m < 0) continue;
            sum += copy(m, i - r - cx, j - r - cy);
            ++count;
          }
      }
      if (count) L.px[t] = sum * (1.0f / count);
    }
  }

  // For every texel, the padded positions outside their own face that show it (the borders of
  // its neighbouring faces), as a compressed list: border_[border_start_[t] .. border_start_[t+1]).
  void index_borders() {
    const int n = L.n, r = o_.patch_radius, side = pad_.side;
    border_start_.assign(L.px.size() + 1, 0);
    auto ring = [&](int i, int j) { return i < r || j < r || i >= n + r || j >= n + r; };
    for (size_t k = 0; k < pad_.idx.size(); ++k)
      if (ring(int(k % side), int(k / side % side))) ++border_start_[pad_.idx[k] + 1];
    for (size_t t = 0; t < L.px.size(); ++t) border_start_[t + 1] += border_start_[t];
    border_.resize(border_start_.back());
    std::vector<int> fill(border_start_.begin(), border_start_.end() - 1);
    for (size_t k = 0; k < pad_.idx.size(); ++k)
      if (ring(int(k % side), int(k / side % side))) border_[fill[pad_.idx[k]]++] = int(k);
  }

  // Per face side (left, right, top, bottom): the quarter turns q that take a step on this face,
  // beyond that side, to the same step on the face there, read from the border two texels deep.
  void edge_turns() {
    const int n = L.n, r = o_.patch_radius, mid = n / 2;
    turns_.fill(-1);
    for (int f = 0; f < 6; ++f)
      for (int side = 0; side < 4; ++side) {
        const int dx = side == 0 ? -1 : side == 1 ? 1 : 0, dy = side == 2 ? -1 : side == 3 ? 1 : 0;
        const int x = side == 0 ? 0 : side == 1 ? n - 1 : mid, y = side == 2 ? 0 : side == 3 ? n - 1 : mid;
        auto there = [&](int ax, int ay) {  // the neighbour face's texel at padded offset (ax, ay)
          const int u = pad_.idx[pad_.at(f, x + ax + r, y + ay + r)];
          return Offset{u % n, u / n % n};
        };
        const Offset u1 = there(dx, dy), u2 = there(2 * dx, 2 * dy), u3 = there(dx + dy, dy + dx);
        for (int q = 0; q < 4; ++q) {
          // Both the step away from the edge and the step along it must agree (a turn, no mirror).
          const Offset out = turn(q, dx, dy), along = turn(q, dy, dx);
          if (out.x == u2.x - u1.x && out.y == u2.y - u1.y && along.x == u3.x - u1.x && along.y == u3.y - u1.y)
            turns_[f * 4 + side] = q;
        }
      }
  }

  Level& L;
  const CompleteOptions& o_;
  Padded pad_;
  std::uint64_t salt_;
  std::vector<uchar> is_source_;
  std::vector<int> sources_;
  std::vector<int> nnf_;
  std::vector<int> border_start_ = std::vector<int>(L.px.size() + 1, 0), border_;
  std::array<int, 24> turns_{};
};

Level level_from_cube(const CubeMap& cube, const CubeMask& seen) {
  Level l;
  l.n = cube.size;
  l.px.resize(size_t(6) * l.n * l.n);
  l.seen.resize(l.px.size());
  for (int f = 0; f < 6; ++f) {
    if (seen[f].rows != l.n || seen[f].cols != l.n || seen[f].type() != CV_8UC1)
      throw Error("complete", "the seen mask of face " + std::string(kFaceNames[f]) + " is not " + std::to_string(l.n) + "x" +
                                  std::to_string(l.n) + " 8-bit");
    for (int y = 0; y < l.n; ++y)
      for (int x = 0; x < l.n; ++x) {
        const size_t i = (size_t(f) * l.n + y) * l.n + x;
        l.px[i] = encode(cube.texel(f, x, y));
        l.seen[i] = seen[f](y, x) ? 1 : 0;
      }
  }
  return l;
}

// The finer level's unseen texels from the coarser level's result, bilinear within each face.
void upsample_into(const Level& coarse, Level& fine) {
  const int cn = coarse.n, n = fine.n;
  for (int f = 0; f < 6; ++f) {
    cv::Mat3f c(cn, cn), up;
    for (int y = 0; y < cn; ++y)
      for (int x = 0; x < cn; ++x) c(y, x) = coarse.px[(size_t(f) * cn + y) * cn + x];
    cv::resize(c, up, cv::Size(n, n), 0, 0, cv::INTER_LINEAR);
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        const size_t i = (size_t(f) * n + y) * n + x;
        if (!fine.seen[i]) fine.px[i] = up(y, x);
      }
  }
}

}  // namespace

CubeMap complete_cubemap(const CubeMap& cube, const CubeMask& seen, const CompleteOptions& options) {
  // At least 2: the quarter turns between faces are read two texels deep into the border.
  if (options.patch_radius < 2) throw Error("complete", "patch radius must be at least 2");
  // Halved down to the coarsest size that still has patches to copy from (a patch must lie wholly
  // in the seen part, which shrinks faster than the cube).
  const size_t kMinSources = 32;
  std::vector<Level> pyramid{level_from_cube(cube, seen)};
  if (Synthesis(pyramid[0], options, 0).source_count() == 0)
    throw Error("complete", "no patch lies wholly in the seen part: nothing to copy from");
  while (pyramid.back().n / 2 >= std::max(options.coarsest, 2 * options.patch_radius + 2)) {
    Level next = halve(pyramid.back());
    if (Synthesis(next, options, 0).source_count() < kMinSources) break;
    pyramid.push_back(std::move(next));
  }
  // Coarse to fine; the pyramid is complete, so the syntheses' references to it stay valid.
  std::vector<std::unique_ptr<Synthesis>> s(pyramid.size());
  const int top = int(pyramid.size()) - 1;
  for (int l = top; l >= 0; --l) {
    if (l < top) upsample_into(pyramid[l + 1], pyramid[l]);
    s[l] = std::make_unique<Synthesis>(pyramid[l], options, l);
    s[l]->init(l < top ? s[l + 1].get() : nullptr);
    const int rounds = l == top ? 2 * options.iterations : options.iterations;
    for (int i = 0; i < rounds; ++i) s[l]->iterate(i);
  }
  CubeMap out = cube;
  const Level& fine = pyramid[0];
  for (int f = 0; f < 6; ++f)
    for (int y = 0; y < cube.size; ++y)
      for (int x = 0; x < cube.size; ++x) {
        const size_t i = (size_t(f) * cube.size + y) * cube.size + x;
        if (!fine.seen[i]) out.faces[f].set_rgb(x, y, decode(fine.px[i]));
      }
  return out;
}

// ---- measures ----

double seen_fraction(const CubeMask& seen) {
  const int n = seen[0].rows;
  double s = 0, all = 0;
  for (int f = 0; f < 6; ++f)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        const double omega = cube_texel_solid_angle(x, y, n);
        all += omega;
        if (seen[f](y, x)) s += omega;
      }
  return s / all;
}

FlatReport flat_report(const CubeMap& cube, const CubeMask& seen, int radius, double factor) {
  const int n = cube.size;
  const Padded pad(n, radius, true);
  std::vector<float> luma(size_t(6) * n * n);
  for (int f = 0; f < 6; ++f)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        const cv::Vec3f e = encode(cube.texel(f, x, y));
        luma[(size_t(f) * n + y) * n + x] = 0.2126f * e[0] + 0.7152f * e[1] + 0.0722f * e[2];
      }
  const std::vector<float> p = pad.gather(luma);
  const int w = 2 * radius + 1;
  std::vector<float> sd(luma.size()), seen_sd;
  for (int f = 0; f < 6; ++f)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        double s = 0, s2 = 0;
        for (int b = 0; b < w; ++b)
          for (int a = 0; a < w; ++a) {
            const double v = p[pad.at(f, x + a, y + b)];
            s += v, s2 += v * v;
          }
        const double m = s / (w * w);
        const size_t i = (size_t(f) * n + y) * n + x;
        sd[i] = float(std::sqrt(std::max(0.0, s2 / (w * w) - m * m)));
        if (seen[f](y, x)) seen_sd.push_back(sd[i]);
      }
  if (seen_sd.empty()) return {std::nan(""), std::nan("")};
  std::nth_element(seen_sd.begin(), seen_sd.begin() + seen_sd.size() / 2, seen_sd.end());
  const double threshold = factor * seen_sd[seen_sd.size() / 2];
  // Flat texels, joined into regions across face edges too (4-neighbours, union-find).
  std::vector<int> parent(luma.size(), -1);
  std::function<int(int)> root = [&](int i) { return parent[i] == i ? i : parent[i] = root(parent[i]); };
  for (size_t i = 0; i < sd.size(); ++i)
    if (sd[i] < threshold) parent[i] = int(i);
  const Padded ring(n, 1, true);
  for (int f = 0; f < 6; ++f)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        const int i = (f * n + y) * n + x;
        if (parent[i] < 0) continue;
        for (const auto& [dx, dy] : {std::pair{1, 0}, {-1, 0}, {0, 1}, {0, -1}}) {
          const int j = ring.idx[ring.at(f, x + 1 + dx, y + 1 + dy)];
          if (parent[j] >= 0) parent[root(i)] = root(j);
        }
      }
  std::vector<double> region(luma.size(), 0.0);
  FlatReport r;
  double all = 0;
  for (int f = 0; f < 6; ++f)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        const int i = (f * n + y) * n + x;
        const double omega = cube_texel_solid_angle(x, y, n);
        all += omega;
        if (parent[i] < 0) continue;
        r.fraction += omega;
        region[root(i)] += omega;
      }
  r.fraction /= all;
  r.largest = *std::max_element(region.begin(), region.end()) / all;
  return r;
}

SeamReport seam_report(const CubeMap& cube, int band) {
  const int n = cube.size;
  band = std::clamp(band, 1, n - 1);
  const Padded pad(n, 1, true);
  std::vector<cv::Vec3f> texels(size_t(6) * n * n);
  for (int f = 0; f < 6; ++f)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) texels[(size_t(f) * n + y) * n + x] = encode(cube.texel(f, x, y));
  const std::vector<cv::Vec3f> p = pad.gather(texels);
  auto mad = [](const cv::Vec3f& a, const cv::Vec3f& b) {
    return (std::abs(a[0] - b[0]) + std::abs(a[1] - b[1]) + std::abs(a[2] - b[2])) / 3.0;
  };
  // Per unordered face pair: sum and count across the edge, and inside the two faces' bands.
  double across[6][6] = {}, within[6][6] = {};
  int n_across[6][6] = {}, n_within[6][6] = {};
  for (int f = 0; f < 6; ++f)
    for (int side = 0; side < 4; ++side)
      for (int k = 0; k < n; ++k) {
        // The edge texel (x, y), the step (dx, dy) from it away from the edge, into the face.
        const int x = side == 0 ? 0 : side == 1 ? n - 1 : k, y = side == 2 ? 0 : side == 3 ? n - 1 : k;
        const int dx = side == 0 ? 1 : side == 1 ? -1 : 0, dy = side == 2 ? 1 : side == 3 ? -1 : 0;
        const size_t beyond = pad.at(f, x - dx + 1, y - dy + 1);
        const int g = pad.idx[beyond] / (n * n);
        const int lo = std::min(f, g), hi = std::max(f, g);
        across[lo][hi] += mad(p[pad.at(f, x + 1, y + 1)], p[beyond]);
        ++n_across[lo][hi];
        for (int j = 0; j < band; ++j) {
          const int ax = x + j * dx, ay = y + j * dy;
          within[lo][hi] += mad(texels[(size_t(f) * n + ay) * n + ax], texels[(size_t(f) * n + ay + dy) * n + ax + dx]);
          ++n_within[lo][hi];
        }
      }
  SeamReport r;
  int edges = 0;
  for (int a = 0; a < 6; ++a)
    for (int b = a + 1; b < 6; ++b) {
      if (!n_across[a][b]) continue;
      const double ratio = (across[a][b] / n_across[a][b]) / std::max(1e-9, within[a][b] / n_within[a][b]);
      r.worst = std::max(r.worst, ratio);
      r.mean += ratio;
      ++edges;
    }
  r.mean /= std::max(1, edges);
  return r;
}

}  // namespace envmap
