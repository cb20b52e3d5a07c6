#!/usr/bin/env bash
# Bad input to maskrl-nav: each case must exit non-zero with one clear line naming the problem,
# and must not touch an earlier good result. Usage: nav-cli.sh <maskrl-nav> <scratch dir>
set -uo pipefail
nav=$1
work=$2
rm -rf "$work"
mkdir -p "$work"
failures=0

expect_error() {  # message-substring, args...
    local want=$1
    shift
    local out
    out=$("$nav" "$@" 2>&1 >/dev/null)
    local rc=$?
    if [ $rc -eq 0 ]; then
        echo "FAIL (exit 0): maskrl-nav $*"
        failures=$((failures + 1))
    elif ! grep -qF -- "$want" <<<"$out"; then
        echo "FAIL (message): maskrl-nav $*"
        echo "   wanted: $want"
        echo "   got:    $out"
        failures=$((failures + 1))
    fi
}

# A small good agent to damage.
"$nav" train --steps 2048 --out "$work/good" --progress 0 \
    --config <(echo '{"ppo": {"n_envs": 2, "n_steps": 256, "batch_size": 128,
               "n_epochs": 1}, "network": {"actor": [8], "critic": [8]}}') >/dev/null 2>&1 || {
    echo "FAIL: could not train the small agent"
    exit 1
}
good="$work/good/agent.mrl"
cp "$good" "$work/good.copy"

expect_error "--mask: 'clever' is not none, simple or advanced" \
    train --mask clever --out "$work/x"
expect_error "--preset: 'slow' is not quick, paper or tuned" train --preset slow --out "$work/x"
expect_error "unknown command 'evaluate'; expected one of train, eval, render, export, search" \
    evaluate --checkpoint "$work/x"
expect_error "--steps" train --steps 0 --out "$work/x"
expect_error "--steps" train --steps -5 --out "$work/x"
expect_error "seed '-1' is not a whole number" train --seed -1 --out "$work/x"
expect_error "--reward: 'kind' is not authors or progress" train --reward kind --out "$work/x"
expect_error "--decision-steps" train --decision-steps 0 --out "$work/x"
expect_error "--decision-steps" train --decision-steps 65 --out "$work/x"
expect_error "--policy: 'lstm' is not mlp or gru" train --policy lstm --out "$work/x"
expect_error "--learner-threads 2: a GRU policy trains on one thread" \
    train --policy gru --learner-threads 2 --out "$work/x"
expect_error "'policy' = \"cnn\", expected mlp or gru" \
    train --out "$work/x" --config <(echo '{"policy": "cnn"}')
expect_error "'gru.sequence_length' = 0" \
    train --out "$work/x" --config <(echo '{"gru": {"sequence_length": 0}}')
expect_error "--eval-every" train --eval-every -3 --out "$work/x"
expect_error "--eval-maps-per-set" train --eval-maps-per-set 0 --out "$work/x"
expect_error "--eval-every cannot be combined with --resume" train --resume "$work/good" --eval-every 9
expect_error "--reward cannot be combined with --resume" train --resume "$work/good" --reward progress
expect_error "--stall-escape: 'maybe' is not on or off" eval --agent "$good" --seed 1 --stall-escape maybe --out "$work/x"
expect_error "--stall-escape: 'sometimes' is not on or off" search --agent "$good" --seed 1 --maps 1 --stall-escape sometimes --out "$work/x"
expect_error "seed '1.5' is not a whole number" eval --policy random --seed 1.5 --out "$work/e"
expect_error "seed '18446744073709551616' is not a whole number" \
    search --seed 18446744073709551616 --maps 1 --out "$work/s"
expect_error "already holds agent.mrl" train --out "$work/good"
expect_error "cannot create the directory" train --out /proc/maskrl-cannot-write
expect_error "--config $work/none.json: cannot open" train --config "$work/none.json" --out "$work/x"
echo '{"ppo": {"gamma": 2}}' >"$work/bad.json"
expect_error "'ppo.gamma' = 2, expected (0, 1]" train --config "$work/bad.json" --out "$work/x"
echo '{"ppo": {"normalize_observations": true}}' >"$work/normalized.json"
expect_error "'ppo.normalize_observations' = true, expected false" \
    train --config "$work/normalized.json" --out "$work/x"
