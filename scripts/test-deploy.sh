#!/usr/bin/env bash
# The deployment recipes run with Debian's podman (called by scripts/test-container.sh, which
# builds the image and the podman configuration first):
#   1. docker/k8s.yaml with `podman kube play`: the Deployment's pods start from the image,
#      report SERVING, and each answers one Estimate from the host; then `podman kube down`.
#   2. docker/compose.yaml with podman-compose: two replicas behind nginx; one Estimate per
#      replica from the host and the compose file's own load run through nginx. Then the fault
#      test: a closed loop of 4 callers through nginx for SECONDS (default 60) from the host;
#      after a third of it one replica is killed with SIGKILL and, 15 s later, started again.
#      Reported: requests sent, OK, failed by status, the failed ones that were in flight on
#      the killed replica when it died (from nginx's access log: upstream, start and end of
#      every call), and the time from the restart until the replica answers SERVING again.
# Usage: scripts/test-deploy.sh IMAGE CONTAINERS_CONF BIN_DIR DATASET [SECONDS]; the Debian
# packages it needs (podman-compose, the CNI dnsname plugin, catatonit) are installed by
# test-container.sh with the others.
set -euo pipefail
cd "$(dirname "$0")/.."
IMAGE=$1 CONF=$2 BIN=$3 DS=$4 SECONDS_LOAD=${5:-60}
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
say() { echo "test-deploy: $*"; }
pm() { $SUDO env CONTAINERS_CONF="$CONF" podman "$@"; }
WORK=$(mktemp -d /tmp/scenepose_deploy_XXXXXX)
PROJECT=scenepose

compose() { (cd docker && $SUDO env CONTAINERS_CONF="$CONF" podman-compose -p "$PROJECT" -f compose.yaml "$@"); }
cleanup() {
  local rc=$?
  pm kube down "${KUBE:-docker/k8s.yaml}" > /dev/null 2>&1 || true
  compose down -v > /dev/null 2>&1 || true
  rm -rf "$WORK"
  exit $rc
}
trap cleanup EXIT

# The names the recipes use for the images.
pm tag "$IMAGE" localhost/scenepose:0.1.0 localhost/scenepose:latest
ip_of() {  # container -> its address on its (first) network; for a pod's container, the pod's
  local c=$1 ip
  ip=$(pm inspect --format '{{range .NetworkSettings.Networks}}{{.IPAddress}} {{end}}' "$c" | awk '{print $1}')
  if [ -z "$ip" ]; then
    local infra
    infra=$(pm inspect --format '{{.Pod}}' "$c")
    infra=$(pm pod inspect --format '{{.InfraContainerID}}' "$infra")
    ip=$(pm inspect --format '{{range .NetworkSettings.Networks}}{{.IPAddress}} {{end}}' "$infra" | awk '{print $1}')
  fi
  echo "$ip"
}
wait_serving() {  # ADDR SECONDS -> 0 once health is SERVING
  local addr=$1 n=$(( $2 * 10 ))
  for _ in $(seq "$n"); do
    "$BIN/scenepose-client" --server "$addr" --deadline-ms 1000 --retries 0 health > /dev/null 2>&1 && return 0
    sleep 0.1
  done
  return 1
}

# --- 1. docker/k8s.yaml with podman kube play -------------------------------------------------------
say "podman kube play docker/k8s.yaml (podman $(pm version --format '{{.Client.Version}}'))"
KUBE=docker/k8s.yaml
if ! pm kube play --replace "$KUBE" > "$WORK/kube.log" 2>&1; then
  # podman 4.3 publishes every containerPort on the host, so the Deployment's second replica
  # cannot bind 50051 / 9464 once the first has (containers/podman#16765; Kubernetes gives
  # each pod its own address). Play the same manifest without the Deployment's `ports:`
  # (nothing else reads them under podman: the probes and this script use port numbers).
  say "kube play of docker/k8s.yaml as it is failed: $(grep -m1 -E 'bind|Error' "$WORK/kube.log")"
  pm kube down "$KUBE" > /dev/null 2>&1 || true
  KUBE=$WORK/k8s-podman.yaml
  /usr/bin/python3 - docker/k8s.yaml "$KUBE" <<'EOF'
