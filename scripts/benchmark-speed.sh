#!/usr/bin/env bash
# Issue 27's rows, from one command: the segmentation pipelines' time per frame and accuracy,
# their training times and peaks, the baseline's time per frame and the calibration's validation
# frames, each beside the machine's reference figure (scenepose-reference: a fixed single-thread
# Eigen GEMM and a sort), timed at the start and at the end of the same run, so that rows from
# different machines compare by their ratio to it. Not part of scripts/test.sh.
#
#   scripts/benchmark-speed.sh            # every row (about 1.5 h on 2 cores)
#   SCENES=4 scripts/benchmark-speed.sh   # a quick look: 4 scenes per evaluation set
#
# Sets (rendered, which flatters every method): ln66 seed 66 (developed on) and 2727 (fresh),
# 20 scenes x 3 frames; jhuscene seed 50 (developed on) and 2728 (fresh), 20 scenes x 2 frames.
# The training rows use lmo_frame3's 8 meshes (../shared/data, or SHARED=DIR) with 12 object-free
# views per environment, as issue 15 measured them. Results: build/bench/speed/, the table on
# stdout.
set -euo pipefail
cd "$(dirname "$0")/.."
SCENES=${SCENES:-20}
SHARED=${SHARED:-../shared/data}
scripts/install-deps.sh > /dev/null
cmake --preset release > /dev/null 2>&1 || cmake --preset release
cmake --build --preset release -j "$(nproc)" > /dev/null
BIN=build/bin
OUT=build/bench/speed
mkdir -p "$OUT"
ROWS="$OUT/rows.txt"
: > "$ROWS"
row() { echo "$*" | tee -a "$ROWS"; }
ref_start=$("$BIN/scenepose-reference")

# --- data and bundles -------------------------------------------------------------------------
synth_scenes() {  # preset seed frames out
  [ -d "$4" ] || "$BIN/scenepose-synth" --log-level warn scenes --preset "$1" --objects procedural --out "$4" \
      --scenes "$SCENES" --frames "$3" --seed "$2"
}
synth_scenes ln66 66 3 "$OUT/ln66_s66"
synth_scenes ln66 2727 3 "$OUT/ln66_s2727"
synth_scenes jhuscene 50 2 "$OUT/jhu_s50"
synth_scenes jhuscene 2728 2 "$OUT/jhu_s2728"
timed() {  # log cmd...: runs cmd, appends "seconds peak_kb" to the log's last line
  local log=$1; shift
  /usr/bin/time -f "wall %e s, peak %M KB" "$@" > "$log" 2>&1
  tail -1 "$log"
}
[ -d "$OUT/ln66_views" ] || "$BIN/scenepose-synth" --log-level warn views --objects procedural:ln66 --out "$OUT/ln66_views" \
    --background-views 0 --seed 7
[ -d "$OUT/ln66_midlevel" ] || timed "$OUT/train_ln66_midlevel.log" "$BIN/scenepose-train" --no-calibration \
    --pipeline midlevel --objects procedural:ln66 --views "$OUT/ln66_views" --out "$OUT/ln66_midlevel" > /dev/null
if [ ! -d "$OUT/jhu_views" ]; then
  "$BIN/scenepose-synth" --log-level warn views --objects procedural:jhuscene --out "$OUT/jhu_views" \
      --background-views 0 --azimuths 8 --random-views 4
  "$BIN/scenepose-synth" --log-level warn scenes --preset jhuscene --objects procedural --out "$OUT/jhu_background" \
      --scenes 1 --frames 8 --seed 77
fi
if [ ! -d "$OUT/jhu_hierarchical" ]; then
  # Calibrated on jhuscene validation frames, for the served configuration's row (global
  # verification at the operating point); the paper's rows below use --verification none.
  h=$(timed "$OUT/train_jhu_hierarchical.log" "$BIN/scenepose-train" --validation-presets jhuscene \
      --pipeline hierarchical --objects procedural:jhuscene --views "$OUT/jhu_views" \
      --background "$OUT/jhu_background" --svm-solver liblinear --out "$OUT/jhu_hierarchical")
  echo "$h" > "$OUT/train_jhu_hierarchical.txt"
fi

# --- per-frame rows ---------------------------------------------------------------------------
evaluate() {  # tag dataset bundle eval-args... (VERIFICATION=global for the served configuration)
  local tag=$1 ds=$2 bundle=$3; shift 3
  "$BIN/scenepose-eval" --log-level warn --verification "${VERIFICATION:-none}" --dataset "$ds" --models "$bundle" \
      --seed 1 --json "$OUT/$tag.json" "$@" > "$OUT/$tag.log" 2>&1
  /usr/bin/python3 - "$OUT/$tag.json" "$tag" <<'PY' | tee -a "$ROWS"
import json, sys
r = json.load(open(sys.argv[1]))
t = r["ms_per_frame"]
stages = ", ".join(f"{k} {v:.0f}" for k, v in sorted(r["stages_ms"].items()) if v >= 1)
print(f"{sys.argv[2]}: P {r['precision']['mean']:.3f} R {r['recall']['mean']:.3f} F {r['f1']['mean']:.3f} "
      f"({r['frames']} frames); median {t['median']:.0f} ms, p90 {t['p90']:.0f} ms (stage medians: {stages})")
PY
}
for s in 66 2727; do
  evaluate "baseline_NS+B_ln66_s$s" "$OUT/ln66_s$s" "$OUT/ln66_midlevel" --pipeline baseline --segmentation none \
      --recognizer orr --registration B
  for reg in GB GO; do
    evaluate "midlevel_S+${reg}_ln66_s$s" "$OUT/ln66_s$s" "$OUT/ln66_midlevel" --segmentation predicted --registration "$reg"
  done