echo '{"ppo": {' >"$work/broken.json"
expect_error "not valid JSON" train --config "$work/broken.json" --out "$work/x"

expect_error "cannot open (missing or unreadable)" \
    eval --agent "$work/missing.mrl" --seed 1 --out "$work/e"
: >"$work/empty.mrl"
expect_error "empty file" eval --agent "$work/empty.mrl" --seed 1 --out "$work/e"
head -c 100 "$good" >"$work/truncated.mrl"
expect_error "truncated" eval --agent "$work/truncated.mrl" --seed 1 --out "$work/e"
cp "$good" "$work/flipped.mrl"
printf '\xff' | dd of="$work/flipped.mrl" bs=1 seek=200 conv=notrunc status=none
expect_error "checksum" eval --agent "$work/flipped.mrl" --seed 1 --out "$work/e"
expect_error "eval needs --agent FILE or --policy random" eval --seed 1 --out "$work/e"
expect_error "--policy: 'smart' is not random" eval --policy smart --seed 1 --out "$work/e"
expect_error "--episodes-per-set" eval --policy random --seed 1 --episodes-per-set 0 --out "$work/e"
expect_error "--deny-ds: '13' is not a sensor index" \
    eval --policy random --seed 1 --deny-ds 1,13 --out "$work/e"
expect_error "--mask: 'x'" eval --policy random --mask x --seed 1 --out "$work/e"
expect_error "--set" render --set 9 --seed 1 --out "$work/r.svg"
expect_error "--seed" eval --policy random --out "$work/e"

expect_error "cannot open (missing or unreadable)" \
    search --agent "$work/missing.mrl" --seed 1 --out "$work/s"
expect_error "truncated" search --agent "$work/truncated.mrl" --seed 1 --out "$work/s"
expect_error "--maps" search --agent "$good" --maps 0 --seed 1 --out "$work/s"
expect_error "--maps" search --agent "$good" --maps 100001 --seed 1 --out "$work/s"
expect_error "--maps" search --agent "$good" --maps many --seed 1 --out "$work/s"
expect_error "--baseline: 'clever' is not none or random" \
    search --agent "$good" --baseline clever --seed 1 --out "$work/s"
expect_error "cannot create the directory" \
    search --agent "$good" --maps 1 --seed 1 --out /proc/maskrl-cannot-write
expect_error "--seed" search --agent "$good" --maps 1 --out "$work/s"
expect_error "--out" search --agent "$good" --maps 1 --seed 1
expect_error "--threads" search --agent "$good" --maps 1 --seed 1 --threads 0 --out "$work/s"

expect_error "exactly one of --out DIR or --resume DIR" train
expect_error "--seed cannot be combined with --resume" train --resume "$work/good" --seed 4
expect_error "training already finished" train --resume "$work/good"
expect_error "cannot open" train --resume "$work/nowhere"
expect_error "is a file; --resume takes the run's folder" train --resume "$good"

# Killing training at any moment leaves a readable checkpoint (or none yet): saves are atomic.
# 20 stages of 20 000 steps rewrite agent.mrl about every 0.1 to 0.25 s (the whole run takes 2 to
# 5 s on the 2-core machine), so each kill lands while the process runs and mostly after a save;
# a round counts only if the process was still running when killed and left an agent.
stages=$(printf '{"map": "corridor", "obstacles": 2, "target_min": 2, "target_max": 2, "steps": 128},%.0s' $(seq 20))
checked_kills=0
for delay in 0.2 0.5 0.9 1.3 1.7; do
    rm -rf "$work/killed"
    "$nav" train --steps 400000 --out "$work/killed" --progress 0 --config <(echo '{"ppo":
        {"n_envs": 2, "n_steps": 64, "batch_size": 64, "n_epochs": 1}, "network": {"actor": [8],
        "critic": [8]}, "curriculum": ['"${stages%,}"']}') >/dev/null 2>&1 &
    pid=$!
    sleep "$delay"
    alive=0
    kill -0 "$pid" 2>/dev/null && alive=1
    kill -9 "$pid" 2>/dev/null
    wait "$pid" 2>/dev/null
    if [ -f "$work/killed/agent.mrl" ]; then
        if "$nav" eval --agent "$work/killed/agent.mrl" --seed 1 --episodes-per-set 1 \
            --out "$work/killed/e" --progress 0 >/dev/null 2>&1; then
            [ "$alive" = 1 ] && checked_kills=$((checked_kills + 1))
        else
            echo "FAIL: checkpoint unreadable after kill -9 at ${delay}s"; failures=$((failures + 1))
        fi
    fi
