#!/usr/bin/env bash
# Builds docker/Dockerfile with podman on this machine and checks the image end to end: the
# container starts as a non-root user, reports SERVING through its HEALTHCHECK and to a client
# on the host, and answers one Estimate on a frame made by scenepose-synth. Prints the image
# size. The container is removed on exit (SCENEPOSE_KEEP=1 keeps it).
#
# What this machine needs, and the script sets up (idempotent):
#  - podman, runc and debootstrap from Debian (apt-get, through sudo when not root);
#  - the runc runtime (crun fails here on setrlimit) and default_ulimits for nofile / nproc no
#    higher than this shell's hard limits (nproc: nor kernel.pid_max), in a containers.conf
#    passed with CONTAINERS_CONF;
#  - no registry is reachable, so the FROM images are made locally: debootstrap --variant=minbase
#    bookworm from deb.debian.org, imported with podman and tagged debian:bookworm (and, with
#    the documentation and locales left out the way the official slim image does,
#    debian:bookworm-slim). The root file systems are cached as tarballs under
#    $SCENEPOSE_CONTAINER_BASE (default /var/tmp/scenepose-container-base), so reruns skip
#    debootstrap; the build runs with --pull=never and --network host (apt inside the build).
#
# Then the deployment recipes with the same image (scripts/test-deploy.sh): docker/k8s.yaml with
# `podman kube play` and docker/compose.yaml with podman-compose, with a replica killed under
# load (SCENEPOSE_DEPLOY=0 skips them).
#
# Environment: SCENEPOSE_IMAGE (default localhost/scenepose:test), SCENEPOSE_BIN_DIR (host
# scenepose-client and scenepose-synth, default build/bin, built when missing),
# SCENEPOSE_CONTAINER_BASE, SCENEPOSE_KEEP=1, JOBS (parallel compile jobs inside the build),
# SCENEPOSE_SKIP_BUILD=1 (use the image already built).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
START=$SECONDS

IMAGE=${SCENEPOSE_IMAGE:-localhost/scenepose:test}
BIN=${SCENEPOSE_BIN_DIR:-$ROOT/build/bin}
BASE=${SCENEPOSE_CONTAINER_BASE:-/var/tmp/scenepose-container-base}
NAME=scenepose-test-$$
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
say() { echo "test-container: $*"; }

# --- packages -----------------------------------------------------------------------------------
missing=()
# podman-compose, the CNI dnsname plugin (containers find each other by service name) and
# catatonit (podman's pause image for pods) are for the deployment recipes (test-deploy.sh).
for p in podman runc debootstrap podman-compose golang-github-containernetworking-plugin-dnsname catatonit; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  say "installing ${missing[*]}"
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get update -qq
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# --- podman configuration -----------------------------------------------------------------------
$SUDO mkdir -p "$BASE"
CONF="$BASE/containers.conf"
# podman's defaults (nofile 1048576, nproc from the host) are more than the container's root may
# set here: no higher than this shell's hard limits, and nproc no higher than kernel.pid_max
# (a larger RLIMIT_NPROC is refused with EPERM on this machine's kernel).
nofile=$(ulimit -Hn); nproc=$(ulimit -Hu); pid_max=$(cat /proc/sys/kernel/pid_max)
[ "$nofile" = unlimited ] && nofile=1048576
[ "$nproc" = unlimited ] && nproc=$pid_max
[ "$nproc" -gt "$pid_max" ] && nproc=$pid_max
$SUDO tee "$CONF" > /dev/null <<EOF
# written by scripts/test-container.sh
[containers]
default_ulimits = ["nofile=$nofile:$nofile", "nproc=$nproc:$nproc"]

[engine]
runtime = "runc"
EOF
pm() { $SUDO env CONTAINERS_CONF="$CONF" podman "$@"; }

