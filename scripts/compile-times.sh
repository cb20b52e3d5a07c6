#!/usr/bin/env bash
# Front-end cost of including maskrl's headers: user CPU seconds of `g++ -std=c++20 -O2
# -fsyntax-only` on a one-line file per header (best of N runs, default 3), and of maskrl-nav's
# heaviest source files. Usage: scripts/compile-times.sh [runs]
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:-3}
cxx=${CXX:-g++}
flags=(-std=c++20 -O2 -fsyntax-only -Iinclude -I/usr/include/eigen3 -Iexamples/nav)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

best_of() {  # file: prints the smallest user CPU time over $runs runs
    local best=""
    for _ in $(seq "$runs"); do
        /usr/bin/time -f "%U" -o "$tmp/t" "$cxx" "${flags[@]}" "$1" >/dev/null
        t=$(cat "$tmp/t")
        if [ -z "$best" ] || awk "BEGIN{exit !($t < $best)}"; then best=$t; fi
    done
    echo "$best"
}

printf "%-58s %s\n" "translation unit" "user CPU (s)"
for includes in "Eigen/Core" "Eigen/Dense" "maskrl/environment.hpp maskrl/mask.hpp" \
    "maskrl/gae.hpp" "maskrl/mlp.hpp" "maskrl/ppo.hpp" "maskrl/maskrl.hpp"; do
    : >"$tmp/tu.cpp"
    for h in $includes; do echo "#include <$h>" >>"$tmp/tu.cpp"; done
    printf "%-58s %s\n" "#include ${includes// / + }" "$(best_of "$tmp/tu.cpp")"
done
for f in examples/demo/masked_grid.cpp examples/nav/commands/train.cpp \
    examples/nav/commands/eval.cpp examples/nav/main.cpp; do
    printf "%-58s %s\n" "$f" "$(best_of "$f")"
done