done
for s in 50 2728; do
  evaluate "hierarchical_jhuscene_s$s" "$OUT/jhu_s$s" "$OUT/jhu_hierarchical" --pipeline hierarchical --environment dataset \
      --segmentation-cache "$OUT/jhu_segcache_s$s"
  # The same labels (cached), then global verification with the calibrated score (served default).
  VERIFICATION=global evaluate "hierarchical_global_jhuscene_s$s" "$OUT/jhu_s$s" "$OUT/jhu_hierarchical" \
      --pipeline hierarchical --environment dataset --segmentation-cache "$OUT/jhu_segcache_s$s"
done

# --- memory: resident set once loaded (shared by a server's workers) and the peak above it while
# one request runs (what each worker adds), 6 frames each (scenepose-bench) -----------------------
memory() {  # tag dataset bundle bench-args...
  local tag=$1 ds=$2 bundle=$3; shift 3
  "$BIN/scenepose-bench" --dataset "$ds" --models "$bundle" --frames 6 "$@" --benchmark_format=json \
      > "$OUT/mem_$tag.json" 2> "$OUT/mem_$tag.log"
  /usr/bin/python3 - "$OUT/mem_$tag.json" "$tag" <<'PY' | tee -a "$ROWS"
import json, sys
b = json.load(open(sys.argv[1]))["benchmarks"][0]
print(f"memory {sys.argv[2]}: loaded {b['loaded_mb']:.0f} MB, peak per request {b['request_peak_mb']:.0f} MB "
      f"({b['real_time']:.0f} ms per frame)")
PY
}
memory baseline_ln66 "$OUT/ln66_s2727" "$OUT/ln66_midlevel" --pipeline baseline
memory midlevel_ln66 "$OUT/ln66_s2727" "$OUT/ln66_midlevel" --pipeline midlevel --registration GO
memory hierarchical_jhuscene "$OUT/jhu_s2728" "$OUT/jhu_hierarchical" --pipeline hierarchical

# --- training rows ----------------------------------------------------------------------------
hier_s=$(/usr/bin/python3 -c 'import json, sys; print(round(json.load(open(sys.argv[1]))["pipelines"]["hierarchical"]["training"]["seconds"]))' \
    "$OUT/jhu_hierarchical/manifest.json")
row "hierarchical training (jhuscene, 280 views + 8 background frames x 5 environments): ${hier_s} s; with ppf and the calibration: $(cat "$OUT/train_jhu_hierarchical.txt")"
[ -f "$OUT/train_ln66_midlevel.log" ] && row "midlevel training (ln66, 96 views): $(tail -1 "$OUT/train_ln66_midlevel.log")"
if [ -d "$SHARED/lmo_frame3/models" ]; then
  [ -d "$OUT/lmo_views" ] || "$BIN/scenepose-synth" --log-level warn views --objects "$SHARED/lmo_frame3/models" \
      --out "$OUT/lmo_views"
  rm -rf "$OUT/lmo_midlevel" "$OUT/lmo_calibrated"
  t=$(timed "$OUT/train_lmo_midlevel.log" "$BIN/scenepose-train" --no-calibration --pipeline midlevel \
      --objects "$SHARED/lmo_frame3/models" --views "$OUT/lmo_views" --out "$OUT/lmo_midlevel")
  row "midlevel training (lmo_frame3's 8 meshes, $(ls "$OUT"/lmo_views/{train,background}/*/rgb | grep -c png) views): $t;" \
      "$(grep -o 'descriptors [0-9.]* s, codebooks [0-9.]* s, patches [0-9.]* s, SVM [0-9.]* s' "$OUT/train_lmo_midlevel.log")"
  timed "$OUT/train_lmo_calibrated.log" "$BIN/scenepose-train" --objects "$SHARED/lmo_frame3/models" \
      --out "$OUT/lmo_calibrated" > /dev/null
  row "calibration's validation frames (lmo_frame3's 8 meshes, baseline): $(grep -o 'validation frames rendered in [0-9.]* s' "$OUT/train_lmo_calibrated.log");" \
      "$(grep -o 'calibration of [a-z/]*: .*; [0-9.]* s' "$OUT/train_lmo_calibrated.log" | sed 's/:.*;/:/' | tr '\n' ' ')"
else
  row "midlevel training and calibration rows: skipped ($SHARED/lmo_frame3/models is missing; SHARED=DIR)"
fi
ref_end=$("$BIN/scenepose-reference")
echo
echo "reference at the start: $ref_start"
echo "reference at the end:   $ref_end"
echo "rows: $ROWS"
