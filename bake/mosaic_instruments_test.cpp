// Instrument removal before the fusion (mosaic_instruments.h): aligned frames over a textured,
// tissue-coloured background, a grey bar that moves from frame to frame, a grey square that every
// frame sees in one place, and a grey stub that enters one frame across its edge where no other
// frame sees.
#include <algorithm>
#include <iostream>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "mosaic_crop.h"
#include "mosaic_fusion.h"
#include "mosaic_instruments.h"

namespace envmap {
namespace {

constexpr int kFrames = 5, kStep = 40;  // frame i covers canvas columns [kStep i, kStep i + kFrameW)
const cv::Size kCanvas(400, 200), kFrame(240, 200);
constexpr float kInside = 2.0f;  // as the blend's
const cv::Vec3b kBarGrey(150, 150, 150), kSquareGrey(140, 140, 140);
const cv::Rect kSquare(180, 130, 40, 40);  // canvas; inside every frame
const cv::Rect kStub(0, 150, 36, 20);      // canvas; frame 0 alone sees columns 0-39

// The moving bar of frame i, in canvas pixels, 16 px wide: frames 0 and 4 show it where only one
// other frame sees (near that frame's edge, so the bar's frame has the larger feather weight and
// the robust fusion alone keeps it), frames 1-3 where two or more others do.
cv::Rect bar(int i) {
  const int x[kFrames] = {44, 100, 250, 290, 340};
  return cv::Rect(x[i], 10, 16, 100);
}

// Tissue: reddish, saturated (saturation > 0.4), with blotches a few px across.
cv::Mat3b background() {
  cv::Mat1f n(kCanvas);
  cv::RNG rng(7);
  rng.fill(n, cv::RNG::UNIFORM, 0.0, 1.0);
  cv::GaussianBlur(n, n, cv::Size(0, 0), 2.0);
  cv::normalize(n, n, 0, 1, cv::NORM_MINMAX);
  cv::Mat3b bg(kCanvas);
  for (int y = 0; y < bg.rows; ++y)
    for (int x = 0; x < bg.cols; ++x) {
      const float t = n(y, x);
      bg(y, x) = cv::Vec3b(cv::saturate_cast<uchar>(40 + 50 * t), cv::saturate_cast<uchar>(50 + 50 * t),
                           cv::saturate_cast<uchar>(150 + 80 * t));
    }
  return bg;
}

// The frames as the blend hands them to the fusion: colours and feather weights (distance to the
// frame's edge) in each frame's canvas rectangle. `with_objects`: the bar, square and stub drawn.
std::vector<FusionFrame> frames(bool with_objects) {
  const cv::Mat3b bg = background();
  cv::Mat1b valid(kFrame, 255);
  valid.row(0).setTo(0); valid.row(valid.rows - 1).setTo(0); valid.col(0).setTo(0); valid.col(valid.cols - 1).setTo(0);
  cv::Mat1f w;
  cv::distanceTransform(valid, w, cv::DIST_L2, 3);
  std::vector<FusionFrame> out;
  for (int i = 0; i < kFrames; ++i) {
    const cv::Rect roi(kStep * i, 0, kFrame.width, kFrame.height);
    cv::Mat3b canvas = bg.clone();
    if (with_objects) {
      canvas(bar(i)).setTo(cv::Scalar(kBarGrey));
      canvas(kSquare).setTo(cv::Scalar(kSquareGrey));
      if (i == 0) canvas(kStub).setTo(cv::Scalar(kBarGrey));
    }
    out.push_back({roi, canvas(roi).clone(), w.clone()});
  }
  return out;
}

struct Fused {
  cv::Mat3b raw;
  cv::Mat1b coverage;
};

Fused fuse(std::vector<FusionFrame> fs, bool remove) {
  FeatherFusion f(kCanvas, true, kInside, remove);
  for (FusionFrame& fr : fs) f.add(std::move(fr));
  Fused out;
  f.resolve(out.raw, out.coverage);
  return out;
}

int max_difference(const cv::Vec3b& a, const cv::Vec3b& b) {
  return std::max({std::abs(a[0] - b[0]), std::abs(a[1] - b[1]), std::abs(a[2] - b[2])});
}

// Share of `rect`'s pixels where `a` differs from `b` by more than `levels` in some channel.
double differing(const cv::Mat3b& a, const cv::Mat3b& b, const cv::Rect& rect, int levels) {
  int n = 0;
  for (int y = rect.y; y < rect.br().y; ++y)
    for (int x = rect.x; x < rect.br().x; ++x) n += max_difference(a(y, x), b(y, x)) > levels;
  return double(n) / rect.area();
}

TEST(MosaicInstruments, AMovingGreyBarIsFusedOutAndAStillGreySquareKept) {
  const Fused clean = fuse(frames(false), false);
  const Fused removed = fuse(frames(true), true), kept = fuse(frames(true), false);
  double worst_removed = 0, worst_kept = 0;
  for (int i = 0; i < kFrames; ++i) {
    worst_removed = std::max(worst_removed, differing(removed.raw, clean.raw, bar(i), 8));
    worst_kept = std::max(worst_kept, differing(kept.raw, clean.raw, bar(i), 8));
  }
  std::cout << "[ figures ] worst bar footprint, share off the clean fusion by > 8 levels: removal " << worst_removed
            << ", robust fusion alone " << worst_kept << "\n";
  // Every bar footprint is seen by other frames as tissue: nothing of the bar may be left, even
  // where the robust fusion alone leaves most of it.
  EXPECT_GT(worst_kept, 0.5);
  EXPECT_EQ(worst_removed, 0.0);
  // The still square is scenery: every frame sees it in one place, so it stays, exactly grey.
  EXPECT_EQ(differing(removed.raw, fuse(frames(true), false).raw, kSquare, 0), 0.0);
  for (int y = kSquare.y; y < kSquare.br().y; ++y)
    for (int x = kSquare.x; x < kSquare.br().x; ++x) ASSERT_LE(max_difference(removed.raw(y, x), kSquareGrey), 1);
}

TEST(MosaicInstruments, WhatNoOtherFrameSeesIsInpaintedFromTheTissueNotLeftGreyOrDark) {
  const Fused removed = fuse(frames(true), true), kept = fuse(frames(true), false);
  int stub_kept = 0;
  for (int y = kStub.y; y < kStub.br().y; ++y)
    for (int x = 3; x < kStub.br().x; ++x) stub_kept += instrument_like(kept.raw(y, x));
  // Without the removal the stub is in the mosaic (the robust fusion has nothing to weigh it against).
  EXPECT_GT(stub_kept, 0.9 * (kStub.br().x - 3) * kStub.height);
  const CroppedMosaic c = crop_and_inpaint(removed.raw, removed.coverage, 5.0);
  ASSERT_TRUE(c.failure.empty()) << c.failure;
  int checked = 0;
  for (int y = kStub.y; y < kStub.br().y; ++y)
    for (int x = 0; x < kStub.br().x; ++x) {
      const cv::Point p(x - c.crop.x, y - c.crop.y);
      if (!cv::Rect(0, 0, c.inpainted.cols, c.inpainted.rows).contains(p)) continue;
      ++checked;
      EXPECT_EQ(removed.coverage(y, x), 0) << "stub pixel " << x << "," << y << " still covered";
      const cv::Vec3b v = c.inpainted(p);
      ASSERT_TRUE(tissue_like(v)) << "stub pixel " << x << "," << y << " inpainted as " << v;
      ASSERT_GE(v[2], 100) << "stub pixel " << x << "," << y << " dark";
    }
  EXPECT_GT(checked, kStub.area() / 2);
}

TEST(MosaicInstruments, RegionsAreFoundAndTheMasksDoNotDependOnTheThreadCount) {
  const std::vector<FusionFrame> fs = frames(true);
  const int threads = cv::getNumThreads();
  cv::setNumThreads(1);
  const InstrumentRemoval one = find_moving_instruments(fs, kInside);
  cv::setNumThreads(threads);
  const InstrumentRemoval many = find_moving_instruments(fs, kInside);
  // Each frame's bar, and frame 0's stub.
  EXPECT_EQ(one.regions, kFrames + 1);
  EXPECT_EQ(one.pixels, many.pixels);
  for (int i = 0; i < kFrames; ++i) {
    ASSERT_FALSE(one.masks[i].empty()) << "frame " << i << ": its bar was not found";
    ASSERT_FALSE(many.masks[i].empty()) << "frame " << i << ": its bar was not found";
    EXPECT_EQ(cv::norm(one.masks[i], many.masks[i], cv::NORM_INF), 0) << "frame " << i;
    EXPECT_EQ(cv::countNonZero(one.masks[i](kSquare - fs[i].roi.tl())), 0) << "frame " << i << ": the still square was taken";
  }
}

// A grey patch in one of three aligned frames, where the other two see tissue of one colour: it is
// contradicted when that colour lies more than 24 levels from the grey in some channel, above or
// below, and not when every channel is within 24. The frames sit off the canvas origin.
TEST(MosaicInstruments, TissueContradictsGreyByAnyChannelAboveOrBelow) {
  const cv::Rect patch(40, 35, 30, 30);  // frame pixels
  const cv::Vec3b grey(100, 100, 100);
  auto found = [&](const cv::Vec3b& tissue, cv::Point origin) {
    cv::Mat1b valid(100, 120, uchar(255));
    valid.row(0).setTo(0); valid.row(valid.rows - 1).setTo(0); valid.col(0).setTo(0); valid.col(valid.cols - 1).setTo(0);
    cv::Mat1f w;
    cv::distanceTransform(valid, w, cv::DIST_L2, 3);
    std::vector<FusionFrame> fs;
    for (int i = 0; i < 3; ++i) {
      cv::Mat3b img(valid.size(), cv::Vec3b(60, 70, 180));
      img(patch).setTo(cv::Scalar(i == 0 ? grey : tissue));
      fs.push_back({cv::Rect(origin, valid.size()), img, w.clone()});
    }
    const InstrumentRemoval r = find_moving_instruments(fs, kInside);
    return r.masks[0].empty() ? 0 : cv::countNonZero(r.masks[0](patch));
  };
  // Tissue colours (BGR) and whether they contradict the grey: 24 levels off is not enough, 25 is.
  const std::vector<std::pair<cv::Vec3b, bool>> cases = {
      {{55, 60, 100}, true},   {{100, 100, 160}, true}, {{80, 82, 118}, false},
      {{76, 82, 118}, false},  {{80, 82, 124}, false},  {{75, 90, 118}, true}, {{80, 82, 125}, true}};
  for (const auto& [tissue, contradicts] : cases) {
    ASSERT_TRUE(tissue_like(tissue)) << tissue;
    for (const cv::Point origin : {cv::Point(0, 0), cv::Point(37, 21)})
      EXPECT_EQ(found(tissue, origin), contradicts ? patch.area() : 0) << "tissue " << tissue << ", frames at " << origin;
  }
}

}  // namespace
}  // namespace envmap