done
if [ "$checked_kills" -lt 1 ]; then
    echo "FAIL: no kill -9 landed while training ran with an agent on disk (0 of 5 rounds)"
    failures=$((failures + 1))
fi

# Settings from --config apply unless a flag overrides them.
echo '{"seed": 7, "mask": "none", "ppo": {"n_envs": 2, "n_steps": 256, "batch_size": 128,
      "n_epochs": 1}, "network": {"actor": [8], "critic": [8]}}' >"$work/seeded.json"
"$nav" train --config "$work/seeded.json" --steps 1536 --out "$work/seeded" --progress 0 \
    >/dev/null 2>&1
grep -q '"seed": 7' "$work/seeded/config.json" && grep -q '"mask": "none"' "$work/seeded/config.json" ||
    { echo "FAIL: --config seed/mask not applied"; failures=$((failures + 1)); }
"$nav" train --config "$work/seeded.json" --seed 9 --steps 1536 --out "$work/seeded" --force \
    --progress 0 >/dev/null 2>&1
grep -q '"seed": 9' "$work/seeded/config.json" ||
    { echo "FAIL: --seed did not override the config file"; failures=$((failures + 1)); }

# Files that must not be replaced: an existing output without --force, the input itself, a
# device, a planted link; JSON nested too deep; a huge wrong value is not echoed whole.
"$nav" export --agent "$good" --out "$work/exported.mrl" >/dev/null ||
    { echo "FAIL: export"; failures=$((failures + 1)); }
expect_error "already exists; pass --force" export --agent "$good" --out "$work/exported.mrl"
expect_error "is the input file itself" export --agent "$good" --out "$good" --force
"$nav" render --set 0 --seed 1 --out "$work/map.svg" >/dev/null ||
    { echo "FAIL: render"; failures=$((failures + 1)); }
expect_error "already exists; pass --force" render --set 0 --seed 1 --out "$work/map.svg"
expect_error "is a device" render --set 0 --seed 1 --out /dev/null --force
[ -c /dev/null ] || { echo "FAIL: /dev/null was replaced"; failures=$((failures + 1)); }
echo "victim" >"$work/victim.txt"
ln -s "$work/victim.txt" "$work/planted.svg.tmp"
"$nav" render --set 0 --seed 1 --out "$work/planted.svg" >/dev/null ||
    { echo "FAIL: render beside a planted link"; failures=$((failures + 1)); }
[ "$(cat "$work/victim.txt")" = "victim" ] ||
    { echo "FAIL: a planted link redirected a write"; failures=$((failures + 1)); }
awk 'BEGIN { printf "{\"ppo\": "; for (i = 0; i < 100000; i++) printf "[";
            for (i = 0; i < 100000; i++) printf "]"; print "}" }' >"$work/deep.json"
expect_error "nested more than 64 levels deep" train --config "$work/deep.json" --out "$work/x"
awk 'BEGIN { printf "{\"ppo\": {\"gamma\": \""; for (i = 0; i < 1000000; i++) printf "x";
            print "\"}}" }' >"$work/huge.json"
