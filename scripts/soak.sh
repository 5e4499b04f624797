#!/usr/bin/env bash
# Soak test (bounded): one scenepose-server (--workers 2 --queue 8, the demo bundle) under
# several clients at once for SECONDS (default 240):
#   - a closed loop of 3 unary callers (more than the 2 workers: requests queue);
#   - an open loop of Poisson arrivals at 3 / s on top (together past capacity: some are
#     refused with RESOURCE_EXHAUSTED, the documented answer of a full queue);
#   - a camera stream of 5 frames / s with --newest-only (frames the pool cannot take are
#     answered SKIPPED);
#   - a bundle reload (SIGHUP) every 20 s, swapped in between requests.
# The server's resident set (VmRSS from /proc) is sampled every 2 s into rss.csv. Passes when
#   - the server is alive at the end and exits cleanly on SIGTERM;
#   - every answer of every client is OK, RESOURCE_EXHAUSTED or SKIPPED, and each client got
#     OK answers;
#   - the largest RSS of the last third exceeds the largest RSS of the middle third by at most
#     SCENEPOSE_SOAK_RSS_MB (default 16) MiB. The first third is warm-up (allocator pools,
#     OpenCV / OpenMP buffers, gRPC arenas); RSS then swings by about a bundle with every
#     reload (two bundles are resident while one is swapped for the other), so the peaks of
#     equal stretches are compared: memory that leaks per request or per reload raises them.
# Usage: scripts/soak.sh [SECONDS]; builds the release preset when its binaries are missing.
# Output (reports, server log, rss.csv) in build/soak/.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-240}
bound_mb=${SCENEPOSE_SOAK_RSS_MB:-16}
BIN=build/bin
if [ ! -x "$BIN/scenepose-server" ] || [ ! -x "$BIN/scenepose-client" ]; then
  bash scripts/install-deps.sh
  cmake --preset release > /dev/null
  cmake --build --preset release -j "$(nproc)"
fi
say() { echo "soak: $*"; }
WORK=build/soak
rm -rf "$WORK"
mkdir -p "$WORK"
"$BIN/scenepose-synth" --log-level warn objects --set demo --out "$WORK/objects"
"$BIN/scenepose-synth" --log-level warn scenes --objects "$WORK/objects" --out "$WORK/dataset" \
  --preset table --scenes 4 --frames 3 --seed 2026
"$BIN/scenepose-train" --no-calibration --log-level warn --pipeline baseline --objects "$WORK/objects" \
  --out "$WORK/models" --bundle-id soak

"$BIN/scenepose-server" --models "$WORK/models" --listen 127.0.0.1:0 --port-file "$WORK/port" \
  --workers 2 --queue 8 --metrics-listen 127.0.0.1:0 --metrics-port-file "$WORK/metrics_port" \
  --log-level info --summary-seconds 60 > "$WORK/server.log" 2>&1 &
server=$!
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  kill -TERM "$server" 2>/dev/null || true
}
trap cleanup EXIT
for _ in $(seq 300); do [ -s "$WORK/port" ] && [ -s "$WORK/metrics_port" ] && break; sleep 0.1; done
addr="127.0.0.1:$(cat "$WORK/port")"
"$BIN/scenepose-client" --server "$addr" --deadline-ms 60000 health --wait > /dev/null
say "server $addr (pid $server) SERVING; ${seconds} s with 3 clients and a reload every 20 s"

client() {  # name, load flags...
  local name=$1; shift
  "$BIN/scenepose-client" --server "$addr" --deadline-ms 60000 load --dataset "$WORK/dataset" \
    --warmup 0 --duration "$seconds" --json "$WORK/$name.json" "$@" > "$WORK/$name.log" 2>&1 &
  pids+=($!)
}
client closed --concurrency 3
client poisson --rate 3 --poisson --seed 7
client stream --stream --newest-only --rate 5

