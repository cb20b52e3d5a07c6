#!/usr/bin/env bash
# Sets up, builds and runs the flagship job: the shipped advanced-mask agent on the paper's
# 600-map evaluation (fixed evaluation seed), the mask-only baseline beside it, and pictures
# of one map with the agent's trajectory, and the search use case (the agent looking for a
# rubber duck, with frontier targets and with the random-target baseline). Results go to out/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
build=${MASKRL_BUILD_DIR:-build}
cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build "$build" --target maskrl-nav
nav="$build/examples/maskrl-nav"
seed=20261212
echo
echo "== shipped agent (models/nav-advanced.mrl), 600 evaluation maps, seed $seed =="
"$nav" eval --agent models/nav-advanced.mrl --seed "$seed" --out out/eval-advanced
echo
echo "== mask only: uniform over the actions the advanced mask allows =="
"$nav" eval --policy random --mask advanced --seed "$seed" --out out/eval-mask-only
for set in 1 5; do
    "$nav" render --set "$set" --seed "$seed" --agent models/nav-advanced.mrl \
        --out "out/trajectory-set$set.svg" --force
done
echo
echo "== search: find the duck on 100 random 25-obstacle maps (docs/SEARCH.md) =="
"$nav" search --agent models/nav-advanced.mrl --maps 100 --seed "$seed" --out out/search
"$nav" search --agent models/nav-advanced.mrl --maps 100 --seed "$seed" --baseline random \
    --out out/search-random
echo
echo "results: out/eval-advanced/eval.json, out/eval-mask-only/eval.json, out/search*/search.json;"
echo "pictures: out/*.svg, out/search*/map-*.svg"