out=$("$nav" train --config "$work/huge.json" --out "$work/x" 2>&1 >/dev/null)
[ ${#out} -lt 400 ] || { echo "FAIL: a huge value was echoed (${#out} bytes)"; failures=$((failures + 1)); }
expect_error "is a directory, not a regular file" eval --agent "$work" --seed 1 --out "$work/e2"
expect_error "is a device, not a regular file" eval --agent /dev/zero --seed 1 --out "$work/e2"

expect_error "empty file (0 bytes)" eval --agent /proc/self/mem --seed 1 --out "$work/e2"
mkfifo "$work/fifo.mrl"
expect_error "is a FIFO, not a regular file" eval --agent "$work/fifo.mrl" --seed 1 --out "$work/e2"
# Numbers beyond a double, a range the float cannot hold, a configuration too big for memory.
echo '{"ppo": {"gamma": 1e999}}' >"$work/overflow.json"
expect_error "overflow.json: a number too large for a double" \
    train --config "$work/overflow.json" --out "$work/x"
awk 'BEGIN { printf "{\"seed\": "; for (i = 0; i < 400; i++) printf "9"; print "}" }' \
    >"$work/digits.json"
expect_error "digits.json: a number too large for a double" \
    train --config "$work/digits.json" --out "$work/x"
echo '{"ppo": {"clip_range": 1e-50}}' >"$work/tiny.json"
expect_error "'ppo.clip_range' = 1e-50, expected (0, 10]" train --config "$work/tiny.json" --out "$work/x"
echo '{"ppo": {"n_envs": 1024, "n_steps": 1048576}}' >"$work/memory.json"
expect_error "memory.json: PpoConfig: n_envs 1024 x n_steps 1048576 with these networks needs" \
    train --config "$work/memory.json" --out "$work/x"
# One output folder, one run: a second run is told who holds it.
rm -rf "$work/locked"
"$nav" train --steps 400000 --out "$work/locked" --progress 0 >/dev/null 2>&1 &
holder=$!
for _ in $(seq 50); do [ -s "$work/locked/.maskrl-lock" ] && break; sleep 0.1; done
expect_error "--out $work/locked: in use by another run (maskrl-nav train, started" \
    train --steps 2048 --out "$work/locked" --force
expect_error "in use by another run" eval --policy random --seed 1 --out "$work/locked"
kill "$holder" 2>/dev/null
wait "$holder" 2>/dev/null
# A file name that is not UTF-8 is written into eval.json with U+FFFD, not an error at the end.
odd=$(printf '%s/odd-\377.mrl' "$work")
cp "$good" "$odd"
"$nav" eval --agent "$odd" --seed 3 --episodes-per-set 1 --out "$work/odd" --progress 0 >/dev/null ||
    { echo "FAIL: eval of an agent whose name is not UTF-8"; failures=$((failures + 1)); }
grep -q '"agent": ".*odd-' "$work/odd/eval.json" ||
    { echo "FAIL: eval.json of a non-UTF-8 agent name"; failures=$((failures + 1)); }
# An evaluation does not replace another one's results without --force (another agent, seed
# or setting); the same evaluation again replaces them, and --force replaces any.
ev="$work/ev"
"$nav" eval --agent "$good" --seed 3 --episodes-per-set 1 --out "$ev" --progress 0 >/dev/null ||
    { echo "FAIL: eval into a new folder"; failures=$((failures + 1)); }
expect_error "--out $ev: holds the eval.json of another configuration (agent \"$good\", seed 3)" \
    eval --agent "$good" --seed 4 --episodes-per-set 1 --out "$ev" --progress 0
expect_error "pass --force to replace it" \
    eval --agent "$odd" --seed 3 --episodes-per-set 1 --out "$ev" --progress 0
grep -q '"seed": 3' "$ev/eval.json" || { echo "FAIL: a refused eval touched eval.json"; failures=$((failures + 1)); }
"$nav" eval --agent "$good" --seed 3 --episodes-per-set 1 --out "$ev" --progress 0 >/dev/null ||
    { echo "FAIL: the same evaluation again was refused"; failures=$((failures + 1)); }
"$nav" eval --agent "$good" --seed 4 --episodes-per-set 1 --out "$ev" --progress 0 --force \
    >/dev/null || { echo "FAIL: eval --force was refused"; failures=$((failures + 1)); }
grep -q '"seed": 4' "$ev/eval.json" || { echo "FAIL: eval --force did not replace eval.json"; failures=$((failures + 1)); }
echo '{"config": ' > "$ev/eval.json"
expect_error "holds the eval.json of an earlier run that cannot be read" \
    eval --agent "$good" --seed 3 --episodes-per-set 1 --out "$ev" --progress 0
"$nav" search --agent "$good" --maps 1 --seed 1 --out "$work/search" --progress 0 >/dev/null ||
    { echo "FAIL: search of one map"; failures=$((failures + 1)); }
expect_error "--out $work/search: holds the search.json of another configuration" \
    search --agent "$good" --maps 1 --seed 2 --out "$work/search" --progress 0
# A file-size limit (with SIGXFSZ ignored, as Python and many launchers run programs) stops
# training with the file's name, and the log keeps whole rows only.
rm -rf "$work/limited"
(trap '' XFSZ; ulimit -f 16; "$nav" train --steps 30000 --out "$work/limited" --progress 0 \
    --config <(echo '{"ppo": {"n_envs": 2, "n_steps": 64, "batch_size": 64, "n_epochs": 1},
    "network": {"actor": [8], "critic": [8]}}') >/dev/null 2>"$work/limited.err")
rc=$?
if [ $rc -eq 0 ] || ! grep -qF "(File too large)" "$work/limited.err"; then
    echo "FAIL: a file-size limit went unnoticed (exit $rc): $(cat "$work/limited.err")"
    failures=$((failures + 1))
fi
for f in "$work"/limited/train.csv*; do
    [ -e "$f" ] || continue
    [ -z "$(tail -c 1 "$f")" ] || { echo "FAIL: $f ends in a cut row"; failures=$((failures + 1)); }
done
# ... and the last checkpoint resumes, without the limit, to the end
"$nav" train --resume "$work/limited" --progress 0 >/dev/null 2>&1 && [ -s "$work/limited/train.csv" ] ||
    { echo "FAIL: --resume after the write error"; failures=$((failures + 1)); }

# An earlier run's files are never replaced without --force, even without its agent.mrl.
small='{"ppo": {"n_envs": 2, "n_steps": 256, "batch_size": 128, "n_epochs": 1}, "network":
    {"actor": [8], "critic": [8]}}'
rm -rf "$work/earlier" && mkdir -p "$work/earlier"
cp "$work/good/config.json" "$work/good/train.csv" "$work/earlier/"
expect_error "already holds config.json of an earlier run; pass --force" \
    train --steps 2048 --out "$work/earlier" --config <(echo "$small")
cmp -s "$work/good/config.json" "$work/earlier/config.json" ||
    { echo "FAIL: a refused train replaced config.json"; failures=$((failures + 1)); }
# ... with --force, none of it stays behind once the new run has its own files
"$nav" train --steps 2048 --out "$work/earlier" --config <(echo "$small") --force --seed 5 \
    --stop-after-stages 1 --progress 0 >/dev/null 2>&1 ||
    { echo "FAIL: train --force over an earlier run"; failures=$((failures + 1)); }
[ ! -e "$work/earlier/train.csv" ] && grep -q '"seed": 5' "$work/earlier/config.json" ||
    { echo "FAIL: train --force left the earlier run's log or config"; failures=$((failures + 1)); }
# ... --stop-after-stages on --resume must lie past the stages done
expect_error "has 1 of 6 stages done already" \
    train --resume "$work/earlier" --stop-after-stages 1
# A link where a run will write is refused before the training, not after it.
rm -rf "$work/linked" && mkdir -p "$work/linked"
ln -s "$work/good.copy" "$work/linked/agent.mrl"
expect_error "linked/agent.mrl is a symbolic link" \
    train --steps 400000 --out "$work/linked" --force
[ ! -e "$work/linked/config.json" ] ||
    { echo "FAIL: a refused train wrote config.json"; failures=$((failures + 1)); }
# A GRU too large for the memory limit is refused by name, not with std::bad_alloc.
out=$( (ulimit -v 1500000; "$nav" train --policy gru --out "$work/x" \
    --config <(echo '{"gru": {"hidden": 4096}}') 2>&1 >/dev/null) )
rc=$?
if [ $rc -eq 0 ] || ! grep -qF "PpoConfig: n_envs 16 x n_steps 512 with these networks needs" <<<"$out"; then
    echo "FAIL: a GRU beyond the memory limit (exit $rc): $out"
    failures=$((failures + 1))
fi
# export --format c never replaces its own input, even with --force
mkdir -p "$work/xc" && cp "$good" "$work/xc/nav_robot.c"
expect_error "is the input file itself" \
    export --agent "$work/xc/nav_robot.c" --format c --out "$work/xc" --force
cmp -s "$good" "$work/xc/nav_robot.c" ||
    { echo "FAIL: export --format c replaced its input"; failures=$((failures + 1)); }

cmp -s "$good" "$work/good.copy" || {
    echo "FAIL: a failed command changed the earlier good agent"
    failures=$((failures + 1))
}
# A short evaluation that works, with all keys present.
"$nav" eval --agent "$good" --seed 3 --episodes-per-set 1 --out "$work/e" --progress 0 >/dev/null ||
    { echo "FAIL: eval of the good agent"; failures=$((failures + 1)); }
for key in overall sets episodes success_rate reward_mean reward_std length_mean length_std \
    collision_steps_mean; do
    grep -q "\"$key\"" "$work/e/eval.json" || { echo "FAIL: eval.json lacks $key"; failures=$((failures + 1)); }
done
# A short search with the shipped agent (the default), twice: the same seed, the same file.
for run in s1 s2; do
    "$nav" search --maps 2 --seed 7 --out "$work/$run" --progress 0 --pictures 1 >/dev/null ||
        { echo "FAIL: search with the shipped agent"; failures=$((failures + 1)); }
done
cmp -s "$work/s1/search.json" "$work/s2/search.json" ||
    { echo "FAIL: the same seed gave different search.json"; failures=$((failures + 1)); }
for key in episodes success_rate steps_mean steps_std explored_fraction_mean; do
    grep -q "\"$key\"" "$work/s1/search.json" ||
        { echo "FAIL: search.json lacks $key"; failures=$((failures + 1)); }
done
[ -s "$work/s1/map-0.svg" ] && [ ! -e "$work/s1/map-1.svg" ] ||
    { echo "FAIL: search --pictures 1 should draw map-0.svg only"; failures=$((failures + 1)); }
# ... and a later search into the same folder leaves none of an earlier one's pictures
touch "$work/s1/map-01.svg" "$work/s1/notes.svg"
"$nav" search --maps 2 --seed 8 --out "$work/s1" --progress 0 --pictures 0 --baseline random \
    --force >/dev/null || { echo "FAIL: search --pictures 0"; failures=$((failures + 1)); }
[ ! -e "$work/s1/map-0.svg" ] && [ -e "$work/s1/map-01.svg" ] && [ -e "$work/s1/notes.svg" ] ||
    { echo "FAIL: a search kept an earlier search's map-0.svg, or removed a file not its own"
      failures=$((failures + 1)); }
# The contact model: bad names refused, a run's choice recorded in its config and agent, and
# evaluation following the agent unless told otherwise.
expect_error "--contact: 'soft' is not axes or rigid" train --contact soft --out "$work/x"
expect_error "--contact: 'soft' is not axes or rigid" eval --agent "$good" --seed 1 --contact soft --out "$work/x"
expect_error "--physics: 'webots' is not kinematic or ode" train --physics webots --out "$work/x"
expect_error "--contact cannot be combined with --resume" train --resume "$work/good" --contact rigid
expect_error "'contact' = \"soft\", expected axes or rigid" \
    train --out "$work/x" --config <(echo '{"contact": "soft"}')
"$nav" train --steps 2048 --contact rigid --out "$work/rigid" --progress 0 \
    --config <(echo '{"ppo": {"n_envs": 2, "n_steps": 256, "batch_size": 128,
               "n_epochs": 1}, "network": {"actor": [8], "critic": [8]}}') >/dev/null 2>&1 ||
    { echo "FAIL: train --contact rigid"; failures=$((failures + 1)); }
grep -q '"contact": "rigid"' "$work/rigid/config.json" ||
    { echo "FAIL: config.json does not record contact rigid"; failures=$((failures + 1)); }
"$nav" eval --agent "$work/rigid/agent.mrl" --seed 3 --episodes-per-set 1 --progress 0 \
    --out "$work/rigid-eval" >/dev/null 2>&1 &&
    grep -q '"contact": "rigid"' "$work/rigid-eval/eval.json" ||
    { echo "FAIL: eval of a rigid-contact agent does not run on rigid contact"
      failures=$((failures + 1)); }
"$nav" eval --agent "$work/rigid/agent.mrl" --seed 3 --episodes-per-set 1 --progress 0 \
    --contact axes --out "$work/axes-eval" >/dev/null 2>&1 &&
    ! grep -q '"contact"' "$work/axes-eval/eval.json" ||
    { echo "FAIL: eval --contact axes of a rigid agent"; failures=$((failures + 1)); }
if [ $failures -gt 0 ]; then
    echo "$failures CLI check(s) failed"
    exit 1
fi
echo "all maskrl-nav bad-input checks passed"
