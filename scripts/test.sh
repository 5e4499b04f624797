#!/usr/bin/env bash
# Installs dependencies, builds the release preset into build/ (binaries in build/bin/) and
# runs every test with output on failure. Usage: scripts/test.sh [extra ctest args]
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
start=$(date +%s)
cmake --preset release
cmake --build --preset release -j "$(nproc)"
built=$(date +%s)
ctest --preset release -j "$(nproc)" "$@"
done_at=$(date +%s)
echo "test.sh: build $((built - start)) s, tests $((done_at - built)) s"
