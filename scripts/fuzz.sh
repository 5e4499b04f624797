#!/usr/bin/env bash
# Builds the libFuzzer target over the request decoding path (tests/fuzz, Debian's clang with
# ASan + UBSan) into build-fuzz/ and fuzzes it for a bounded time from a seed corpus of valid
# requests. Exits non-zero on any crash, sanitizer report, leak, timeout or out-of-memory
# (the input that caused it is left in build-fuzz/artifacts/).
# Usage: scripts/fuzz.sh [SECONDS (default 600)] [extra libFuzzer flags]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-600}
shift || true
bash scripts/install-deps.sh
out=build-fuzz
mkdir -p "$out"
CC=clang CXX=clang++ cmake -S tests/fuzz -B "$out" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo > "$out/configure.log" 2>&1 ||
  { cat "$out/configure.log"; exit 1; }
cmake --build "$out" -j "$(nproc)"
corpus="$out/corpus"
mkdir -p "$corpus" "$out/artifacts"
SCENEPOSE_FUZZ_WRITE_SEEDS="$corpus" "$out/request_fuzz"
# Inputs that once failed (tests/fuzz/regressions/, e.g. image headers claiming 20000 x 20000
# pixels) run first, once each, under the same limits; they stay in the corpus afterwards.
# Before the header checks of lib/io/image_io.cc the two PNG ones ran out of memory (OpenCV
# allocated 800 MB / 1.2 GB); the JPEG one did not (libjpeg stops at the missing tables).
limits=(-rss_limit_mb=2048 -malloc_limit_mb=512 -timeout=10)
"$out/request_fuzz" "${limits[@]}" tests/fuzz/regressions/* > "$out/regressions.log" 2>&1 ||
  { tail -n 40 "$out/regressions.log"; echo "fuzz.sh: a regression input FAILED"; exit 1; }
echo "fuzz.sh: $(ls tests/fuzz/regressions | wc -l) regression inputs pass"
start=$(date +%s)
# One job per core; 2 GiB RSS and 512 MiB per allocation are well above what a 640 x 480 frame
# needs and far below what a decompression bomb would take.
"$out/request_fuzz" "$corpus" tests/fuzz/regressions -max_total_time="$seconds" -jobs="$(nproc)" \
  -workers="$(nproc)" "${limits[@]}" -max_len=262144 -print_final_stats=1 \
  -artifact_prefix="$out/artifacts/" "$@" > "$out/fuzz.log" 2>&1 || {
  tail -n 60 "$out/fuzz.log" fuzz-*.log 2>/dev/null
  echo "fuzz.sh: FAILED after $(( $(date +%s) - start )) s; inputs in $out/artifacts/"
  exit 1
}
runs=$(grep -ho "stat::number_of_executed_units: *[0-9]*" "$out/fuzz.log" fuzz-*.log 2>/dev/null |
  awk '{s += $2} END {print s + 0}')
rm -f fuzz-*.log
echo "fuzz.sh: ${seconds} s x $(nproc) jobs, ${runs} inputs, corpus $(ls "$corpus" | wc -l) files, no crash"
