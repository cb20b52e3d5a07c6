#!/usr/bin/env bash
# harvest-comparison.sh ROOT [TRAIN FLAGS...]: Huang and Ontanon's comparison, every regime x
# map x seed, each run in ROOT/map<M>/<regime>/seed<S> (result.json, curve.svg, train.log),
# then the table by scripts/harvest-summary.py ROOT (ROOT/summary.md). Runs that already have
# result.json are skipped and an unfinished run with a checkpoint is resumed from it (train
# saves one every 51 200 steps), so an interrupted comparison is continued by starting it
# again, and
# a run that another copy of this script is training (it holds the flock on DIR/.lock) is
# skipped too, so two copies with overlapping choices share the work on two cores.
# The choice is narrowed by variables (space-separated lists; the defaults are the study's):
#   MAPS="4 10 16 24" REGIMES="masking naive penalty:0 penalty:-0.01 penalty:-0.1 penalty:-1"
#   SEEDS="1 2 3 4"; MASKRL_HARVEST_JOBS runs at once (default 1); MASKRL_HARVEST names the
#   program (default build/examples/maskrl-harvest). Extra flags go to every run (e.g.
#   --steps 100000).
# The study's `removed` row needs no training of its own: a masking run also evaluates its
# agent without the mask, and harvest-summary.py tables that. Add "removed" to REGIMES to train
# it apart anyway (the same training, bit for bit).
set -euo pipefail
root=${1:?usage: harvest-comparison.sh ROOT [TRAIN FLAGS...]}
shift
here=$(cd "$(dirname "$0")" && pwd)
harvest=${MASKRL_HARVEST:-build/examples/maskrl-harvest}
if [ ! -x "$harvest" ]; then
    echo "harvest-comparison.sh: no program at $harvest (set MASKRL_HARVEST)" >&2
    exit 2
fi
maps=${MAPS:-4 10 16 24}
regimes=${REGIMES:-masking naive penalty:0 penalty:-0.01 penalty:-0.1 penalty:-1}
seeds=${SEEDS:-1 2 3 4}
jobs=${MASKRL_HARVEST_JOBS:-1}
if ! [[ $jobs =~ ^[1-9][0-9]*$ ]]; then
    echo "harvest-comparison.sh: MASKRL_HARVEST_JOBS='$jobs' is not a whole number of runs at once" >&2
    exit 2
fi

one() {  # map regime[:penalty] seed [flags...]
    local map=$1 spec=$2 seed=$3
    shift 3
    local regime=${spec%%:*} name=${spec/:/}
    local dir="$root/map$map/$name/seed$seed"
    # a finished run is kept as it is: its settings are not compared with this call's flags
    # (harvest-summary.py refuses a row of runs trained with different settings)
    if [ -f "$dir/result.json" ]; then
        echo "skipped: map $map $name seed $seed (finished earlier: $dir/result.json)"
        return 0
    fi
    mkdir -p "$dir"
    local lock
    exec {lock}>"$dir/.lock"
    if ! flock -n "$lock"; then
        echo "busy: map $map $name seed $seed (another copy is training it)"
        return 0
    fi
    [ -f "$dir/result.json" ] && return 0
    local extra=()
    [ "$regime" != "$spec" ] && extra=(--penalty "${spec#*:}")
    # a folder without result.json holds no finished run (train writes its outputs all at
    # once, result.json among them): one with a checkpoint is resumed, any other started over
    local start=--force
    if [ -f "$dir/checkpoint.mrl" ]; then start=--resume; else : >"$dir/train.log"; fi
    "$harvest" train --map "$map" --regime "$regime" "${extra[@]}" --seed "$seed" \
        --out "$dir" "$start" --progress 60 "$@" >>"$dir/train.log" 2>&1 ||
        { echo "failed: map $map $name seed $seed (see $dir/train.log)" >&2; return 1; }
    echo "done: map $map $name seed $seed"
}

start=$(date +%s)
status=0
running=0
for map in $maps; do
    for spec in $regimes; do
        for seed in $seeds; do
            one "$map" "$spec" "$seed" "$@" &
            running=$((running + 1))
            if [ "$running" -ge "$jobs" ]; then
                wait -n || status=1
                running=$((running - 1))
            fi
        done
    done
done
while [ "$running" -gt 0 ]; do
    wait -n || status=1
    running=$((running - 1))
done
echo "wall time: $(($(date +%s) - start)) s for the runs not already done"
python3 "$here/harvest-summary.py" "$root" | tee "$root/summary.md"
exit $status
