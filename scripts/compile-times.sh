#!/usr/bin/env bash
# Front-end cost of including maskrl's headers: user CPU seconds of `g++ -std=c++20 -O2
# -fsyntax-only` on a one-line file per header (best of N runs, default 3), and of maskrl-nav's
# heaviest source files; then the whole compile (`-O3 -c`) of the README's sample beside
# `#include <Eigen/Dense>` alone, with and without the networks and PPO's learner compiled once
# elsewhere (MASKRL_EXTERN_TEMPLATES, as a program linking maskrl::instances compiles it), and
# that instances.cpp itself.
# Usage: scripts/compile-times.sh [runs]
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:-3}
cxx=${CXX:-g++}
flags=(-std=c++20 -O2 -fsyntax-only -Iinclude -I/usr/include/eigen3 -Iexamples/nav)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

best_of() {  # file [extra flags]: prints the smallest user CPU time over $runs runs
    local best="" file=$1
    shift
    for _ in $(seq "$runs"); do
        /usr/bin/time -f "%U" -o "$tmp/t" "$cxx" "${flags[@]}" "$@" "$file" >/dev/null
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

# The README's sample, as a user compiles it (its first C++ block, kept in step with README.md).
flags=(-std=c++20 -O3 -c -o /dev/null -Iinclude -I/usr/include/eigen3)
awk '/^```cpp$/{f=1;next} /^```$/{if(f)exit} f' README.md >"$tmp/readme.cpp"
printf '#include <Eigen/Dense>\nint main() {}\n' >"$tmp/dense.cpp"
printf "\n%-58s %s\n" "whole compile, -O3 -c" "user CPU (s)"
printf "%-58s %s\n" "#include <Eigen/Dense> alone" "$(best_of "$tmp/dense.cpp")"
printf "%-58s %s\n" "README sample (Corridor + Ppo::iterate)" "$(best_of "$tmp/readme.cpp")"
printf "%-58s %s\n" "README sample with maskrl::instances" \
    "$(best_of "$tmp/readme.cpp" -DMASKRL_EXTERN_TEMPLATES)"
printf "%-58s %s\n" "src/instances.cpp (once per program)" "$(best_of src/instances.cpp)"
