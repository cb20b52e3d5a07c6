#!/usr/bin/env bash
# maskrl-harvest in seconds: short runs of every regime and of the study-code switches write
# result.json with the fields the comparison reads, curve.svg and agent.mrl; export turns the
# agent into C that compiles as C99 (with a C compiler at hand); bad flags and files exit
# non-zero naming the flag or the file.
# Usage: harvest-cli.sh <maskrl-harvest> <scratch dir> <a maskrl checkpoint that is not a
#        harvest agent (the export must refuse it)>
set -uo pipefail
harvest=$1
work=$2
other_agent=$3
rm -rf "$work"
mkdir -p "$work"
failures=0
fail() {
    echo "FAIL: $*"
    failures=$((failures + 1))
}

number='-?[0-9]+(\.[0-9]+)?([eE][-+]?[0-9]+)?'
expect_field() {  # file, key, value pattern
    grep -qE "^  \"$2\": $3,?\$" "$1" || fail "$1: no \"$2\" matching $3"
}

for regime in masking removed penalty; do
    out="$work/$regime"
    if ! "$harvest" train --map 4 --regime "$regime" --seed 3 --steps 4096 --eval-episodes 2 \
        --progress 0 --out "$out" >"$work/$regime.log" 2>&1; then
        fail "train --regime $regime exited non-zero"
        cat "$work/$regime.log"
        continue
    fi
    json="$out/result.json"
    expect_field "$json" final_return "$number"
    expect_field "$json" first_step_return_40 "($number|null)"
    expect_field "$json" approx_kl "$number"
    expect_field "$json" invalid_per_episode "$number"
    expect_field "$json" regime "\"$regime\""
    expect_field "$json" steps 4096
    grep -A1 '^  "products": \[$' "$json" | grep -qE '^    "(Eigen|OpenBLAS [^"]*, [^"]+ kernels)"$' ||
        fail "$json: no \"products\" list naming the kernels"
    head -c 4 "$out/curve.svg" | grep -q '<svg' || fail "$out/curve.svg is not an SVG"
done
# with the mask no invalid action is possible; without it an untrained policy makes many
expect_field "$work/masking/result.json" invalid_per_episode '0(\.0)?'
grep -qE '"invalid_per_episode": [1-9]' "$work/removed/result.json" ||
    fail "removed: no invalid actions counted in the unmasked evaluation"
expect_field "$work/penalty/result.json" penalty '-0\.1'
# a negative entropy weight (the sign of the study's code) is taken and recorded
if "$harvest" train --map 4 --regime masking --ent-coef -0.01 --seed 3 --steps 4096 \
    --eval-episodes 1 --progress 0 --out "$work/entropy-penalty" >"$work/entropy.log" 2>&1; then
    grep -qE '^    "ent_coef": -0\.01,?$' "$work/entropy-penalty/result.json" ||
        fail "--ent-coef -0.01: not recorded as the run's ent_coef"
else
    fail "train --ent-coef -0.01 exited non-zero"
    cat "$work/entropy.log"
fi
# a policy head drawn with another gain is recorded and changes the updates (two iterations,
# the fewest --steps allows: the linear schedule reaches lr 0 at the budget's end)
kl_of() { grep -E '^  "approx_kl": ' "$1" | head -1; }
if "$harvest" train --map 4 --regime masking --policy-head-gain 1 --seed 3 --steps 4096 \
    --eval-episodes 1 --progress 0 --out "$work/head-gain" >"$work/head-gain.log" 2>&1 &&
    "$harvest" train --map 4 --regime masking --seed 3 --steps 4096 --eval-episodes 1 \
        --progress 0 --out "$work/head-default" >>"$work/head-gain.log" 2>&1; then
    expect_field "$work/head-gain/result.json" policy_head_gain '1(\.0)?'
    expect_field "$work/head-default/result.json" policy_head_gain '0\.01'
    [ "$(kl_of "$work/head-gain/result.json")" != "$(kl_of "$work/head-default/result.json")" ] ||
        fail "--policy-head-gain 1: approx_kl over two iterations is the default head's"
