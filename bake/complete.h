#pragma once
// `bake cubemap --mapping sphere --fill complete`: the sphere the footage did not see, filled with
// texture synthesized from the part it saw, instead of the mirrored, blurred mosaic that fades to
// its mean colour (cubemap_mapping.h).
//
// Patch-based completion in the manner of Wexler, Shechtman and Irani (2007): coarse to fine over a
// pyramid of the cube, each level alternates a nearest-neighbour field (every unseen texel's 7 x 7
// patch -> the most similar patch lying wholly in the seen part, in any of four quarter turns,
// found by PatchMatch: propagation and random search) with voting (each unseen texel becomes the
// mean of what the 3 x 3 patches nearest it copy there). The coarsest level starts as 8 x 8 blocks
// copied from random places of the seen part. It runs on the cube itself: every face is read with
// a border of its neighbours' texels (looked up through the directions beyond its edges), so a
// patch straddles a face edge like any other place, the patches of both faces vote on an edge
// texel, and a copy carries on across an edge, turned as the neighbour face's frame is.
#include <cstdint>

#include "cubemap_mapping.h"

namespace envmap {

struct CompleteOptions {
  int patch_radius = 3;       // patches of (2r+1)^2 texels, r >= 2
  int coarsest = 16;          // the smallest face size of the pyramid
  int iterations = 4;         // search + vote rounds per level (twice as many at the coarsest)
  bool across_edges = true;   // false: each face is synthesized alone, its border clamped (the
                              // counter-example of the seam test; never what the tool does)
  std::uint32_t seed = 1;
};

// `cube` with every texel where `seen` is zero replaced by synthesized texture; the seen texels
// are returned unchanged and the unseen ones' input values are not used. The coarsest level starts
// as blocks copied from random places of the seen part. The result is a pure function of the
// inputs and the options, whatever the thread count. Throws Error when no patch lies wholly in the
// seen part.
CubeMap complete_cubemap(const CubeMap& cube, const CubeMask& seen, const CompleteOptions& options = {});

// ---- measures (the tests' and the command's report) ----

// The share of the sphere's solid angle that `seen` marks.
double seen_fraction(const CubeMask& seen);

// Flat texels: those whose (2 radius + 1)^2 neighbourhood (across face edges) has a luma standard
// deviation below `factor` times the median of that over the seen texels (luma of gamma-encoded
// values). Shares of the sphere's solid angle: all flat texels, and the largest connected region of
// them (4-neighbours, across face edges). NaN when nothing is seen.
struct FlatReport {
  double fraction = 0;
  double largest = 0;
};
FlatReport flat_report(const CubeMap& cube, const CubeMask& seen, int radius = 2, double factor = 0.25);

// Per cube edge (12), the mean absolute difference between the texels facing each other across it,
// over the mean absolute difference between neighbouring texels (in the same direction) inside the
// two faces, within `band` texels of the edge. Gamma-encoded RGB.
struct SeamReport {
  double worst = 0;  // the largest of the 12 ratios
  double mean = 0;   // their mean
};
SeamReport seam_report(const CubeMap& cube, int band = 8);

}  // namespace envmap
