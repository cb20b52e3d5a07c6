#!/usr/bin/env bash
# Builds the libFuzzer targets with clang and runs each for SECONDS (default 600), both at
# once, on copies of the seed corpus. Crashes land in fuzz/findings/.
# Usage: scripts/fuzz.sh [SECONDS]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-600}
cmake -S . -B build-fuzz -G Ninja -DCMAKE_CXX_COMPILER=clang++ -DMASKRL_FUZZ=ON \
    -DMASKRL_BUILD_TESTS=OFF -DMASKRL_BUILD_EXAMPLES=OFF -DMASKRL_BUILD_BENCHMARKS=OFF >/dev/null
cmake --build build-fuzz --target fuzz-checkpoint fuzz-config
mkdir -p fuzz/findings
for target in checkpoint config; do
    work=build-fuzz/corpus-$target
    mkdir -p "$work"
    cp fuzz/corpus/$target/* "$work/"
    build-fuzz/fuzz/fuzz-$target "$work" -max_total_time="$seconds" -rss_limit_mb=2048 \
        -artifact_prefix=fuzz/findings/$target- -print_final_stats=1 \
        >"build-fuzz/fuzz-$target.log" 2>&1 &
done
wait
for target in checkpoint config; do
    echo "== $target"
    grep -E "stat::number_of_executed_units|stat::peak_rss_mb|ERROR|SUMMARY" \
        "build-fuzz/fuzz-$target.log" || true
done
