#!/usr/bin/env bash
# Builds the asan preset (AddressSanitizer + UBSan, build-asan/) and runs every test under it;
# UBSan halts on the first report and LeakSanitizer is on. Slow, so it is not part of
# scripts/test.sh: from a cold cache on 2 cores its build took 70-100 min beside other jobs and
# its tests about 40 min (README, Robustness). Deadlines scale by 5 (SCENEPOSE_TIME_SCALE).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
cmake --preset asan
cmake --build --preset asan -j "$(nproc)"
ctest --preset asan -j "$(nproc)" "$@"
