#!/usr/bin/env bash
# fuzz/run.sh TARGET SECONDS [libFuzzer options...]
# Builds the fuzz targets (clang, ASan+UBSan+libFuzzer) in $FUZZ_BUILD (default build-fuzz), then
# fuzzes TARGET (scene_fuzz, obj_fuzz, camera_fuzz, image_fuzz) for SECONDS, starting from the
# committed seed corpus fuzz/corpus/TARGET. New inputs go to $FUZZ_BUILD/corpus/TARGET (not the
# repository); crashes are written to $FUZZ_BUILD/findings/TARGET/.
# FUZZ_CORPUS=1 fuzz/run.sh make_corpus 0 regenerates the seed corpus with the project's writers.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD="${FUZZ_BUILD:-$ROOT/build-fuzz}"
TARGET="${1:?usage: fuzz/run.sh TARGET SECONDS}"
SECONDS_TO_RUN="${2:?usage: fuzz/run.sh TARGET SECONDS}"
shift 2

if [ ! -f "$BUILD/CMakeCache.txt" ]; then
  CC=clang-14 CXX=clang++-14 cmake -S "$ROOT/fuzz" -B "$BUILD" >/dev/null
fi
cmake --build "$BUILD" -j "${FUZZ_JOBS:-2}" --target "$TARGET" >/dev/null

if [ "$TARGET" = make_corpus ]; then
  rm -rf "$ROOT/fuzz/corpus"
  "$BUILD/make_corpus" "$ROOT/fuzz/corpus"
  exit 0
fi

EXTRA=()
case "$TARGET" in
  # OIIO 2.4's PNG reader leaks its error string when libpng longjmps out of a truncated file
  # (PNGInput::PngReadCallback -> geterror): a third-party leak, so leaks are not findings here.
  image_fuzz) MAX_LEN=65536; EXTRA=(-detect_leaks=0); ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=0}" ;;
  *) MAX_LEN=16384 ;;
esac
WORK="$BUILD/corpus/$TARGET"
FINDINGS="$BUILD/findings/$TARGET"
mkdir -p "$WORK" "$FINDINGS"
# UBSan findings abort (the build uses -fno-sanitize-recover); leaks are findings too.
# The targets write each input to a temporary file: keep those in memory when possible.
[ -d /dev/shm ] && [ -w /dev/shm ] && export TMPDIR="${TMPDIR:-/dev/shm}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:allocator_may_return_null=0}"
exec "$BUILD/$TARGET" -max_total_time="$SECONDS_TO_RUN" -max_len="$MAX_LEN" -rss_limit_mb=2048 \
  -malloc_limit_mb=2048 -timeout=10 -print_final_stats=1 -artifact_prefix="$FINDINGS/" \
  "${EXTRA[@]}" "$@" "$WORK" "$ROOT/fuzz/corpus/$TARGET"
