#!/usr/bin/env bash
# maskrl-nav against a crafted agent, hard links at the names it writes, outputs that the end
# would refuse, strict flags and JSON, a run stopped and mixed with another, and SIGINT /
# SIGTERM (issue 33). Usage: nav-reliability.sh <maskrl-nav> <scratch dir>
set -uo pipefail
nav=$1
work=$2
rm -rf "$work"
mkdir -p "$work"
failures=0

fail() {
    echo "FAIL: $*"
    failures=$((failures + 1))
}

expect_error() {  # message-substring, args...
    local want=$1
    shift
    local out rc
    out=$("$nav" "$@" 2>&1 >/dev/null)
    rc=$?
    if [ $rc -eq 0 ]; then
        fail "(exit 0) maskrl-nav $*"
    elif ! grep -qF -- "$want" <<<"$out"; then
        fail "(message) maskrl-nav $*"
        echo "   wanted: $want"
        echo "   got:    $out"
    fi
}

# fnv1a64 of a file's bytes but its last 8, written into those 8 (little-endian), as the
# checkpoint format wants: a crafted file then passes the checksum. Bash's 64-bit arithmetic
# wraps like the C++ does.
repair_checksum() {
    local file=$1 size h=$((0xcbf29ce484222325)) byte i
    size=$(stat -c %s "$file")
    for byte in $(head -c $((size - 8)) "$file" | od -An -v -tu1); do
        h=$(((h ^ byte) * 0x100000001b3))
    done
    local tail=""
    for i in 0 1 2 3 4 5 6 7; do tail+=$(printf '\\%03o' $(((h >> (8 * i)) & 255))); done
    printf "$tail" | dd of="$file" bs=1 seek=$((size - 8)) conv=notrunc status=none
}

tiny='{"ppo": {"n_envs": 2, "n_steps": 256, "batch_size": 128, "n_epochs": 1}, "network":
    {"actor": [8], "critic": [8]}}'
"$nav" train --steps 2048 --out "$work/good" --progress 0 --config <(echo "$tiny") \
    >/dev/null 2>&1 || { echo "FAIL: could not train the small agent"; exit 1; }
good="$work/good/agent.mrl"

# 1. A crafted space with a valid checksum (the kind word of the "space" section set to
# MultiDiscrete, its one component still 5) is refused by every subcommand, naming the file,
# before any output exists.
crafted="$work/crafted.mrl"
cp "$good" "$crafted"
at=$(grep -obUa "space" "$crafted" | head -1 | cut -d: -f1)
printf '\001' | dd of="$crafted" bs=1 seek=$((at + 5 + 8 + 4)) conv=notrunc status=none
repair_checksum "$crafted"
why="$crafted (space): the policy's action space is MultiDiscrete([5]), the environment's is"
why+=" Discrete(5)"
expect_error "$why" eval --agent "$crafted" --seed 1 --out "$work/c-eval"
expect_error "$why" search --agent "$crafted" --seed 1 --maps 1 --out "$work/c-search"
expect_error "$why" render --agent "$crafted" --set 0 --seed 1 --out "$work/c-render.svg"
expect_error "$why" export --agent "$crafted" --out "$work/c-export.mrl"
expect_error "$why" export --agent "$crafted" --format c --out "$work/c-export-c"
for out in c-eval c-search c-render.svg c-export.mrl c-export-c; do
    [ ! -e "$work/$out" ] || fail "a crafted agent left $out behind"
done

# 2. Hard links. At the lock file: refused, the file it shares untouched.
echo precious >"$work/victim"
for cmd in eval search train; do
    dir="$work/lock-$cmd"
    mkdir -p "$dir"
    ln "$work/victim" "$dir/.maskrl-lock"
    case $cmd in
    eval) args=(eval --agent "$good" --seed 1 --episodes-per-set 1 --progress 0) ;;
    search) args=(search --agent "$good" --seed 1 --maps 1 --progress 0) ;;
    train) args=(train --steps 512 --progress 0 --config "$work/tiny.json") ;;
    esac
    echo "$tiny" >"$work/tiny.json"
    expect_error "$dir/.maskrl-lock has " "${args[@]}" --out "$dir"
    [ "$(cat "$work/victim")" = precious ] || fail "$cmd wrote through a hard link at .maskrl-lock"
