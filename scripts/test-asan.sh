#!/usr/bin/env bash
# Builds the asan preset (AddressSanitizer + UBSan, build-asan/) and runs every test under it;
# UBSan halts on the first report and LeakSanitizer is on. Slow (about 10 min on 2 cores), so
# it is not part of scripts/test.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake --preset asan
cmake --build --preset asan -j "$(nproc)"
ctest --preset asan -j "$(nproc)" "$@"
