#!/usr/bin/env bash
# scripts/check-setup.sh must fail, naming the package, when a build used a file from a package
# that setup.sh does not install, and pass when setup.sh's list has it. The case is the one a
# fresh machine hit: oneDNN's CMake package finding libOpenCL.so (ocl-icd-opencl-dev).
# Usage: check-setup-test.sh <maskrl source dir> <scratch dir>; exit 77 (skipped) without the file.
set -euo pipefail
src=$1
work=$2
lib=/usr/lib/x86_64-linux-gnu/libOpenCL.so
[ -e "$lib" ] || { echo "skipped: $lib is not installed (ocl-icd-opencl-dev)"; exit 77; }
rm -rf "$work"
mkdir -p "$work"
printf 'OpenCL_LIBRARY:FILEPATH=%s\nCMAKE_CXX_COMPILER:FILEPATH=/usr/bin/c++\n' "$lib" > "$work/CMakeCache.txt"
base="cmake ninja-build g++ libeigen3-dev libdnnl-dev"
if out=$(MASKRL_SETUP_PACKAGES="$base" bash "$src/scripts/check-setup.sh" "$work"); then
    echo "$out"; echo "FAIL: the check passed without ocl-icd-opencl-dev in the list"; exit 1
fi
echo "$out"
grep -q "libOpenCL.so, from the Debian package ocl-icd-opencl-dev" <<< "$out" || { echo "FAIL: package not named"; exit 1; }
out=$(MASKRL_SETUP_PACKAGES="$base ocl-icd-opencl-dev" bash "$src/scripts/check-setup.sh" "$work") ||
    { echo "$out"; echo "FAIL: the check failed with ocl-icd-opencl-dev in the list"; exit 1; }
echo "$out"