else
    fail "train --policy-head-gain 1 exited non-zero"
    cat "$work/head-gain.log"
fi
# per-component ratios are recorded and change the updates (the default-head run above is
# the same run with one ratio per action)
if "$harvest" train --map 4 --regime masking --per-component-ratio --seed 3 --steps 4096 \
    --eval-episodes 1 --progress 0 --out "$work/per-component" >"$work/per-component.log" 2>&1; then
    expect_field "$work/per-component/result.json" per_component_ratio true
    expect_field "$work/head-default/result.json" per_component_ratio false
    [ "$(kl_of "$work/per-component/result.json")" != "$(kl_of "$work/head-default/result.json")" ] ||
        fail "--per-component-ratio: approx_kl over two iterations is the joint ratio's"
else
    fail "train --per-component-ratio exited non-zero"
    cat "$work/per-component.log"
fi
# a masking run also evaluates without the mask; as `removed` trains the same bits, that block
# is the removed run's result
block_value() {  # file, block, key: the key's value inside the named object of result.json
    awk -v block="  \"$2\": {" -v key="    \"$3\": " '
        $0 == block { inside = 1; next }
        inside && /^  }/ { inside = 0 }
        inside && index($0, key) == 1 { v = substr($0, length(key) + 1); sub(/,$/, "", v); print v }
    ' "$1"
}
for key in mean_return invalid_per_episode mask_forbidden_choices_per_episode; do
    unmasked=$(block_value "$work/masking/result.json" evaluation_without_mask $key)
    removed=$(block_value "$work/removed/result.json" evaluation $key)
    [ -n "$unmasked" ] || fail "masking: no evaluation_without_mask.$key in result.json"
    [ "$unmasked" = "$removed" ] ||
        fail "$key: masking's evaluation without the mask ($unmasked) is not removed's ($removed)"
done
expect_field "$work/removed/result.json" final_return \
    "$(block_value "$work/removed/result.json" evaluation mean_return)"
[ -z "$(block_value "$work/removed/result.json" evaluation_without_mask mean_return)" ] ||
    fail "removed: an evaluation_without_mask block (only masking writes one)"
grep -q "^steps 4096 / 4096 (100 %), [0-9]* steps/s, ETA 0:00:00" "$work/masking.log" ||
    fail "no progress line with steps, rate and ETA"

expect_error() {  # message substring, args...
    local want=$1
    shift
    local msg
    msg=$("$harvest" "$@" 2>&1 >/dev/null)
    local rc=$?
    [ $rc -ne 0 ] || fail "exit 0: maskrl-harvest $*"
    grep -qF -- "$want" <<<"$msg" || fail "maskrl-harvest $*: wanted '$want', got '$msg'"
}
expect_error "--map: '5' is not one of 4, 10, 16 or 24" \
    train --map 5 --regime masking --seed 1 --out "$work/x"
expect_error "--map: '4.0' is not one of 4, 10, 16 or 24" \
    train --map 4.0 --regime masking --seed 1 --out "$work/x"
# one rollout would train nothing (its update has learning rate 0): refused before training
expect_error "--steps: '2048' is outside [2049, 1099511627776]: one rollout trains nothing" \
    train --map 4 --regime masking --seed 1 --steps 2048 --out "$work/x"
expect_error "--steps: '1e3' is not a whole number in [2049, 1099511627776]" \
    train --map 4 --regime masking --seed 1 --steps 1e3 --out "$work/x"
# a penalty float rounds to 0 would be no penalty at all
expect_error "--penalty: '-1e-50' rounds to 0 as a float" \
    train --map 4 --regime penalty --penalty -1e-50 --seed 1 --out "$work/x"
expect_error "unknown command 'eval'; expected one of train, export" eval --map 4
expect_error "--regime: clever not in" train --map 4 --regime clever --seed 1 --out "$work/x"
expect_error "--penalty: applies to --regime penalty only, not naive" \
    train --map 4 --regime naive --penalty -1 --seed 1 --out "$work/x"
expect_error "--penalty: '0.5' is not a finite number in [-1e+06, 0]" \
    train --map 4 --regime penalty --penalty 0.5 --seed 1 --out "$work/x"
