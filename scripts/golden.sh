#!/usr/bin/env bash
# Golden runs: every pipeline's outputs on small rendered data, written so that two builds can
# be compared byte for byte (a refactor must not change a single answer).
#
#   scripts/golden.sh record DIR [BIN]    train, run and write DIR/{bundles,outputs}
#   scripts/golden.sh compare DIR [BIN]   run again into DIR.new and diff the outputs with DIR's
#
# BIN is the folder of the binaries (default build/bin). Each pipeline (baseline, midlevel,
# textured, hierarchical) is trained from the same seeded views with small settings (seconds,
# not the papers' sizes), then run per frame and as a tracking stream by scenepose-track-bench
# --dump (poses, scores, explained pixels, label image hashes, track ids; no times) and scored by
# scenepose-eval (BOP CSV without its time column, candidates CSV), and on hand-held videos
# whose frames between full detections are tracked. The bundles' model files
# are compared too, except the manifest's training times. About 10 minutes on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
mode=${1:?record|compare}
dir=${2:?output folder}
BIN=${3:-build/bin}
[ "$mode" = record ] || [ "$mode" = compare ] || { echo "golden.sh: record|compare" >&2; exit 2; }
out=$dir
[ "$mode" = compare ] && out=$dir.new
rm -rf "$out"
mkdir -p "$out/data" "$out/bundles" "$out/outputs"
D=$out/data
B=$out/bundles
O=$out/outputs
q=(--log-level warn)

# Data: the demo set on the table preset (baseline, midlevel, tracking), the textured set, and
# three jhuscene hand tools in one environment (hierarchical). All seeded.
"$BIN/scenepose-synth" "${q[@]}" objects --set demo --out "$D/demo"
"$BIN/scenepose-synth" "${q[@]}" scenes --objects "$D/demo" --out "$D/table" --preset table \
  --scenes 2 --frames 3 --seed 2026
"$BIN/scenepose-synth" "${q[@]}" views --objects "$D/demo" --out "$D/demo_views" --azimuths 4 \
  --random-views 2 --background-views 3 --seed 5
"$BIN/scenepose-synth" "${q[@]}" scenes --objects procedural:textured --out "$D/textured" \
  --preset textured --scenes 1 --frames 2 --seed 2027
"$BIN/scenepose-synth" "${q[@]}" views --objects "$D/textured/models" --out "$D/textured_views" \
  --azimuths 4 --random-views 0 --background-views 0 --all-orientations --seed 6
"$BIN/scenepose-synth" "${q[@]}" scenes --objects procedural:jhuscene --out "$D/jhu" \
  --preset jhuscene --scenes 1 --frames 2 --seed 2028
"$BIN/scenepose-synth" "${q[@]}" views --objects "$D/jhu/models" --out "$D/jhu_views" \
  --azimuths 3 --random-views 0 --background-views 0 --seed 7
# Hand-held videos (1 degree a frame): the frames between full detections are tracked. The
# scenes above move the camera too far between frames for a track to survive.
"$BIN/scenepose-synth" "${q[@]}" scenes --objects "$D/demo" --out "$D/video" --preset table \
  --scenes 1 --frames 8 --sweep-deg 1 --jitter-deg 0.3 --seed 2029
"$BIN/scenepose-synth" "${q[@]}" scenes --objects "$D/textured/models" --out "$D/textured_video" \
  --preset textured --scenes 1 --frames 6 --sweep-deg 1 --jitter-deg 0.3 --seed 2030

small_mid='midlevel.segmentation.codewords=40'
train() {  # NAME PIPELINE ARGS...
  local name=$1 pipeline=$2
  shift 2
  "$BIN/scenepose-train" "${q[@]}" --pipeline "$pipeline" --out "$B/$name" --bundle-id "$name" \
    --version golden --no-calibration "$@"
}
train baseline baseline --objects "$D/demo"
train midlevel midlevel --objects "$D/demo" --views "$D/demo_views" --set "$small_mid"
train textured textured --objects "$D/textured/models" --views "$D/textured_views"
train hierarchical hierarchical --objects "$D/jhu/models" --views "$D/jhu_views" \
  --background "$D/jhu" --svm-solver liblinear --set \
  'hierarchical.segmentation={"codewords": 40, "codebook_samples": 4000, "soft_knn": 8, "sift_seeds": 60, "fpfh_seeds": 60, "seed_samples": 4000, "regions_per_order": 12}'

run() {  # NAME DATASET ARGS...
  local name=$1 data=$2
  shift 2
  "$BIN/scenepose-track-bench" --dataset "$data" --models "$B/$name" --threads 2 --full-every 2 \
    --dump "$O/$name.track.txt" "$@" > /dev/null
  "$BIN/scenepose-eval" "${q[@]}" --dataset "$data" --models "$B/$name" --threads 2 \
    --csv "$O/$name.bop.csv" --candidates-csv "$O/$name.candidates.csv" "$@" > /dev/null
  # BOP's last column is the run time.
  sed -i 's/,[^,]*$//' "$O/$name.bop.csv"
}
run baseline "$D/table"
run midlevel "$D/table"
run textured "$D/textured"
run hierarchical "$D/jhu"
video() {  # NAME DATASET FULL_EVERY: a tracking stream with tracked frames
  "$BIN/scenepose-track-bench" --dataset "$2" --models "$B/$1" --threads 2 --full-every "$3" \
    --dump "$O/$1.video.txt" > /dev/null
}
video baseline "$D/video" 4
video midlevel "$D/video" 4
video textured "$D/textured_video" 3

# The bundles' files, without the manifest's measured training times and the source paths.
(cd "$B" && find . -type f ! -name manifest.json | LC_ALL=C sort | xargs sha256sum) > "$O/bundles.sha256"
for m in "$B"/*/manifest.json; do
  /usr/bin/python3 - "$m" <<'EOF' >> "$O/manifests.txt"
import json, sys
def strip(v):
    if isinstance(v, dict):
        return {k: strip(x) for k, x in v.items() if "second" not in k and k not in ("created", "host", "source")}
    if isinstance(v, list):
        return [strip(x) for x in v]
    return v
print(sys.argv[1].split("/")[-2], json.dumps(strip(json.load(open(sys.argv[1]))), sort_keys=True))
EOF
done

if [ "$mode" = record ]; then
  echo "golden: recorded $(ls "$O" | wc -l) files in $O"
  exit 0
fi
if diff -r "$dir/outputs" "$O" > "$out/diff.txt"; then
  echo "golden: $(ls "$O" | wc -l) outputs byte-identical to $dir/outputs"
else
  echo "golden: outputs differ from $dir/outputs (whole diff in $out/diff.txt):" >&2
  diff -rq "$dir/outputs" "$O" >&2 || true
  exit 1
fi
