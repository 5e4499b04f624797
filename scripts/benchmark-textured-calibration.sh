#!/usr/bin/env bash
# Reproduces the README's "textured score that has seen wrong answers" figures: the textured
# bundle of the 10 procedural textured objects (views of every resting orientation, seed 14)
# calibrated without decoys (as before issue 30) and with them (--min-negatives 0, to see the
# fit that the default refuses), each evaluated with global verification on three fresh
# rendered sets: the clutter preset (seed 7301), the textured preset (7302) and the clutter
# preset with 4 decoys per scene and objects leaning up to 30 degrees (7303). About 40 min on 2
# cores. Results in build/bench/textured_cal/*.json and the table on stdout.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=build/bin
OUT=build/bench/textured_cal
mkdir -p "$OUT"
q=(--log-level warn)
[ -d "$OUT/views" ] || "$BIN/scenepose-synth" "${q[@]}" views --objects procedural:textured --out "$OUT/views" \
  --background-views 0 --all-orientations --seed 14
[ -d "$OUT/clutter7301" ] || "$BIN/scenepose-synth" "${q[@]}" scenes --preset clutter --objects procedural:textured \
  --scenes 10 --frames 2 --seed 7301 --out "$OUT/clutter7301"
[ -d "$OUT/textured7302" ] || "$BIN/scenepose-synth" "${q[@]}" scenes --preset textured --objects procedural:textured \
  --scenes 10 --frames 2 --seed 7302 --out "$OUT/textured7302"
[ -d "$OUT/decoys7303" ] || "$BIN/scenepose-synth" "${q[@]}" scenes --preset clutter --objects procedural:textured \
  --scenes 10 --frames 2 --seed 7303 --decoys 4 --max-tilt-deg 30 --out "$OUT/decoys7303"
for cal in plain decoys; do
  extra=(--min-negatives 0)
  [ "$cal" = plain ] && extra+=(--validation-decoy-scenes 0)
  [ -d "$OUT/bundle_$cal" ] || "$BIN/scenepose-train" --log-level info --pipeline textured \
    --objects procedural:textured --views "$OUT/views" --out "$OUT/bundle_$cal" "${extra[@]}" 2>&1 |
    grep "calibration of textured" || true
  for ds in clutter7301 textured7302 decoys7303; do
    "$BIN/scenepose-eval" "${q[@]}" --dataset "$OUT/$ds" --models "$OUT/bundle_$cal" --pipeline textured \
      --min-visib 0.1 --verification global --json "$OUT/${cal}_$ds.json" > /dev/null
  done
done
/usr/bin/python3 - "$OUT" <<'PY'
import json, sys
out = sys.argv[1]
print("| set | calibration | P | R | P / R at 0.5 | ECE |")
print("| --- | --- | --- | --- | --- | --- |")
for ds in ("clutter7301", "textured7302", "decoys7303"):
    for cal in ("plain", "decoys"):
        j = json.load(open(f"{out}/{cal}_{ds}.json"))
        op = j["operating_point"]
        print(f"| {ds} | {cal} | {j['precision']['mean']:.3f} | {j['recall']['mean']:.3f} | "
              f"{op['precision']['mean']:.3f} / {op['recall']['mean']:.3f} | {j['calibration']['ece']:.3f} |")
PY
