#!/usr/bin/env bash
# The environment from footage, several ways, against the liver inside the cavity (issue 16 §2).
#
#   rt-reference/fidelity.sh BIN_DIR OUT_DIR [--size N] [--truth-spp N] [--spp N] [--frames N]
#                            [--modes "local seed ibl ibl-noao ibl-sampled"]
#
# A `bake synth --cavity` sequence is the footage and its cavity is the truth: the liver placed in
# it and path traced with the cavity as geometry (all bounces, the scope light). From the footage
# the environment is baked each way below, the liver is rendered in it by the reference and every
# realtime mode, and each image is compared with the truth over the liver's pixels alone
# (`rt-reference compare --mask-from --object-only`). Writes OUT_DIR/fidelity.csv (environment,
# renderer, mode, flip_mean, rmse, seconds: the reference's render time, a realtime mode's mean
# frame time from `realtime bench`), fidelity.json, fidelity.svg/png (error against time) and
# every scene and image it measured.
#
# The ways (each is one more modelling step than the one before it):
#   seed-crop       the thesis's: six squares cut from the mosaic, no geometry, at infinity
#   sphere          each mosaic pixel at its direction through the reference camera, the unseen
#                   sphere mirrored and blurred (bake cubemap --fill mirror), at infinity
#   sphere-complete the same with the unseen sphere synthesised (--fill complete, the default)
#   distance        the (mirror-filled) sphere on a proxy sphere about the liver (environment.proxy): a
#                   parallax-corrected lookup, radius from the footage's depth
#   relit           the proxy's texels relit for the scene's lights instead of the filming scope
#                   (bake scene --relight)
#   relit-complete  the same on the completed sphere
#   relit-depth     relit on the frames' depth (environment.proxy.distance) instead of a sphere
#   oracle          not from footage: the cavity's own light (path traced, all bounces, the scene's
#                   lights, without the liver) seen from the liver's centre, on its true distances.
#                   A reference ceiling for the physically based modes (its faces are SIZE/4 px and
#                   carry the path tracer's noise); left out of the goal's verdict.
set -Eeuo pipefail  # -E: the ERR trap below fires inside functions too
usage() { echo "usage: rt-reference/fidelity.sh BIN_DIR OUT_DIR [--size N] [--truth-spp N] [--spp N] [--frames N] [--modes \"M ...\"]" >&2; exit 2; }
[ $# -ge 2 ] || usage
[ -d "$1" ] || { echo "fidelity.sh: $1: no such folder (the programs' bin/)" >&2; exit 2; }
BIN="$(cd "$1" && pwd)"; OUT="$2"; shift 2
SIZE=256 TRUTH_SPP=256 SPP=64 FRAMES=8 MODES="local seed ibl ibl-noao ibl-sampled"
while [ $# -gt 0 ]; do
  [ $# -ge 2 ] || usage
  case "$1" in
    --size) SIZE="$2"; shift 2 ;;
    --truth-spp) TRUTH_SPP="$2"; shift 2 ;;
    --spp) SPP="$2"; shift 2 ;;
    --frames) FRAMES="$2"; shift 2 ;;
    --modes) MODES="$2"; shift 2 ;;
    *) echo "fidelity.sh: unknown option '$1'" >&2; exit 2 ;;
  esac