expect_error "--seed is required" train --map 4 --regime masking --out "$work/x"
expect_error "--ent-coef: '2' is not a finite number in [-1, 1]" \
    train --map 4 --regime masking --ent-coef 2 --seed 1 --out "$work/x"
expect_error "--policy-head-gain: '0' is not a finite number in (0, 10]" \
    train --map 4 --regime masking --policy-head-gain 0 --seed 1 --out "$work/x"
expect_error "--policy-head-gain: '11' is not a finite number in (0, 10]" \
    train --map 4 --regime masking --policy-head-gain 11 --seed 1 --out "$work/x"
# NaN passes CLI::Range (every comparison with it is false); these checks refuse it by name
expect_error "--progress: --progress 'nan' is not a number of seconds" \
    train --map 4 --regime masking --seed 1 --progress nan --out "$work/x"
expect_error "--ent-coef: 'nan' is not a finite number" \
    train --map 4 --regime masking --ent-coef nan --seed 1 --out "$work/x"
expect_error "--penalty: 'inf' is not a finite number" \
    train --map 4 --regime penalty --penalty inf --seed 1 --out "$work/x"
expect_error "seed '-1' is not a whole number" \
    train --map 4 --regime masking --seed -1 --out "$work/x"
# a finished run's folder is not trained over without --force (refused before training), and
# an output name that is a folder is refused before training too
expect_error "--out $work/masking: holds agent.mrl of an earlier run; pass --force" \
    train --map 4 --regime masking --seed 1 --steps 4096 --out "$work/masking"
mkdir -p "$work/planted/result.json"
expect_error "$work/planted/result.json is a directory" \
    train --map 4 --regime masking --seed 1 --steps 4096 --force --out "$work/planted"
touch "$work/file"
expect_error "--out $work/file: cannot create the directory" \
    train --map 4 --regime masking --seed 1 --steps 4096 --out "$work/file"

# whole numbers only, as every other count (CLI11's range took 0x10 as 16)
expect_error "--eval-episodes: '1e3' is not a whole number in [1, 100000]" \
    train --map 4 --regime masking --seed 1 --eval-episodes 1e3 --out "$work/x"
# a --stop-after the run ends before would be ignored
expect_error "--stop-after: 4096 is not below --steps 4096" \
    train --map 4 --regime masking --seed 1 --steps 4096 --stop-after 4096 --out "$work/x"
# resuming a folder that does not exist names it and creates nothing
expect_error "--resume: --out $work/typo/deep is not a folder" \
    train --map 4 --regime masking --seed 1 --resume --out "$work/typo/deep"
[ ! -e "$work/typo" ] || fail "--resume into a missing folder created $work/typo"
# the penalty's environment has no mask: its evaluation used none
grep -qE '^    "use_mask": false,?$' "$work/penalty/result.json" ||
    fail "penalty: evaluation.use_mask is not false"
grep -qE '^    "use_mask": true,?$' "$work/masking/result.json" ||
    fail "masking: evaluation.use_mask is not true"
# one run per folder: a second train into a folder in use is refused, naming the first; and
# --force removes an earlier run's outputs when the new run starts (left beside its checkpoint,
# they would make one folder of two runs)
"$harvest" train --map 4 --regime masking --seed 3 --steps 4096 --progress 0 \
    --out "$work/busy" >"$work/busy.log" 2>&1 || fail "train into $work/busy failed"
"$harvest" train --map 4 --regime masking --seed 3 --steps 16384 --progress 0 --force \
    --out "$work/busy" >>"$work/busy.log" 2>&1 &
busy=$!
for _ in $(seq 100); do [ ! -e "$work/busy/result.json" ] && break; sleep 0.05; done
sleep 0.2
if kill -0 "$busy" 2>/dev/null; then
    for name in result.json agent.mrl curve.svg episodes.csv; do
        [ ! -e "$work/busy/$name" ] || fail "--force left the earlier run's $name while training"
    done
    expect_error "--out $work/busy: in use by another run (maskrl-harvest train --map 4 --regime masking --seed 3, process $busy)" \
        train --map 4 --regime masking --seed 4 --steps 4096 --force --out "$work/busy"
