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
cd "$(dirname "$0")/.."
nav=${MASKRL_NAV:-build/examples/maskrl-nav}
out=${1:-runs/repro}
eval_seed=20261212
mkdir -p "$out"
export OMP_NUM_THREADS=1

train_and_eval() {  # mask seed
    local dir="$out/$1-$2"
    # shellcheck disable=SC2086  # the extra flags are words
    /usr/bin/time -f "%e" -o "$dir.time" "$nav" train --mask "$1" --seed "$2" --out "$dir" \
        --force --progress 60 ${MASKRL_TRAIN_FLAGS:-} >"$dir.log" 2>&1
    "$nav" eval --agent "$dir/agent.mrl" --seed "$eval_seed" --out "$dir/eval" --progress 0 \
        >"$dir/eval.txt" 2>&1
    if [ -n "${MASKRL_EVAL_SEED2:-}" ]; then
        "$nav" eval --agent "$dir/agent.mrl" --seed "$MASKRL_EVAL_SEED2" \
            --out "$dir/eval-$MASKRL_EVAL_SEED2" --progress 0 >"$dir/eval-$MASKRL_EVAL_SEED2.txt" 2>&1
    fi
}

seeds=${MASKRL_SEEDS:-1 2 3}
ablation_seed=${ABLATION_SEED:-${seeds##* }}
jobs=()
[ "${2:-}" = "ablations-only" ] || {
for seed in $seeds; do
    for mask in advanced simple none; do
        jobs+=("$mask $seed")
    done
done
running=0
for job in "${jobs[@]}"; do
    train_and_eval $job &
    running=$((running + 1))
    if [ "$running" -ge 2 ]; then
        wait -n
        running=$((running - 1))
    fi
done
wait
}
[ "${2:-}" = "table1-only" ] && { echo "done: $out (Table 1 runs only)"; exit 0; }

agent="$out/advanced-$ablation_seed/agent.mrl"
ablate() {  # name, extra flags
    local name=$1
    shift
    "$nav" eval --seed "$eval_seed" --out "$out/ablation-$name" --progress 0 "$@" \
        >"$out/ablation-$name.txt" 2>&1
}
ablate no-distance --agent "$agent" --deny-ds all &
ablate half --agent "$agent" --deny-ds half
wait
ablate no-touch --agent "$agent" --no-touch &
ablate mask-only --policy random --mask advanced
wait
ablate full --agent "$agent"
echo "done: $out"
