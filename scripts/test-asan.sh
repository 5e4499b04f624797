#!/usr/bin/env bash
# Builds the asan preset (AddressSanitizer + UBSan, build-asan/) and runs every test under it;
# UBSan halts on the first report and LeakSanitizer is on. Slow, so it is not part of
# scripts/test.sh: on 2 cores its build takes 70-100 min from a cold cache and its tests 79 min
# (README, Robustness). Deadlines scale by 5 (SCENEPOSE_TIME_SCALE).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake --preset asan
cmake --build --preset asan -j "$(nproc)"
ctest --preset asan -j "$(nproc)" "$@"
