#!/usr/bin/env bash
# Whole-process timings of maskrl-nav with 1, 2 and 8 threads, on an idle machine and beside
# two busy processes (shell loops, one core each): `eval --threads N` of the shipped agent, and
# `train --learner-threads N` of a small run with 256 x 256 networks (whose products the
# thread team splits). Each case is run ROUNDS times; the median wall time is printed. The
# results must not depend on the threads: eval's episodes.csv, and train.csv (but for its
# steps/s and run id columns) with the exported actor, are compared byte for byte.
# With KEEP=DIR the outputs stay in DIR (to compare two builds' bits afterwards).
# Usage: scripts/thread-timings.sh [MASKRL_NAV] [EPISODES_PER_SET] [ROUNDS] [TRAIN_STEPS]
set -euo pipefail
cd "$(dirname "$0")/.."
nav=$(realpath "${1:-build/examples/maskrl-nav}")
per_set=${2:-20}
rounds=${3:-3}
train_steps=${4:-16384}
if [ -n "${KEEP:-}" ]; then
    work=$KEEP
    rm -rf "$work" && mkdir -p "$work"
else
    work=$(mktemp -d /tmp/maskrl-thread-timings-XXXXXX)
fi
busy=()
stop_busy() {
    for pid in "${busy[@]}"; do kill "$pid" 2>/dev/null || true; done
    busy=()
}
trap 'stop_busy; [ -n "${KEEP:-}" ] || rm -rf "$work"' EXIT
echo '{"ppo": {"n_envs": 4, "n_steps": 256, "batch_size": 256, "n_epochs": 2},
       "network": {"actor": [256, 256], "critic": [256, 256]}}' >"$work/train.json"

median() { sort -n | awk '{ v[NR] = $1 } END { print v[int((NR + 1) / 2)] }'; }
seconds() {  # command...: its wall time in seconds
    local start end
    start=$(date +%s.%N)
    "$@" >/dev/null 2>&1
    end=$(date +%s.%N)
    echo "$end - $start" | bc
}

echo "machine: $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg)"
printf '%-8s %-8s %8s %8s %8s   %s\n' command beside "1 thr" "2 thr" "8 thr" "same bits"
for load in idle busy; do
    if [ $load = busy ]; then
        for _ in 1 2; do (while :; do :; done) & busy+=($!); done
    fi
    for cmd in eval train; do
        line=()
        for threads in 1 2 8; do
            out="$work/$cmd-$load-$threads"
            times=()
            for round in $(seq "$rounds"); do
                rm -rf "$out"
                if [ $cmd = eval ]; then
                    times+=("$(seconds "$nav" eval --agent models/nav-advanced.mrl --seed 11 \
                        --episodes-per-set "$per_set" --threads "$threads" --progress 0 \
                        --out "$out")")
                else
                    times+=("$(seconds "$nav" train --steps "$train_steps" --seed 3 --progress 0 \
                        --learner-threads "$threads" --config "$work/train.json" --out "$out")")
                fi
            done
            line+=("$(printf '%s\n' "${times[@]}" | median)")
            if [ $cmd = train ]; then
                "$nav" export --agent "$out/agent.mrl" --format c --out "$out/c" >/dev/null
                cut -d, -f1-13,15-24 "$out/train.csv" >"$out/log-numbers.csv"
            fi
        done
        same=yes
        first="$work/$cmd-idle-1"
        for threads in 1 2 8; do
            out="$work/$cmd-$load-$threads"
            if [ $cmd = eval ]; then
                cmp -s "$first/episodes.csv" "$out/episodes.csv" || same=no
            else
                cmp -s "$first/log-numbers.csv" "$out/log-numbers.csv" || same=no
                cmp -s "$first/c/nav_policy.c" "$out/c/nav_policy.c" || same=no
            fi
        done
        printf '%-8s %-8s %8.2f %8.2f %8.2f   %s\n' "$cmd" "$load" "${line[@]}" "$same"
    done
    stop_busy
done
