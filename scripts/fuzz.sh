#!/usr/bin/env bash
# Builds the libFuzzer targets with clang and runs each for SECONDS (default 600), two at a
# time (this machine has 2 cores), on copies of the seed corpus. The corpus gets the crafted
# training-state checkpoints (make-corpus) and, generated here because they are large, JSON
# nested 100 000 deep and a 128 KB wrong-typed value; inputs may be up to MAX_LEN bytes
# (default 262144), so nesting attacks are within reach. Crashes land in fuzz/findings/.
# Usage: scripts/fuzz.sh [SECONDS] [MAX_LEN]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-600}
max_len=${2:-262144}
cmake -S . -B build-fuzz -G Ninja -DCMAKE_CXX_COMPILER=clang++ -DMASKRL_FUZZ=ON \
    -DMASKRL_BUILD_TESTS=OFF -DMASKRL_BUILD_EXAMPLES=OFF -DMASKRL_BUILD_BENCHMARKS=OFF >/dev/null
cmake --build build-fuzz --target fuzz-checkpoint fuzz-config fuzz-meta fuzz-agent make-corpus
mkdir -p fuzz/findings
targets=(checkpoint config meta agent)
for target in "${targets[@]}"; do
    work=build-fuzz/corpus-$target
    mkdir -p "$work"
    if [ -d fuzz/corpus/$target ]; then cp fuzz/corpus/$target/* "$work/"; fi
done
build-fuzz/fuzz/make-corpus build-fuzz/corpus-checkpoint build-fuzz/corpus-agent
deep() {  # $1 opening text, $2 depth, $3 closing text
    awk -v head="$1" -v n="$2" -v tail="$3" 'BEGIN { printf "%s", head;
        for (i = 0; i < n; i++) printf "["; for (i = 0; i < n; i++) printf "]"; printf "%s", tail }'
}
deep '{"ppo": ' 100000 '}' >build-fuzz/corpus-config/deep-100000.json
deep '{"format": "maskrl-nav agent", "mask": ' 100000 '}' >build-fuzz/corpus-meta/deep-100000.json
awk 'BEGIN { printf "{\"ppo\": {\"gamma\": \""; for (i = 0; i < 131072; i++) printf "x"; printf "\"}}" }' \
    >build-fuzz/corpus-config/wrong-type-128k.json

run() {
    build-fuzz/fuzz/fuzz-$1 "build-fuzz/corpus-$1" -max_total_time="$seconds" -max_len="$max_len" \
        -timeout=20 -rss_limit_mb=2048 -artifact_prefix=fuzz/findings/$1- -print_final_stats=1 \
        >"build-fuzz/fuzz-$1.log" 2>&1
}
run checkpoint &
run config &
wait
run meta &
run agent &
wait
for target in "${targets[@]}"; do
    echo "== $target"
    grep -E "^#[0-9]+.*(DONE|pulse)" "build-fuzz/fuzz-$target.log" | tail -1 || true
    grep -E "stat::number_of_executed_units|stat::peak_rss_mb|ERROR|SUMMARY" \
        "build-fuzz/fuzz-$target.log" || true
done
