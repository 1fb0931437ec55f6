// Mosaic stage 7a, instrument removal: grey regions that other frames contradict with tissue
// colour, left out of the fusion (mosaic_instruments.h).
#include "mosaic_instruments.h"

#include <algorithm>
#include <cstdlib>

#include <opencv2/imgproc.hpp>

namespace envmap {

namespace {

// Levels of 255 (largest channel difference): a grey pixel this far from another frame's tissue
// colour at the same place is contradicted by it; within kAgree of another frame's pixel it is
// confirmed. The scope light moves with the camera, so the same tissue differs between frames by
// more than the sensor noise; what tells metal from tissue is mostly the saturation test.
constexpr int kContradict = 24;
constexpr int kAgree = 24;
constexpr int kOpenRadius = 2;    // px: contradicted slivers thinner than ~5 px are parallax at edges, not objects
constexpr int kDilateRadius = 4;  // px: the region's edge, mixed with the tissue by the warps' interpolation
constexpr double kMinSeedShare = 2e-4;  // of the frame's valid pixels (at least kMinSeedPixels)
constexpr int kMinSeedPixels = 16;
// A grey region that no other frame sees at all has no motion to contradict it. It is taken for
// an instrument when it enters across the frame's outer edge (instruments come in from outside
// the view; a grey patch of scenery lies anywhere), is large (this share of the frame's valid
// pixels) and lies mostly (kAloneShare) where the frame alone sees.
constexpr double kMinAloneRegionShare = 0.005;
constexpr double kAloneShare = 0.8;
constexpr int kEdgeWidth = 3;  // px inside the frame's outer edge that count as touching it

int max_difference(const cv::Vec3b& a, const cv::Vec3b& b) {
  return std::max({std::abs(a[0] - b[0]), std::abs(a[1] - b[1]), std::abs(a[2] - b[2])});
}

// Per pixel of frame i's roi, what the other frames say about it (only its grey pixels are looked at).
struct Evidence {
  cv::Mat1b grey;        // 255: frame i's pixel is valid and instrument-like
  cv::Mat1b contra;      // 255: another frame sees tissue colour, far from it, at the same place
  cv::Mat1b confirmed;   // 255: another frame sees about the same colour there (and is not flagged there); only asked where not contra
  cv::Mat1b alone;       // 255: grey, and no other frame's valid pixel lands there
  cv::Mat1b edge;        // 255: within kEdgeWidth of the frame's outer edge (not of holes in its mask)
  int valid = 0;         // frame i's valid pixels
};

// The band just inside the outer contour of the frame's valid pixels: the field stop and the
// frame's border, not the holes the highlight mask cuts.
cv::Mat1b outer_edge(const cv::Mat1b& valid) {
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(valid.clone(), contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  cv::Mat1b edge(valid.size(), 0);
  cv::drawContours(edge, contours, -1, cv::Scalar(255), 2 * kEdgeWidth + 1);
  return edge & valid;
}

// What every frame says at a canvas pixel, summed once: how many frames see it (a valid pixel
// there), and the per-channel range of the tissue-coloured pixels among them. A grey pixel of
// frame i is contradicted exactly when some frame's tissue colour there differs from it by more
// than kContradict in some channel, that is when the range reaches beyond it by that much in some
// channel (frame i's own grey pixel is never tissue-coloured, so it is not in the range). Frame
// against frame this cost 25 frames x 24 others at every grey pixel (endo.mp4, 25 frames: 0.85 of
// the stage's 1.5 CPU s). Summed only over the canvas tiles where some frame has a grey pixel
// (7 bytes a pixel there): a whole-canvas summary cost a 30-frame 1080p pan, which has none,
// 130 MB and 0.5 s. Nothing per frame is held beyond its valid count.
class Consensus {
 public:
  static constexpr int kTile = 64;
  struct Cell {
    uchar seen;           // frames whose valid pixel lands here, counted to 2 (all that gather asks)
    cv::Vec3b hi, lo_inv; // per channel, the tissue pixels' greatest value and 255 less their least (zero: none)
  };

  Consensus(const std::vector<FusionFrame>& frames, float inside);
  int valid(size_t i) const { return valid_[i]; }          // frame i's valid pixels
  bool has_grey(size_t i) const { return has_grey_[i]; }   // whether frame i has a grey pixel
  // The summary at canvas pixel c, which must lie in a tile with a grey pixel (as every grey pixel does).
  Cell at(cv::Point c) const {
    const int k = index_[((c.y - box_.y) / kTile) * tiles_x_ + (c.x - box_.x) / kTile];
    CV_DbgAssert(k >= 0);
    const Tile& t = tiles_[k];
    const cv::Point q = c - t.area.tl();
    return {t.seen(q), t.hi(q), t.lo_inv(q)};
  }

 private:
  struct Tile {
    cv::Rect area;  // canvas pixels (clipped to the frames' union)
    cv::Mat1b seen;
    cv::Mat3b hi, lo_inv;
  };
  void accumulate(const FusionFrame& f, float inside, Tile& t) const;

  cv::Rect box_;  // the union of the frames' rois
  int tiles_x_ = 0;
  std::vector<int> index_;  // per tile of the box, its entry in tiles_, or -1 (no grey pixel)
  std::vector<Tile> tiles_;
  std::vector<int> valid_;
  std::vector<bool> has_grey_;
};

Consensus::Consensus(const std::vector<FusionFrame>& frames, float inside) {
  const int n = int(frames.size());
  for (const FusionFrame& f : frames) box_ |= f.roi;
  tiles_x_ = (box_.width + kTile - 1) / kTile;
  const int tiles_y = (box_.height + kTile - 1) / kTile;
  // Which tiles hold a grey pixel: per frame apart (no shared writes), then joined.
  std::vector<std::vector<uchar>> marks(n, std::vector<uchar>(size_t(tiles_x_) * tiles_y, 0));
  valid_.assign(n, 0);
  std::vector<uchar> grey(n, 0);
  cv::parallel_for_(cv::Range(0, n), [&](const cv::Range& range) {
    for (int i = range.start; i < range.end; ++i) {
      const FusionFrame& f = frames[i];
      for (int y = 0; y < f.roi.height; ++y)
        for (int x = 0; x < f.roi.width; ++x) {
          if (f.w(y, x) <= inside) continue;
          ++valid_[i];
          if (!instrument_like(f.img(y, x))) continue;
          grey[i] = 1;
          marks[i][((y + f.roi.y - box_.y) / kTile) * tiles_x_ + (x + f.roi.x - box_.x) / kTile] = 1;
        }
    }
  });
  has_grey_.assign(grey.begin(), grey.end());
  index_.assign(size_t(tiles_x_) * tiles_y, -1);
  for (size_t k = 0; k < index_.size(); ++k)
    for (const auto& m : marks)
      if (m[k]) {
        const cv::Rect area(box_.x + int(k % tiles_x_) * kTile, box_.y + int(k / tiles_x_) * kTile, kTile, kTile);
        index_[k] = int(tiles_.size());
        tiles_.push_back({area & box_, {}, {}, {}});
        break;
      }
  // Each tile over every frame: no two workers write one pixel.
  cv::parallel_for_(cv::Range(0, int(tiles_.size())), [&](const cv::Range& range) {
    for (int k = range.start; k < range.end; ++k) {
      Tile& t = tiles_[k];
      t.seen = cv::Mat1b(t.area.size(), uchar(0));
      t.hi = cv::Mat3b(t.area.size(), cv::Vec3b(0, 0, 0));
      t.lo_inv = cv::Mat3b(t.area.size(), cv::Vec3b(0, 0, 0));
      for (const FusionFrame& f : frames) accumulate(f, inside, t);
    }
  });
}

void Consensus::accumulate(const FusionFrame& f, float inside, Tile& t) const {
  const cv::Rect r = f.roi & t.area;
  for (int cy = r.y; cy < r.br().y; ++cy)
    for (int cx = r.x; cx < r.br().x; ++cx) {
      const int y = cy - f.roi.y, x = cx - f.roi.x, ty = cy - t.area.y, tx = cx - t.area.x;
      if (f.w(y, x) <= inside) continue;
      uchar& seen = t.seen(ty, tx);
      seen = uchar(std::min(2, seen + 1));
      const cv::Vec3b q = f.img(y, x);
      if (!tissue_like(q)) continue;
      cv::Vec3b &lo_inv = t.lo_inv(ty, tx), &hi = t.hi(ty, tx);
      for (int k = 0; k < 3; ++k) {
        lo_inv[k] = std::max(lo_inv[k], uchar(255 - q[k]));
        hi[k] = std::max(hi[k], q[k]);
      }
    }
}

// Whether some tissue-coloured pixel, its channels within [255 - lo_inv, hi], differs from p by
// more than kContradict in some channel. (No tissue pixel, lo = 255 and hi = 0, can never reach.)
bool contradicted(const cv::Vec3b& p, const cv::Vec3b& lo_inv, const cv::Vec3b& hi) {
  for (int k = 0; k < 3; ++k)
    if (hi[k] - p[k] > kContradict || p[k] - (255 - lo_inv[k]) > kContradict) return true;
  return false;
}

// Whether a frame other than i sees about p's colour at canvas pixel c (within kAgree), outside
// its own `flagged` pixels: the first such frame decides.
bool confirmed_by_another(const std::vector<FusionFrame>& frames, size_t i, const cv::Point& c, const cv::Vec3b& p, float inside,
                          const std::vector<cv::Mat1b>* flagged) {
  for (size_t j = 0; j < frames.size(); ++j) {
    const FusionFrame& g = frames[j];
    if (j == i || !g.roi.contains(c)) continue;
    const int gx = c.x - g.roi.x, gy = c.y - g.roi.y;
    if (g.w(gy, gx) <= inside || max_difference(p, g.img(gy, gx)) > kAgree) continue;
    if (!(flagged && !(*flagged)[j].empty() && (*flagged)[j](gy, gx))) return true;
  }
  return false;
}

// `flagged` (optional, per frame, roi-sized or empty for none): a frame's pixels already taken for an instrument do
// not confirm anything (two frames that both show the instrument at one place do not make it scenery).
// `with_confirmed`: fill e.confirmed too, where a pixel is grey and not contradicted (the only
// place regions_of reads it, and only when it grows over the unconfirmed pixels alone).
Evidence gather(const std::vector<FusionFrame>& frames, size_t i, float inside, const Consensus& cs, bool with_confirmed,
                const std::vector<cv::Mat1b>* flagged) {
  const FusionFrame& f = frames[i];
  const cv::Mat1b none(f.roi.size(), 0);
  Evidence e{none.clone(), none.clone(), none.clone(), none.clone(), outer_edge(f.w > inside), cs.valid(i)};
  cv::parallel_for_(cv::Range(0, f.roi.height), [&](const cv::Range& rows) {
    for (int y = rows.start; y < rows.end; ++y)
      for (int x = 0; x < f.roi.width; ++x) {
        const cv::Vec3b p = f.img(y, x);
        if (f.w(y, x) <= inside || !instrument_like(p)) continue;
        e.grey(y, x) = 255;
        const cv::Point c(x + f.roi.x, y + f.roi.y);
        const Consensus::Cell cell = cs.at(c);
        if (cell.seen < 2) {  // frame i's own pixel alone
          e.alone(y, x) = 255;
          continue;
        }
        if (contradicted(p, cell.lo_inv, cell.hi)) e.contra(y, x) = 255;
        else if (with_confirmed && confirmed_by_another(frames, i, c, p, inside, flagged)) e.confirmed(y, x) = 255;
      }
  });
  return e;
}

// The frame's instrument regions: connected grey pixels, each region kept when it holds enough
// contradicted pixels left after an opening, or when it is a large region the frame alone sees
// that enters across its edge. `all_grey`: over every grey pixel, else only over those
// contradicted or unconfirmed.
cv::Mat1b regions_of(const Evidence& e, bool all_grey, int& regions) {
  cv::Mat1b seeds, growable = all_grey ? e.grey : e.grey & (e.contra | ~e.confirmed);
  const cv::Mat open = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * kOpenRadius + 1, 2 * kOpenRadius + 1));
  cv::morphologyEx(e.contra, seeds, cv::MORPH_OPEN, open);
  cv::Mat1i labels;
  const int n = cv::connectedComponents(growable, labels, 8, CV_32S);
  std::vector<int> seeded(n, 0), alone(n, 0), area(n, 0);
  std::vector<bool> at_edge(n, false);
  for (int y = 0; y < labels.rows; ++y)
    for (int x = 0; x < labels.cols; ++x) {
      const int k = labels(y, x);
      seeded[k] += seeds(y, x) != 0;
      alone[k] += e.alone(y, x) != 0;
      ++area[k];
      if (e.edge(y, x)) at_edge[k] = true;
    }
  const int min_seed = std::max(kMinSeedPixels, int(kMinSeedShare * e.valid));
  std::vector<bool> keep(n, false);
  regions = 0;
  for (int k = 1; k < n; ++k) {
    keep[k] = seeded[k] >= min_seed ||
              (at_edge[k] && area[k] >= kMinAloneRegionShare * e.valid && alone[k] >= kAloneShare * area[k]);
    regions += keep[k];
  }
  cv::Mat1b out(labels.size(), 0);
  for (int y = 0; y < labels.rows; ++y)
    for (int x = 0; x < labels.cols; ++x)
      if (keep[labels(y, x)]) out(y, x) = 255;
  return out;
}

}  // namespace

