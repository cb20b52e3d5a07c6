#!/usr/bin/env bash
# sweep.sh ROOT [TRAIN FLAGS...]: the common "many runs" case, 3 masks x 3 seeds (1, 2, 3), each
# trained and evaluated (600 maps, seed 20261212) in its own folder ROOT/MASK-SEED, then
# summarised by scripts/summarise.py ROOT. Runs that already have eval/eval.json are skipped,
# so an interrupted sweep is continued by starting it again.
#
# Where the runs go:
#   - started by mpirun (mpirun -np K scripts/sweep.sh ROOT), rank r takes runs r, r + K, ...:
#     one run per rank, across the machines of the hostfile; each run is a plain single-process
#     run (the MPI variables are removed before maskrl-nav starts);
#   - otherwise MASKRL_SWEEP_JOBS runs at once on this machine (default 1).
# MASKRL_NAV names the program (default build/examples/maskrl-nav).
set -euo pipefail
root=${1:?usage: sweep.sh ROOT [TRAIN FLAGS...]}
shift
nav=${MASKRL_NAV:-build/examples/maskrl-nav}
runs=()
for mask in none simple advanced; do
    for seed in 1 2 3; do runs+=("$mask-$seed"); done
done
one() {  # one MASK-SEED: train and evaluate, alone; non-zero (and a line saying so) on failure
    local name=$1 dir="$root/$1"
    shift
    [ -f "$dir/eval/eval.json" ] && return 0
    mkdir -p "$dir"
    rm -rf "$dir/eval"  # an evaluation of an earlier agent must not outlive a new training
    if ! env -u OMPI_COMM_WORLD_SIZE -u PMI_SIZE -u PMIX_RANK "$nav" train --mask "${name%-*}" \
        --seed "${name##*-}" --out "$dir" --force --progress 60 "$@" >"$dir.log" 2>&1; then
        echo "failed: $name training (see $dir.log)" >&2
        return 1
    fi
    if ! env -u OMPI_COMM_WORLD_SIZE -u PMI_SIZE -u PMIX_RANK "$nav" eval --agent "$dir/agent.mrl" \
        --seed 20261212 --out "$dir/eval" --progress 0 >>"$dir.log" 2>&1; then
        echo "failed: $name evaluation (see $dir.log)" >&2
        return 1
    fi
    echo "$name done"
}
jobs=${MASKRL_SWEEP_JOBS:-1}
if ! [[ $jobs =~ ^[1-9][0-9]*$ ]]; then
    echo "sweep.sh: MASKRL_SWEEP_JOBS='$jobs' is not a whole number of runs at once (1 or more)" >&2
    exit 2
fi
rank=${OMPI_COMM_WORLD_RANK:-${PMI_RANK:-${PMIX_RANK:-}}}
status=0
if [ -n "$rank" ]; then
    size=${OMPI_COMM_WORLD_SIZE:-${PMI_SIZE:-1}}
    for ((i = rank; i < ${#runs[@]}; i += size)); do one "${runs[$i]}" "$@" || status=1; done
else
    export -f one
    export root nav
    printf '%s\n' "${runs[@]}" |
        xargs -P "$jobs" -I{} bash -c 'one "$@"' _ {} "$@" || status=1
fi
if [ $status -ne 0 ]; then
    echo "sweep.sh: some runs failed (above); starting it again retries them" >&2
    exit 1
fi
if [ -z "$rank" ] || [ "$rank" = 0 ]; then echo "summary: python3 scripts/summarise.py $root"; fi