else
    fail "the 16 384-step run ended before a second one could be started beside it"
fi
wait "$busy" || fail "the run holding $work/busy failed"
[ -f "$work/busy/result.json" ] || fail "the --force run wrote no result.json"

# a run stopped at its checkpoint and resumed gives the bits of one never stopped (4x4:
# 200-step episodes meet the 2048-step rollouts every 51 200 steps, where the save is made)
resume_run() {  # out, extra flags...
    local out=$1
    shift
    "$harvest" train --map 4 --regime penalty --penalty -0.01 --seed 5 --steps 53248 \
        --eval-episodes 2 --progress 0 --out "$out" "$@" >>"$work/resume.log" 2>&1
}
if resume_run "$work/whole" && resume_run "$work/stopped" --stop-after 51200 &&
    [ -f "$work/stopped/checkpoint.mrl" ] && [ ! -e "$work/stopped/result.json" ]; then
    grep -q "stopped at 51200 steps (--stop-after 51200)" "$work/resume.log" ||
        fail "--stop-after: no line saying where the run stopped"
    grep -q "^checkpoint at 51200 steps: $work/stopped/checkpoint.mrl" "$work/resume.log" ||
        fail "no line saying where the checkpoint was saved"
    expect_error "seed = 5, this command 6 (resume with the run's settings)" \
        train --map 4 --regime penalty --penalty -0.01 --seed 6 --steps 53248 \
        --out "$work/stopped" --resume
    expect_error "regime = \"penalty\", this command \"masking\"" \
        train --map 4 --regime masking --seed 5 --steps 53248 --out "$work/stopped" --resume
    expect_error "holds checkpoint.mrl of an unfinished run; pass --resume to continue it" \
        train --map 4 --regime penalty --penalty -0.01 --seed 5 --steps 53248 \
        --out "$work/stopped"
    expect_error "--resume: cannot be combined with --force" \
        train --map 4 --regime masking --seed 5 --out "$work/stopped" --resume --force
    # what an end interrupted between its renames leaves beside the checkpoint: not a finished
    # run (only result.json, written last, says that); the resume replaces them
    printf 'half' >"$work/stopped/agent.mrl"
    printf 'half' >"$work/stopped/curve.svg"
    if resume_run "$work/stopped" --resume; then
        for f in agent.mrl episodes.csv; do
            cmp -s "$work/whole/$f" "$work/stopped/$f" ||
                fail "resumed run: $f differs from the run never stopped"
        done
        [ ! -e "$work/stopped/checkpoint.mrl" ] || fail "a finished run kept its checkpoint.mrl"
        expect_error "holds result.json: the run there has finished; nothing to resume" \
            train --map 4 --regime penalty --penalty -0.01 --seed 5 --steps 53248 \
            --out "$work/stopped" --resume
    else
        fail "train --resume exited non-zero"
        cat "$work/resume.log"
    fi
else
    fail "the runs for --resume failed, or --stop-after left no checkpoint.mrl"
    cat "$work/resume.log"
fi
# SIGTERM stops a run after the iteration in progress, with status 143 and a line that says
# what its checkpoint holds; no temporary file is left behind
signalled() {  # out, log, the log line to wait for, steps, extra flags...
    local out=$1 log=$2 line=$3 steps=$4
    shift 4
    "$harvest" train --map 4 --regime penalty --penalty -0.01 --seed 7 --steps "$steps" \
        --eval-episodes 2 --progress 0 --out "$out" "$@" >"$log" 2>&1 &
    local pid=$!
    for _ in $(seq 600); do grep -q "$line" "$log" 2>/dev/null && break; sleep 0.05; done
    kill -TERM "$pid"
    wait "$pid"
    local rc=$?
    [ $rc -eq 143 ] || fail "train stopped by SIGTERM exited $rc, not 143: $(cat "$log")"
    local left
    left=$(cd "$out" && ls -A | grep -v -x -e .maskrl-lock -e checkpoint.mrl)
    [ -z "$left" ] || fail "train stopped by SIGTERM left $left in $out"
}
# long before the first checkpoint (51 200 steps): nothing kept
signalled "$work/sig-early" "$work/sig-early.log" "^steps 4096 " 53248
grep -qE "^maskrl-harvest: stopped by SIGTERM at [0-9]+ steps, before its first checkpoint \(one every 51200 steps\): nothing was kept; run the same command again to start over$" \
    "$work/sig-early.log" || fail "SIGTERM before a checkpoint: $(tail -1 "$work/sig-early.log")"
