#!/usr/bin/env bash
# An ODE that is there but does not build a program (here: a header that stops the compiler and
# an empty library, found first through ODE_ROOT) must turn the ODE robot model off with one
# line naming libode-dev, in maskrl's own configure and in a consumer's find_package(maskrl),
# and fail neither.
# Usage: broken-ode.sh <maskrl source dir> <scratch dir>
set -euo pipefail
src=$1
work=$2
rm -rf "$work"
mkdir -p "$work/fake-ode/include/ode" "$work/fake-ode/lib"
gen=()
command -v ninja >/dev/null && gen=(-G Ninja)
echo '#error "this ODE is broken on purpose"' > "$work/fake-ode/include/ode/ode.h"
: > "$work/fake-ode/lib/libode.so"
expect='maskrl: ODE is installed but unusable .*apt-get install libode-dev.*: the ODE robot model \(maskrl::ode\) off'
fail() { cat "$1"; echo "FAIL: $2"; exit 1; }
minimal=(-DMASKRL_BUILD_TESTS=OFF -DMASKRL_BUILD_EXAMPLES=OFF -DMASKRL_BUILD_BENCHMARKS=OFF
    -DMASKRL_MPI=OFF -DMASKRL_DNNL=OFF -DMASKRL_BLAS=OFF)

cmake -S "$src" -B "$work/own" "${gen[@]}" "${minimal[@]}" -DODE_ROOT="$work/fake-ode" \
    >"$work/own.log" 2>&1 || fail "$work/own.log" "maskrl's configure failed"
grep -Eq "$expect" "$work/own.log" || fail "$work/own.log" "no line saying the ODE model is off"
[ "$(grep -c 'maskrl: ODE' "$work/own.log")" -eq 1 ] || fail "$work/own.log" "more than one line"

# A consumer of a maskrl installed with the ODE model, when ODE is broken afterwards.
cmake -S "$src" -B "$work/maskrl" "${gen[@]}" "${minimal[@]}" >"$work/install.log" 2>&1
cmake --install "$work/maskrl" --prefix "$work/prefix" >>"$work/install.log"
if [ ! -f "$work/prefix/share/cmake/maskrl/maskrlOdeTargets.cmake" ]; then
    echo "broken-ode: no working ODE here to install the model with; consumer half not run"
    exit 0
fi
cat > "$work/CMakeLists.txt" <<'CMAKE'
cmake_minimum_required(VERSION 3.21)
project(broken_ode_consumer LANGUAGES CXX)
find_package(maskrl CONFIG REQUIRED)
if(maskrl_ode_FOUND OR TARGET maskrl::ode)
    message(FATAL_ERROR "maskrl::ode offered although ODE is broken")
endif()
CMAKE
cmake -S "$work" -B "$work/consumer" "${gen[@]}" -DCMAKE_PREFIX_PATH="$work/prefix" \
    -DODE_ROOT="$work/fake-ode" >"$work/consumer.log" 2>&1 \
    || fail "$work/consumer.log" "the consumer's configure failed"
grep -Eq "$expect" "$work/consumer.log" || fail "$work/consumer.log" "consumer: no line"
# And with the real ODE the consumer gets maskrl::ode.
mkdir -p "$work/good"
cat > "$work/good/CMakeLists.txt" <<'CMAKE'
cmake_minimum_required(VERSION 3.21)
project(good_ode_consumer LANGUAGES CXX)
find_package(maskrl CONFIG REQUIRED)
if(NOT maskrl_ode_FOUND OR NOT TARGET maskrl::ode)
    message(FATAL_ERROR "maskrl::ode missing although ODE works")
endif()
CMAKE
cmake -S "$work/good" -B "$work/good/build" "${gen[@]}" -DCMAKE_PREFIX_PATH="$work/prefix" \
    >"$work/good.log" 2>&1 || fail "$work/good.log" "the working consumer's configure failed"
echo "broken-ode: maskrl's configure and a consumer's find_package(maskrl) both turned the model off"
