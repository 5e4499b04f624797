#!/usr/bin/env bash
# Installs dependencies, builds the release preset into build/ (binaries in build/bin/), runs
# every test with output on failure, then a short fuzz smoke run of the request decoding path
# (scripts/fuzz.sh, SCENEPOSE_FUZZ_SECONDS per target, default 60; 0 skips it).
# Usage: scripts/test.sh [extra ctest args]
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
start=$(date +%s)
cmake --preset release
cmake --build --preset release -j "$(nproc)"
built=$(date +%s)
ctest --preset release -j "$(nproc)" "$@"
tested=$(date +%s)
fuzz_s=${SCENEPOSE_FUZZ_SECONDS:-60}
if [ "$fuzz_s" -gt 0 ]; then bash scripts/fuzz.sh "$fuzz_s"; fi
done_at=$(date +%s)
echo "test.sh: build $((built - start)) s, tests $((tested - built)) s, fuzz smoke $((done_at - tested)) s"
