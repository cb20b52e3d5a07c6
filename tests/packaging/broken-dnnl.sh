#!/usr/bin/env bash
# A oneDNN whose CMake package config is installed but broken (as Debian's libdnnl-dev is
# without ocl-icd-opencl-dev: its dnnl-config.cmake requires a package that is not there) must
# turn the bf16 backend off with one line, both in maskrl's own configure and in a consumer's
# find_package(maskrl), and never fail either.
# Usage: broken-dnnl.sh <maskrl source dir> <scratch dir>
set -euo pipefail
src=$1
work=$2
rm -rf "$work"
mkdir -p "$work/fake-dnnl"
gen=()
command -v ninja >/dev/null && gen=(-G Ninja)
cat > "$work/fake-dnnl/dnnl-config.cmake" <<'CMAKE'
# What Debian's file does when OpenCL's files are missing: a required package not found.
find_package(MaskrlTestMissingOpenCL REQUIRED)
CMAKE
echo 'set(PACKAGE_VERSION 2.6.3)' > "$work/fake-dnnl/dnnl-config-version.cmake"
expect='maskrl: oneDNN is installed but unusable .*: the bf16 backend \(maskrl::dnnl\) off'

# maskrl's own configure with the broken package.
cmake -S "$src" -B "$work/own" "${gen[@]}" -Ddnnl_DIR="$work/fake-dnnl" -DMASKRL_BUILD_TESTS=OFF \
    -DMASKRL_BUILD_EXAMPLES=OFF -DMASKRL_BUILD_BENCHMARKS=OFF -DMASKRL_MPI=OFF \
    >"$work/own.log" 2>&1 || { cat "$work/own.log"; echo "FAIL: maskrl's configure failed"; exit 1; }
grep -Eq "$expect" "$work/own.log" || { cat "$work/own.log"; echo "FAIL: no line saying the backend is off"; exit 1; }
[ "$(grep -c 'maskrl: oneDNN' "$work/own.log")" -eq 1 ] || { echo "FAIL: more than one line"; exit 1; }
grep -q 'bf16 backend (maskrl::dnnl) is built' "$work/own.log" && { echo "FAIL: backend built"; exit 1; }

# A consumer's find_package(maskrl) of a maskrl installed with the backend, when oneDNN breaks
# afterwards. Without a working oneDNN here there is no backend to install: the own-configure
# half above is then the whole test.
cmake -S "$src" -B "$work/maskrl" "${gen[@]}" -DMASKRL_BUILD_TESTS=OFF -DMASKRL_BUILD_EXAMPLES=OFF \
    -DMASKRL_BUILD_BENCHMARKS=OFF -DMASKRL_MPI=OFF >"$work/install.log" 2>&1
cmake --install "$work/maskrl" --prefix "$work/prefix" >>"$work/install.log"
if [ ! -f "$work/prefix/share/cmake/maskrl/maskrlDnnlTargets.cmake" ]; then
    echo "broken-dnnl: maskrl's configure turned the backend off; no working oneDNN to install a backend with, consumer half not run"
    exit 0
fi
cat > "$work/CMakeLists.txt" <<'CMAKE'
cmake_minimum_required(VERSION 3.21)
project(broken_dnnl_consumer LANGUAGES CXX)
find_package(maskrl CONFIG REQUIRED)
if(maskrl_dnnl_FOUND OR TARGET maskrl::dnnl)
    message(FATAL_ERROR "maskrl::dnnl offered although oneDNN is broken")
endif()
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE maskrl::maskrl)
CMAKE
printf '#include <maskrl/maskrl.hpp>\nint main() { return maskrl::Mask<3>::all().count() == 3 ? 0 : 1; }\n' \
    > "$work/main.cpp"
cmake -S "$work" -B "$work/consumer" "${gen[@]}" -DCMAKE_PREFIX_PATH="$work/prefix" \
    -Ddnnl_DIR="$work/fake-dnnl" >"$work/consumer.log" 2>&1 \
    || { cat "$work/consumer.log"; echo "FAIL: the consumer's configure failed"; exit 1; }
grep -Eq "$expect" "$work/consumer.log" || { cat "$work/consumer.log"; echo "FAIL: consumer: no line"; exit 1; }
cmake --build "$work/consumer" >>"$work/consumer.log"
"$work/consumer/consumer"
echo "broken-dnnl: maskrl's configure and a consumer's find_package(maskrl) both turned the backend off"