import sys, yaml
docs = [d for d in yaml.safe_load_all(open(sys.argv[1])) if d]
for d in docs:
    if d.get("kind") == "Deployment":
        for c in d["spec"]["template"]["spec"]["containers"]:
            c.pop("ports", None)
yaml.safe_dump_all(docs, open(sys.argv[2], "w"), sort_keys=False)
EOF
  say "playing it again without the Deployment's ports"
  pm kube play --replace "$KUBE" > "$WORK/kube.log" 2>&1 || { cat "$WORK/kube.log"; say "kube play FAILED"; exit 1; }
fi
grep -iE "warn|not supported|replica" "$WORK/kube.log" | sed 's/^/  kube play: /' || true
mapfile -t kube_ctrs < <(pm ps --format '{{.Names}}' | grep -E '^scenepose-pod-[0-9]+-scenepose$' || true)
say "kube play started ${#kube_ctrs[@]} server container(s): ${kube_ctrs[*]} (the Deployment asks for 2)"
[ ${#kube_ctrs[@]} -ge 1 ] || { pm ps -a; exit 1; }
for c in "${kube_ctrs[@]}"; do
  ip=$(ip_of "$c")
  wait_serving "$ip:50051" 120 || { pm logs "$c" | tail -n 20; say "$c ($ip) never SERVING"; exit 1; }
  health=$(pm inspect --format '{{.State.Health.Status}}' "$c" 2>/dev/null || true)
  say "$c at $ip:50051: SERVING from the host; podman's own probe state: ${health:-none (podman runs no gRPC probe)}"
  "$BIN/scenepose-client" --server "$ip:50051" --deadline-ms 60000 estimate --dataset "$DS" --summary-label "kube $c" | tail -n 1
done
pm kube down "$KUBE" > /dev/null
say "podman kube down: done"

# --- 2. docker/compose.yaml with podman-compose ------------------------------------------------------
say "building the nginx image (docker/Dockerfile target nginx)"
pm build --runtime runc --pull=never --network host --format docker --target nginx -f docker/Dockerfile \
  -t localhost/scenepose-nginx:latest . > "$WORK/nginx-build.log" 2>&1 || { tail -n 30 "$WORK/nginx-build.log"; exit 1; }
say "podman-compose up (two replicas, nginx, the dataset and the compose file's load run)"
compose up -d > "$WORK/compose-up.log" 2>&1 || { tail -n 40 "$WORK/compose-up.log"; say "podman-compose up FAILED"; exit 1; }
r1=${PROJECT}_scenepose-1_1 r2=${PROJECT}_scenepose-2_1 ngx=${PROJECT}_nginx_1 load=${PROJECT}_load_1
ip1=$(ip_of "$r1") ip2=$(ip_of "$r2")
for pair in "$r1 $ip1" "$r2 $ip2"; do
  set -- $pair
  wait_serving "$2:50051" 120 || { pm logs "$1" | tail -n 20; say "$1 never SERVING"; exit 1; }
  "$BIN/scenepose-client" --server "$2:50051" --deadline-ms 60000 estimate --dataset "$DS" --summary-label "compose $1" | tail -n 1
done
wait_serving 127.0.0.1:8080 60 || { pm logs "$ngx" | tail -n 20; say "nginx never answered"; exit 1; }
say "replicas $r1 ($ip1), $r2 ($ip2) and nginx on 127.0.0.1:8080 SERVING"
for _ in $(seq 300); do
  [ "$(pm inspect --format '{{.State.Status}}' "$load" 2>/dev/null)" = exited ] && break
  sleep 1
done
say "the compose file's load service (through nginx): exit $(pm inspect --format '{{.State.ExitCode}}' "$load"); $(pm logs "$load" 2>&1 | grep -iE 'throughput|statuses|served_by|OK' | head -n 4 | tr '\n' ' ')"

# Fault test.
kill_at=$((SECONDS_LOAD / 3)) down_s=15
: > "$WORK/events"
"$BIN/scenepose-client" --server 127.0.0.1:8080 --deadline-ms 60000 load --dataset "$DS" --concurrency 4 \
  --duration "$SECONDS_LOAD" --warmup 0 --json "$WORK/fault.json" > "$WORK/fault.log" 2>&1 &
loadpid=$!
t0=$(date +%s.%N)
sleep "$kill_at"
pid1=$(pm inspect --format '{{.State.Pid}}' "$r1")
kill_t=$(date +%s.%N)
$SUDO kill -KILL "$pid1"  # the server process itself dies, as in a crash
say "t=$(awk -v a="$kill_t" -v b="$t0" 'BEGIN{printf "%.1f", a - b}') s: SIGKILL to $r1's scenepose-server (pid $pid1)"
# The replica's restart policy (unless-stopped) brings it back by itself; without one, start it
# after $down_s s. Either way: the time until it answers SERVING on its address again.
ip1b=$ip1 how="" restart_t=""
for _ in $(seq $((down_s * 10))); do
  if [ "$(pm inspect --format '{{.State.Status}}' "$r1")" = running ] &&
     [ "$(pm inspect --format '{{.State.Pid}}' "$r1")" != "$pid1" ]; then
    how="its restart policy (restart count $(pm inspect --format '{{.RestartCount}}' "$r1"))"
    restart_t=$(date -d "$(pm inspect --format '{{.State.StartedAt}}' "$r1" | awk '{print $1, $2}')" +%s.%N)
    break
  fi
  sleep 0.1
done
if [ -z "$how" ]; then
  restart_t=$(date +%s.%N)
  pm start "$r1" > /dev/null
  how="podman start, ${down_s} s after the kill"
fi
ip1b=$(ip_of "$r1")
if wait_serving "$ip1b:50051" 120; then
  serve_t=$(date +%s.%N)
  say "$r1 restarted by $how, $(awk -v a="$restart_t" -v b="$kill_t" 'BEGIN{printf "%.2f", a - b}') s after the kill;" \
      "SERVING again $(awk -v a="$serve_t" -v b="$restart_t" 'BEGIN{printf "%.2f", a - b}') s after its restart" \
      "($(awk -v a="$serve_t" -v b="$kill_t" 'BEGIN{printf "%.2f", a - b}') s after the kill; address $ip1 -> $ip1b)"
else
  say "$r1 did not answer SERVING within 120 s of its restart"
fi
wait "$loadpid" || true
pm logs -t "$ngx" > "$WORK/nginx.log" 2>&1 || true
/usr/bin/python3 - "$WORK/fault.json" "$WORK/nginx.log" "$ip1:50051" "$kill_t" <<'EOF'
import datetime, json, re, sys
report, nginx_log, killed, kill_t = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4])
r = json.load(open(report))
print(f"test-deploy: fault test: {r['requests']} requests sent, {r['ok']} OK, failed by status {r['errors']}, "
      f"served_by {r.get('served_by')}")
# nginx logs a call when it ends ('... grpc_status=S upstream=ADDR request_s=T ...'); podman logs -t
# prefixes the time. A call was in flight on the killed replica when it went to that upstream and
# started before the kill and ended after it.
in_flight, failed_there, failed_elsewhere = 0, 0, 0
for line in open(nginx_log, errors="replace"):
    m = re.search(r'grpc_status=(\S*) upstream=(\S+) request_s=([\d.]+)', line)
    if not m or "Perception/Estimate" not in line:
        continue
    end = datetime.datetime.fromisoformat(line.split()[0][:26] + "+00:00").timestamp()
    start = end - float(m.group(3))
    ok = m.group(1) == "0"
    there = killed in m.group(2)
    if not ok:
        if there:
            failed_there += 1
        else:
            failed_elsewhere += 1
    if there and start <= kill_t <= end + 0.05:
        in_flight += 1
print(f"test-deploy: nginx: {in_flight} calls in flight on the killed replica ({killed}) at the kill; "
      f"failed calls: {failed_there} on it, {failed_elsewhere} elsewhere")
EOF
compose down -v > /dev/null 2>&1 || true
say "podman-compose down: done"
