#!/usr/bin/env bash
# nav-mpi.sh NAV WORK: `mpirun -np 2 maskrl-nav train` end to end: one run on 2 ranks; the
# same run interrupted and resumed on 2 ranks ends with the same agent, byte for byte; a rank
# that throws or dies ends the whole run, naming it, and the last checkpoint resumes; --resume
# on another rank count is refused; subcommands other than train are refused under mpirun.
set -uo pipefail
nav=$1
work=$2
here=$(cd "$(dirname "$0")" && pwd)
rm -rf "$work"
mkdir -p "$work"
cfg="$work/small.json"
echo '{"ppo": {"n_envs": 2, "n_steps": 128, "batch_size": 64, "n_epochs": 1},
       "network": {"actor": [8], "critic": [8]}}' >"$cfg"
common=(--steps 12288 --progress 0 --config "$cfg")
failures=0
fail() {
    echo "FAIL: $*"
    failures=$((failures + 1))
}
on() {  # on NP ARGS...: maskrl-nav ARGS on NP ranks
    local np=$1
    shift
    "$here/run.sh" "$np" "$nav" "$@"
}

on 2 train "${common[@]}" --out "$work/whole" >"$work/whole.log" 2>&1 ||
    fail "2-rank training failed: $(tail -5 "$work/whole.log")"
[ -f "$work/whole/agent.mrl" ] && [ -f "$work/whole/train.csv" ] ||
    fail "the 2-rank run left no agent.mrl or train.csv"
# one line of output: rank 0 alone prints
[ "$(grep -c '^trained' "$work/whole.log")" = 1 ] || fail "expected one 'trained' line"

on 2 train "${common[@]}" --out "$work/parts" --stop-after-stages 2 >"$work/parts.log" 2>&1 ||
    fail "2-rank training of 2 stages failed"
on 2 train --resume "$work/parts" --progress 0 >>"$work/parts.log" 2>&1 ||
    fail "2-rank --resume failed: $(tail -5 "$work/parts.log")"
cmp -s "$work/whole/agent.mrl" "$work/parts/agent.mrl" ||
    fail "interrupted and resumed on 2 ranks, the agent differs from the uninterrupted run's"

# a rank that throws after update 6 (in stage 3): the run stops, naming the rank
MASKRL_NAV_FAULT=1:6 on 2 train "${common[@]}" --out "$work/throw" >"$work/throw.log" 2>&1 &&
    fail "a rank threw, but the run succeeded"
grep -q "error on rank 1 of 2: fault injected by MASKRL_NAV_FAULT after update 6" \
    "$work/throw.log" || fail "the failed rank is not named: $(tail -5 "$work/throw.log")"
on 2 train --resume "$work/throw" --progress 0 >>"$work/throw.log" 2>&1 ||
    fail "the checkpoint before the fault does not resume: $(tail -5 "$work/throw.log")"
cmp -s "$work/whole/agent.mrl" "$work/throw/agent.mrl" ||
    fail "resumed after the fault, the agent differs from the uninterrupted run's"

# a rank killed by SIGKILL: mpirun ends the run and names the rank
MASKRL_NAV_FAULT=1:6:kill on 2 train "${common[@]}" --out "$work/kill" >"$work/kill.log" 2>&1 &&
    fail "a rank was killed, but the run succeeded"
grep -qi "rank 1" "$work/kill.log" || fail "the killed rank is not named: $(tail -5 "$work/kill.log")"
on 2 train --resume "$work/kill" --progress 0 >>"$work/kill.log" 2>&1 ||
    fail "the checkpoint before the kill does not resume"

# the rank count is the checkpoint's
on 2 train "${common[@]}" --out "$work/count" --stop-after-stages 1 >/dev/null 2>&1
"$nav" train --resume "$work/count" >"$work/count.log" 2>&1 && fail "resumed on 1 rank"
grep -q "saved by a run of 2 rank(s) of 1 shard(s) each; this run has 1 of 1" "$work/count.log" ||
    fail "resuming on 1 rank: $(tail -2 "$work/count.log")"
on 3 train --resume "$work/count" >"$work/count3.log" 2>&1 && fail "resumed on 3 ranks"
grep -q "this run has 3 of 1" "$work/count3.log" || fail "resuming on 3 ranks: $(tail -2 "$work/count3.log")"

on 2 eval --agent "$work/whole/agent.mrl" --out "$work/e" >"$work/eval.log" 2>&1 &&
    fail "eval ran on 2 ranks"
grep -q "only train runs on several MPI ranks" "$work/eval.log" || fail "eval under mpirun: $(tail -2 "$work/eval.log")"

[ "$failures" = 0 ] && echo "nav-mpi: all cases passed"
exit "$failures"
