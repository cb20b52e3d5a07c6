#!/usr/bin/env bash
# Soak under ASan + UBSan: a long random drive and a long training run with flat memory.
# Usage: scripts/soak.sh [DRIVE_STEPS] [TRAIN_ITERATIONS]   (defaults 5 000 000 and 300)
set -euo pipefail
cd "$(dirname "$0")/.."
cmake -S . -B build-sanitize -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DMASKRL_SANITIZE=ON \
    -DMASKRL_BUILD_EXAMPLES=OFF -DMASKRL_BUILD_BENCHMARKS=OFF >/dev/null
cmake --build build-sanitize --target maskrl-soak
# a 32 MB quarantine (ASan's default is 256 MB) so that memory use reaches its plateau early
ASAN_OPTIONS=${ASAN_OPTIONS:-quarantine_size_mb=32} OMP_NUM_THREADS=1 \
    build-sanitize/tests/maskrl-soak "${1:-5000000}" "${2:-300}"