done
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
mkdir -p "$OUT"
cd "$OUT"
# A step that fails stops the script with one line; its own message is in OUT/logs/.
mkdir -p logs
exec 3>&2  # the trap's line reaches the caller even from a step whose stderr goes to a log
trap 'echo "fidelity.sh: a step failed (line $LINENO); its messages are in $PWD/logs/" >&3' ERR
command -v oiiotool >/dev/null || { echo "fidelity.sh: needs oiiotool (Debian openimageio-tools) for the oracle's cube faces" >&2; exit 2; }
# Every result comes from this run: a rerun with fewer frames must not mosaic the last run's.
rm -rf cavity frames mosaic cube_* oracle_*.json oracle_faces oracle.cube oracle.distance ./*.exr ./*.exr.json ./*.bench.json fidelity.csv fidelity.json
log() { printf '== fidelity: %s\n' "$*" >&2; }
now() { date +%s.%N; }
field() { python3 -c "import json,sys; j=json.load(open(sys.argv[1])); print(eval(sys.argv[2]))" "$@"; }

# The base scene: the liver at the requested size, every path absolute (bake scene rewrites them).
python3 - "$ROOT/scenes/liver" "$SIZE" > base.json <<'PY'
import json, sys
d, n = sys.argv[1], int(sys.argv[2])
j = json.load(open(d + '/scene.json'))
j['camera']['resolution'] = [n, n]
j['mesh']['obj'] = d + '/' + j['mesh']['obj']
j['material']['base_texture'] = d + '/' + j['material']['base_texture']
j['environment'] = {'constant': [0, 0, 0]}
print(json.dumps(j))
PY

log "footage: bake synth --cavity ($FRAMES frames), mosaic"
"$BIN/bake" synth --cavity --frames "$FRAMES" --out cavity >/dev/null 2>logs/synth.log
mkdir -p frames && cp cavity/frame_*.png frames/
"$BIN/bake" mosaic --camera cavity/camera.json --out mosaic frames >/dev/null 2>logs/mosaic.log

log "truth: the liver inside the cavity, $TRUTH_SPP spp"
"$BIN/bake" scene base.json --cavity cavity --enclosure --cube cavity/truth_lit --out truth.json >/dev/null 2>logs/truth.log
"$BIN/rt-reference" render truth.json --out truth.exr --spp "$TRUTH_SPP" --seed 1 >/dev/null 2>>logs/truth.log

log "environments"
for c in "seed-crop --mapping seed-crop" "sphere --mapping sphere --fill mirror" "sphere-complete --mapping sphere --fill complete"; do
  # shellcheck disable=SC2086  # name, then bake cubemap's options, as words
  set -- $c
  name="$1"; shift
  "$BIN/bake" cubemap mosaic/mosaic_inpainted.png "$@" --out "cube_$name" >/dev/null 2>"logs/cube_$name.log"
done
WAYS=(seed-crop sphere sphere-complete distance relit relit-complete relit-depth oracle)
declare -A SCENE_ARGS=([seed-crop]="--cube cube_seed-crop" [sphere]="--cube cube_sphere"
  [sphere-complete]="--cube cube_sphere-complete" [distance]="--cube cube_sphere --proxy liver"
  [relit]="--cube cube_sphere --proxy liver --relight" [relit-complete]="--cube cube_sphere-complete --proxy liver --relight"
  [relit-depth]="--cube cube_sphere --proxy depth --relight")

# The oracle: six 90-degree views from the liver's centre of truth.json's scene without the liver,
# the scope light left where the viewer's camera is (a spot light there);
# each face flopped into the cube's left-handed layout (core/cubemap.h: +x's u runs along -z).
oracle_cube() {
  local size=$(( SIZE / 4 > 16 ? SIZE / 4 : 16 ))
  mkdir -p oracle_faces oracle.cube oracle.distance
  python3 - truth.json "$size" <<'PY2'
import json, sys
t = json.load(open(sys.argv[1])); n = int(sys.argv[2])
cam = t['camera']; p, c = cam['position'], cam['target']
fwd = [c[i] - p[i] for i in range(3)]
for l in t['lights']:
    if l['type'] == 'scope': l.update(type='spot', position=p, direction=fwd)
# The liver shrunk to a speck 2 mm below the centre: no view sees it. (Moved far away instead, it
# would stretch the scene's bounds, and the ray offsets that scale with them.)
t['mesh']['translate'] = [c[0], c[1] - 0.002, c[2]]
t['mesh']['scale'] = 1e-5
t['environment'] = {'constant': [0, 0, 0]}
axes = {'px': ([1, 0, 0], [0, 1, 0]), 'nx': ([-1, 0, 0], [0, 1, 0]), 'py': ([0, 1, 0], [0, 0, -1]),
        'ny': ([0, -1, 0], [0, 0, 1]), 'pz': ([0, 0, 1], [0, 1, 0]), 'nz': ([0, 0, -1], [0, 1, 0])}
for f, (a, up) in axes.items():
    t['camera'] = {'fov_y_deg': 90, 'position': c, 'target': [c[i] + a[i] for i in range(3)], 'up': up, 'resolution': [n, n]}
    json.dump(t, open('oracle_%s.json' % f, 'w'))  # beside truth.json: its relative paths hold
PY2
  for f in px nx py ny pz nz; do
    "$BIN/rt-reference" render "oracle_$f.json" --out "oracle_faces/$f.exr" --spp "$TRUTH_SPP" --seed 1 >/dev/null
    oiiotool "oracle_faces/$f.exr" --ch R,G,B --flop -o "oracle.cube/$f.exr"
    oiiotool "oracle_faces/$f.exr" --ch "R=depth.Z,G=depth.Z,B=depth.Z" --flop -o "oracle.distance/$f.exr"
  done
  # The liver's scene as relit.json has it (an earlier way in WAYS), its environment the oracle's.
  python3 - relit.json cavity/poses.json > oracle.json <<'PY2'
import json, sys
j = json.load(open(sys.argv[1])); bound = 2 * max(json.load(open(sys.argv[2]))['scene']['wall_semi_axes'])
c = j['camera']['target']
j['environment'] = {'cube': 'oracle.cube', 'proxy': {'center': c, 'capture': c, 'radius': bound, 'distance': 'oracle.distance'}}
print(json.dumps(j))
PY2
}

echo "environment,renderer,mode,flip_mean,rmse,seconds" > fidelity.csv.tmp
row() {  # row WAY RENDERER MODE IMAGE SECONDS
  "$BIN/rt-reference" compare truth.exr "$4" --mask-from "$1.reference.exr" --object-only --json "$4.json" >/dev/null 2>>"logs/$1.log"
  echo "$1,$2,$3,$(field "$4.json" "round(j['flip']['mean'],5)"),$(field "$4.json" "'%.6g' % j['rmse']"),$5" >> fidelity.csv.tmp
}
for way in "${WAYS[@]}"; do
  log "$way"
  if [ "$way" = oracle ]; then oracle_cube 2>"logs/$way.log"
  # shellcheck disable=SC2086  # the arguments are words
  else "$BIN/bake" scene base.json --cavity cavity ${SCENE_ARGS[$way]} --out "$way.json" >/dev/null 2>"logs/$way.log"; fi
  s=$(now); "$BIN/rt-reference" render "$way.json" --out "$way.reference.exr" --spp "$SPP" --seed 1 >/dev/null 2>>"logs/$way.log"; e=$(now)
  row "$way" reference path-traced "$way.reference.exr" "$(printf '%.3f' "$(echo "$e - $s" | bc)")"
  for m in $MODES; do
    "$BIN/realtime" render "$way.json" --mode "$m" --out "$way.$m.exr" >/dev/null 2>>"logs/$way.log"
    "$BIN/realtime" bench "$way.json" --mode "$m" --frames 30 > "$way.$m.bench.json" 2>>"logs/$way.log"
    row "$way" realtime "$m" "$way.$m.exr" "$(field "$way.$m.bench.json" "j['mean_ms'] / 1000")"
  done
done
mv fidelity.csv.tmp fidelity.csv

# The chart: error against time, one point per environment and renderer/mode.
cat > fidelity.gp <<'GP'
set datafile separator ','
set key outside right
set logscale x
set xlabel 'seconds (reference: render; realtime: frame)'
set ylabel 'mean FLIP over the liver, against the in-cavity truth'
set grid
GP
{
  printf "plot "
  sep=""
  for way in "${WAYS[@]}"; do
    printf "%s'fidelity.csv' using (strcol(1) eq '%s' ? \$6 : 1/0):4 with points pointsize 1.5 title '%s'" "$sep" "$way" "$way"
    sep=", "
  done
  printf ", 'fidelity.csv' using 6:4:3 with labels font ',7' offset 0,0.7 notitle\n"  # each point's mode
} > fidelity.plot
if command -v gnuplot >/dev/null; then
  { cat fidelity.gp; echo "set terminal svg size 900,560 dynamic"; echo "set output 'fidelity.svg'"; cat fidelity.plot;
    echo "set terminal pngcairo size 900,560"; echo "set output 'fidelity.png'"; cat fidelity.plot; } > fidelity.full.gp
  gnuplot fidelity.full.gp 2>/dev/null || gnuplot <(sed '/pngcairo/,$d' fidelity.full.gp)
fi
python3 - > fidelity.json.tmp <<'PY'
import csv, json
rows = list(csv.DictReader(open('fidelity.csv')))
for r in rows:
    for k in ('flip_mean', 'rmse', 'seconds'): r[k] = float(r[k])
seed = {r['environment']: r for r in rows if r['mode'] == 'seed'}
# The oracle is not an environment from footage: no part of the verdict.
realtime = [r for r in rows if r['renderer'] == 'realtime' and r['environment'] != 'oracle']
for r in realtime:
    if r['environment'] in seed: r['frame_time_over_seed'] = r['seconds'] / seed[r['environment']]['seconds']
out = {'rows': rows}
if realtime:
    out['best_realtime'] = min(realtime, key=lambda r: r['flip_mean'])
    # The goal: FLIP <= 0.05 at <= 1.5x the seed shader's frame time, by any realtime row.
    timed = [r for r in realtime if 'frame_time_over_seed' in r]
    out['goal'] = {'flip': 0.05, 'frame_time_over_seed': 1.5,
                   'met': any(r['flip_mean'] <= 0.05 and r['frame_time_over_seed'] <= 1.5 for r in timed) if timed else None}
print(json.dumps(out))
PY
mv fidelity.json.tmp fidelity.json
log "wrote $OUT/fidelity.csv"