# --- local base images --------------------------------------------------------------------------
make_rootfs_tarballs() {
  local rootfs="$BASE/rootfs" slim="$BASE/rootfs-slim"
  say "debootstrap --variant=minbase bookworm (cached in $BASE afterwards)"
  $SUDO rm -rf "$rootfs" "$slim"
  $SUDO debootstrap --variant=minbase bookworm "$rootfs" http://deb.debian.org/debian > "$BASE/debootstrap.log" 2>&1 ||
    { tail -n 30 "$BASE/debootstrap.log"; exit 1; }
  # The sources of the official image: the release, its updates and its security updates.
  $SUDO rm -f "$rootfs/etc/apt/sources.list"
  $SUDO tee "$rootfs/etc/apt/sources.list.d/debian.sources" > /dev/null <<'EOF'
Types: deb
URIs: http://deb.debian.org/debian
Suites: bookworm bookworm-updates
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg

Types: deb
URIs: http://deb.debian.org/debian-security
Suites: bookworm-security
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg
EOF
  # No package cache in the image, and none kept after installs (as in the official image).
  $SUDO tee "$rootfs/etc/apt/apt.conf.d/docker-clean" > /dev/null <<'EOF'
DPkg::Post-Invoke { "rm -f /var/cache/apt/archives/*.deb /var/cache/apt/archives/partial/*.deb /var/cache/apt/*.bin || true"; };
APT::Update::Post-Invoke { "rm -f /var/cache/apt/archives/*.deb /var/cache/apt/archives/partial/*.deb /var/cache/apt/*.bin || true"; };
Dir::Cache::pkgcache "";
Dir::Cache::srcpkgcache "";
EOF
  $SUDO chroot "$rootfs" apt-get clean
  $SUDO rm -rf "$rootfs"/var/lib/apt/lists/* "$rootfs"/var/log/*.log "$rootfs"/var/cache/apt/*.bin
  # slim: no documentation, manual pages or translations, now or from later installs.
  $SUDO cp -a "$rootfs" "$slim"
  $SUDO tee "$slim/etc/dpkg/dpkg.cfg.d/docker-slim" > /dev/null <<'EOF'
path-exclude /usr/share/doc/*
path-include /usr/share/doc/*/copyright
path-exclude /usr/share/man/*
path-exclude /usr/share/groff/*
path-exclude /usr/share/info/*
path-exclude /usr/share/lintian/*
path-exclude /usr/share/linda/*
path-exclude /usr/share/locale/*
EOF
  $SUDO find "$slim/usr/share/doc" -mindepth 1 -not -name copyright -not -type d -delete
  $SUDO find "$slim/usr/share/doc" -mindepth 1 -type d -empty -delete
  $SUDO rm -rf "$slim"/usr/share/man/* "$slim"/usr/share/info/* "$slim"/usr/share/locale/* \
    "$slim"/usr/share/groff/* "$slim"/usr/share/lintian/*
  for d in rootfs rootfs-slim; do
    $SUDO tar -C "$BASE/$d" --numeric-owner --exclude='./dev/*' --exclude='./proc/*' --exclude='./sys/*' \
      -cf "$BASE/$d.tar.tmp" .
    $SUDO mv "$BASE/$d.tar.tmp" "$BASE/$d.tar"
  done
  $SUDO rm -rf "$rootfs" "$slim"
}

import_base() {  # tarball tag...
  local tar=$1; shift
  local id
  id=$(pm import --quiet --change 'ENV PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin' \
         --change 'CMD ["bash"]' "$tar" | tail -n 1)
  for t in "$@"; do pm tag "$id" "$t"; done
}

need_base=0
for t in docker.io/library/debian:bookworm docker.io/library/debian:bookworm-slim; do
  pm image exists "$t" || need_base=1
done
if [ $need_base -eq 1 ]; then
  if [ ! -s "$BASE/rootfs.tar" ] || [ ! -s "$BASE/rootfs-slim.tar" ]; then make_rootfs_tarballs; fi
  say "importing the base images from $BASE"
  import_base "$BASE/rootfs.tar" docker.io/library/debian:bookworm localhost/debian:bookworm
  import_base "$BASE/rootfs-slim.tar" docker.io/library/debian:bookworm-slim localhost/debian:bookworm-slim
else
  say "base images debian:bookworm and debian:bookworm-slim present"
fi

# --- build --------------------------------------------------------------------------------------
build_start=$SECONDS
if [ "${SCENEPOSE_SKIP_BUILD:-0}" = 1 ] && pm image exists "$IMAGE"; then
  say "using the image $IMAGE already built (SCENEPOSE_SKIP_BUILD=1)"
else
say "building $IMAGE from docker/Dockerfile (compiles the project: minutes)"
nice -n 10 $SUDO env CONTAINERS_CONF="$CONF" podman build --runtime runc --pull=never --network host \
  --format docker --ulimit "nofile=$nofile:$nofile" --ulimit "nproc=$nproc:$nproc" \
  --build-arg "JOBS=${JOBS:-$(nproc)}" --target runtime -f docker/Dockerfile -t "$IMAGE" . \
  > "$BASE/build.log" 2>&1 || { tail -n 60 "$BASE/build.log"; say "image build FAILED (log: $BASE/build.log)"; exit 1; }
say "image built in $((SECONDS - build_start)) s (log: $BASE/build.log)"
fi

# --- host tools and a one-frame dataset ---------------------------------------------------------
if [ ! -x "$BIN/scenepose-client" ] || [ ! -x "$BIN/scenepose-synth" ]; then
  say "building the host scenepose-client and scenepose-synth"
  bash scripts/install-deps.sh
  cmake --preset release > /dev/null
  cmake --build --preset release --target scenepose-client scenepose-synth
  BIN=$ROOT/build/bin
fi
WORK=$(mktemp -d /tmp/scenepose_container_XXXXXX)
cleanup() {
  local rc=$?
  if [ $rc -ne 0 ] && pm container exists "$NAME" 2>/dev/null; then
    say "container log:"; pm logs "$NAME" 2>&1 | tail -n 40 || true
  fi
  if [ "${SCENEPOSE_KEEP:-0}" = 1 ]; then say "kept container $NAME"; else pm rm -f -t 5 "$NAME" > /dev/null 2>&1 || true; fi
  rm -rf "$WORK"
  exit $rc
}
trap cleanup EXIT
"$BIN/scenepose-synth" --log-level warn objects --set demo --out "$WORK/objects"
"$BIN/scenepose-synth" --log-level warn scenes --objects "$WORK/objects" --out "$WORK/ds" \
  --preset table --scenes 1 --frames 1 --seed 2026

# --- run ----------------------------------------------------------------------------------------
say "starting $NAME"
pm run -d --name "$NAME" --runtime runc -p 127.0.0.1::50051 --read-only --cap-drop ALL \
  --security-opt no-new-privileges "$IMAGE" --workers 1 --log-level info > /dev/null
hostport=$(pm port "$NAME" 50051/tcp | head -n 1)
ADDR="127.0.0.1:${hostport##*:}"
say "server published on $ADDR; user $(pm exec "$NAME" id -u):$(pm exec "$NAME" id -g)"

healthy=0
for _ in $(seq 120); do
  state=$(pm inspect --format '{{.State.Status}}' "$NAME")
  [ "$state" = running ] || { say "container is $state"; exit 1; }
  if pm healthcheck run "$NAME" > /dev/null 2>&1; then healthy=1; break; fi
  sleep 1
done
[ $healthy -eq 1 ] || { say "HEALTHCHECK never passed"; exit 1; }
say "HEALTHCHECK (scenepose-client health inside the container) passed: $(pm inspect --format '{{.State.Health.Status}}' "$NAME" 2>/dev/null || echo healthy)"
"$BIN/scenepose-client" --server "$ADDR" --deadline-ms 30000 health --wait
"$BIN/scenepose-client" --server "$ADDR" info

say "scenepose-client estimate from the host"
"$BIN/scenepose-client" --server "$ADDR" --deadline-ms 60000 estimate --dataset "$WORK/ds" --summary-label container

# --- size -----------------------------------------------------------------------------------------
size=$(pm image inspect --format '{{.Size}}' "$IMAGE")
say "image $IMAGE: $size bytes ($((size / 1000000)) MB)"
pm images
pm rm -f -t 5 "$NAME" > /dev/null 2>&1 || true

# --- the deployment recipes (SCENEPOSE_DEPLOY=0 skips) --------------------------------------------
[ "${SCENEPOSE_DEPLOY:-1}" = 1 ] || exit 0
bash scripts/test-deploy.sh "$IMAGE" "$CONF" "$BIN" "$WORK/ds"
say "OK in $((SECONDS - START)) s"