bool instrument_like(const cv::Vec3b& p) {
  const int hi = std::max({p[0], p[1], p[2]}), lo = std::min({p[0], p[1], p[2]});
  return hi >= 24 && 5 * (hi - lo) < hi;
}

bool tissue_like(const cv::Vec3b& p) {
  const int hi = std::max({p[0], p[1], p[2]}), lo = std::min({p[0], p[1], p[2]});
  return hi >= 24 && 10 * (hi - lo) >= 3 * hi;
}

InstrumentRemoval find_moving_instruments(const std::vector<FusionFrame>& frames, float inside) {
  // Two passes. The first takes, in each frame, every grey region connected to contradicted
  // pixels. The second grows the contradicted pixels only over grey pixels that no frame confirms
  // from outside its own first-pass regions: where the instrument lies at one place in two frames
  // (its shaft, pivoting about its port) each frame's pixels "confirm" the other's, but both lie
  // in regions that move elsewhere; a still grey thing beside the instrument is confirmed by
  // frames in which it is not joined to one, and stays.
  // Each frame's regions depend on the frames (and, in the second pass, on every frame's first
  // pass) alone: the frames are spread over the workers, and the result is the same for any
  // thread count (endo.mp4's 8 frames: 0.18 s one frame after another).
  const int n = int(frames.size());
  const Consensus cs(frames, inside);
  std::vector<cv::Mat1b> first(n);
  // A frame without grey pixels has no regions (they grow over grey pixels alone): skipped.
  cv::parallel_for_(cv::Range(0, n), [&](const cv::Range& range) {
    for (int i = range.start; i < range.end; ++i) {
      if (!cs.has_grey(i)) continue;
      int unused = 0;
      first[i] = regions_of(gather(frames, i, inside, cs, false, nullptr), true, unused);
      if (cv::countNonZero(first[i]) == 0) first[i].release();  // most frames: a frame-sized mask less held
    }
  });
  const cv::Mat grow = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * kDilateRadius + 1, 2 * kDilateRadius + 1));
  InstrumentRemoval out;
  out.masks.resize(n);
  std::vector<int> regions(n, 0), pixels(n, 0);
  cv::parallel_for_(cv::Range(0, n), [&](const cv::Range& range) {
    for (int i = range.start; i < range.end; ++i) {
      if (!cs.has_grey(i)) continue;
      cv::Mat1b m = regions_of(gather(frames, i, inside, cs, true, &first), false, regions[i]);
      cv::dilate(m, m, grow);
      m.setTo(0, frames[i].w <= inside);
      pixels[i] = cv::countNonZero(m);
      if (pixels[i] > 0) out.masks[i] = m;
    }
  });
  for (int i = 0; i < n; ++i) {
    out.pixels += pixels[i];
    out.regions += regions[i];
  }
  return out;
}

}  // namespace envmap