done
# At every name written by renaming a new file over it: the name is replaced, the file it
# shared keeps its bytes.
links() {  # dir names...: a hard link to the victim at each name
    local dir=$1 name
    shift
    mkdir -p "$dir"
    for name in "$@"; do rm -f "$dir/$name" && ln "$work/victim" "$dir/$name"; done
}
links "$work/l-eval" episodes.csv eval.json
"$nav" eval --agent "$good" --seed 1 --episodes-per-set 1 --progress 0 --out "$work/l-eval" \
    --force >/dev/null 2>&1 || fail "eval beside hard links"
links "$work/l-search" search.json map-0.svg
"$nav" search --agent "$good" --seed 1 --maps 1 --progress 0 --out "$work/l-search" \
    --force >/dev/null 2>&1 || fail "search beside hard links"
links "$work/l-render" map.svg
"$nav" render --set 0 --seed 1 --out "$work/l-render/map.svg" --force >/dev/null 2>&1 ||
    fail "render over a hard link"
links "$work/l-export" agent.mrl
"$nav" export --agent "$good" --out "$work/l-export/agent.mrl" --force >/dev/null 2>&1 ||
    fail "export over a hard link"
links "$work/l-export-c" nav_policy.h nav_policy.c nav_robot.h nav_robot.c
"$nav" export --agent "$good" --format c --out "$work/l-export-c" --force >/dev/null 2>&1 ||
    fail "export --format c over hard links"
links "$work/l-train" agent.mrl best.mrl config.json train.csv train.csv.part curves.svg
"$nav" train --steps 512 --eval-every 256 --eval-maps-per-set 1 --out "$work/l-train" --force \
    --progress 0 --config "$work/tiny.json" >/dev/null 2>&1 || fail "train --force over hard links"
[ "$(cat "$work/victim")" = precious ] || fail "a write went through a hard link"
# the victim keeps its own name and the three lock files: every other name was replaced
links_now=$(stat -c %h "$work/victim")
[ "$links_now" = 4 ] || fail "victim has $links_now links, not 4"

# 3. Running out of memory while reading an agent names the file (a sparse 900 MB file under
# a 500 MB address-space limit), instead of a bare std::bad_alloc.
truncate -s 900M "$work/huge.mrl"
out=$( (ulimit -v 500000
    "$nav" eval --agent "$work/huge.mrl" --seed 1 --out "$work/x" 2>&1 >/dev/null) )
grep -qF "$work/huge.mrl: not enough memory to read it" <<<"$out" ||
    fail "out of memory reading an agent: $out"
rm -f "$work/huge.mrl"

# 5. Outputs checked before the work, written all or none; empty paths refused up front.
mkdir -p "$work/o-eval" && ln -s "$work/victim" "$work/o-eval/eval.json"
expect_error "o-eval/eval.json is a symbolic link" \
    eval --agent "$good" --seed 1 --episodes-per-set 100 --progress 0 --out "$work/o-eval"
[ ! -e "$work/o-eval/episodes.csv" ] || fail "eval wrote episodes.csv before refusing eval.json"
mkdir -p "$work/o-search" && ln -s "$work/victim" "$work/o-search/map-1.svg"
expect_error "o-search/map-1.svg is a symbolic link" \
    search --agent "$good" --seed 1 --maps 4 --progress 0 --out "$work/o-search"
[ ! -e "$work/o-search/search.json" ] || fail "search wrote before refusing map-1.svg"
mkdir -p "$work/o-c" && ln -s "$work/victim" "$work/o-c/nav_robot.c"
expect_error "o-c/nav_robot.c is a symbolic link" \
    export --agent "$good" --format c --out "$work/o-c" --force
[ -z "$(ls "$work/o-c" | grep -v nav_robot.c)" ] || fail "export --format c wrote some of its files"
expect_error "--out: an empty path" render --set 0 --seed 1 --out ""
expect_error "--out: an empty path" export --agent "$good" --out ""
expect_error "--out: an empty path" eval --agent "$good" --seed 1 --out ""

# 6. Strict flags and JSON.
expect_error "--progress 'nan' is not a number of seconds" \
    eval --agent "$good" --seed 1 --progress nan --out "$work/x"