rss_kb() { awk '/^VmRSS:/ {print $2}' "/proc/$server/status"; }
echo "t_s,rss_kb" > "$WORK/rss.csv"
start=$SECONDS
next_reload=20
reloads=0
while kill -0 "$server" 2>/dev/null; do
  t=$((SECONDS - start))
  echo "$t,$(rss_kb)" >> "$WORK/rss.csv"
  alive=0
  for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null && alive=1; done
  [ $alive -eq 1 ] || break
  if [ "$t" -ge "$next_reload" ] && [ "$t" -lt "$seconds" ]; then
    kill -HUP "$server"
    reloads=$((reloads + 1))
    next_reload=$((next_reload + 20))
  fi
  sleep 2
done
kill -0 "$server" 2>/dev/null || { say "FAILED: the server died"; tail -n 40 "$WORK/server.log"; exit 1; }
failed=0
for p in "${pids[@]}"; do wait "$p" || failed=1; done
pids=()
curl_metrics=$(/usr/bin/python3 -c "import urllib.request,sys; print(urllib.request.urlopen('http://127.0.0.1:' + sys.argv[1] + '/metrics', timeout=10).read().decode())" "$(cat "$WORK/metrics_port")")
echo "$curl_metrics" > "$WORK/metrics.txt"
kill -TERM "$server"
wait "$server" || { say "FAILED: the server exited with $?"; exit 1; }
trap - EXIT

/usr/bin/python3 - "$WORK" "$bound_mb" "$reloads" "$failed" <<'EOF'
import csv, json, re, sys
work, bound_mb, reloads, failed = sys.argv[1], float(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
ok = failed == 0
allowed = {"RESOURCE_EXHAUSTED", "SKIPPED"}
seen = {}  # (method, status) -> answers the clients counted
for name in ("closed", "poisson", "stream"):
    j = json.load(open(f"{work}/{name}.json"))
    method = "StreamEstimate" if name == "stream" else "Estimate"
    for code, n in list(j["errors"].items()) + [("OK", j["ok"])]:
        seen[(method, code)] = seen.get((method, code), 0) + n
    bad = {k: v for k, v in j["errors"].items() if k not in allowed}
    print(f"soak: {name:8s} {j['requests']:5d} requests, {j['ok']:5d} OK, errors {j['errors']}, "
          f"p50 {j['latency_ms']['p50']:.0f} ms, p99 {j['latency_ms']['p99']:.0f} ms")
    if bad or j["ok"] == 0:
        print(f"soak: FAILED: {name} got {bad or 'no OK answer'}")
        ok = False
rows = [(int(r["t_s"]), int(r["rss_kb"])) for r in csv.DictReader(open(f"{work}/rss.csv")) if r["rss_kb"]]
end = rows[-1][0]
middle = max(kb for t, kb in rows if end / 3 <= t < 2 * end / 3)
last = max(kb for t, kb in rows if t >= 2 * end / 3)
growth = (last - middle) / 1024
print(f"soak: server RSS {rows[0][1] / 1024:.0f} MiB at start; peak {middle / 1024:.0f} MiB in the middle third, "
      f"{last / 1024:.0f} MiB in the last (growth {growth:+.1f} MiB, bound {bound_mb:.0f}); "
      f"min after warm-up {min(kb for t, kb in rows if t >= end / 3) / 1024:.0f} MiB; {len(rows)} samples over {end} s")
metrics = open(f"{work}/metrics.txt").read()
gen = re.search(r"^scenepose_bundle_generation\S* (\S+)", metrics, re.M)
print(f"soak: {reloads} SIGHUP reloads sent; scenepose_bundle_generation {gen.group(1) if gen else '?'}")
counted = {}
for m in re.finditer(r'^scenepose_requests_total\{code="(\w+)",method="(\w+)"\} (\S+)', metrics, re.M):
    counted[(m.group(2), m.group(1))] = int(float(m.group(3)))
counted = {k: v for k, v in counted.items() if k[0] in ("Estimate", "StreamEstimate") and v}
print(f"soak: the server's scenepose_requests_total: {dict(sorted(counted.items()))}")
if counted != seen:
    print(f"soak: FAILED: the server counted {counted}, the clients {seen}")
    ok = False
if growth > bound_mb:
    print(f"soak: FAILED: RSS grew {growth:.1f} MiB > {bound_mb:.0f} MiB")
    ok = False
print("soak: OK" if ok else "soak: FAILED")
sys.exit(0 if ok else 1)
EOF
