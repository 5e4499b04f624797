#!/usr/bin/env bash
# Builds the three libFuzzer targets with Debian's clang, ASan and UBSan, and fuzzes each for a
# bounded time from a seed corpus of valid inputs:
#   request_fuzz  (tests/fuzz, build-fuzz/): the request decoding path, no pipeline;
#   model_fuzz    (tests/fuzz, build-fuzz/): object model files (PLY, PCD, OBJ, glTF, GLB, STL)
#                 through LoadModel, Assimp included;
#   pipeline_fuzz (the whole project with SCENEPOSE_FUZZ=ON, build-fuzz-pipeline/): valid
#                 frames of at most 96 x 72 run through Pipeline::Run on a two-object bundle.
# Exits non-zero on any crash, sanitizer report, leak, timeout or out-of-memory (the input
# that caused it is left in build-fuzz*/artifacts/).
# Usage: scripts/fuzz.sh [SECONDS per target (default 600)] [extra libFuzzer flags]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-600}
shift || true
bash scripts/install-deps.sh
start=$(date +%s)

out=build-fuzz
mkdir -p "$out"
CC=clang CXX=clang++ cmake -S tests/fuzz -B "$out" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo > "$out/configure.log" 2>&1 ||
  { cat "$out/configure.log"; exit 1; }
cmake --build "$out" -j "$(nproc)"
pout=build-fuzz-pipeline
mkdir -p "$pout"
CC=clang CXX=clang++ cmake -S . -B "$pout" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DSCENEPOSE_FUZZ=ON \
  -DSCENEPOSE_BUILD_TESTS=OFF > "$pout/configure.log" 2>&1 || { cat "$pout/configure.log"; exit 1; }
cmake --build "$pout" -j "$(nproc)" --target pipeline_fuzz
built=$(date +%s)
echo "fuzz.sh: the targets built in $((built - start)) s"

# fuzz NAME BINARY OUTDIR MAX_LEN LIMITS...: seeds, the regression inputs once each, then
# -max_total_time=$seconds on every core.
fuzz() {
  local name=$1 bin=$2 dir=$3 max_len=$4
  shift 4
  local limits=("$@")
  local corpus="$dir/corpus"
  mkdir -p "$corpus" "$dir/artifacts"
  SCENEPOSE_FUZZ_WRITE_SEEDS="$corpus" "$bin"
  # Inputs that once failed (tests/fuzz/regressions/, e.g. image headers claiming 20000 x 20000
  # pixels, absurd intrinsics and depth scales) run first, once each, under the same limits;
  # they stay in the corpus afterwards. Before the header checks of lib/io/image_io.cc the two
  # PNG ones ran out of memory (OpenCV allocated 800 MB / 1.2 GB).
  "$bin" "${limits[@]}" tests/fuzz/regressions/* > "$dir/regressions.log" 2>&1 ||
    { tail -n 40 "$dir/regressions.log"; echo "fuzz.sh: $name: a regression input FAILED"; exit 1; }
  echo "fuzz.sh: $name: $(ls tests/fuzz/regressions | wc -l) regression inputs pass"
  local t0 abs_bin abs_reg
  t0=$(date +%s)
  abs_bin=$(realpath "$bin")
  abs_reg=$(realpath tests/fuzz/regressions)
  # From $dir, so that the jobs' fuzz-N.log files land there.
  (cd "$dir" && "$abs_bin" corpus "$abs_reg" -max_total_time="$seconds" \
    -jobs="$(nproc)" -workers="$(nproc)" "${limits[@]}" -max_len="$max_len" -print_final_stats=1 \
    -artifact_prefix=artifacts/ "${EXTRA[@]}" > fuzz.log 2>&1) || {
    tail -n 60 "$dir/fuzz.log" "$dir"/fuzz-*.log 2>/dev/null
    echo "fuzz.sh: $name FAILED after $(( $(date +%s) - t0 )) s; inputs in $dir/artifacts/"
    exit 1
  }
  local runs
  runs=$(grep -ho "stat::number_of_executed_units: *[0-9]*" "$dir/fuzz.log" "$dir"/fuzz-*.log 2>/dev/null |
    awk '{s += $2} END {print s + 0}')
  rm -f "$dir"/fuzz-*.log
  echo "fuzz.sh: $name: ${seconds} s x $(nproc) jobs, ${runs} inputs, corpus $(ls "$corpus" | wc -l) files, no crash"
}
EXTRA=("$@")
# 2 GiB RSS and 512 MiB per allocation are well above what a 640 x 480 frame needs and far
# below what a decompression bomb would take.
fuzz request_fuzz "$out/request_fuzz" "$out" 262144 -rss_limit_mb=2048 -malloc_limit_mb=512 -timeout=10
# Model files: Assimp 5.2.5 leaks a decoded buffer on a bad glTF data URI (its issue #6508),
# suppressed by name in tests/fuzz/model_fuzz.lsan.supp.
mkdir -p "$out/model"
LSAN_OPTIONS="suppressions=$(realpath tests/fuzz/model_fuzz.lsan.supp)" \
  fuzz model_fuzz "$out/model_fuzz" "$out/model" 65536 -rss_limit_mb=2048 -malloc_limit_mb=512 -timeout=10
# Each pipeline run stops itself after 2 s (its cancellation check); 30 s is a hang.
fuzz pipeline_fuzz "$pout/bin/pipeline_fuzz" "$pout" 65536 -rss_limit_mb=2048 -malloc_limit_mb=512 -timeout=30
echo "fuzz.sh: done in $(( $(date +%s) - start )) s"
