#!/usr/bin/env bash
# The main job end to end on the shipped defaults: build, generate the procedural objects
# and a small cluttered dataset, train models/demo, start the server on a free loopback port,
# wait for SERVING, estimate every frame, print the detections and a summary line, stop.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake --preset release > /dev/null 2>&1 || cmake --preset release  # quiet unless it fails
cmake --build --preset release -j "$(nproc)"

BIN=build/bin
WORK=build/demo
rm -rf "$WORK"
mkdir -p "$WORK"
"$BIN/scenepose-synth" --log-level warn objects --set demo --out "$WORK/objects"
"$BIN/scenepose-synth" --log-level warn scenes --objects "$WORK/objects" --out "$WORK/dataset" \
  --preset table --scenes 4 --frames 3 --seed 2026
rm -rf models/demo
"$BIN/scenepose-train" --log-level warn --pipeline baseline --objects "$WORK/objects" \
  --out models/demo --bundle-id demo

"$BIN/scenepose-server" --models models/demo --listen 127.0.0.1:0 --port-file "$WORK/port" \
  --workers 1 --log-level warn &
server=$!
trap 'kill -TERM $server 2>/dev/null || true' EXIT
for _ in $(seq 100); do [ -s "$WORK/port" ] && break; sleep 0.1; done
addr="127.0.0.1:$(cat "$WORK/port")"
"$BIN/scenepose-client" --server "$addr" --deadline-ms 30000 health --wait > /dev/null
echo "demo: server $addr is SERVING models/demo"
"$BIN/scenepose-client" --server "$addr" --deadline-ms 60000 estimate --dataset "$WORK/dataset" \
  --csv "$WORK/results.csv" --summary-label demo | tee "$WORK/estimate.log" | grep -v "^demo:"
kill -TERM $server
wait $server
trap - EXIT
tail -n 1 "$WORK/estimate.log"
