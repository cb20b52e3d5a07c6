#!/usr/bin/env bash
# Sets up, builds (Release) and runs the whole test suite: unit tests, packaging checks, and a
# build of the examples. The benchmarks are not part of it (`cmake -S . -B build
# -DMASKRL_BUILD_BENCHMARKS=ON && cmake --build build --target maskrl-bench` builds them in the
# same folder; .ci/run does).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
build=${MASKRL_BUILD_DIR:-build}
cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DMASKRL_BUILD_BENCHMARKS=OFF
cmake --build "$build"
ctest --test-dir "$build" --output-on-failure --parallel 2
