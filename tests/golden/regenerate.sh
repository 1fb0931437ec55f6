#!/usr/bin/env bash
# Regenerates the image-diff test inputs (scenes/small/: mesh, cube map, IBL data, AO) and the
# goldens (tests/golden/) with the project's own programs. The one documented command:
#   tests/golden/regenerate.sh [--realtime-only] [BUILD_DIR]   (default: build, with bin/ holding every program)
# --realtime-only keeps the scene inputs and the path-traced golden (14 s on 2 cores) and redoes the realtime ones.
# Review the new images (e.g. rt-reference compare OLD NEW --map diff.png) before committing them.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
REALTIME_ONLY=0
if [ "${1:-}" = "--realtime-only" ]; then REALTIME_ONLY=1; shift; fi
BIN="$(cd "${1:-$ROOT/build}" && pwd)/bin"
SMALL="$ROOT/scenes/small"
GOLD="$ROOT/tests/golden"
# The reference golden: many samples, so that its own noise is small next to the test's (the z-test
# adds both variances); the tests render with another seed and far fewer samples.
GOLDEN_SPP=${GOLDEN_SPP:-4096}
GOLDEN_SEED=7

if [ "$REALTIME_ONLY" = 0 ]; then
"$SMALL/make_blob.sh"

# A small HDR cube map: bright overhead, warm and cool sides fading to a dark red floor.
mkdir -p "$SMALL/cube"
face() {  # face NAME TOP BOTTOM: a vertical gradient (row 0 is up on the side faces)
  oiiotool --pattern "fill:top=$2:bottom=$3" 32x32 3 -d float -o "$SMALL/cube/$1.exr"
}
face py 2.0,1.9,1.8 2.0,1.9,1.8
face ny 0.15,0.05,0.04 0.15,0.05,0.04
face px 1.2,0.7,0.4 0.2,0.08,0.05
face nx 0.6,0.7,0.9 0.15,0.06,0.05
face pz 0.9,0.85,0.8 0.2,0.08,0.06
face nz 0.8,0.6,0.5 0.25,0.1,0.08

rm -rf "$SMALL/ibl"
"$BIN/bake" ibl "$SMALL/cube" --mesh "$SMALL/blob.obj" --ao-out "$SMALL/blob.ao.json" --out "$SMALL/ibl" --seed 1
fi

for m in local seed ibl ibl-noao ibl-sampled; do
  "$BIN/realtime" render "$SMALL/scene.json" --mode "$m" --out "$GOLD/realtime_$m.exr"
done
[ "$REALTIME_ONLY" = 1 ] && { echo "regenerated the realtime goldens with $BIN" >&2; exit 0; }
"$BIN/rt-reference" render "$SMALL/scene.json" --spp "$GOLDEN_SPP" --seed "$GOLDEN_SEED" \
  --out "$GOLD/reference_full.exr" --json "$GOLD/reference.json"
# Keep what the z-test reads (radiance, the object mask, the variance of the mean), at full precision.
oiiotool "$GOLD/reference_full.exr" --ch R,G,B,depth.Z,variance.R,variance.G,variance.B -d float -o "$GOLD/reference.exr"
rm -f "$GOLD/reference_full.exr"
echo "regenerated scenes/small and tests/golden with $BIN" >&2
