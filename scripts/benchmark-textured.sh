#!/usr/bin/env bash
# Reproduces the README's textured (ICARCV'14 Table II) figures: a `textured` benchmark set of
# 100 frames (25 scenes x 4 camera poses, 4-6 of the 10 textured household objects per frame),
# a bundle trained on rendered views of those objects in every stable resting orientation,
# and the real Kinect milk frame with a model trained on views rendered from the milk points
# seen from around the recording direction. SORSAC and the plain-RANSAC baseline, 5 trials.
# Results: build/bench/textured_*.json, build/bench/milk_*.json and the tables on stdout.
# Takes about 10 minutes (most of it rendering the training views).
set -euo pipefail
cd "$(dirname "$0")/.."
TRIALS=${TRIALS:-5}
SHARED=${SHARED:-../shared/data}
cmake --preset release > /dev/null 2>&1 || cmake --preset release
cmake --build --preset release -j "$(nproc)" > /dev/null
BIN=build/bin
OUT=build/bench
mkdir -p "$OUT"
[ -d "$OUT/textured" ] || "$BIN/scenepose-synth" --log-level warn scenes --preset textured --objects procedural \
    --out "$OUT/textured" --scenes 25 --frames 4 --seed 14
[ -d "$OUT/textured_views" ] || "$BIN/scenepose-synth" --log-level warn views --objects procedural:textured \
    --out "$OUT/textured_views" --background-views 0 --all-orientations --seed 14
if [ ! -d "$OUT/textured_bundle" ]; then
  start=$SECONDS
  "$BIN/scenepose-train" --no-calibration --log-level warn --pipeline textured --objects procedural:textured \
      --views "$OUT/textured_views" --out "$OUT/textured_bundle"
  echo "train textured: $((SECONDS - start)) s"
fi
run() {  # dataset bundle registration tag
  echo "=== $4: registration $3, $TRIALS trials"
  "$BIN/scenepose-eval" --verification none --dataset "$1" --models "$2" --registration "$3" --trials "$TRIALS" --seed 1 \
      --json "$OUT/$4.json" 2> "$OUT/$4.log" | grep -E "overall|true positives|time per"
}
for reg in SORSAC RANSAC; do run "$OUT/textured" "$OUT/textured_bundle" "$reg" "textured_$reg"; done
# The same baseline without the early stop at tau: classic RANSAC that spends its budget.
[ -d "$OUT/textured_bundle_full" ] || "$BIN/scenepose-train" --no-calibration --log-level warn --pipeline textured \
    --objects procedural:textured --views "$OUT/textured_views" --out "$OUT/textured_bundle_full" --ransac-full-budget
run "$OUT/textured" "$OUT/textured_bundle_full" RANSAC textured_RANSAC_full_budget

MILK="$SHARED/kinect_milk"
if [ -d "$MILK" ]; then
  [ -d "$OUT/milk_frame" ] || "$BIN/scenepose-synth" --log-level warn import-pcd \
      --pcd "$MILK/milk_cartoon_all_small_clorox.pcd" --model "$MILK/milk_color.pcd" --out "$OUT/milk_frame"
  [ -d "$OUT/milk_views" ] || "$BIN/scenepose-synth" --log-level warn views --objects "$MILK/milk_color.pcd" \
      --viewpoints sensor --out "$OUT/milk_views" --background-views 0
  [ -d "$OUT/milk_textured" ] || "$BIN/scenepose-train" --no-calibration --log-level warn --pipeline textured \
      --objects "$MILK/milk_color.pcd" --point-normals sensor --views "$OUT/milk_views" --out "$OUT/milk_textured"
  for reg in SORSAC RANSAC; do run "$OUT/milk_frame" "$OUT/milk_textured" "$reg" "milk_$reg"; done
else
  echo "no $MILK: skipping the real milk frame"
fi
