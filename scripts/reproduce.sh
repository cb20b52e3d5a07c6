#!/usr/bin/env bash
# Reproduces the paper's Tables 1 and 2 with the quick preset: three masks x three training
# seeds, each evaluated on the 600 maps of one evaluation seed no training used, then the
# sensor-denial ablations on one advanced agent. Two jobs run at a time (two cores).
# Usage: scripts/reproduce.sh [results dir] [ablations-only | table1-only]   (default runs/repro)
# MASKRL_TRAIN_FLAGS adds flags to every training run (e.g. "--precision bf16", or
# "--preset tuned" for the agent that beats the paper); MASKRL_SEEDS the training seeds
# (default "1 2 3"); MASKRL_EVAL_SEED2 a second evaluation seed (each agent is evaluated on it
# as well, into <run>/eval-<seed>). The ablations use the advanced agent of training seed
# $ABLATION_SEED (default: the last of MASKRL_SEEDS). The shipped agent, models/nav-advanced.mrl:
#   MASKRL_TRAIN_FLAGS="--preset tuned" MASKRL_SEEDS="101 102 103" MASKRL_EVAL_SEED2=777 \
#   ABLATION_SEED=101 scripts/reproduce.sh runs/tuned   (its advanced-101/agent.mrl)
set -euo pipefail
usage="usage: scripts/reproduce.sh [results dir] [ablations-only | table1-only]"
mode=${2:-all}
case $mode in
    all | ablations-only | table1-only) ;;
    *) echo "reproduce.sh: unknown mode '$mode'; $usage" >&2; exit 2 ;;
esac
# paths the caller gives are the caller's: resolved before moving to the repository
out=$(realpath -m -- "${1:-runs/repro}")
nav=${MASKRL_NAV:+$(realpath -m -- "$MASKRL_NAV")}
cd "$(dirname "$0")/.."
nav=${nav:-$PWD/build/examples/maskrl-nav}
[ -x "$nav" ] || { echo "reproduce.sh: no program at $nav (build it, or set MASKRL_NAV)" >&2; exit 2; }
eval_seed=20261212
mkdir -p "$out"
export OMP_NUM_THREADS=1

train_and_eval() {  # mask seed; writes DIR.time (training seconds), fails naming the log
    local dir="$out/$1-$2" start
    rm -rf "$dir/eval" "$dir"/eval-*  # evaluations of an earlier agent must not outlive it
    start=$(date +%s.%N)
    # shellcheck disable=SC2086  # the extra flags are words
    "$nav" train --mask "$1" --seed "$2" --out "$dir" --force --progress 60 \
        ${MASKRL_TRAIN_FLAGS:-} >"$dir.log" 2>&1 ||
        { echo "failed: training $1 seed $2 (see $dir.log)" >&2; return 1; }
    awk -v a="$start" -v b="$(date +%s.%N)" 'BEGIN { printf "%.2f\n", b - a }' >"$dir.time"
    "$nav" eval --agent "$dir/agent.mrl" --seed "$eval_seed" --out "$dir/eval" --progress 0 \
        >"$dir/eval.txt" 2>&1 ||
        { echo "failed: evaluating $1 seed $2 (see $dir/eval.txt)" >&2; return 1; }
    if [ -n "${MASKRL_EVAL_SEED2:-}" ]; then
        "$nav" eval --agent "$dir/agent.mrl" --seed "$MASKRL_EVAL_SEED2" \
            --out "$dir/eval-$MASKRL_EVAL_SEED2" --progress 0 >"$dir/eval-$MASKRL_EVAL_SEED2.txt" 2>&1 ||
            { echo "failed: evaluating $1 seed $2 on seed $MASKRL_EVAL_SEED2" >&2; return 1; }
    fi
}

status=0
# Runs "$@" in the background, two at a time; finish waits for every one and records failures
# (each job prints its own).
declare -a pids=()
start_job() {
    "$@" &
    pids+=($!)
    if [ ${#pids[@]} -ge 2 ]; then
        local finished=""
        wait -n -p finished "${pids[@]}" || status=1
        local left=()
        for pid in "${pids[@]}"; do [ "$pid" = "$finished" ] || left+=("$pid"); done
        pids=("${left[@]}")
    fi
}
finish() {
    for pid in "${pids[@]}"; do wait "$pid" || status=1; done
    pids=()
}

seeds=${MASKRL_SEEDS:-1 2 3}
ablation_seed=${ABLATION_SEED:-${seeds##* }}
if [ "$mode" != ablations-only ]; then
    for seed in $seeds; do
        for mask in advanced simple none; do start_job train_and_eval "$mask" "$seed"; done
    done
    finish
fi
if [ "$mode" = table1-only ]; then
    [ $status -eq 0 ] || { echo "reproduce.sh: some runs failed (above)" >&2; exit 1; }
    echo "done: $out (Table 1 runs only)"
    exit 0
fi

agent="$out/advanced-$ablation_seed/agent.mrl"
[ -f "$agent" ] || { echo "reproduce.sh: no agent $agent for the ablations" >&2; exit 1; }
ablate() {  # name, extra flags
    local name=$1
    shift
    "$nav" eval --seed "$eval_seed" --out "$out/ablation-$name" --progress 0 "$@" \
        >"$out/ablation-$name.txt" 2>&1 ||
        { echo "failed: ablation $name (see $out/ablation-$name.txt)" >&2; return 1; }
}
start_job ablate no-distance --agent "$agent" --deny-ds all
start_job ablate half --agent "$agent" --deny-ds half
start_job ablate no-touch --agent "$agent" --no-touch
start_job ablate mask-only --policy random --mask advanced
start_job ablate full --agent "$agent"
finish
[ $status -eq 0 ] || { echo "reproduce.sh: some runs failed (above)" >&2; exit 1; }
echo "done: $out"
