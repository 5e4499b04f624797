#!/usr/bin/env bash
# Reproduces the README's midlevel (ISRR'15) figures on the ln66 benchmark set: trains the
# midlevel bundle on ln66 turntable views only (as the paper does), then runs the nine rows
# NS/S/GS x B/GB/GO with 5 trials each, plus our S rows with grown class regions. The
# segmentation is computed once per frame and reused by every S row (--segmentation-cache).
# Results: build/bench/ln66_midlevel_*.json and the tables on stdout. Takes about an hour.
set -euo pipefail
cd "$(dirname "$0")/.."
TRIALS=${TRIALS:-5}
cmake --preset release > /dev/null 2>&1 || cmake --preset release
cmake --build --preset release -j "$(nproc)" > /dev/null
BIN=build/bin
OUT=build/bench
mkdir -p "$OUT"
[ -d "$OUT/ln66" ] || "$BIN/scenepose-synth" --log-level warn scenes --preset ln66 --objects procedural --out "$OUT/ln66" \
    --scenes 20 --frames 3 --seed 66
[ -d "$OUT/ln66_views" ] || "$BIN/scenepose-synth" --log-level warn views --objects procedural:ln66 \
    --out "$OUT/ln66_views" --background-views 0 --seed 7
if [ ! -d "$OUT/ln66_midlevel" ]; then
  start=$SECONDS
  "$BIN/scenepose-train" --no-calibration --pipeline midlevel --objects procedural:ln66 --views "$OUT/ln66_views" --out "$OUT/ln66_midlevel"
  echo "train: $((SECONDS - start)) s"
fi
rm -rf "$OUT/segcache"
run() {  # seg reg dilation tag
  echo "=== ln66 midlevel: segmentation $1, registration $2, region dilation $3, $TRIALS trials"
  "$BIN/scenepose-eval" --verification none --dataset "$OUT/ln66" --models "$OUT/ln66_midlevel" --segmentation "$1" --registration "$2" \
      --region-dilation "$3" --trials "$TRIALS" --seed 1 --segmentation-cache "$OUT/segcache" \
      --json "$OUT/ln66_midlevel_$4.json" 2> "$OUT/ln66_midlevel_$4.log" | grep -E "overall|segmentation:|time per"
}
for reg in B GB GO; do run predicted "$reg" 0 "S+$reg"; done
for reg in GB GO; do run predicted "$reg" 6 "S+$reg+dilate6"; done
for reg in B GB GO; do run groundtruth "$reg" 0 "GS+$reg"; done
for reg in B GB GO; do run none "$reg" 0 "NS+$reg"; done