[ ! -e "$work/sig-early/checkpoint.mrl" ] || fail "SIGTERM before a checkpoint left checkpoint.mrl"
# just past it (the next is 25 iterations away): the checkpoint is kept; and a resumed run
# stopped at once still holds it
kept="maskrl-harvest: stopped by SIGTERM at [0-9]+ steps: $work/sig-kept/checkpoint.mrl holds the run at 51200 steps; continue it with the same command and --resume"
signalled "$work/sig-kept" "$work/sig-kept.log" "^checkpoint at 51200 steps" 102400
grep -qE "^$kept" "$work/sig-kept.log" ||
    fail "SIGTERM after a checkpoint: $(tail -1 "$work/sig-kept.log")"
signalled "$work/sig-kept" "$work/sig-resumed.log" "^resumed at 51200 steps" 102400 --resume
grep -qE "^$kept" "$work/sig-resumed.log" ||
    fail "SIGTERM in a resumed run: $(tail -1 "$work/sig-resumed.log")"

mkdir -p "$work/none"  # a folder without a checkpoint
expect_error "--resume: $work/none/checkpoint.mrl does not exist" \
    train --map 4 --regime masking --seed 1 --out "$work/none" --resume
expect_error "--stop-after: needs checkpoints" \
    train --map 4 --regime masking --seed 1 --out "$work/x" --checkpoint-every 0 --stop-after 9

# export: the masking run's agent as C (float32 and int8), strict C99
agent="$work/masking/agent.mrl"
[ -f "$agent" ] || fail "train wrote no agent.mrl"
for weights in float32 int8; do
    if "$harvest" export --agent "$agent" --weights $weights --prefix "h_$weights" \
        --out "$work/c" >"$work/export-$weights.log" 2>&1; then
        grep -q "4x4 map, $weights weights, observations normalised" "$work/export-$weights.log" ||
            fail "export --weights $weights: $(cat "$work/export-$weights.log")"
        grep -q "27 x 4 x 4 -> conv16k2 -> 16 x 3 x 3" "$work/c/h_$weights.h" ||
            fail "export --weights $weights: the header does not name the trunk"
        # the build has a C compiler (the export tests need one); CC names another
        "${CC:-cc}" -std=c99 -Wall -Wextra -Werror -pedantic -c "$work/c/h_$weights.c" \
            -o "$work/c/h_$weights.o" || fail "h_$weights.c does not compile as C99"
    else
        fail "export --weights $weights exited non-zero: $(cat "$work/export-$weights.log")"
    fi
done
expect_error "h_float32.h exists (--force replaces it)" \
    export --agent "$agent" --prefix h_float32 --out "$work/c"
"$harvest" export --agent "$agent" --prefix h_float32 --out "$work/c" --force >/dev/null ||
    fail "export --force did not replace the files"
expect_error "$work/masking/result.json: not a maskrl checkpoint" \
    export --agent "$work/masking/result.json" --out "$work/c"
expect_error "no 'harvest' section (the map it was trained on): not an agent written by" \
    export --agent "$other_agent" --out "$work/c"
head -c 200 "$agent" >"$work/cut.mrl"
expect_error "$work/cut.mrl" export --agent "$work/cut.mrl" --out "$work/c"
expect_error "--prefix: '9x' is not a C identifier" \
    export --agent "$agent" --prefix 9x --out "$work/c"
expect_error "--weights: int4 not in {float32,int8}" \
    export --agent "$agent" --weights int4 --out "$work/c"

[ $failures -eq 0 ] && echo "maskrl-harvest: all checks passed"
exit $((failures > 0))
