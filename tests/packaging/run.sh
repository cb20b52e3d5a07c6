#!/usr/bin/env bash
# Builds the consumer project against maskrl in each of the three supported ways, or in the one
# named. Usage: run.sh <maskrl source dir> <scratch dir> [subdirectory|fetchcontent|package]
set -euo pipefail
src=$1
work=$2
only=${3:-}
rm -rf "$work"
mkdir -p "$work"
gen=()
command -v ninja >/dev/null && gen=(-G Ninja)

for via in subdirectory fetchcontent; do
    [ -z "$only" ] || [ "$only" = "$via" ] || continue
    cmake -S "$src/tests/packaging/consumer" -B "$work/$via" "${gen[@]}" -DMASKRL_VIA=$via \
        -DMASKRL_SOURCE_DIR="$src" >"$work/$via.log"
    cmake --build "$work/$via" >>"$work/$via.log"
    "$work/$via/consumer"
done

if [ -n "$only" ] && [ "$only" != package ]; then
    echo "packaging: the $only consumer built and ran"
    exit 0
fi
# The installed package: configure maskrl alone, install it, then find_package it.
cmake -S "$src" -B "$work/maskrl" "${gen[@]}" -DMASKRL_BUILD_TESTS=OFF \
    -DMASKRL_BUILD_EXAMPLES=OFF -DMASKRL_BUILD_BENCHMARKS=OFF -DMASKRL_INSTALL=ON \
    >"$work/install.log"
cmake --install "$work/maskrl" --prefix "$work/prefix" >>"$work/install.log"
cmake -S "$src/tests/packaging/consumer" -B "$work/package" "${gen[@]}" -DMASKRL_VIA=package \
    -DCMAKE_PREFIX_PATH="$work/prefix" >"$work/package.log"
cmake --build "$work/package" >>"$work/package.log"
"$work/package/consumer"
# maskrl::instances took effect: squad.cpp calls PPO's update without compiling it
symbols=$(nm -C "$work/package/CMakeFiles/squad.dir/squad.cpp.o")
if ! grep -q ' U maskrl::BasicPpoLearner<float>::update(' <<<"$symbols"; then
    echo "packaging: squad.cpp compiled PPO's learner itself: maskrl::instances had no effect" >&2
    exit 1
fi
# train and save in one process, load and act in another
"$work/package/squad" train "$work/package/squad.mrl"
"$work/package/squad" act "$work/package/squad.mrl"
echo "packaging: the ${only:-subdirectory, fetchcontent and find_package} consumer(s) built and ran"