expect_error "--progress 'inf' is not a number of seconds" train --progress inf --out "$work/x"
expect_error "--config: an empty path" train --config "" --out "$work/x"
expect_error "key 'ppo.gamma' given twice" \
    train --out "$work/x" --config <(echo '{"ppo": {"gamma": 0.9, "gamma": 0.5}}')
expect_error "a NUL byte at offset 11" train --out "$work/x" --config <(printf '{"seed": 5}\0junk')
[ ! -e "$work/x" ] || fail "a refused train created its folder"

# 4. One run per folder: train --force over an earlier run, killed before its first stage
# ends, leaves none of the earlier run (and --resume says there is nothing to resume yet).
cp -r "$work/good" "$work/mixed"
"$nav" train --steps 400000 --out "$work/mixed" --force --progress 0 --config <(echo "$tiny") \
    >/dev/null 2>&1 &
pid=$!
for _ in $(seq 100); do [ -s "$work/mixed/train.csv.part" ] && break; sleep 0.05; done
kill -9 $pid 2>/dev/null
wait $pid 2>/dev/null
[ ! -e "$work/mixed/agent.mrl" ] && [ ! -e "$work/mixed/train.csv" ] ||
    fail "train --force killed early left the earlier run's agent.mrl or train.csv"
expect_error "holds no checkpoint (agent.mrl) yet" train --resume "$work/mixed"

# 7. SIGTERM and SIGINT: training stops after the iteration in progress, saying what it kept
# and how to go on; no temporary file stays.
rm -rf "$work/stopped"
"$nav" train --out "$work/stopped" --progress 0 --config <(echo '{"ppo": {"n_envs": 2,
    "n_steps": 64, "batch_size": 64, "n_epochs": 1}, "network": {"actor": [8], "critic": [8]},
    "curriculum": [{"map": "corridor", "obstacles": 2, "target_min": 2, "target_max": 2,
    "steps": 128}, {"map": "corridor", "obstacles": 2, "target_min": 2, "target_max": 2,
    "steps": 1000000}]}') >/dev/null 2>"$work/stopped.err" &
pid=$!
for _ in $(seq 200); do [ -e "$work/stopped/agent.mrl" ] && break; sleep 0.05; done
sleep 0.1
kill -TERM $pid
wait $pid
rc=$?
[ $rc -eq 143 ] || fail "train after SIGTERM: exit $rc, not 143"
grep -qF "stopped by SIGTERM at" "$work/stopped.err" &&
    grep -qF "kept $work/stopped/agent.mrl, the checkpoint at the end of stage 1" \
        "$work/stopped.err" &&
    grep -qF "continue with: maskrl-nav train --resume $work/stopped" "$work/stopped.err" ||
    fail "train's SIGTERM line: $(cat "$work/stopped.err")"
[ "$(wc -l <"$work/stopped.err")" -le 2 ] ||
    fail "more than the stop line: $(cat "$work/stopped.err")"
ls -a "$work/stopped" | grep -q '\.tmp-' && fail "SIGTERM left a temporary file"
"$nav" eval --agent "$work/stopped/agent.mrl" --seed 1 --episodes-per-set 1 --progress 0 \
    --out "$work/stopped-eval" >/dev/null 2>&1 ||
    fail "the checkpoint kept at SIGTERM does not load"
# an evaluation stops at once, writing nothing
"$nav" eval --agent "$good" --seed 1 --episodes-per-set 100000 --progress 0 \
    --out "$work/eval-stopped" >/dev/null 2>"$work/eval-stopped.err" &
pid=$!
for _ in $(seq 100); do [ -e "$work/eval-stopped/.maskrl-lock" ] && break; sleep 0.05; done
sleep 0.2
kill -INT $pid
wait $pid
rc=$?
[ $rc -eq 130 ] || fail "eval after SIGINT: exit $rc, not 130"
grep -qF "stopped by SIGINT before its outputs were written: none was written" \
    "$work/eval-stopped.err" || fail "eval's SIGINT line: $(cat "$work/eval-stopped.err")"
[ -z "$(ls "$work/eval-stopped")" ] || fail "eval stopped by SIGINT left $(ls "$work/eval-stopped")"

if [ $failures -gt 0 ]; then
    echo "$failures reliability check(s) failed"
    exit 1
fi
echo "all maskrl-nav reliability checks passed"
